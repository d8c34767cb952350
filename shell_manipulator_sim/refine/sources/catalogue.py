"""The catalogue: the model extensions of model/extensions.py that can act in the session (the session model
lists them: friction extensions, a constant force, sensor-side effects on each recorded channel, and in
luffing sessions joint damping, clearance, support stiffness and the valve dead band)."""
from __future__ import annotations

from ..effects import CATALOGUE
from .proposal import Proposal


def propose(model, state, context) -> Proposal:
    selected = {e.name for e in state.effects if e.source == CATALOGUE}
    candidates = [c for c in model.candidates() if c.name not in selected]
    notes = []
    if hasattr(model, "skipped_candidates"):
        notes = [f"{name}: not tried: {why}" for name, why in model.skipped_candidates()]
    return Proposal(CATALOGUE, candidates, {"candidates": len(candidates)}, notes)
