"""The stale-kernel check (model/kernel_cache.py): nothing at import, once when a model is built, and it says
what it cleared."""
from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

from shell_manipulator_sim.model import build, kernel_cache
from shell_manipulator_sim.params import load_params, replace_params

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "shell_manipulator_sim"


def _fake_package(tmp_path: Path) -> Path:
    package = tmp_path / "pkg"
    for folder in kernel_cache.SOURCE_FOLDERS:
        (package / folder / "__pycache__").mkdir(parents=True)
        (package / folder / "kernels.py").write_text("x = 1\n")
    return package


def test_purge_removes_only_cross_module_kernels_and_logs_the_directory(tmp_path, monkeypatch, caplog):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    package = _fake_package(tmp_path)
    model_cache = package / "model" / "__pycache__"
    solver_cache = package / "solver" / "__pycache__"
    stale = [model_cache / "system.system_rhs-437.py311.nbi", model_cache / "flexible_frame.flex_point-996.py311.nbc",
             solver_cache / "rkf45.integrate-158.py311.nbi"]
    kept = [model_cache / "frame.body_point-80.py311.nbi", model_cache / "system.cpython-311.pyc"]
    for path in stale + kept:
        path.write_bytes(b"cached")
    with caplog.at_level(logging.WARNING, logger=kernel_cache.LOG.name):
        removed = kernel_cache.purge_stale_kernel_cache(package)
    assert sorted(removed) == sorted(stale)
    assert not any(p.exists() for p in stale) and all(p.exists() for p in kept)
    assert (model_cache / kernel_cache.STAMP_NAME).read_text() == kernel_cache.sources_digest(package)
    [record] = caplog.records
    assert "removed 3 cached cross-module kernel files" in record.getMessage()
    assert str(model_cache) in record.getMessage() and str(solver_cache) in record.getMessage()

    # same sources: nothing to do, nothing said
    caplog.clear()
    (model_cache / "system.system_rhs-437.py311.nbi").write_bytes(b"fresh")
    with caplog.at_level(logging.WARNING, logger=kernel_cache.LOG.name):
        assert kernel_cache.purge_stale_kernel_cache(package) == []
    assert not caplog.records and (model_cache / "system.system_rhs-437.py311.nbi").exists()
    # an edited source: stale again
    (package / "solver" / "kernels.py").write_text("x = 2\n")
    assert kernel_cache.purge_stale_kernel_cache(package) == [model_cache / "system.system_rhs-437.py311.nbi"]


def test_importing_the_model_touches_no_cache(tmp_path, monkeypatch):
    """A stale stamp and a cross-module kernel file in a NUMBA_CACHE_DIR survive importing the model and the
    solver; the first check (what building a model runs) then clears them and says so on stderr."""
    cache_root = tmp_path / "numba"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache_root))
    model_cache, solver_cache = (kernel_cache.kernel_cache_dirs(PACKAGE, f)[1] for f in ("model", "solver"))
    assert model_cache.parent == cache_root
    model_cache.mkdir(parents=True)
    solver_cache.mkdir(parents=True)
    fake = model_cache / "system.system_rhs-1.py311.nbi"
    fake.write_bytes(b"stale")
    stamp = model_cache / kernel_cache.STAMP_NAME
    stamp.write_text("not the sources")
    script = (
        "import json, pathlib, sys\n"
        "import shell_manipulator_sim.model.system, shell_manipulator_sim.model.simulation\n"
        "import shell_manipulator_sim.solver.rkf45\n"
        f"fake = pathlib.Path({str(fake)!r}); stamp = pathlib.Path({str(stamp)!r})\n"
        "after_import = [fake.exists(), stamp.read_text()]\n"
        "from shell_manipulator_sim.model import kernel_cache\n"
        "kernel_cache.ensure_fresh_kernel_cache()\n"
        "after_check = [fake.exists(), stamp.read_text() == kernel_cache.sources_digest("
        "pathlib.Path(kernel_cache.__file__).resolve().parent.parent)]\n"
        "print(json.dumps([after_import, after_check]))\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_root), "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    after_import, after_check = json.loads(out.stdout)
    assert after_import == [True, "not the sources"]
    assert after_check == [False, True]
    assert f"removed 1 cached cross-module kernel files from {model_cache}" in out.stderr
    remaining = sorted(p.name for p in cache_root.rglob("*"))
    assert fake.name not in remaining and kernel_cache.STAMP_NAME in remaining


def test_building_a_model_runs_the_check_once_first(monkeypatch):
    calls = []
    monkeypatch.setattr(kernel_cache, "_checked", False)
    monkeypatch.setattr(kernel_cache, "purge_stale_kernel_cache", lambda *a: calls.append("check") or [])
    params = replace_params(load_params(), {"effects.flexible_frame": False})
    model = build.build_model(params)
    build.build_model(params)
    assert calls == ["check"]
    assert model.P.size and kernel_cache._checked
