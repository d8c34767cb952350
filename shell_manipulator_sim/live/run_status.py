"""What the simulator's /sim/status says about a run: its states, the model's integration and contact
figures, the summary line and level, and stamps that never repeat."""
from __future__ import annotations

import math
from typing import Any

IDLE, WAITING, RUNNING, DONE, FAILED = "idle", "waiting", "running", "done", "failed"
CONTACT_STATE_NAMES = {0: "free flight", 1: "line contact", 2: "annular-plane contact",
                       3: "line + annular-plane contact"}
NOT_MODELLED_RIGID = ("strain_beam1", "strain_beam2", "tip_deflection", "tip_velocity")
BEHIND_FRACTION = 0.9      # a paced run below this fraction of its rate is "behind real time"


class StatusStamps:
    """Stamps [ns] of the status: the simulated time; a state change at an unchanged time 1 ns after the
    previous status (stamps never repeat); a periodic status at an unchanged time is not sent (None)."""

    def __init__(self) -> None:
        self.last_ns = -1

    def next(self, stamp_ns: int, periodic: bool) -> int | None:
        if self.last_ns >= 0 and stamp_ns <= self.last_ns:
            if periodic:
                return None                  # waiting for input: nothing has moved
            stamp_ns = self.last_ns + 1
        return stamp_ns

    def sent(self, stamp_ns: int) -> None:
        self.last_ns = stamp_ns

    def reset(self) -> None:
        self.last_ns = -1


def model_values(sim: Any, last_contact: dict[str, int]) -> dict[str, Any]:
    """The integration figures of a model (None: not built yet) and the contact states of both joints."""
    stats = sim.stats() if sim is not None else {}
    step = math.nan
    if sim is not None:
        from ..solver.rkf45 import C

        step = float(sim.integrator.ctl[C.h])
    return {
        "integration_real_time_factor": stats.get("real_time_factor", math.nan),
        "solver_step_s": step, "min_step_s": stats.get("min_step_s", math.nan),
        "max_step_s": stats.get("max_step_s", math.nan), "steps": stats.get("steps", 0),
        "rejected_steps": stats.get("rejected_steps", 0),
        "contact_left": last_contact["left"], "contact_left_name": CONTACT_STATE_NAMES[last_contact["left"]],
        "contact_right": last_contact["right"], "contact_right_name": CONTACT_STATE_NAMES[last_contact["right"]],
    }


def is_behind(state: str, paced: bool, rate: float, achieved_rtf: float) -> bool:
    """A paced (valve-driven, rate > 0) running model that falls short of its rate."""
    return state == RUNNING and paced and rate > 0 and achieved_rtf < BEHIND_FRACTION * rate


def status_summary(state: str, wait_reason: str, sim_t: float, behind: bool) -> tuple[str, str]:
    """(level name of diagnostic_msgs/DiagnosticStatus: OK, WARN or ERROR, message)."""
    level = "ERROR" if state == FAILED else "WARN" if behind or state == WAITING else "OK"
    message = (f"{state}" + (f" for {wait_reason}" if state == WAITING and wait_reason else "")
               + f", t = {sim_t:.3f} s" + (", behind real time" if behind else ""))
    return level, message
