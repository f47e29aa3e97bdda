"""Egocentric pose (thesis ch. 4 and 7): a virtual world seen from a head camera, optical flow, and the
PoseReg state regressor that estimates the wearer's body from it (``anima ego``)."""
