"""The Foxglove layout shipped with the package (layouts/live_comparison.json), built from msg_configs: sim
against rig for hub angle, piston position, both chamber pressures and both strains; the error topics; both
joints' contact forces and bearing-centre loci; the simulator's status and the comparison's statistics.

Every series is a msg_configs topic name with its signal's field (/sim/hub_joint.position[0]) on header stamps,
so the same layout shows a live view (nodes/live_view.py advertises the msg_configs names by default) and a
recorded mcap bag (the recorder keeps those names and stamps). `python -m
shell_manipulator_sim.live.view_layout [FILE]` writes it (test_live_view.py checks the shipped file is current).
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..topics import TopicCatalog, load_topics

LAYOUT_FILE = "live_comparison.json"
SIM_COLOR, RIG_COLOR = "#1f77b4", "#d62728"
# (tab, [(panel title, signal key)]): sim and rig overlaid
OVERLAID = (
    ("Motion", (("Hub angle [rad]", "hub_angle"), ("Piston position [m]", "piston_position"))),
    ("Pressures", (("Rodless chamber p_A [Pa]", "pressure_rodless"), ("Rod chamber p_B [Pa]", "pressure_rod"))),
    ("Strains", (("Strain beam 1 [1]", "strain_beam1"), ("Strain beam 2 [1]", "strain_beam2"))),
)
CONTACT_JOINTS = ("left", "right")


def series_path(catalog: TopicCatalog, namespace: str, signal_key: str) -> str:
    """'/sim/hub_joint.position[0]': a msg_configs signal as a Foxglove message path."""
    spec, signal = catalog.signal(namespace, signal_key)
    return f"{spec.name}.{signal.field}"


def _series(fl, catalog, namespace: str, key: str, label: str, color: str | None = None):
    return fl.PlotSeries(value=series_path(catalog, namespace, key), label=label, color=color,
                         timestamp_method="headerStamp", enabled=True)


def _plot(fl, title: str, paths, **config):
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=list(paths), show_legend=True, **config))


def _column(fl, panels):
    return fl.SplitContainer(direction="column", items=[fl.SplitItem(content=p) for p in panels])


def build_layout(catalog: TopicCatalog | None = None):
    """The layout as a foxglove.layouts.Layout."""
    import foxglove.layouts as fl

    catalog = catalog or load_topics()
    tabs = []
    for tab, panels in OVERLAID:
        plots = [_plot(fl, title, [_series(fl, catalog, "sim", key, "sim", SIM_COLOR),
                                   _series(fl, catalog, "rig", key, "rig", RIG_COLOR)])
                 for title, key in panels]
        tabs.append(fl.TabItem(title=tab, content=_column(fl, plots)))
    errors = [spec for spec in catalog.topics("comparison") if f"{spec.key}" in spec.signals]
    error_plots = [_plot(fl, f"{spec.key} [{spec.signals[spec.key].unit}] (sim - rig)",
                         [_series(fl, catalog, "comparison", spec.key, "sim - rig")]) for spec in errors]
    half = (len(error_plots) + 1) // 2
    tabs.append(fl.TabItem(title="Errors", content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=_column(fl, error_plots[:half])),
        fl.SplitItem(content=_column(fl, error_plots[half:]))])))
    contact = []
    for joint in CONTACT_JOINTS:
        forces = _plot(fl, f"Contact force, {joint} joint [N]",
                       [_series(fl, catalog, "sim", f"contact_{joint}_{axis}", axis.upper()) for axis in ("x", "y")])
        x_path = series_path(catalog, "sim", f"eccentricity_{joint}_x")
        locus = _plot(fl, f"Bearing-centre locus, {joint} joint [m]",
                      [fl.PlotSeries(value=series_path(catalog, "sim", f"eccentricity_{joint}_y"),
                                     x_value_path=x_path, label="Y against X", enabled=True)],
                      x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=x_path, enabled=True),
                      axis_scales_mode="lockedScales", time_range="all")
        contact.append(fl.SplitItem(content=_column(fl, [forces, locus])))
    tabs.append(fl.TabItem(title="Contact", content=fl.SplitContainer(direction="row", items=contact)))
    status = catalog.topic("sim", "status").name
    statistics = catalog.topic("comparison", "statistics").name
    tabs.append(fl.TabItem(title="Status", content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=fl.DiagnosticsSummaryPanel(
            title="Simulator status", config=fl.DiagnosticsSummaryConfig(topic_to_render=status))),
        fl.SplitItem(content=fl.DiagnosticsDetailPanel(
            title="Comparison statistics", config=fl.DiagnosticsDetailConfig(topic_to_render=statistics)))])))
    return fl.Layout(content=fl.TabContainer(tabs=tabs))


def layout_json(catalog: TopicCatalog | None = None) -> str:
    import json

    # indented and with a final newline: a reviewable file in the repository
    return json.dumps(json.loads(build_layout(catalog).to_json()), indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    from ..resources import layouts_dir

    target = Path(argv[0]) if argv else layouts_dir() / LAYOUT_FILE
    target.write_text(layout_json())
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
