"""The perturbation of one ensemble member: the initial state and first step moved at the integration tolerance.

The ensembles themselves (running members, medians and ranges) are studies on the model
(studies/ensemble.py); the simulation only needs to apply a member's perturbation. Pure: numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATE_SCALE = 1.0      # initial state: standard normal x (atol_i + rtol |y_i|) per state
STEP_SCALE = 0.25      # first step: x a factor uniform in [1 - 0.25, 1 + 0.25]


@dataclass(frozen=True)
class Perturbation:
    """Member `member` of an ensemble with random stream `seed` (member 0: no perturbation)."""

    member: int
    seed: int = 0
    state: float = STATE_SCALE
    step: float = STEP_SCALE

    @property
    def nominal(self) -> bool:
        return self.member == 0

    def apply(self, y0: np.ndarray, atol: np.ndarray, rtol: float, initial_step: float
              ) -> tuple[np.ndarray, float]:
        """(perturbed initial state, perturbed first step); the inputs themselves are not modified."""
        y0 = np.array(y0, dtype=float)
        if self.nominal:
            return y0, float(initial_step)
        rng = np.random.default_rng([int(self.seed), int(self.member)])
        scale = np.asarray(atol, float) + rtol * np.abs(y0)
        y0 = y0 + self.state * scale * rng.standard_normal(y0.size)
        factor = 1.0 + self.step * rng.uniform(-1.0, 1.0)
        return y0, float(initial_step) * factor


def perturbations(members: int, seed: int = 0) -> list[Perturbation]:
    if isinstance(members, bool) or not isinstance(members, int) or members < 1:
        raise ValueError(f"members must be an integer >= 1, got {members!r}")
    return [Perturbation(m, seed) for m in range(members)]
