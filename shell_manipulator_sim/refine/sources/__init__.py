"""Where refine's candidates come from: one module per kind, each yielding `Candidate`s with physical names and
units, which the one fit/score/select loop of search.py treats alike.

* catalogue.py       the model extensions of model/extensions.py (what the emulator can inject)
* parameters.py      every numeric parameter of the current model (rig file + rig terms): a finite-difference
                     sensitivity screen once per session, linearised fits, the best few fitted nonlinearly
                     (1-D and the best pair), confounded groups, what the data cannot see (blind spots)
* structure.py       model-structure switches: the friction-law ladder, film form, contact laws, effect switches
* periodic.py        a friction periodic along the stroke (grooves, gear mesh, cogging), named by its period
* residual_model.py  sparse regression of the residual over physically named regressors (scikit-learn's
                     LassoLarsIC with BIC), each term mapped to the effect it stands for

Each source's `propose(model, state, context)` returns a `Proposal`: its candidates and what it found (for the
report). `propose_all` asks every source.
"""
from __future__ import annotations

from .proposal import Proposal  # noqa: F401 (what every source returns)


def propose_all(model, state, context) -> list[Proposal]:
    """Every source's proposal for the round whose current model is `state` (parameters first: the residual
    model's named terms join its fitted candidates)."""
    from . import catalogue, parameters, periodic, residual_model, structure

    out = [catalogue.propose(model, state, context)]
    residual = residual_model.propose(model, state, context)
    out.append(parameters.propose(model, state, context, extra=residual.report.get("parameters", ())))
    out.append(structure.propose(model, state, context))
    out.append(periodic.propose(model, state, context))
    out.append(residual)
    return out
