"""Identification data: rig signals from a bag, resampled to a uniform grid, conditioned, force balance."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..io.bags import Series
from ..io.fastread import read_input_signals
from .conditioning import DifferentiatorSettings, differentiate, lowpass
from .rig_terms import AREA_ROD_ERROR, AREA_RODLESS_ERROR, MASS, OFFSET, STIFFNESS, RigTerms


@dataclass
class IdentificationData:
    """Uniformly sampled, conditioned inputs of the friction fit (SI)."""

    t: np.ndarray
    x: np.ndarray                 # displacement (as measured, resampled)
    v: np.ndarray                 # conditioned velocity
    a: np.ndarray                 # conditioned acceleration
    p_A: np.ndarray
    p_B: np.ndarray
    known_force: np.ndarray       # A_A p_A - A_B p_B + sum gain_i F_i  [N]
    gravity_factor: float         # g sin(alpha): the mass term is m (a + gravity_factor)
    match: np.ndarray             # bool: matching points of the fitness
    source: str = ""
    notes: list[str] = field(default_factory=list)
    differentiator: str = "td"    # how v and a were obtained: "td" or "central" (see `condition`)
    session: np.ndarray | None = None      # pooled sessions: the index into session_names of every sample
    session_names: list[str] = field(default_factory=list)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def n_match(self) -> int:
        return int(np.count_nonzero(self.match))

    def measured_friction(self, mass: float, offset: float, stiffness: float = 0.0) -> np.ndarray:
        """F_f,meas of the force balance for a moving mass, force offset and position stiffness."""
        return self.known_force - mass * (self.a + self.gravity_factor) - offset - stiffness * self.x

    @property
    def sessions(self) -> list[str]:
        """The session names (a bag's directory name, session_label)."""
        return list(self.session_names) or [session_label(self.source)]

    def session_index(self) -> np.ndarray:
        return self.session if self.session is not None else np.zeros(self.t.size, dtype=np.int64)

    def session_starts(self) -> np.ndarray:
        """True at the first sample of each session (the friction states restart from rest there)."""
        index = self.session_index()
        starts = np.zeros(index.size, dtype=bool)
        starts[0] = True
        starts[1:] = index[1:] != index[:-1]
        return starts

    def balance_column(self, name: str) -> np.ndarray:
        """The per-sample column of a linear force-balance term (rig_terms.BALANCE_TERMS or offset@SESSION):
        F_f,meas = known - sum_j c_j column_j."""
        if name == MASS:
            return self.a + self.gravity_factor
        if name == OFFSET:
            return np.ones(self.t.size)
        if name == STIFFNESS:
            return self.x
        if name == AREA_RODLESS_ERROR:       # (A_A + dA_A) p_A: dA_A p_A adds to the known force
            return -self.p_A
        if name == AREA_ROD_ERROR:           # -(A_B + dA_B) p_B
            return self.p_B
        if name.startswith(OFFSET + "@"):
            session = name.split("@", 1)[1]
            return (self.session_index() == self.sessions.index(session)).astype(float)
        raise KeyError(f"unknown force-balance term {name!r}")

    def balance_columns(self, names=(MASS, OFFSET, STIFFNESS)) -> np.ndarray:
        return np.column_stack([self.balance_column(n) for n in names])

    def split(self, fraction: float) -> tuple["IdentificationData", "IdentificationData"]:
        """Matching points before / after `fraction` of the record (states still run over all of it)."""
        cut = self.t[0] + fraction * (self.t[-1] - self.t[0])
        first = _with_match(self, self.match & (self.t < cut))
        second = _with_match(self, self.match & (self.t >= cut))
        return first, second


def _with_match(data: IdentificationData, match: np.ndarray) -> IdentificationData:
    return dataclasses.replace(data, match=match, notes=list(data.notes))


def required_signals(terms: RigTerms) -> list[str]:
    names = [terms.position_signal]
    if terms.uses_rodless_pressure:
        names.append("pressure_rodless")
    if terms.uses_rod_pressure:
        names.append("pressure_rod")
    names.extend(name for name, gain in terms.measured_forces.items() if gain != 0.0)
    return names


def _gaps(t: np.ndarray, max_gap: float) -> list[tuple[float, float]]:
    d = np.diff(t)
    idx = np.nonzero(d > max_gap)[0]
    return [(float(t[i]), float(t[i + 1])) for i in idx]


def _check(series: Series, name: str, source: str) -> None:
    if series.t.size < 8:
        raise DataError(f"{source}: signal {name} has only {series.t.size} samples")
    bad = ~np.isfinite(series.values)
    if bad.any():
        raise DataError(f"{source}: signal {name} is not finite at t = {series.t[np.argmax(bad)]:.6f} s")
    if np.any(np.diff(series.t) < 0):
        i = int(np.argmax(np.diff(series.t) < 0))
        raise DataError(f"{source}: signal {name}: time goes backwards at t = {series.t[i + 1]:.6f} s")


def velocity_noise(v: np.ndarray, rate: float, cutoff: float, order: int = 4) -> float:
    """Robust standard deviation of the conditioned velocity's noise: 1.4826 MAD of its part above a quarter
    of the conditioning cutoff (the band the velocity filter passes but slow strokes and ramps hardly reach;
    the median makes the few fast transients irrelevant)."""
    if cutoff <= 0.0 or v.size < 16:
        cutoff = 0.1 * rate
    high = v - lowpass(v, rate, 0.25 * cutoff, order)
    return float(1.4826 * np.median(np.abs(high - np.median(high))))


def near_rest_velocity(v: np.ndarray, rate: float, cutoff: float, speed: float, order: int) -> np.ndarray:
    """Near rest, replace the velocity by a much slower low-pass of it.

    The LuGre bristle equation rectifies zero-mean velocity noise: every noise excursion against the
    deflection relaxes it, so a held force (dwell, pre-sliding creep) decays in the simulation although the
    displacement hardly moves. A slow low-pass (a few Hz) keeps the real creep of a dwell and removes the
    noise; above `speed` the full-bandwidth velocity is used, with a smooth blend in between.
    """
    if cutoff <= 0.0 or speed <= 0.0:
        return v
    slow = lowpass(v, rate, cutoff, order)
    w = np.clip(np.abs(slow) / speed, 0.0, 1.0)
    w = w * w * (3.0 - 2.0 * w)
    return w * v + (1.0 - w) * slow


DIFFERENTIATORS = ("td", "central")


def central_derivatives(x: np.ndarray, rate: float, cutoff: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of uniformly sampled x: zero-phase Butterworth, then central differences
    (one-sided at the ends), as the EMPS reference's inverse dynamic identification does."""
    smooth = lowpass(x, rate, cutoff, order)
    v = np.gradient(smooth, 1.0 / rate)
    return v, np.gradient(v, 1.0 / rate)


def recorded_rate(t: np.ndarray) -> float:
    """The grid rate of a record without a resample rate: its median sample rate to 4 significant digits (the
    stamps' jitter apart, so sessions of one logger share a grid and a session's numbers do not depend on
    which other session set the rate)."""
    rate = 1.0 / float(np.median(np.diff(t)))
    return float(f"{rate:.4g}")


def force_filter(terms: RigTerms, differentiator: str) -> tuple[float, int, bool]:
    """(cutoff, order, whether to filter) of the forces and pressures under a differentiator's conditioning: the
    least-squares Butterworth always for "central", the conditioning's own (if it filters forces) for "td"."""
    c = terms.conditioning
    if differentiator == "central":
        return (terms.least_squares.cutoff or c.cutoff), terms.least_squares.order, True
    return c.cutoff, c.order, c.filter_forces


def condition(signals: Mapping[str, Series], terms: RigTerms, source: str = "", differentiator: str = "td",
              rate: float | None = None, filter_forces: bool | None = None) -> IdentificationData:
    """Resample, differentiate and low-pass the signals; force balance; matching points.

    `differentiator`: "td" (Han's tracking differentiator, delay-compensated, then the conditioning's
    Butterworth) or "central" (the `least_squares` Butterworth on position and forces, central differences).
    `rate`: the uniform grid's rate (default: conditioning.resample_rate, else the median sample rate).
    `filter_forces`: low-pass the pressures and forces or not (default: as the conditioning says; False gives the
    raw force balance of a noise split)."""
    if differentiator not in DIFFERENTIATORS:
        raise ValueError(f"unknown differentiator {differentiator!r}")
    names = required_signals(terms)
    missing = [n for n in names if n not in signals]
    if missing:
        raise DataError(f"{source}: signal(s) {', '.join(missing)} needed by the rig terms are missing")
    for name in names:
        _check(signals[name], name, source)
    c = terms.conditioning
    position = signals[terms.position_signal]
    t0 = max(float(signals[n].t[0]) for n in names)
    t1 = min(float(signals[n].t[-1]) for n in names)
    rate = rate or c.resample_rate or recorded_rate(position.t)
    n = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    if n < 16:
        raise DataError(f"{source}: the signals overlap for only {t1 - t0:.3f} s")
    t = t0 + np.arange(n) / rate
    notes = []

    def resampled(name: str) -> np.ndarray:
        s = signals[name]
        tt, idx = np.unique(s.t, return_index=True)
        return np.interp(t, tt, s.values[idx])

    x = resampled(terms.position_signal)
    cutoff, order, filtered = force_filter(terms, differentiator)
    filter_forces = filtered if filter_forces is None else filter_forces
    if differentiator == "central":
        velocity, acceleration = central_derivatives(x, rate, cutoff, order)
    else:
        settings = DifferentiatorSettings(c.td_velocity_speed, c.td_acceleration_speed, c.td_filter_factor,
                                          c.cutoff, c.order, c.compensate_delay)
        deriv = differentiate(x, 1.0 / rate, settings)
        velocity = near_rest_velocity(deriv.velocity, rate, c.dwell_cutoff, c.dwell_speed, c.order)
        velocity = np.where(np.abs(velocity) < c.velocity_deadband, 0.0, velocity)
        acceleration = deriv.acceleration

    def force_signal(name: str) -> np.ndarray:
        values = resampled(name)
        return lowpass(values, rate, cutoff, order) if filter_forces else values

    zeros = np.zeros(n)
    p_A = force_signal("pressure_rodless") if terms.uses_rodless_pressure else zeros
    p_B = force_signal("pressure_rod") if terms.uses_rod_pressure else zeros
    known = terms.area_rodless * p_A - terms.area_rod * p_B
    for name, gain in terms.measured_forces.items():
        if gain != 0.0:
            known = known + gain * force_signal(name)

    match = (t >= t0 + terms.matching.skip_start) & (t <= t1 - terms.matching.skip_end)
    gaps = sorted({gap for name in names for gap in _gaps(signals[name].t, c.max_gap)})
    for start, end in gaps:
        match &= ~((t > start) & (t < end + c.gap_margin))
    if gaps:
        notes.append(f"{len(gaps)} sampling gap(s) longer than {c.max_gap:g} s excluded from the matching points")
    if not match.any():
        raise DataError(f"{source}: no matching points left after skip_start/skip_end and gaps")
    gravity_factor = terms.gravity * float(np.sin(terms.inclination))
    return IdentificationData(t, x, velocity, acceleration, p_A, p_B, known, gravity_factor,
                              match, source, notes, differentiator)


def load_identification_data(bag: str | Path, terms: RigTerms, differentiator: str = "td",
                             rate: float | None = None) -> IdentificationData:
    """Read the rig signals the rig terms need from a bag and condition them."""
    names = required_signals(terms)
    signals = read_input_signals(bag, "rig", names)   # NaN / inf / stamps going back: an error, not dropped
    return condition(signals, terms, str(bag), differentiator, rate)


def session_label(source: str) -> str:
    """A short, unique-enough name of a session for parameter names (offset@NAME): the bag's directory name."""
    return Path(str(source)).name or str(source)


def pool(datasets: list[IdentificationData]) -> IdentificationData:
    """Several conditioned sessions as one record: samples end to end on one uniform time grid (each session
    keeps its own matching points; the friction states restart at each session's first sample, see
    session_starts). The sessions must share the grid rate (condition them with the same `rate`)."""
    if len(datasets) == 1:
        return datasets[0]
    dt = datasets[0].dt
    for d in datasets[1:]:
        if abs(d.dt - dt) > 1e-9 * dt:
            raise DataError(f"{d.source}: sampled at {1.0 / d.dt:g} Hz, {datasets[0].source} at {1.0 / dt:g} Hz "
                            f"(pooled sessions need one rate: set conditioning.resample_rate in the rig terms)")
        if d.gravity_factor != datasets[0].gravity_factor or d.differentiator != datasets[0].differentiator:
            raise ValueError("pooled sessions must be conditioned with the same rig terms")
    names = [session_label(d.source) for d in datasets]
    if len(set(names)) != len(names):
        names = [str(d.source) for d in datasets]
    if len(set(names)) != len(names):
        raise DataError(f"the same session is given twice: {', '.join(names)}")
    n = sum(d.t.size for d in datasets)
    t = datasets[0].t[0] + dt * np.arange(n)
    cat = lambda attr: np.concatenate([getattr(d, attr) for d in datasets])
    session = np.concatenate([np.full(d.t.size, i, dtype=np.int64) for i, d in enumerate(datasets)])
    notes = [f"{name}: {note}" for name, d in zip(names, datasets) for note in d.notes]
    return IdentificationData(t, cat("x"), cat("v"), cat("a"), cat("p_A"), cat("p_B"), cat("known_force"),
                              datasets[0].gravity_factor, cat("match"), ", ".join(str(d.source) for d in datasets),
                              notes, datasets[0].differentiator, session, names)


def load_sessions(bags, terms: RigTerms, differentiator: str = "td") -> IdentificationData:
    """Several bags conditioned on one grid rate (the first session's) and pooled."""
    return read_sessions(bags, terms, differentiator)[0]


def read_sessions(bags, terms: RigTerms, differentiator: str = "td", rate: float | None = None
                  ) -> tuple[IdentificationData, list[dict[str, Series]], list[str]]:
    """(pooled conditioned data, each bag's raw signals, their session labels) of several bags conditioned on
    one grid rate (`rate`, else the first session's)."""
    names = required_signals(terms)
    raw, conditioned, labels = [], [], []
    for bag in bags:
        signals = read_input_signals(bag, "rig", names)
        grid = 1.0 / conditioned[0].dt if conditioned else rate
        conditioned.append(condition(signals, terms, str(bag), differentiator, grid))
        raw.append(signals)
    pooled = pool(conditioned)
    return pooled, raw, pooled.sessions
