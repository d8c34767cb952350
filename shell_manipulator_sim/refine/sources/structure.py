"""Model-structure upgrades: switches the model already has, as candidates with their extra parameters fitted.

The session model lists them (`structure_options()`), each a `StructureOption`: fixed settings (dotted keys of
the rig file, e.g. friction.model: stribeck) and the parameters the new structure adds, fitted from the rig
file's values within their identification bounds. Friction sessions: the nested friction laws upward from the
current one (coulomb_viscous -> stribeck -> lugre -> lugre_film), the film form, the zeta reading, a
quasi-static film, and beside them for the static maps friction hysteresis with non-local memory: the
Generalized Maxwell-Slip presliding (`friction.hysteresis=gms`, model/gms_friction.py; its length fitted, plausible
up to GMS_STROKE_SHARE of the stroke: a seal's presliding spans tenths of a millimetre, not the stroke). Luffing sessions: the effect switches (joint friction, axial contact, cylinder inertia, oil
mass, support compliance, valve dynamics, film dynamics), the other friction laws and the other contact and
damping laws of the joints.

A switch without parameters is charged one parameter by the information criterion (a choice made on the data).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..effects import STRUCTURE, Candidate, Dimension
from .proposal import Proposal


@dataclass(frozen=True)
class StructureOption:
    label: str                                   # e.g. "friction.model=stribeck"
    title: str
    settings: tuple[tuple[str, object], ...]
    dimensions: tuple[Dimension, ...] = ()
    units: tuple[tuple[str, str], ...] = ()
    plausible: tuple[tuple[str, float, float], ...] = ()

    def candidate(self) -> Candidate:
        return Candidate(self.label, self.dimensions, "", STRUCTURE, self.settings, title=self.title,
                         units=self.units, causes=(self.label, *(k for k, _ in self.settings)),
                         plausible=self.plausible)


GMS_STROKE_SHARE = 0.05            # plausible presliding length: up to this share of the stroke
GMS_SEARCH = (1e-4, 0.2)           # searched presliding length, as shares of the stroke (log scale)


def hysteresis_option(law: str, elements: int, stroke: float) -> StructureOption:
    """The GMS presliding upgrade of a static map (coulomb_viscous, stribeck): its length fitted."""
    lower, upper = GMS_SEARCH[0] * stroke, GMS_SEARCH[1] * stroke
    start = (lower * upper) ** 0.5 / 10.0
    dim = Dimension("friction.gms_length", lower, upper, start, True)
    return StructureOption("friction.hysteresis=gms", f"friction law {law} -> {law} with Generalized Maxwell-Slip "
                           f"presliding ({elements} elements, + gms_length fitted)",
                           (("friction.hysteresis", "gms"),), (dim,), (("friction.gms_length", "m"),),
                           (("friction.gms_length", 0.0, GMS_STROKE_SHARE * stroke),))


def propose(model, state, context) -> Proposal:
    if not hasattr(model, "structure_options"):
        return Proposal(STRUCTURE, notes=["structure: this session model has no switches to try"])
    taken = {k for e in state.effects if e.source == STRUCTURE for k, _ in e.settings}
    options, notes = model.structure_options()
    candidates = [o.candidate() for o in options if not any(k in taken for k, _ in o.settings)]
    return Proposal(STRUCTURE, candidates, {"options": [o.label for o in options]}, notes)
