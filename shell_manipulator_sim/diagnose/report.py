"""The diagnosis as text (a table per fleet; the command's table formatter), JSON and a figure per unit."""
from __future__ import annotations

from pathlib import Path

FINDINGS_HEADER = ("unit", "verdict", "distance", "structure", "largest |z|", "effect", "size",
                   "equivalent (the data cannot separate)", "how sure")


def baseline_lines(baseline) -> list[str]:
    units = ", ".join(baseline.units)
    lines = [f"baseline: {len(baseline.units)} healthy unit(s) ({units}); {baseline.model}, rig terms "
             f"{baseline.rig_terms}; torques in {baseline.force_unit}"]
    values = ", ".join(f"{k} {v:.4g}" for k, v in baseline.parameters.items())
    lines.append(f"baseline model: {values} (written to {baseline.params_path})")
    own = ", ".join(f"{k} {v:.4g}" for k, v in baseline.own.items())
    lines.append(f"healthy structure (each unit against its own model): {own}")
    spread = ", ".join(f"{k} {baseline.parameter_mean[k]:.4g} +- {v:.2g}" for k, v in baseline.parameter_spread.items())
    lines.append(f"healthy parameters (mean +- spread): {spread}")
    lines.append(f"like the baseline: distance from its own model <= {baseline.threshold:.4g} "
                 f"({baseline.threshold_rule})")
    for w in baseline.weaknesses:
        lines.append(f"baseline weakness: {w}")
    return lines


def findings_rows(findings: list[dict]) -> list[tuple]:
    rows = []
    for f in findings:
        effect = f["effect"]
        zmax = max(f["parameter_z"].items(), key=lambda kv: abs(kv[1]), default=("", 0.0))
        rows.append((f["unit"], f["verdict"], f"{f['distance']:.4g}", f"{f['structure_ratio']:.2f}x",
                     f"{abs(zmax[1]):.1f} ({zmax[0]})" if zmax[0] else "",
                     effect["label"] if effect else "", effect["size"] if effect else "",
                     ", ".join(f["equivalents"]) if effect else "", f["sure"] or ""))
    return rows


def report_text(baseline, findings: list[dict], format_table) -> str:
    lines = baseline_lines(baseline)
    lines.append(format_table(FINDINGS_HEADER, findings_rows(findings)))
    for f in findings:
        lines.append(f"{f['unit']}: {f['verdict']}: {f['why']}")
    return "\n".join(lines)


def to_json(baseline, findings: list[dict], figures: list[str]) -> dict:
    slim = [{k: v for k, v in f.items() if k != "trace"} for f in findings]
    return {"baseline": baseline.to_json(), "units": slim, "figures": figures,
            "relative_units": bool(baseline.relative_signals)}


def write_figures(folder: Path, baseline, findings: list[dict]) -> list[Path]:
    """Per unit: its residual against the baseline over time, the healthy band, and the effect's reading."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for f in findings:
        trace = f["trace"]
        t, r = np.asarray(trace["t"]), np.asarray(trace["residual"])
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=False)
        ax = axes[0]
        what = ("residual against the baseline calibrated to the unit" if trace.get("calibrated") else
                "residual against the baseline")
        ax.plot(t, r, ".", ms=1, color="0.3", label=what)
        if trace["reading"]:
            ax.plot(t, np.asarray(trace["reading"]), ".", ms=1, color="C3", label=f"effect: {f['effect']['label']}")
        band = baseline.threshold
        ax.axhspan(-band, band, color="C2", alpha=0.12, label="healthy spread (RMS threshold)")
        ax.set_xlabel("elapsed time of the unit's compared samples (fit part, then held-out part) [s]")
        ax.set_ylabel(f"torque [{baseline.force_unit}]")
        ax.set_title(f"{f['unit']}: {f['verdict']}" + (f" - {f['effect']['label']} ({f['effect']['size']}, "
                                                       f"{f['sure']})" if f["effect"] else ""), fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[1]
        x = np.asarray(trace["position"])
        if x.size and np.isfinite(x).any():
            ax.plot(x, r, ".", ms=1, color="0.3", label="residual")
            if trace["reading"]:
                ax.plot(x, np.asarray(trace["reading"]), ".", ms=1, color="C3", label="effect")
            ax.set_xlabel(f"position [{baseline.position_unit}]")
            ax.set_ylabel(f"torque [{baseline.force_unit}]")
            ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        path = folder / f"diagnose_{f['unit']}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        out.append(path)
    return out
