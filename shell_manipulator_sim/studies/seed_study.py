"""The seed's reported figures beside ours (`shell-manipulator study seed`, issue 18).

    result = run_seed_study(params)                        # the seed's cases, one run each
    result = run_seed_study(params, members=8, map_function=dask_map)   # ensembles (studies/ensemble.py)
    result.rows()            # one row per figure the seed states: seed value, ours, ensemble range, verdict
    result.plot(directory)   # figures after the seed's Figs. 16-23

Cases (all with the flexible frame unless the caller says otherwise, each an independent `SeedCase`, run by the
module-level `run_seed_case(case, perturbation)`): the Sec. 5.2 validation without and with the shell (radial
clearance 0.025 mm [S], axial 0.1 mm [S]), the Sec. 6.1 clearances 0.1 and 0.5 mm and the Sec. 6.2 support
stiffnesses (Y) 6.4e5, 6.4e6, 6.4e8 N/m, all other parameters as given (the design stiffness is the given one,
6.4e7 N/m by default). The loaded validation case is the design case of Sec. 6.

What the seed compares and what we can: its Fig. 13 errors are simulation minus experiment; we have no rig
record of the seed's machine, so the row shows our tracking error of the hub-2 angle against the reference
motion (what the experiment followed), labelled as such. Its Sec. 4.2 identification error is on its measured
friction; ours is on the emulated clean friction session (`bags/friction_id_clean`), so it measures the
identification machinery, not the model.

Chaotic figures (impact peaks, contact onsets) move between runs that differ in the last bit; with
`members > 1` every case runs as an ensemble (studies/ensemble.py: member 0 the nominal run, the others from
initial states perturbed at the integration tolerance) and each figure is reported as the nominal value, the
median and the 5-95 % range; claims as the fraction of members in which they hold. Figures of several cases
(errors against the design case) pair the members by index.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError

SEED_CLEARANCES = (0.025e-3, 0.1e-3, 0.5e-3)          # m, Sec. 6.1 [S]
SEED_AXIAL_CLEARANCE = 0.1e-3                         # m, Sec. 5.2 [S]
SEED_STIFFNESSES = (6.4e5, 6.4e6, 6.4e8)              # N/m, Sec. 6.2 around the design value (as `study stiffness`)
# a figure is called chaotic when its ensemble's 5-95 % range exceeds this fraction of its median
CHAOTIC_RANGE = 0.05
# "far less": the axial peak below this fraction of the radial peak (the seed gives no number)
FAR_LESS = 0.25


@dataclass(frozen=True)
class CaseSpec:
    name: str
    description: str
    overrides: tuple[tuple[str, Any], ...]


def _case_specs(params) -> tuple[CaseSpec, ...]:
    k = list(params.hydraulics.support_stiffness)

    def stiffness(value):
        return (("hydraulics.support_stiffness", [k[0], float(value), k[2]]),)

    specs = [CaseSpec("noload", "Sec. 5.2 without load (Figs. 13-18), c = 0.025 mm", (("effects.shell_load", False),)),
             CaseSpec("load", "Sec. 5.2 with load (Figs. 13-19); design case of Sec. 6, c = 0.025 mm", ())]
    for c in SEED_CLEARANCES[1:]:
        specs.append(CaseSpec(f"c={c * 1e3:g}mm", f"Sec. 6.1, c = {c * 1e3:g} mm (Figs. 20-21)",
                              (("joints.radial_clearance", c),)))
    for value in SEED_STIFFNESSES:
        specs.append(CaseSpec(f"Ky={value:.1e}", f"Sec. 6.2, K_y = {value:.1e} N/m (Figs. 22-23)", stiffness(value)))
    return tuple(specs)


@dataclass(frozen=True)
class SeedCase:
    name: str
    description: str
    parameters: dict                 # plain rig parameters (to_plain) with the case's overrides
    duration: float
    output_rate: float
    pressures: tuple | None = None   # (t, p_A, p_B): pressure-driven (the seed's set-up), else the valve


def seed_cases(params, duration: float | None = None, output_rate: float | None = None,
               pressures: tuple | None = None, frame: str = "flexible") -> list[SeedCase]:
    """The independent cases of the seed study (validation without/with load, Sec. 6.1 and 6.2)."""
    from ..params import replace_params
    from ..typed_config import to_plain

    if frame not in ("flexible", "rigid", "config"):
        raise ConfigError("--frame", frame, "must be flexible, rigid or config")
    base = {"joints.radial_clearance": SEED_CLEARANCES[0], "joints.axial_clearance": SEED_AXIAL_CLEARANCE,
            "effects.shell_load": True}
    if frame != "config":
        base["effects.flexible_frame"] = frame == "flexible"
    params = replace_params(params, base)
    duration = float(params.motion.duration if duration is None else duration)
    if not (duration > params.motion.settle_time and math.isfinite(duration)):
        raise ConfigError("--duration", str(duration),
                          f"must be finite and longer than the settle time ({params.motion.settle_time:g} s)")
    rate = float(params.solver.output_rate if output_rate is None else output_rate)
    return [SeedCase(s.name, s.description, to_plain(replace_params(params, dict(s.overrides))), duration, rate,
                     pressures) for s in _case_specs(params)]


@dataclass
class CaseRecord:
    """What one run of a case gives the study: output-grid arrays and the run's contact statistics."""

    name: str
    t: np.ndarray
    settle_time: float
    motion_end: float                # settle time + swing duration: the "set position" is reached
    clearance: float
    hub_angle: np.ndarray
    angle_reference: np.ndarray
    tip_displacement: np.ndarray     # |r_tip(t) - r_tip(0)| [m]
    tip_speed: np.ndarray            # |r_tip'(t)| [m/s]
    tip_deflection: np.ndarray
    force: dict[str, np.ndarray]     # side -> (n, 3) force on the bearing x, y (radial plane), z (axial)
    eccentricity: dict[str, np.ndarray]   # side -> (n, 2) journal minus bearing centre, x, y
    gap: dict[str, np.ndarray]       # side -> radial penetration delta (> 0 in contact)
    axial_gap: dict[str, np.ndarray]
    contact_state: dict[str, np.ndarray]
    stats: dict

    def radial(self, side: str) -> np.ndarray:
        return np.hypot(self.force[side][:, 0], self.force[side][:, 1])


def run_seed_case(case: SeedCase, perturbation=None) -> CaseRecord:
    """Simulate one case (module level, picklable); `perturbation`: an ensemble member (None: nominal)."""
    from ..params import params_from_dict
    from ..model.simulation import PressureInput, simulate

    params = params_from_dict(case.parameters, f"seed study case {case.name}")
    inputs = PressureInput(*case.pressures) if case.pressures is not None else None
    kwargs = {} if perturbation is None or getattr(perturbation, "nominal", False) else {"perturbation": perturbation}
    r = simulate(params, case.duration, pressure_input=inputs, output_rate=case.output_rate, **kwargs)
    x, y = r.derived["tip_x"], r.derived["tip_y"]
    force = {s: np.column_stack([r.signals[f"contact_{s}_{c}"] for c in "xyz"]) for s in ("left", "right")}
    ecc = {s: np.column_stack([r.signals[f"eccentricity_{s}_{c}"] for c in "xy"]) for s in ("left", "right")}
    m = params.motion
    return CaseRecord(case.name, r.t, m.settle_time, m.settle_time + m.swing_duration,
                      params.joints.radial_clearance, r.signals["hub_angle"], r.column("theta_ref"),
                      np.hypot(x - x[0], y - y[0]), np.hypot(r.derived["tip_vx"], r.derived["tip_vy"]),
                      r.signals["tip_deflection"], force, ecc,
                      {s: r.column(f"gap_{s}") for s in ("left", "right")},
                      {s: r.column(f"gap_axial_{s}") for s in ("left", "right")},
                      r.contact_state, dict(r.stats))


# ============================================================================================ the figures

@dataclass(frozen=True)
class FigureSpec:
    key: str
    figure: str                      # where the seed states it
    quantity: str                    # what is compared (ours, in words)
    seed: float | bool | None        # the seed's number, or True for a claim it makes
    seed_text: str
    unit: str = ""
    kind: str = "value"              # value | claim
    note: str = ""


def _after(rec: CaseRecord) -> np.ndarray:
    return rec.t >= rec.settle_time


def _onsets(state: np.ndarray) -> int:
    """Contact onsets on the output grid (free flight -> radial contact)."""
    radial = (state & 1) > 0
    return int(np.count_nonzero(radial[1:] & ~radial[:-1]))


def _tip_errors(rec: CaseRecord, design: CaseRecord) -> tuple[float, float]:
    n = min(rec.t.size, design.t.size)
    e_d = rec.tip_displacement[:n] - design.tip_displacement[:n]
    e_v = rec.tip_speed[:n] - design.tip_speed[:n]
    return float(np.abs(e_d).max()), float(np.abs(e_v).max())


def member_figures(records: Mapping[str, CaseRecord]) -> dict[str, Any]:
    """Every figure of one ensemble member (records: case name -> CaseRecord of that member)."""
    out: dict[str, Any] = {}
    load, noload = records["load"], records["noload"]
    for tag, rec in (("noload", noload), ("load", load)):
        a = _after(rec)
        st = rec.stats
        error = np.degrees(np.abs(rec.hub_angle - rec.angle_reference))[a]
        out[f"angle_error_deg.{tag}"] = float(error.max())
        out[f"left_contact_after_actuation.{tag}"] = float(st["contact_fraction_after_actuation"]["left"])
        out[f"left_transitions_before_actuation.{tag}"] = _onsets(rec.contact_state["left"][~a])
        out[f"right_free_flight_after_actuation.{tag}"] = 1.0 - float(st["contact_fraction_after_actuation"]["right"])
        out[f"right_permanent_contact_s.{tag}"] = st["permanent_contact_time_s"]["right"]
        pen = {s: float(max(rec.gap[s][a].max(), 0.0)) for s in ("left", "right")}
        out[f"penetration_left_um.{tag}"] = 1e6 * pen["left"]
        out[f"penetration_right_um.{tag}"] = 1e6 * pen["right"]
        out[f"left_penetrates_more.{tag}"] = pen["left"] > pen["right"]
        for s in ("left", "right"):
            radial_peak = float(st["max_radial_force_N"][s])
            axial_peak = float(st["max_axial_force_N"][s])
            out[f"axial_peak_N.{s}.{tag}"] = axial_peak
            out[f"radial_peak_N.{s}.{tag}"] = radial_peak
            out[f"axial_over_radial.{s}.{tag}"] = axial_peak / radial_peak if radial_peak > 0 else math.nan
            radial_time = float(np.mean(rec.gap[s][a] > 0.0))
            axial_time = float(np.mean(rec.axial_gap[s][a] > 0.0))
            out[f"axial_contact_time.{s}.{tag}"] = axial_time
            out[f"axial_shorter_than_radial.{s}.{tag}"] = axial_time < radial_time
            f = rec.force[s][a]
            span_x = float(f[:, 0].max() - f[:, 0].min())
            span_y = float(f[:, 1].max() - f[:, 1].min())
            out[f"vertical_over_horizontal_variation.{s}.{tag}"] = span_y / span_x if span_x > 0 else math.inf
            late = rec.t >= rec.motion_end
            radial = rec.radial(s)[late]
            out[f"radial_fluctuation_after_set_position.{s}.{tag}"] = (
                float(radial.std() / radial.mean()) if radial.size and radial.mean() > 0 else 0.0)
    out["left_penetrates_more_with_load"] = out["penetration_left_um.load"] > out["penetration_left_um.noload"]
    out["right_penetrates_more_with_load"] = out["penetration_right_um.load"] > out["penetration_right_um.noload"]
    # Sec. 6.1: clearance
    by_clearance = [("0.025", load), ("0.1", records["c=0.1mm"]), ("0.5", records["c=0.5mm"])]
    for label, rec in by_clearance:
        for s in ("left", "right"):
            out[f"peak_radial_N.{s}.c{label}"] = float(rec.stats["max_radial_force_N"][s])
        out[f"left_in_contact_after_actuation.c{label}"] = rec.stats["contact_fraction_after_actuation"]["left"] >= 0.999
    out["right_peak_ratio_0.5_over_0.025"] = out["peak_radial_N.right.c0.5"] / out["peak_radial_N.right.c0.025"]
    out["left_peak_ratio_0.5_over_0.025"] = out["peak_radial_N.left.c0.5"] / out["peak_radial_N.left.c0.025"]
    errors = {label: _tip_errors(rec, load) for label, rec in by_clearance[1:]}
    out["tip_displacement_error_mm.c0.1"] = 1e3 * errors["0.1"][0]
    out["tip_displacement_error_mm.c0.5"] = 1e3 * errors["0.5"][0]
    out["tip_velocity_error_m_s.c0.1"] = errors["0.1"][1]
    out["tip_velocity_error_m_s.c0.5"] = errors["0.5"][1]
    out["tip_errors_grow_with_clearance"] = errors["0.5"][0] > errors["0.1"][0] and errors["0.5"][1] > errors["0.1"][1]
    out["velocity_more_sensitive_to_clearance"] = (
        errors["0.5"][1] / max(load.tip_speed.max(), 1e-12) > errors["0.5"][0] / max(load.tip_displacement.max(), 1e-12))
    # Sec. 6.2: support stiffness (Y)
    soft, softer, stiff = records[f"Ky={SEED_STIFFNESSES[1]:.1e}"], records[f"Ky={SEED_STIFFNESSES[0]:.1e}"], \
        records[f"Ky={SEED_STIFFNESSES[2]:.1e}"]
    e_soft, e_softer, e_stiff = (_tip_errors(r, load) for r in (soft, softer, stiff))
    out["tip_velocity_error_m_s.Ky6.4e5"] = e_softer[1]
    out["tip_velocity_error_m_s.Ky6.4e6"] = e_soft[1]
    out["tip_velocity_error_m_s.Ky6.4e8"] = e_stiff[1]
    out["tip_displacement_error_mm.Ky6.4e5"] = 1e3 * e_softer[0]
    out["tip_displacement_error_mm.Ky6.4e8"] = 1e3 * e_stiff[0]
    out["softer_support_larger_errors"] = e_softer[0] > e_soft[0] > 0.0 and e_softer[1] > e_soft[1] > 0.0
    out["stiffer_support_slight_effect"] = e_stiff[1] < 0.5 * e_soft[1] and e_stiff[0] < 0.5 * e_soft[0]
    out["velocity_more_sensitive_to_stiffness"] = (
        e_softer[1] / max(load.tip_speed.max(), 1e-12) > e_softer[0] / max(load.tip_displacement.max(), 1e-12))
    for s in ("left", "right"):
        design_peak = float(load.stats["max_radial_force_N"][s])
        out[f"peak_radial_N.{s}.Ky6.4e5"] = float(softer.stats["max_radial_force_N"][s])
        out[f"softer_support_higher_peak.{s}"] = out[f"peak_radial_N.{s}.Ky6.4e5"] > design_peak
    # claims as plain bools (numpy comparisons give numpy bools)
    return {k: (bool(v) if isinstance(v, (bool, np.bool_)) else v) for k, v in out.items()}


def _specs() -> tuple[FigureSpec, ...]:
    specs: list[FigureSpec] = []
    add = specs.append
    for tag, word, seed in (("noload", "without load", 0.2), ("load", "with load", 0.5)):
        add(FigureSpec(f"angle_error_deg.{tag}", "Fig. 13", f"max angle error after actuation, {word}", seed,
                       f"{seed} deg (sim vs experiment)", "deg",
                       note="ours: hub-2 angle vs the reference motion (no record of the seed's rig)"))
    for tag, word in (("noload", "no load"), ("load", "load")):
        fig = "Figs. 16, 18" if tag == "noload" else "Figs. 17, 19"
        add(FigureSpec(f"left_contact_after_actuation.{tag}", fig, f"left joint's contact time after actuation, {word}",
                       1.0, "always in contact", "", note="fraction of the time"))
        add(FigureSpec(f"left_transitions_before_actuation.{tag}", fig,
                       f"left contact onsets before actuation, {word}", None, "several transitions", "",
                       note="contact onsets on the output grid, t < 0.2 s"))
        add(FigureSpec(f"right_free_flight_after_actuation.{tag}", fig,
                       f"right joint's free-flight time after actuation, {word}", None,
                       "contact / free flight alternate for a long time", "", note="fraction of the time"))
        add(FigureSpec(f"right_permanent_contact_s.{tag}", fig, f"right joint in permanent contact from, {word}",
                       0.7, "0.7 s", "s"))
        add(FigureSpec(f"left_penetrates_more.{tag}", fig, f"left penetration > right, {word}", True,
                       "left deeper than right", "", kind="claim"))
        add(FigureSpec(f"penetration_left_um.{tag}", fig, f"max left penetration after actuation, {word}", None, "-",
                       "um"))
        add(FigureSpec(f"penetration_right_um.{tag}", fig, f"max right penetration after actuation, {word}", None, "-",
                       "um"))
    add(FigureSpec("left_penetrates_more_with_load", "Figs. 16-17", "left penetration larger with load", True,
                   "deeper with load (both joints)", "", kind="claim"))
    add(FigureSpec("right_penetrates_more_with_load", "Figs. 16-17", "right penetration larger with load", True,
                   "deeper with load (both joints)", "", kind="claim"))
    for tag, word in (("noload", "no load"), ("load", "load")):
        fig = "Fig. 18" if tag == "noload" else "Fig. 19"
        for s in ("left", "right"):
            add(FigureSpec(f"axial_over_radial.{s}.{tag}", fig, f"{s}: axial peak / radial peak, {word}", None,
                           f"far less (taken as < {FAR_LESS:g})", "", note="peaks after actuation"))
            add(FigureSpec(f"axial_peak_N.{s}.{tag}", fig, f"{s}: max axial force after actuation, {word}", None, "-",
                           "N"))
            add(FigureSpec(f"axial_shorter_than_radial.{s}.{tag}", fig, f"{s}: axial contact time < radial, {word}",
                           True, "duration far less", "", kind="claim"))
            add(FigureSpec(f"vertical_over_horizontal_variation.{s}.{tag}", fig,
                           f"{s}: range of F_y / range of F_x after actuation, {word}", None,
                           "vertical varies significantly more (> 1)", ""))
            add(FigureSpec(f"radial_fluctuation_after_set_position.{s}.{tag}", fig,
                           f"{s}: std / mean of |F| after the set position, {word}", None, "still fluctuates (> 0)",
                           ""))
    seed_peaks = {"left": (3253.0, 3650.0, 3811.0), "right": (1283.0, 1670.0, 4478.0)}
    for s in ("left", "right"):
        for label, value in zip(("0.025", "0.1", "0.5"), seed_peaks[s]):
            add(FigureSpec(f"peak_radial_N.{s}.c{label}", "Fig. 21", f"{s}: max radial force after actuation, "
                           f"c = {label} mm", value, f"{value:.0f} N", "N"))
    add(FigureSpec("right_peak_ratio_0.5_over_0.025", "Fig. 21", "right peak at 0.5 mm / at 0.025 mm",
                   4478.0 / 1283.0, "3.49 (\"huge impact force on the right\")", ""))
    add(FigureSpec("left_peak_ratio_0.5_over_0.025", "Fig. 21", "left peak at 0.5 mm / at 0.025 mm",
                   3811.0 / 3253.0, "1.17", ""))
    for label in ("0.025", "0.1", "0.5"):
        add(FigureSpec(f"left_in_contact_after_actuation.c{label}", "Fig. 21",
                       f"left force > 0 throughout after actuation, c = {label} mm", True, "always > 0", "",
                       kind="claim"))
    add(FigureSpec("tip_displacement_error_mm.c0.1", "Fig. 20", "max tip displacement error, c = 0.1 mm", None, "-",
                   "mm"))
    add(FigureSpec("tip_displacement_error_mm.c0.5", "Fig. 20", "max tip displacement error, c = 0.5 mm", None, "-",
                   "mm"))
    add(FigureSpec("tip_velocity_error_m_s.c0.1", "Fig. 20", "max tip velocity error, c = 0.1 mm", None, "-", "m/s"))
    add(FigureSpec("tip_velocity_error_m_s.c0.5", "Fig. 20", "max tip velocity error, c = 0.5 mm", None, "-", "m/s"))
    add(FigureSpec("tip_errors_grow_with_clearance", "Fig. 20", "tip errors grow with the clearance", True,
                   "errors increase with c", "", kind="claim"))
    add(FigureSpec("velocity_more_sensitive_to_clearance", "Fig. 20",
                   "relative velocity error > relative displacement error, c = 0.5 mm", True,
                   "velocity more sensitive", "", kind="claim"))
    for label in ("6.4e5", "6.4e6", "6.4e8"):
        add(FigureSpec(f"tip_velocity_error_m_s.Ky{label}", "Fig. 22", f"max tip velocity error, K_y = {label} N/m",
                       None, "-", "m/s"))
    add(FigureSpec("tip_displacement_error_mm.Ky6.4e5", "Fig. 22", "max tip displacement error, K_y = 6.4e5 N/m",
                   None, "-", "mm"))
    add(FigureSpec("tip_displacement_error_mm.Ky6.4e8", "Fig. 22", "max tip displacement error, K_y = 6.4e8 N/m",
                   None, "-", "mm"))
    add(FigureSpec("softer_support_larger_errors", "Fig. 22", "errors grow as K_y drops below the design", True,
                   "errors increase", "", kind="claim"))
    add(FigureSpec("stiffer_support_slight_effect", "Fig. 22",
                   "K_y above the design: errors < half those of K_y / 10", True, "effect slight", "", kind="claim"))
    add(FigureSpec("velocity_more_sensitive_to_stiffness", "Fig. 22",
                   "relative velocity error > relative displacement error, K_y = 6.4e5", True,
                   "velocity more sensitive", "", kind="claim"))
    for s in ("left", "right"):
        add(FigureSpec(f"peak_radial_N.{s}.Ky6.4e5", "Fig. 23", f"{s}: max radial force, K_y = 6.4e5 N/m", None, "-",
                       "N"))
        add(FigureSpec(f"softer_support_higher_peak.{s}", "Fig. 23", f"{s}: peak rises as K_y drops", True,
                       "peak increases", "", kind="claim"))
    return tuple(specs)


def _figure_order(spec: FigureSpec) -> float:
    digits = "".join(ch if ch.isdigit() else " " for ch in spec.figure).split()
    return float(digits[0]) if digits else 0.0


FIGURES: tuple[FigureSpec, ...] = tuple(sorted(_specs(), key=_figure_order))
_FIGURE_KEYS = {f.key for f in FIGURES}


def contact_stiffness_check(params, deltas=(2e-6, 5e-6, 1e-5, 2e-5, 5e-5)) -> dict:
    """Sec. 5.1: "L = 10 mm so that the contact stiffness values are basically the same" as Ref. [2]'s (a
    Hertz/Lankarani-Nikravesh law without L): our conformal law at L = 10 mm over LN for a Ref. [2]-like
    joint (R_B = 10 mm, R_J = 9.5 mm, the Flores slider-crank pin; model-reference §2.2 / §8)."""
    from ..params import replace_params
    from ..model import contact as ct

    joint = {"joints.journal_radius": 9.5e-3, "joints.radial_clearance": 0.5e-3, "joints.contact_length": 10e-3}
    ratios = []
    laws = {}
    for law in ("conformal", "lankarani_nikravesh"):
        p = replace_params(params, {**joint, "joints.contact_law": law})
        laws[law] = ct.joint_vector(p)
    for d in deltas:
        ratios.append(float(ct.radial_elastic_force.py_func(d, laws["conformal"])
                            / ct.radial_elastic_force.py_func(d, laws["lankarani_nikravesh"])))
    return {"deltas_m": list(deltas), "conformal_over_ln": ratios, "min": min(ratios), "max": max(ratios)}


def friction_identification_check(bag, params, particles: int = 40, iterations: int = 300, seed: int = 0,
                                  mapper: Callable = map) -> dict:
    """Sec. 4.2: the mean force error per matching point (< 5 N) and the MELPSO convergence (~230 iterations),
    on the emulated clean friction session (our own model's data: a check of the machinery)."""
    from ..identify.fit import identify_friction

    result = identify_friction(bag, None, "lugre_film", "melpso", 1, seed, params=params, particles=particles,
                               iterations=iterations, mapper=mapper)
    curve = np.asarray(result.best_run.convergence, float)
    final = curve[-1]
    within = np.nonzero(curve <= final + 0.01 * abs(final))[0]
    reached = int(within[0]) + 1 if within.size else None
    return {"bag": str(bag), "mean_abs_error_N": float(result.mean_abs_error_N),
            "still_improving": bool(reached is None or reached > 0.9 * iterations),
            "noise_floor_N": None if result.noise_floor_N is None else float(result.noise_floor_N),
            "iterations_to_within_1_percent": int(within[0]) + 1 if within.size else None,
            "iterations": iterations, "particles": particles, "unidentifiable": list(result.unidentifiable)}


# ============================================================================================ the study

def _ensemble_module():
    try:
        from . import ensemble
    except ImportError:
        return None
    return ensemble


def _spread(values: Sequence[Any]) -> dict | None:
    finite = [float(v) for v in values if v is not None and not isinstance(v, bool) and math.isfinite(float(v))]
    if not finite:
        return None
    arr = np.asarray(finite)
    return {"median": float(np.median(arr)), "p05": float(np.percentile(arr, 5)),
            "p95": float(np.percentile(arr, 95)), "members": len(finite), "missing": len(values) - len(finite)}


@dataclass
class SeedStudyResult:
    cases: list[SeedCase]
    records: list[list[CaseRecord]]          # [case][member]
    figures: list[dict[str, Any]]            # per member
    checks: dict = field(default_factory=dict)   # contact stiffness (Sec. 5.1), friction identification (Sec. 4.2)
    info: dict = field(default_factory=dict)

    @property
    def members(self) -> int:
        return len(self.figures)

    def rows(self) -> list[dict]:
        rows = []
        nominal = self.figures[0]
        for spec in FIGURES:
            values = [f.get(spec.key) for f in self.figures]
            row = {"key": spec.key, "figure": spec.figure, "quantity": spec.quantity, "seed": spec.seed,
                   "seed_text": spec.seed_text, "unit": spec.unit, "kind": spec.kind, "ours": nominal.get(spec.key)}
            if spec.note:
                row["note"] = spec.note
            if spec.kind == "claim" or isinstance(row["ours"], bool):
                held = [bool(v) for v in values if v is not None]
                row["holds_fraction"] = sum(held) / len(held) if held else None
                row["verdict"] = _claim_verdict(spec, row["ours"], row["holds_fraction"], self.members)
            else:
                sp = _spread(values) if self.members > 1 else None
                if sp is not None:
                    row["ensemble"] = sp
                    width = sp["p95"] - sp["p05"]
                    row["chaotic"] = bool(width > CHAOTIC_RANGE * max(abs(sp["median"]), 1e-12))
                row["verdict"] = _value_verdict(spec, row)
            rows.append(row)
        rows.extend(self._check_rows())
        return rows

    def _check_rows(self) -> list[dict]:
        out = []
        k = self.checks.get("contact_stiffness")
        if k:
            out.append({"key": "contact_stiffness_L10mm_over_ln", "figure": "Sec. 5.1 (Figs. 8-9)",
                        "quantity": "conformal law at L = 10 mm / Lankarani-Nikravesh, Ref. [2]-like pin, "
                                    "delta 2-50 um", "seed": 1.0, "seed_text": "basically the same stiffness",
                        "unit": "", "kind": "value", "ours": k["max"], "range": [k["min"], k["max"]],
                        "verdict": f"ratio {k['min']:.2f}-{k['max']:.2f}"})
        f = self.checks.get("friction_identification")
        if f:
            out.append({"key": "friction_mean_abs_error_N", "figure": "Sec. 4.2 (Fig. 7)",
                        "quantity": "mean |force error| per matching point (emulated clean session)", "seed": 5.0,
                        "seed_text": "< 5 N", "unit": "N", "kind": "value", "ours": f["mean_abs_error_N"],
                        "verdict": ("below" if f["mean_abs_error_N"] < 5.0 else "above")
                        + (f"; noise floor {f['noise_floor_N']:.2f} N" if f.get("noise_floor_N") is not None else "")})
            out.append({"key": "friction_iterations_to_converge", "figure": "Sec. 4.2 (Fig. 7b)",
                        "quantity": "MELPSO iterations to within 1 % of the final fitness", "seed": 230.0,
                        "seed_text": "~230", "unit": "", "kind": "value",
                        "ours": f["iterations_to_within_1_percent"],
                        "verdict": f"{f['particles']} particles x {f['iterations']} iterations"
                        + ("; still improving at the end" if f.get("still_improving") else "")})
        elif "friction_identification_skipped" in self.checks:
            out.append({"key": "friction_mean_abs_error_N", "figure": "Sec. 4.2 (Fig. 7)",
                        "quantity": "mean |force error| per matching point", "seed": 5.0, "seed_text": "< 5 N",
                        "unit": "N", "kind": "value", "ours": None,
                        "verdict": "not run: " + self.checks["friction_identification_skipped"]})
        return out

    def to_json(self) -> dict:
        return {"study": "seed", "members": self.members, "cases": [{"name": c.name, "description": c.description}
                                                                    for c in self.cases],
                "rows": self.rows(), "checks": self.checks, **self.info}

    def plot(self, directory: str | Path) -> list[Path]:
        """Figures after the seed's Figs. 16-19 (loci, force components) and 20-23 (studies), nominal runs."""
        from . import parameter_studies as st

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        nominal = {c.name: r[0] for c, r in zip(self.cases, self.records)}
        files = _plot_validation(nominal, directory)
        for study, names in (("clearance", ["load", "c=0.1mm", "c=0.5mm"]),
                             ("stiffness", ["load"] + [f"Ky={v:.1e}" for v in SEED_STIFFNESSES])):
            cases = []
            for name in names:
                rec = nominal[name]
                value = rec.clearance if study == "clearance" else _support_stiffness(self.cases, name)
                cases.append(st.CaseResult(study, value, name == "load", rec.t, rec.tip_displacement, rec.tip_speed,
                                           rec.tip_deflection, {s: rec.radial(s) for s in ("left", "right")},
                                           {s: np.abs(rec.force[s][:, 2]) for s in ("left", "right")},
                                           rec.contact_state, rec.stats, rec.hub_angle, rec.settle_time))
            files += st.StudyResult(st.STUDIES[study], cases, {"frame": self.info.get("frame", ""),
                                                                 "drive": self.info.get("drive", "")}).plot(directory)
        return files


def _support_stiffness(cases: Sequence[SeedCase], name: str) -> float:
    case = next(c for c in cases if c.name == name)
    return float(case.parameters["hydraulics"]["support_stiffness"][1])


def _claim_verdict(spec: FigureSpec, ours, fraction, members: int) -> str:
    if ours is None:
        return "n/a"
    holds = bool(ours) == bool(spec.seed if spec.seed is not None else True)
    text = "holds" if holds else "does not hold"
    if members > 1 and fraction is not None:
        text += f" ({fraction * members:.0f}/{members} members)"
    return text


def _value_verdict(spec: FigureSpec, row: dict) -> str:
    ours = row["ours"]
    if ours is None:
        return "none (joint not in contact at the end)" if "permanent" in spec.key else "n/a"
    key = spec.key
    if key.startswith("axial_over_radial"):
        return "far less" if ours < FAR_LESS else "not far less"
    if key.startswith("vertical_over_horizontal"):
        return "holds" if ours > 1.0 else "does not hold"
    if key.startswith("radial_fluctuation"):
        return "fluctuates" if ours > 1e-3 else "steady"
    if key.startswith("right_free_flight"):
        return "flies free" if ours > 0.0 else "never free"
    if key.startswith("left_transitions"):
        return "several" if ours >= 2 else ("one" if ours == 1 else "none")
    if key.startswith("left_contact_after"):
        return "holds" if ours >= 0.999 else "does not hold"
    if isinstance(spec.seed, float) and spec.seed != 0.0:
        text = f"{ours / spec.seed:.2f} x seed"
        sp = row.get("ensemble")
        if sp is not None:
            text += "; seed inside the 5-95 % range" if sp["p05"] <= spec.seed <= sp["p95"] else ""
        return text
    return ""


def run_seed_study(params, members: int = 1, map_function: Callable[[Callable, Iterable], Iterable] = map,
                   duration: float | None = None, output_rate: float | None = None, pressures: tuple | None = None,
                   frame: str = "flexible", friction_bag: str | Path | None = None, friction_budget=(40, 300),
                   seed: int = 0) -> SeedStudyResult:
    """Run every case (x members) through `map_function` and collect the figures."""
    if isinstance(members, bool) or not isinstance(members, int) or members < 1:
        raise ConfigError("--ensemble", str(members), "must be an integer >= 1")
    cases = seed_cases(params, duration, output_rate, pressures, frame)
    if members == 1:
        flat = list(map_function(run_seed_case, cases))
        records = [[r] for r in flat]
    else:
        ens = _ensemble_module()
        if ens is None:
            raise ConfigError("--ensemble", str(members), "needs studies/ensemble.py (issue 17), not installed here")
        records = ens.run_ensemble(run_seed_case, cases, members, seed=seed, map_function=map_function)
    names = [c.name for c in cases]
    figures = [member_figures({n: records[i][m] for i, n in enumerate(names)}) for m in range(members)]
    missing = _FIGURE_KEYS - set(figures[0])
    if missing:                                    # a figure spec without an extractor: a programming error
        raise RuntimeError(f"seed study: figures without a value: {sorted(missing)}")
    checks: dict[str, Any] = {"contact_stiffness": contact_stiffness_check(params)}
    if friction_bag is not None:
        if Path(friction_bag).exists():
            checks["friction_identification"] = friction_identification_check(
                friction_bag, params, *friction_budget)
        else:
            checks["friction_identification_skipped"] = f"no bag {friction_bag}"
    else:
        checks["friction_identification_skipped"] = "--no-friction"
    first = records[0][0].stats
    info = {"frame": first.get("frame", "rigid"), "duration_s": cases[0].duration,
            "drive": "pressure" if pressures is not None else "valve"}
    return SeedStudyResult(cases, records, figures, checks, info)


# ============================================================================================ figures (plots)

def _plot_validation(nominal: Mapping[str, CaseRecord], directory: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for tag, fig_locus, fig_force in (("noload", 16, 18), ("load", 17, 19)):
        rec = nominal[tag]
        word = "without" if tag == "noload" else "with"
        fig, ax = plt.subplots(1, 2, figsize=(10, 4.8))
        circle = np.linspace(0, 2 * np.pi, 200)
        for k, s in enumerate(("left", "right")):
            e = rec.eccentricity[s]
            a = _after(rec)
            ax[k].plot(1e6 * e[~a, 0], 1e6 * e[~a, 1], lw=0.6, color="0.6", label="t < 0.2 s")
            ax[k].plot(1e6 * e[a, 0], 1e6 * e[a, 1], lw=0.8, label="after actuation")
            ax[k].plot(1e6 * rec.clearance * np.cos(circle), 1e6 * rec.clearance * np.sin(circle), "k--", lw=0.7,
                       label="clearance circle")
            ax[k].set_aspect("equal")
            ax[k].set_title(f"({'ab'[k]}) {s} clearance joint")
            ax[k].set_xlabel("e_x [um]")
            ax[k].set_ylabel("e_y [um]")
            ax[k].grid(True, alpha=0.3)
            ax[k].legend(fontsize=7)
        files.append(_finish(fig, f"bearing centre locus in the radial plane, {word} load (like the seed's Fig. "
                             f"{fig_locus})", directory / f"seed_fig{fig_locus}_locus_{tag}.png"))
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        for k, s in enumerate(("left", "right")):
            for c, name in enumerate(("x (horizontal)", "y (vertical)", "z (axial)")):
                ax[k].plot(rec.t, rec.force[s][:, c], lw=0.7, label=name)
            ax[k].set_title(f"({'ab'[k]}) {s} clearance joint: contact force components [N]")
            ax[k].set_xlabel("t [s]")
            ax[k].grid(True, alpha=0.3)
            ax[k].legend(fontsize=7)
        files.append(_finish(fig, f"contact forces {word} load (like the seed's Fig. {fig_force})",
                             directory / f"seed_fig{fig_force}_forces_{tag}.png"))
    return files


def _finish(fig, title: str, path: Path) -> Path:
    """Title, layout, write and close a figure; its path."""
    import matplotlib.pyplot as plt

    from .parameter_studies import _save

    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def format_rows(rows: Sequence[Mapping], members: int = 1) -> list[list[str]]:
    """Table rows for the text output: figure, quantity, seed, ours, ensemble range, verdict."""
    out = []
    for r in rows:
        sp = r.get("ensemble")
        rng = (f"{_num(sp['median'])} [{_num(sp['p05'])}, {_num(sp['p95'])}]" + (" chaotic" if r.get("chaotic") else "")
               if sp else "")
        out.append([r["figure"], r["quantity"] + (f" [{r['unit']}]" if r.get("unit") else ""), r["seed_text"],
                    _num(r["ours"]), rng, r.get("verdict", "")])
    return out


def _num(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    v = float(v)
    if not math.isfinite(v):
        return str(v)
    if v != 0 and (abs(v) >= 1e4 or abs(v) < 1e-2):
        return f"{v:.3g}"
    if abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.3g}"
