"""Close the loop: residual -> missing effect -> extended model -> error before and after on held-out data.

    from shell_manipulator_sim.refine import refine_sessions, write_extended_params
    run = refine_sessions(["bags/friction_id_a"], holdout=["bags/friction_id_b"])
    run.result.selected                       # e.g. ["direction_asymmetric_friction"] or ["friction.k2"]
    run.result.verdict_after["text"]          # explained / partly explained: ... / unexplained: ...
    write_extended_params("refined.yaml", run)

Modules: session (records, kinds, the session-model interface), friction_session / luffing_session (the model
run with a session's inputs; their parameters, switches, regressors, noise floors), effects (effects and
candidates of every source), sources/ (catalogue, parameters, structure, residual_model: who proposes what),
selection (the selection rules), diagnostics (what the residual depends on), adequacy (the
residual against its noise floor: the verdict), plausibility (sizes, excitation, sensor against physics, the
choice), search (one fit, score, rank, select loop over all sources), core (the entry point, result, extended
parameter file), plots (report figures). The sensor-side extensions both ways are the measurement layer's
(measure/transforms.py; `measured_view` re-exported here).
"""
from __future__ import annotations

__all__ = ["refine_sessions", "write_extended_params", "RefineResult", "RefineRun", "SessionSignals", "measured_view"]


def __getattr__(name: str):
    # lazy: importing the package compiles nothing
    if name in ("refine_sessions", "write_extended_params", "RefineResult", "RefineRun"):
        from . import core

        return getattr(core, name)
    if name == "SessionSignals":
        from .session import SessionSignals

        return SessionSignals
    if name == "measured_view":
        from ..measure.transforms import measured_view

        return measured_view
    raise AttributeError(name)
