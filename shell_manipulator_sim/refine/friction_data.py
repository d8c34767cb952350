"""The data of a friction session (refine/friction_session.py): a conditioned record and its compared samples,
the conditioning (the identification's: identify/compared.py), the settings line of a run, the friction
values a parameter file accepts, and the friction multiplier at every sample."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numba
import numpy as np

from ..identify.conditioning import lowpass
from ..identify.data import IdentificationData, condition, required_signals
from ..identify.names import speed_text
from ..identify.rig_terms import RigTerms
from ..model import friction as fr
from .session import read_source, source_name


# friction.<name> of the GMS law -> its slot of the friction vector
GMS_SLOTS = {"hysteresis": fr.HYSTERESIS, "gms_length": fr.GMS_LENGTH, "gms_elements": fr.GMS_ELEMENTS}


def raw_friction(fp_raw: np.ndarray, data: IdentificationData) -> np.ndarray:
    """F_raw over a conditioned motion: identify's batch simulator, or the GMS law where it is switched on
    (model/gms_friction.py)."""
    from ..identify.batch import prepare_inputs, simulate_force
    from ..model import gms_friction

    if gms_friction.applies(fp_raw):
        return gms_friction.simulate(fp_raw, data.v, data.dt, data.session_starts())
    return simulate_force(fp_raw, prepare_inputs(data, fp_raw))


@numba.njit(cache=True)
def multiplier_series(v, x, t, p_A, p_B, fp):
    """model/friction.py's force_multiplier at every sample."""
    out = np.empty(v.size)
    for k in range(v.size):
        out[k] = fr.force_multiplier(v[k], x[k], t[k], p_A[k], p_B[k], fp)
    return out


@dataclass
class FrictionRecord:
    """One conditioned bag and the samples of it that are fitted / held out."""

    name: str
    data: IdentificationData
    elapsed: np.ndarray                 # t - first stamp of the bag
    forces: dict[str, np.ndarray]       # conditioned measured forces (drive_force, external_force)
    masks: dict[str, np.ndarray]        # part -> bool mask (within the matching points)
    raw: dict | None = None             # the recorded signals (io.bags.Series) before conditioning


def replace_params_model(params, model: str):
    from ..params import replace_params

    return params if params.friction.model == model else replace_params(params, {"friction.model": model})


def _conditioned_force(signal, t: np.ndarray, terms: RigTerms, differentiator: str) -> np.ndarray:
    """A measured force on the uniform grid, filtered as identify/data.py's `condition` filters forces."""
    from ..identify.data import force_filter

    tt, idx = np.unique(signal.t, return_index=True)
    values = np.interp(t, tt, signal.values[idx])
    cutoff, order, filtered = force_filter(terms, differentiator)
    return lowpass(values, 1.0 / float(t[1] - t[0]), cutoff, order) if filtered else values


def load_record(bag, terms: RigTerms, rate: float | None = None, differentiator: str = "td"
                ) -> tuple[IdentificationData, dict, float, dict]:
    """(conditioned data, conditioned measured forces, first stamp, recorded signals) of a session; `rate`: the
    grid rate (several sessions share the first one's)."""
    signals = read_source(bag, required_signals(terms), required=True)
    data, forces = conditioned(signals, terms, source_name(bag), rate, differentiator)
    start = min(float(s.t[0]) for s in signals.values())
    return data, forces, start, signals


def conditioned(signals: Mapping, terms: RigTerms, name: str, rate: float | None = None,
                differentiator: str = "td") -> tuple[IdentificationData, dict]:
    """The conditioned data and measured forces of recorded signals (identify/data.py's `condition`)."""
    data = condition(signals, terms, name, differentiator, rate=rate)
    forces = {key: _conditioned_force(signals[key], data.t, terms, differentiator)
              for key, gain in terms.measured_forces.items() if gain != 0.0}
    return data, forces


def conditioning_for(params, terms: RigTerms, model: str, own: bool) -> tuple[str, str]:
    """The differentiator of a friction refine and why: the identification's (the parameter file's
    force_balance.differentiator, when its friction is for these rig terms), else the one identify-friction
    would use for `model` (central differences for a model linear in its parameters, fitted by least squares)."""
    from ..identify.compared import DIFFERENTIATOR_TEXT
    from ..identify.fit import differentiator_for, resolve_method

    stated = params.force_balance.differentiator
    if own and stated:
        return stated, f"{DIFFERENTIATOR_TEXT[stated]}, as the identification (force_balance.differentiator)"
    method = resolve_method("auto", model, terms)
    chosen = differentiator_for(method)
    return chosen, f"{DIFFERENTIATOR_TEXT[chosen]}, as identify-friction conditions {model} ({method})"


def feasible_friction(values: Mapping[str, float], params) -> dict[str, float]:
    """Friction values the parameter file accepts: K_f v_b^e kept below 0.95 (the steady film thickness is
    dimensionless and < 1; params.Friction.validate) by lowering K_f, so a calibration may roam its bounds."""
    out = dict(values)
    if {"K_f", "v_b", "zeta"} & set(out):
        f = params.friction
        K_f, v_b = out.get("K_f", f.K_f), out.get("v_b", f.v_b)
        exponent = out.get("zeta", f.zeta) if f.zeta_reading == "film_exponent" else fr.FILM_EXPONENT
        limit = 0.95 / v_b ** exponent
        if K_f > limit:
            out["K_f"] = limit
    return out


@dataclass
class SessionSettings:
    """What a friction refine uses and why (the line printed at the start of a run)."""

    model: str
    model_reason: str
    rig_terms: str
    rig_terms_reason: str
    calibrate: bool
    calibrate_reason: str
    min_speed: float
    speed_reason: str
    offsets: str
    offsets_reason: str
    reference_pressure: float | None
    reference_reason: str
    balance: dict[str, float]
    motion: str = "linear"
    differentiator: str = "td"
    conditioning_reason: str = ""

    def line(self) -> str:
        parts = [f"model {self.model} ({self.model_reason})", f"rig terms {self.rig_terms} ({self.rig_terms_reason})",
                 f"conditioning: {self.conditioning_reason}",
                 f"{'calibrated to the fit sessions' if self.calibrate else 'not calibrated'} ({self.calibrate_reason})",
                 f"compared speeds >= {speed_text(self.min_speed, self.motion)} ({self.speed_reason})"]
        if self.offsets == "per_session":
            parts.append(f"one offset per session ({self.offsets_reason})")
        if self.reference_pressure is not None:
            parts.append(f"pressure effect referred to p_A + p_B = {self.reference_pressure / 1e5:.4g} bar "
                         f"({self.reference_reason})")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)
