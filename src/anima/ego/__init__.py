"""Egocentric pose (thesis ch. 4 and 7): a virtual world seen from a head camera, optical flow, the PoseReg
state regressor that estimates the wearer's body from it, that estimate followed in physics by the universal
tracker with a value-based fail-safe (:mod:`.tracked`), and forecasting baselines (:mod:`.forecast`)
(``anima ego``)."""
