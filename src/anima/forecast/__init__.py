"""Diverse human motion forecasting (thesis ch. 8-9): a GRU CVAE, the DSF (DPP) sampler and DLow.

Modules: ``data`` (datasets and windows), ``cvae`` (the reusable past -> future generator), ``losses``
(pure loss functions), ``dsf`` and ``dlow`` (samplers over a frozen CVAE), ``train`` / ``evaluate`` (loops),
``viz`` (stick-figure videos; never imported by evaluation code), ``commands`` (the CLI group).
"""
