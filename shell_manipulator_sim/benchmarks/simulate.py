"""Speed of the compiled model: real-time factors of the loaded 2 s luffing with the rigid and the flexible frame,
and the plain scipy baseline.

Real-time factor = simulated / wall seconds of the integration (best of the repeats); the CPU-time factor
(simulated / process CPU seconds) is printed beside it because other jobs on a shared machine stretch the wall
time. A real-time factor holds on one machine only; beside it the figures that carry over to another one: the
steps per simulated second and the right-hand-side evaluations (what the solver does: only the round-off of
the chaotic contact dynamics moves them between machines, see README "Reproducibility"), the microseconds per
evaluation, and their ratio to the same evaluation run as plain Python/numpy in the same process (the
baseline below: both scale with the machine, the ratio much less). The machine (CPU, the CPU numba compiles
for, the BLAS kernels) is printed first. The baseline is `scipy.integrate.solve_ivp(method="RK45")` over the same equations run as plain
Python/numpy: the compiled functions' `.py_func` (every numba dispatcher of the model modules is swapped for
its Python function while the baseline runs), with the same tolerances and maximum step, in the same process,
over the first `window` seconds of the same case (the initial impacts included). Contact latching is the
solver's, so the baseline uses the un-latched rule (current normal rate, floored) throughout.
"""
from __future__ import annotations

import contextlib
import time

import numpy as np

DESCRIPTION = ("2 s loaded luffing, rigid and flexible frame: real-time factor at c = 0.025 and 0.5 mm; the "
               "compiled loop against solve_ivp(RK45) over the numpy right-hand side")

CLEARANCES = (0.025e-3, 0.5e-3)
FRAMES = ("rigid", "flexible")


@contextlib.contextmanager
def python_kernels():
    """Run the model's numba functions as plain Python (their .py_func) inside the block."""
    from numba.core.registry import CPUDispatcher

    from ..model import contact, flexible_frame, frame, friction, hydraulics, linear_solve, reference, system
    from ..solver import problems

    swapped = []
    for module in (contact, flexible_frame, frame, friction, hydraulics, linear_solve, reference, system, problems):
        for name, value in list(vars(module).items()):
            if isinstance(value, CPUDispatcher):
                swapped.append((module, name, value))
                setattr(module, name, value.py_func)
    try:
        yield
    finally:
        for module, name, value in swapped:
            setattr(module, name, value)


def _best(params, duration: float, repeats: int):
    from ..model.simulation import simulate

    best, best_cpu, result = np.inf, np.inf, None
    for _ in range(repeats):
        cpu = time.process_time()
        result = simulate(params, duration)
        best_cpu = min(best_cpu, time.process_time() - cpu)
        best = min(best, result.stats["wall_time_s"])
    return best, best_cpu, result


def baseline_rate(params, window: float) -> dict:
    """Wall seconds per simulated second of solve_ivp(RK45) over the Python right-hand side."""
    from scipy.integrate import solve_ivp

    from ..model import system as sy
    from ..model.build import build_model
    from ..model.records import LATCH, OUTPUTS

    model = build_model(params)
    W, S = sy.make_workspace(model.n_q)
    latch = np.zeros(LATCH.size)
    aux = np.zeros(OUTPUTS.size)
    empty = np.zeros(0)
    s = params.solver
    calls = [0]

    def fun(t, y):
        D = np.empty((1, y.size))
        sy.system_rhs(t, y, D, 0, model.P, *model.blocks, latch, empty, empty, empty, aux, W, S)
        calls[0] += 1
        return D[0]

    with python_kernels():
        start = time.perf_counter()
        sol = solve_ivp(fun, (0.0, window), model.y0, method="RK45", rtol=s.rtol, atol=model.atol,
                        max_step=s.step_limit(params.effects.flexible_frame),
                        first_step=min(s.initial_step, s.step_limit(params.effects.flexible_frame)))
        wall = time.perf_counter() - start
    return {"window_s": window, "wall_time_s": wall, "steps": int(sol.t.size - 1), "rhs_evaluations": calls[0],
            "status": int(sol.status), "seconds_per_simulated_second": wall / window}


def run(quick: bool = False) -> dict:
    from ..model.simulation import simulate
    from ..numerics import describe_machine, machine
    from ..params import load_params, replace_params

    params = load_params()
    assert params.effects.shell_load, "the benchmark case is the loaded luffing"
    repeats = 1 if quick else 3
    info = machine()
    out: dict = {"machine": info}
    print(f"  machine: {describe_machine(info)}", flush=True)
    window = 0.01 if quick else 0.05
    reference: dict[str, float] = {}
    for frame in FRAMES:
        # the reference computation of this process: the same right-hand side as plain Python/numpy
        p = replace_params(params, {"effects.flexible_frame": frame == "flexible",
                                    "joints.radial_clearance": CLEARANCES[0]})
        simulate(p, 0.01)                                      # compile / load the kernel
        w = window if frame == "rigid" else window / 5        # the Python modal loops are slow
        compiled_wall, _, compiled = _best(p, w, repeats)
        base = baseline_rate(p, w)
        ratio = base["wall_time_s"] / compiled_wall
        base["us_per_rhs_evaluation"] = 1e6 * base["wall_time_s"] / base["rhs_evaluations"]
        reference[frame] = base["us_per_rhs_evaluation"]
        out[f"{frame}_baseline"] = base
        out[f"{frame}_speedup_vs_solve_ivp"] = ratio
        print(f"  {frame:8s} first {w:g} s at c = 0.025 mm: compiled RKF45 {compiled_wall:.4f} s, "
              f"solve_ivp(RK45) over the numpy RHS {base['wall_time_s']:.2f} s ({base['steps']} steps, "
              f"{base['rhs_evaluations']} evaluations, {base['us_per_rhs_evaluation']:.0f} us each) -> "
              f"{ratio:.0f}x faster", flush=True)
    for frame in FRAMES:
        p_frame = replace_params(params, {"effects.flexible_frame": frame == "flexible"})
        for c in CLEARANCES:
            p = replace_params(p_frame, {"joints.radial_clearance": c})
            wall, cpu, result = _best(p, 2.0, repeats)
            st = result.stats
            key = f"{frame}_c_{c * 1e3:g}mm"
            us = 1e6 * wall / st["rhs_evaluations"]
            out[key] = {"real_time_factor": 2.0 / wall, "cpu_real_time_factor": 2.0 / cpu, "wall_time_s": wall,
                        "cpu_time_s": cpu, "steps": st["steps"], "rejected_steps": st["rejected_steps"],
                        "steps_per_simulated_second": st["steps"] / 2.0,
                        "rhs_evaluations": st["rhs_evaluations"], "elastic_modes": st["elastic_modes"],
                        "us_per_rhs_evaluation": us,
                        "rhs_speedup_vs_numpy_rhs": reference[frame] / us}
            print(f"  {frame:8s} c = {c * 1e3:g} mm: 2 s simulated in {wall:.3f} s wall = {2.0 / wall:.1f}x real time "
                  f"({2.0 / cpu:.1f}x per CPU second); {st['steps']} steps = {st['steps'] / 2.0:.0f} per simulated "
                  f"second, {st['rhs_evaluations']} RHS evaluations, {us:.2f} us each = 1/{reference[frame] / us:.0f} "
                  f"of the numpy RHS in this process ({st['elastic_modes']} elastic modes)", flush=True)
    return out
