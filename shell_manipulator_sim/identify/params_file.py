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
    header = [
        f"# cylinder friction identified by shell-manipulator identify-friction ({result.model}, {result.method}{runs})",
        f"# from {', '.join(result.data.get('sessions', [])) or 'the record'}: mean |error| "
        f"{result.mean_abs_error_N:.4g} N, RMSE {result.rmse_N:.4g} N; rig terms {new.force_balance.rig_terms}",
    ]
    if result.unidentifiable:
        header.append("# not identified by these records: " + ", ".join(result.unidentifiable))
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
