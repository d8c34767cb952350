"""Helpers shared by the subcommands: parameter options, JSON output, aligned tables."""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import Any

from ..jsonio import _finite, _json_default, to_json  # noqa: F401 (the commands' JSON, re-exported)


def add_params_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE", help="rig parameter file (default: config/rig.yaml), or a shipped "
                        "alternative by name: reconstruction (config/rig_reconstruction.yaml)")
    parser.add_argument("--set", metavar="dotted.key=value", action="append", default=[], dest="overrides",
                        help="override one parameter, e.g. --set joints.radial_clearance=1e-4 (repeatable)")


class DeprecatedAlias(argparse.Action):
    """An old option spelling that still works: it stores into the new option's dest and warns once on stderr.

        parser.add_argument("--rig", dest="rig_terms", action=DeprecatedAlias, new="--rig-terms", help=...)
    """

    def __init__(self, option_strings, dest, new: str = "", **kwargs):
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"warning: {option_string} is deprecated here, use {self.new} (the same thing)", file=sys.stderr)
        setattr(namespace, self.dest, values)


def load_params_from_args(args: argparse.Namespace):
    from ..params import load_params

    return load_params(args.params, args.overrides)


def check_output(option: str, path, kind: str, create_parents: bool = False):
    """The output path of `option`, checked before any work is done: a UserError when it cannot become a
    `kind` ("file", "directory" or "bag") there. `create_parents`: a missing parent directory is made later."""
    from pathlib import Path

    from ..errors import UserError

    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not create_parents and not parent.is_dir():
        raise UserError(f"{option} {path}: directory {parent} does not exist")
    if parent.exists() and not parent.is_dir():
        raise UserError(f"{option} {path}: {parent} is not a directory")
    if kind == "file" and path.is_dir():
        raise UserError(f"{option} {path}: is a directory")
    if kind == "directory" and path.exists() and not path.is_dir():
        raise UserError(f"{option} {path}: exists and is not a directory")
    if kind == "bag":
        from ..io.bags import is_replaceable

        if not is_replaceable(path):
            raise UserError(f"{option} {path}: exists and is not a bag directory (not replaced)")
    return path


class StagedOutputs:
    """Outputs written under temporary names and moved into place together by `commit()`; without a commit
    (an error on the way) they are removed, so a failed command leaves its output locations as they were.

        with StagedOutputs() as staged:
            write_params_file(staged.file(out), ...)
            write_figures(staged.directory(plots), ...)
            staged.commit()
    """

    def __init__(self) -> None:
        self._items: list[tuple[Any, Any, bool]] = []     # (temporary path, target, is a directory)

    @staticmethod
    def _existing_ancestor(target):
        from pathlib import Path

        parent = Path(target).absolute().parent
        while not parent.is_dir():
            parent = parent.parent
        return parent

    def file(self, target) -> Any:
        import tempfile
        from pathlib import Path

        target = Path(target)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=self._existing_ancestor(target))
        import os

        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)     # mkstemp makes it private; an output file is an ordinary file
        self._items.append((Path(tmp), target, False))
        return Path(tmp)

    def directory(self, target) -> Any:
        import tempfile
        from pathlib import Path

        target = Path(target)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=self._existing_ancestor(target)))
        self._items.append((tmp, target, True))
        return tmp

    def target_of(self, temporary) -> Any:
        return next(target for tmp, target, _ in self._items if tmp == temporary)

    def commit(self) -> None:
        import os
        import shutil

        for tmp, target, is_dir in self._items:
            target.parent.mkdir(parents=True, exist_ok=True)
            if not is_dir or not target.exists():
                os.replace(tmp, target)
            else:          # an existing directory keeps its other files; ours replace theirs
                for f in tmp.iterdir():
                    os.replace(f, target / f.name)
                shutil.rmtree(tmp, ignore_errors=True)
        self._items.clear()

    def discard(self) -> None:
        import shutil

        for tmp, _, is_dir in self._items:
            if is_dir:
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
        self._items.clear()

    def __enter__(self) -> "StagedOutputs":
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()


def emit_json(obj: Any) -> None:
    """The machine-readable result: one JSON object as the last line of stdout."""
    sys.stdout.write(to_json(obj) + "\n")
    sys.stdout.flush()


def format_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    cells = [[str(h) for h in header]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)
