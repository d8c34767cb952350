"""`compare --simulate` on a friction session: the parameter file's friction model and force balance over the
session's measured motion, the friction force compared -- by refine's session model, so compare, refine's
"before" and identify-friction give one number (the conditioning, the compared points and the noise floor of
identify/compared.py).

The error is model - measured (compare's sim - rig), on the compared points of the whole session.
"""
from __future__ import annotations

import math

import numpy as np

from .session import FIT, FRICTION


def friction_comparison(bag, params, rig_terms=None) -> dict:
    """compare's report of a friction session: {"kind", "signals": {signal: entry}, "settings", "notes"}; the
    entry holds count, rmse, mae, max_abs, mean, std (model - measured), the noise floor and the ratio to it."""
    from .core import build_session_model

    sm = build_session_model([bag], [], params, rig_terms=rig_terms, calibrate=False, kind=FRICTION, split=None)
    records = sm.predict((), {}, FIT)
    signal = sm.signal
    error = np.concatenate([r.predicted[signal] - r.measured[signal] for r in records])
    floor = sm.noise_floors()[FIT][signal]
    rmse = float(np.sqrt(np.mean(error * error)))
    entry = {"unit": sm.units[signal], "count": int(error.size), "rmse": rmse, "mae": float(np.mean(np.abs(error))),
             "max_abs": float(np.max(np.abs(error))), "mean": float(np.mean(error)), "std": float(np.std(error)),
             "lag_s": math.nan, "noise_floor": floor.rms, "noise_ratio": floor.ratio(rmse),
             "noise_floor_method": floor.method, "dropped_outside": 0, "dropped_gap": 0}
    return {"kind": FRICTION, "plan": sm.plan, "signals": {signal: entry}, "settings": sm.settings.as_dict(),
            "notes": list(sm.notes)}
