"""The selection rules of refine in one place, used by the search, the plausibility check and the sources.

A candidate is selected only if it lowers the BIC by BIC_MARGIN (twice the usual "very strong evidence"
threshold, as the fit also picked the candidate) and the held-out RMSE by HOLDOUT_MARGIN (2 %); values the
model cannot run with are `model_rejects()` errors, which every search treats as a rejected point.
"""
from __future__ import annotations

BIC_MARGIN = 20.0
HOLDOUT_MARGIN = 0.02


def model_rejects():
    """The errors that mean "the model cannot be run with these values": a parameter combination the rig file's
    validation rejects (ConfigError, e.g. friction K_f v_b^e >= 1 while K_f and v_b are fitted together), a
    diverging simulation, a non-physical value (ValueError)."""
    from ..errors import ConfigError, SimulationError

    return (ConfigError, SimulationError)
