"""The identified rig parameter file (`identify-friction --out`, the friction-identification node's out_path)."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_params_file(path: Path, params, result, rig_terms=None) -> None:
    """The identified rig parameter file, atomically: friction and force_balance sections, a summary header."""
    from .fit import identified_params
    from ..params import params_to_yaml

    new = identified_params(params, result, rig_terms)
    runs = "" if result.method == "ls" else f", {len(result.runs)} run(s)"
    unit = "N*m" if result.data.get("motion") == "rotary" else "N"
    header = [
        f"# friction identified by shell-manipulator identify-friction ({result.model}, {result.method}{runs})",
        f"# from {', '.join(result.data.get('sessions', [])) or 'the record'}: mean |error| "
        f"{result.mean_abs_error_N:.4g} {unit}, RMSE {result.rmse_N:.4g} {unit}; rig terms {new.force_balance.rig_terms}",
    ]
    flagged = dict(result.identifiability)
    for name in result.at_bounds:
        flagged.setdefault(name, "at a bound of its search range")
    if flagged:
        header.append("# not identified by these records (values below are not to be trusted): " + ", ".join(flagged))
        header += [f"#   {name}: {why}" for name, why in flagged.items()]
    if result.data.get("determines"):
        header.append(f"# the rig terms determine {result.data['determines']}")
        header.append(f"# they cannot determine {result.data['cannot_determine']}")
    if result.data.get("relative_signals"):
        header.append(f"# relative units: {', '.join(result.data['relative_signals'])} of unknown scale (import map)")
    text = "\n".join(header) + "\n" + params_to_yaml(new)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
