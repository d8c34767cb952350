"""Stale numba caches of the cross-module kernels: checked once per process, before the first model is built.

numba keys a cached function on its own file's timestamp only, but the compiled derivative and step loop
contain code from several files (contact, frame, hydraulics, friction, ...): after an edit of one of those,
the cached kernel would silently run the old code. So: hash all sources of model/ and solver/ and, when the
hash differs from the stamp of a cache directory (each has its own: the default one beside the sources and a
NUMBA_CACHE_DIR, e.g. the generic-CPU run of .ci/run), delete the cache files of the modules whose functions
call into other files (CROSS_MODULE_KERNELS) there, and say so in a log line.

This runs when a model is built or the step loop is set up (`build_model`, `rkf45.Integrator`), never at
import: a dispatcher loads its cache at its first call, and nothing calls a cross-module kernel before one of
those two.
"""
from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

LOG = logging.getLogger(__name__)

# the cache files (<module>.<function>-<line>.py3xx.nbi/nbc) of modules whose kernels call into other files
CROSS_MODULE_KERNELS = ("system.", "reference.", "problems.", "rkf45.", "flexible_frame.", "gms_friction.")
SOURCE_FOLDERS = ("model", "solver")
STAMP_NAME = "kernel-sources.sha1"

_checked = False


def kernel_cache_dirs(package: Path, folder: str) -> list[Path]:
    """Where numba caches the kernels of package/folder: next to the sources, and under NUMBA_CACHE_DIR when
    that is set (numba's own layout there: <folder>_<sha1 of the source directory>)."""
    dirs = [package / folder / "__pycache__"]
    custom = os.environ.get("NUMBA_CACHE_DIR", "")
    if custom:
        source_dir = os.path.abspath(package / folder)
        dirs.append(Path(os.path.abspath(custom)) / f"{folder}_{hashlib.sha1(source_dir.encode()).hexdigest()}")
    return dirs


def sources_digest(package: Path) -> str:
    digest = hashlib.sha1()
    for folder in SOURCE_FOLDERS:
        for source in sorted((package / folder).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


def purge_stale_kernel_cache(package: Path | None = None) -> list[Path]:
    """Delete the cross-module kernels' cache files wherever the stamp differs from the sources' hash; returns
    the files deleted (each cache directory cleared is logged)."""
    package = Path(__file__).resolve().parent.parent if package is None else package
    digest = sources_digest(package)
    removed: list[Path] = []
    caches = list(zip(kernel_cache_dirs(package, "model"), kernel_cache_dirs(package, "solver")))
    for model_cache, solver_cache in caches:
        stamp = model_cache / STAMP_NAME
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            cleared = []
            for cache in (model_cache, solver_cache):
                for entry in sorted(cache.glob("*.nb[ic]")):
                    if entry.name.startswith(CROSS_MODULE_KERNELS):
                        entry.unlink(missing_ok=True)
                        cleared.append(entry)
            if cleared:
                LOG.warning("model/ or solver/ sources changed since the numba cache was written: removed %d "
                            "cached cross-module kernel files from %s (they compile again)", len(cleared),
                            " and ".join(sorted({str(p.parent) for p in cleared})))
            removed += cleared
            stamp.parent.mkdir(parents=True, exist_ok=True)
            tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}")
            tmp.write_text(digest)
            os.replace(tmp, stamp)
        except OSError:      # read-only install: numba then caches elsewhere; nothing we can do here
            pass
    return removed


def ensure_fresh_kernel_cache() -> None:
    """`purge_stale_kernel_cache` once per process (the first model built or step loop set up)."""
    global _checked
    if _checked:
        return
    _checked = True
    purge_stale_kernel_cache()
