"""`make demo` runs end to end: every step prints its result and writes its files (in a scratch directory)."""
from __future__ import annotations

import re
import subprocess
import sys


def test_demo_runs_every_step(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "shell_manipulator_sim.demo"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    assert len(re.findall(r"^== ", out, flags=re.M)) == 5, out
    # the simulated luffing ends at the reference's end angle (-180 deg start, 55 deg swing): -234.99 deg measured
    # on the seed-calibrated defaults (their 160 kg ramming mass leaves the P controller 0.01 deg short)
    final = re.search(r"final hub angle (-?\d+\.\d\d) deg", out)
    assert final and abs(float(final.group(1)) + 235.0) < 0.05, out
    # compare against the clean session: the hub angle agrees to well under a tenth of a degree
    rmse = float(re.search(r"^hub_angle\s+rad\s+\d+\s+(\S+)", out, flags=re.M).group(1))
    assert rmse < 1e-3
    # refine names the bundled session's effect and cuts the held-out error
    assert re.search(r"^selected: \w+", out, flags=re.M) and "selected: nothing" not in out
    change = re.search(r"^cylinder_friction .*?(-\d+\.\d) %\s+\S+\s+\S+\s+(-\d+\.\d) %", out, flags=re.M)
    assert change and float(change.group(2)) < -50.0, out
    for name in ("simulation", "compare_luffing_load.csv", "identified_friction.yaml", "refined_params.yaml"):
        assert (tmp_path / "demo_out" / name).exists(), name
