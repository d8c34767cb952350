"""The seed's parameter studies (Section 6): radial clearance (§6.1) and Y stiffness of the cylinder support (§6.2).

    result = run_study("clearance", [0.025e-3, 0.1e-3, 0.5e-3], params)       # map over the values
    result.table()        # per value: peak radial force of each joint, max tip displacement/velocity errors
    result.plot(directory)  # figures like the seed's Figs. 20-23

Drive: valve-driven (params.motion: the position controller follows the rest-to-rest reference), or, as the
seed did, by measured chamber pressures (`pressures=(t, p_A, p_B)`: every case gets the same pressures).

Each value is an independent case (`StudyCase`: plain parameters, picklable), run by the module-level
`run_case`; `run_study(..., map_function=...)` takes any map (the builtin `map`, a progress-bar wrapper, a
Dask/executor map). The design value (clearance 0.025 mm; support stiffness 6.4e7 N/m) is the reference of
the errors; it is run as an extra case when it is not among the values.

Ensembles (`members` > 1, studies/ensemble.py): every case runs as `members` members perturbed at the level of
the integration tolerance (member 0 the nominal run), all through the one map. The nominal runs give the
plain fields of the table (and the reference of the tip errors: the design case's own members then show the
chaotic noise floor of the errors); every figure of a row gets its median and 5-95 % range over the members
(`row["ensemble"]`), the seed's peak forces are marked inside or outside that range, the trends are read off
the medians (and said to be resolved only where the ranges do not overlap), and the figures draw the band.
Which figures are robust and which chaotic: README, "Parameter studies".

"Tip" is the tip of beam 4 (the ramming mechanism's attachment), as in the seed's Figs. 20 and 22: its
displacement from the initial position |r(t) - r(0)| and its speed |r'(t)| in the luffing plane (global),
errors = case minus design, sample by sample. The elastic tip deflection (the tip_deflection signal, relative
to the frame at hub 1) is reported too. Peak radial forces: after the cylinder is actuated (the seed's
Figs. 21/23, t >= motion.settle_time) and over the whole run (with the settling impacts of 0-0.2 s).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError

DESIGN_CLEARANCE = 0.025e-3        # m, seed §5.2 / §6.1
DESIGN_SUPPORT_STIFFNESS = 6.4e7   # N/m, Y axis (seed "6.4x10^? N/m"; model-reference §4.4 / §7.3)


@dataclass(frozen=True)
class StudySpec:
    name: str
    label: str                     # axis / legend label
    unit: str
    scale: float                   # display unit per SI unit
    design: float                  # SI
    default_values: tuple[float, ...]

    def overrides(self, value: float, params) -> dict[str, Any]:
        if self.name == "clearance":
            return {"joints.radial_clearance": float(value)}
        k = list(params.hydraulics.support_stiffness)
        k[1] = float(value)                       # Y only, as the seed's §6.2
        return {"hydraulics.support_stiffness": k}

    def describe(self, value: float) -> str:
        return f"{value * self.scale:g} {self.unit}"


STUDIES: dict[str, StudySpec] = {
    "clearance": StudySpec("clearance", "radial clearance c", "mm", 1e3, DESIGN_CLEARANCE,
                           (0.025e-3, 0.1e-3, 0.5e-3)),
    "stiffness": StudySpec("stiffness", "support stiffness K_y", "N/m", 1.0, DESIGN_SUPPORT_STIFFNESS,
                           (6.4e5, 6.4e6, 6.4e7, 6.4e8)),
}

# the seed's §6.1 numbers (max radial contact force [N] per clearance [m]), for the comparison in the table
PAPER_CLEARANCE_PEAKS = {0.025e-3: {"left": 3253.0, "right": 1283.0}, 0.1e-3: {"left": 3650.0, "right": 1670.0},
                         0.5e-3: {"left": 3811.0, "right": 4478.0}}


@dataclass(frozen=True)
class StudyCase:
    study: str
    value: float
    parameters: dict               # plain rig parameters (to_plain) with the case's overrides applied
    duration: float
    output_rate: float
    design: bool = False
    pressures: tuple | None = None   # (t, p_A, p_B) arrays: pressure-driven (the seed's set-up), else the valve


@dataclass
class CaseResult:
    """What one case gives the study (arrays on the common output grid)."""

    study: str
    value: float
    design: bool
    t: np.ndarray
    tip_displacement: np.ndarray   # |r_tip(t) - r_tip(0)| [m]
    tip_speed: np.ndarray          # |r_tip'(t)| [m/s]
    tip_deflection: np.ndarray     # elastic, relative to hub 1 [m]
    radial_force: dict[str, np.ndarray]
    axial_force: dict[str, np.ndarray]
    contact_state: dict[str, np.ndarray]
    stats: dict
    hub_angle: np.ndarray
    settle_time: float


def study_cases(study: str, values: Sequence[float] | None, params, duration: float | None = None,
                output_rate: float | None = None, pressures: tuple | None = None) -> list[StudyCase]:
    """The independent cases of a study (the design case appended if not among the values)."""
    from ..params import replace_params
    from ..typed_config import to_plain

    spec = _spec(study)
    values = list(spec.default_values if values is None else values)
    if not values:
        raise ConfigError("--values", "", "give at least one value")
    for v in values:
        if not (math.isfinite(v) and v > 0.0):
            raise ConfigError("--values", str(v), "values must be positive numbers (SI units)")
    if not any(math.isclose(v, spec.design, rel_tol=1e-9) for v in values):
        values.append(spec.design)
    duration = float(params.motion.duration if duration is None else duration)
    rate = float(params.solver.output_rate if output_rate is None else output_rate)
    cases = []
    for v in values:
        p = replace_params(params, spec.overrides(v, params))
        cases.append(StudyCase(study, float(v), to_plain(p), duration, rate,
                               design=math.isclose(v, spec.design, rel_tol=1e-9), pressures=pressures))
    return cases


def run_case(case: StudyCase, perturbation=None) -> CaseResult:
    """Simulate one case (module level and picklable: a map over cases can run anywhere); `perturbation`: an
    ensemble member (studies/ensemble.py), None the nominal run."""
    from ..params import params_from_dict
    from ..model.simulation import PressureInput, simulate

    params = params_from_dict(case.parameters, f"study {case.study} = {case.value:g}")
    inputs = PressureInput(*case.pressures) if case.pressures is not None else None
    r = simulate(params, case.duration, pressure_input=inputs, output_rate=case.output_rate,
                 perturbation=perturbation)
    x, y = r.derived["tip_x"], r.derived["tip_y"]
    displacement = np.hypot(x - x[0], y - y[0])
    speed = np.hypot(r.derived["tip_vx"], r.derived["tip_vy"])
    radial = {s: np.hypot(r.signals[f"contact_{s}_x"], r.signals[f"contact_{s}_y"]) for s in ("left", "right")}
    axial = {s: np.abs(r.signals[f"contact_{s}_z"]) for s in ("left", "right")}
    stats = {k: v for k, v in r.stats.items()}
    return CaseResult(case.study, case.value, case.design, r.t, displacement, speed, r.signals["tip_deflection"],
                      radial, axial, r.contact_state, stats, r.signals["hub_angle"], params.motion.settle_time)


@dataclass
class StudyResult:
    spec: StudySpec
    cases: list[CaseResult]                    # the nominal runs (member 0)
    info: dict = field(default_factory=dict)
    members: list[list[CaseResult]] = field(default_factory=list)   # per case (order of `cases`) its members

    @property
    def design(self) -> CaseResult:
        return next(c for c in self.cases if c.design)

    @property
    def ensemble_size(self) -> int:
        return len(self.members[0]) if self.members else 1

    def errors(self, case: CaseResult) -> tuple[np.ndarray, np.ndarray]:
        """(tip displacement error, tip speed error) of a case relative to the design case's nominal run [m, m/s]."""
        d = self.design
        n = min(case.t.size, d.t.size)
        return case.tip_displacement[:n] - d.tip_displacement[:n], case.tip_speed[:n] - d.tip_speed[:n]

    def _members_of(self, case: CaseResult) -> list[CaseResult]:
        for nominal, members in zip(self.cases, self.members):
            if nominal is case:
                return members
        return [case]

    def figures(self, c: CaseResult) -> dict:
        """The table's figures of one run (nominal or member): peaks, tip errors, contact fractions, times."""
        e_d, e_v = self.errors(c)
        st = c.stats
        return {
            "peak_radial_force_after_actuation_N": st["max_radial_force_N"],
            "peak_radial_force_whole_run_N": st["max_radial_force_whole_run_N"],
            "peak_axial_force_after_actuation_N": st["max_axial_force_N"],
            "max_tip_displacement_error_m": float(np.abs(e_d).max()) if e_d.size else 0.0,
            "max_tip_velocity_error_m_s": float(np.abs(e_v).max()) if e_v.size else 0.0,
            "max_tip_displacement_m": float(c.tip_displacement.max()),
            "max_tip_speed_m_s": float(c.tip_speed.max()),
            "max_elastic_tip_deflection_m": float(np.abs(c.tip_deflection).max()),
            "contact_fraction_after_actuation": st["contact_fraction_after_actuation"],
            "mean_radial_force_after_actuation_N": {
                s: float(np.mean(c.radial_force[s][c.t >= c.settle_time])) if np.any(c.t >= c.settle_time)
                else math.nan for s in ("left", "right")},
            "permanent_contact_time_s": st["permanent_contact_time_s"],
            "impacts": st["impacts"],
            "steps": st["steps"],
            "real_time_factor": st["real_time_factor"],
            "final_angle_deg": math.degrees(float(c.hub_angle[-1])) if c.hub_angle.size else None,
        }

    def table(self) -> list[dict]:
        from .ensemble import spreads_json, summarize

        rows = []
        for c in sorted(self.cases, key=lambda c: c.value):
            row = {"value": c.value, "value_display": self.spec.describe(c.value), "design": c.design,
                   **self.figures(c)}
            paper = self.paper_peaks(c.value)
            if paper is not None:
                row["paper_peak_radial_force_N"] = paper
            if self.members:
                spreads = summarize([self.figures(m) for m in self._members_of(c)])
                row["ensemble"] = spreads_json(spreads)
                if paper is not None:
                    row["paper_peak_radial_force_inside_range"] = {
                        side: spreads[f"peak_radial_force_after_actuation_N.{side}"].contains(value)
                        for side, value in paper.items()}
            rows.append(row)
        return rows

    def paper_peaks(self, value: float) -> dict | None:
        """The seed's peak radial forces for this value (clearance study), None where it gives none."""
        if self.spec.name == "clearance":
            for v, peaks in PAPER_CLEARANCE_PEAKS.items():
                if math.isclose(v, value, rel_tol=1e-9):
                    return dict(peaks)
        return None

    def trends(self) -> dict:
        """The seed's claims, evaluated on this study (booleans and the numbers behind them)."""
        rows = self.table()
        out: dict[str, Any] = {}

        def figure(r, key, side):
            # the ensemble median where there is an ensemble (robust), else the single run's value
            return r["ensemble"][f"{key}.{side}"]["median"] if "ensemble" in r else r[key][side]

        def rises(key, side) -> bool:
            return bool(np.all(np.diff([figure(r, key, side) for r in rows]) > 0))

        def resolved(key, side) -> bool:
            """Each value's 5 % above the previous value's 95 %: the rise is not the chaotic spread."""
            if "ensemble" not in rows[0]:
                return rises(key, side)
            spans = [r["ensemble"][f"{key}.{side}"] for r in rows]
            return bool(all(b["p05"] > a["p95"] for a, b in zip(spans, spans[1:])))

        sides = ("left", "right")
        peaks = {s: [figure(r, "peak_radial_force_after_actuation_N", s) for r in rows] for s in sides}
        values = [r["value"] for r in rows]
        out["values"] = values
        out["peaks_rise_with_value_after_actuation"] = {s: rises("peak_radial_force_after_actuation_N", s)
                                                        for s in sides}
        out["peaks_rise_with_value_whole_run"] = {s: rises("peak_radial_force_whole_run_N", s) for s in sides}
        if "ensemble" in rows[0]:
            out["trends_from"] = f"ensemble medians ({self.ensemble_size} members)"
            out["peaks_rise_resolved_after_actuation"] = {s: resolved("peak_radial_force_after_actuation_N", s)
                                                          for s in sides}
            out["peaks_rise_resolved_whole_run"] = {s: resolved("peak_radial_force_whole_run_N", s) for s in sides}
        span = {s: (max(peaks[s]) - min(peaks[s])) / max(min(peaks[s]), 1e-9) for s in peaks}
        out["relative_peak_span_after_actuation"] = span
        out["most_sensitive_joint"] = max(span, key=span.get)
        out["left_stays_in_contact_after_actuation"] = [
            bool(r["contact_fraction_after_actuation"]["left"] >= 0.999) for r in rows]
        out["right_permanent_contact_time_s"] = [r["permanent_contact_time_s"]["right"] for r in rows]
        if self.spec.name == "stiffness":
            d = self.design
            below = [r for r in rows if r["value"] < d.value]
            above = [r for r in rows if r["value"] > d.value]
            out["max_tip_velocity_error_below_design_m_s"] = max((r["max_tip_velocity_error_m_s"] for r in below), default=None)
            out["max_tip_velocity_error_above_design_m_s"] = max((r["max_tip_velocity_error_m_s"] for r in above), default=None)
            out["max_tip_displacement_error_below_design_m"] = max((r["max_tip_displacement_error_m"] for r in below), default=None)
            out["max_tip_displacement_error_above_design_m"] = max((r["max_tip_displacement_error_m"] for r in above), default=None)
        return out

    def to_json(self) -> dict:
        return {"study": self.spec.name, "design": self.spec.design, "unit": "SI", "cases": self.table(),
                "trends": self.trends(), **self.info}

    def _band(self, c: CaseResult, series: Callable[[CaseResult], np.ndarray]):
        """(t, 5 %, 95 %) of a time series over the case's members, None without an ensemble."""
        members = self._members_of(c)
        if len(members) < 2:
            return None
        n = min(m.t.size for m in members)
        stack = np.array([series(m)[:n] for m in members])
        low, high = np.percentile(stack, [5.0, 95.0], axis=0)
        return c.t[:n], low, high

    def plot(self, directory: str | Path) -> list[Path]:
        """Figures like the seed's Figs. 20/22 (tip displacement, velocity, errors) and 21/23 (radial forces)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        name = self.spec.name
        cases = sorted(self.cases, key=lambda c: c.value)
        fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
        band_note = (f"; bands: 5-95 % of {self.ensemble_size} ensemble members" if self.members else "")
        for c in cases:
            label = self.spec.describe(c.value) + (" (design)" if c.design else "")
            e_d, e_v = self.errors(c)
            n = e_d.size
            lines = ax[0, 0].plot(c.t, 1e3 * c.tip_displacement, label=label)
            ax[0, 1].plot(c.t, c.tip_speed, label=label, color=lines[0].get_color())
            panels = [(ax[0, 0], lambda m: 1e3 * m.tip_displacement), (ax[0, 1], lambda m: m.tip_speed)]
            if not c.design or self.members:     # the design members' errors: the chaotic noise floor
                ax[1, 0].plot(c.t[:n], 1e3 * e_d, label=label, color=lines[0].get_color())
                ax[1, 1].plot(c.t[:n], e_v, label=label, color=lines[0].get_color())
                panels += [(ax[1, 0], lambda m: 1e3 * self.errors(m)[0]), (ax[1, 1], lambda m: self.errors(m)[1])]
            for axis, series in panels:
                band = self._band(c, series)
                if band is not None:
                    axis.fill_between(*band, color=lines[0].get_color(), alpha=0.25, lw=0)
        titles = [["(a) tip displacement [mm]", "(b) tip velocity [m/s]"],
                  ["(c) displacement error vs design [mm]", "(d) velocity error vs design [m/s]"]]
        for i in range(2):
            for j in range(2):
                ax[i, j].set_title(titles[i][j])
                ax[i, j].grid(True, alpha=0.3)
                ax[i, j].legend(fontsize=8)
            ax[1, i].set_xlabel("t [s]")
        fig.suptitle(f"{self.spec.label} study, {self.info.get('frame', '')} frame, {self.info.get('drive', '')}-driven: "
                     f"tip of beam 4 (like the seed's Fig. {20 if name == 'clearance' else 22}){band_note}")
        fig.tight_layout()
        tip_path = directory / f"{name}_tip.png"
        _save(fig, tip_path)
        plt.close(fig)
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), sharey=False)
        for c in cases:
            label = self.spec.describe(c.value) + (" (design)" if c.design else "")
            for k, side in enumerate(("left", "right")):
                lines = ax[k].plot(c.t, c.radial_force[side], label=label, lw=0.8)
                band = self._band(c, lambda m, side=side: m.radial_force[side])
                if band is not None:
                    ax[k].fill_between(*band, color=lines[0].get_color(), alpha=0.25, lw=0)
        for k, side in enumerate(("left", "right")):
            ax[k].set_title(f"({'ab'[k]}) {side} clearance joint: radial contact force [N]")
            ax[k].set_xlabel("t [s]")
            ax[k].grid(True, alpha=0.3)
            ax[k].legend(fontsize=8)
            peak = max(float(np.max(c.radial_force[side][c.t >= c.settle_time], initial=0.0)) for c in cases)
            ax[k].set_ylim(0.0, 1.15 * peak if peak > 0 else 1.0)   # settling impacts (< 0.2 s) off scale
        fig.suptitle(f"{self.spec.label} study, {self.info.get('frame', '')} frame, {self.info.get('drive', '')}-driven: "
                     f"contact forces (like the seed's Fig. {21 if name == 'clearance' else 23}){band_note}")
        fig.tight_layout()
        force_path = directory / f"{name}_contact_forces.png"
        _save(fig, force_path)
        plt.close(fig)
        return [tip_path, force_path]


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def _spec(study: str) -> StudySpec:
    try:
        return STUDIES[study]
    except KeyError:
        raise ConfigError("study", study, f"unknown study (known: {', '.join(STUDIES)})") from None


def run_study(study: str, values: Sequence[float] | None, params, duration: float | None = None,
              output_rate: float | None = None, pressures: tuple | None = None,
              map_function: Callable[[Callable, Iterable], Iterable] = map, members: int = 1,
              ensemble_seed: int = 0) -> StudyResult:
    """Run the cases of a study through `map_function` (independent: any map will do) and collect them;
    `members` > 1: each case as an ensemble of that many members (studies/ensemble.py), all through the map."""
    from . import ensemble as en

    spec = _spec(study)
    cases = study_cases(study, values, params, duration, output_rate, pressures)
    info = {"duration_s": cases[0].duration, "drive": "pressure" if pressures is not None else "valve"}
    if members > 1:
        grouped = en.run_ensemble(run_case, cases, members, seed=ensemble_seed, map_function=map_function)
        results = [g[0] for g in grouped]
        info["ensemble"] = {"members": members, "seed": ensemble_seed, "state_perturbation": en.STATE_SCALE,
                            "first_step_perturbation": en.STEP_SCALE,
                            "range": f"{en.LOW_PERCENT:g}-{en.HIGH_PERCENT:g} %"}
    else:
        results, grouped = list(map_function(run_case, cases)), []
    frame = results[0].stats.get("frame", "rigid") if results else "rigid"
    return StudyResult(spec, results, {"frame": frame, **info}, grouped)
