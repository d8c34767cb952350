"""The live view's ROS-free parts (live/view_channels.py, live/view_layout.py): display-rate thinning on header
stamps, the bridged channels and their schemas (the same text the recorded mcap bags carry), and the shipped
Foxglove layout (current, every series a msg_configs signal, every required panel present)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.live.view_channels import (Thinning, header_stamp_ns, message_definition,
                                                      thinning_interval_ns, view_channels)
from shell_manipulator_sim.live.view_layout import LAYOUT_FILE, layout_json
from shell_manipulator_sim.topics import load_topics

ROOT = Path(__file__).resolve().parent.parent
CATALOG = load_topics()
SHIPPED = ROOT / "layouts" / LAYOUT_FILE


# ------------------------------------------------------------------------------------------------ thinning
def test_thinning_keeps_one_message_per_display_period_of_stamps():
    """1 kHz stamps over 1 s at 50 Hz: exactly the 50 stamps on the 20 ms grid from the first one."""
    thin = Thinning([20_000_000])
    stamps = (np.arange(1000) * 1_000_000 + 5_000_000).tolist()
    shown = [t for t in stamps if thin.admit(0, t)]
    assert shown == [5_000_000 + k * 20_000_000 for k in range(50)]
    assert thin.passed == [50] and thin.thinned == [950]


def test_thinning_restarts_on_a_stamp_that_goes_back_and_after_a_gap():
    thin = Thinning([10, 0])
    assert [thin.admit(0, t) for t in (100, 105, 110, 50, 55, 60, 200, 207, 212)] == \
           [True, False, True, True, False, True, True, False, True]   # back at 50: a new grid; 200: after a gap
    assert all(thin.admit(1, t) for t in (5, 5, 4, 3))                   # interval 0: every message, any order
    thin.reset([0, 0])
    assert thin.admit(0, 213) and thin.passed == [7, 4]                  # a new rate: counts kept


def test_topics_at_or_below_the_display_rate_pass_whole():
    status, statistics = CATALOG.topic("sim", "status"), CATALOG.topic("comparison", "statistics")
    rig_hub, error = CATALOG.topic("rig", "hub_joint"), CATALOG.topic("comparison", "hub_angle_error")
    assert thinning_interval_ns(status, 50.0) == 0 and thinning_interval_ns(statistics, 50.0) == 0
    assert thinning_interval_ns(rig_hub, 50.0) == 20_000_000 == thinning_interval_ns(error, 50.0)
    assert thinning_interval_ns(rig_hub, 0.0) == 0 and thinning_interval_ns(rig_hub, 2000.0) == 0
    with pytest.raises(ValueError):
        thinning_interval_ns(rig_hub, -1.0)


# ------------------------------------------------------------------------------------------------ channels
def test_every_sim_rig_and_comparison_topic_is_a_channel_with_its_schema():
    channels = view_channels(CATALOG, 50.0, "/rig_a")
    expected = [s.name for ns in ("sim", "rig", "comparison") for s in CATALOG.topics(ns)]
    assert [c.channel_name for c in channels] == expected and len(expected) == 41
    resolved = view_channels(CATALOG, 50.0, "/rig_a", channel_names="resolved")
    assert [c.channel_name for c in resolved] == ["/rig_a" + name for name in expected]
    hub = next(c for c in channels if c.channel_name == "/sim/hub_joint")
    assert hub.schema.splitlines()[:5] == ["std_msgs/Header header", "string[] name", "float64[] position",
                                           "float64[] velocity", "float64[] effort"]
    assert "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec" in hub.schema
    batch = next(c for c in channels if c.channel_name.endswith("_error_batch"))
    assert not batch.has_header and hub.has_header
    with pytest.raises(ValueError):
        view_channels(CATALOG, 50.0, namespaces=["identification"])


def test_schemas_are_the_ones_the_recorded_bags_carry():
    """A recorded mcap bag carries the same .msg text for each type: the app reads live and offline alike."""
    from rosbags.highlevel import AnyReader

    from shell_manipulator_sim.io.bags import typestore

    with AnyReader([ROOT / "bags" / "luffing_load_clean"], default_typestore=typestore()) as reader:
        defs = {c.msgtype: c.msgdef.data for c in reader.connections}
    assert len(defs) >= 3
    for msg_type, text in defs.items():
        assert text.strip() == message_definition(msg_type).strip(), msg_type


def test_header_stamp_of_raw_cdr():
    from shell_manipulator_sim.io.bags import typestore

    store = typestore()
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    Msg = store.types["geometry_msgs/msg/Vector3Stamped"]
    Vec = store.types["geometry_msgs/msg/Vector3"]
    raw = bytes(store.serialize_cdr(Msg(header=Header(stamp=Time(sec=12, nanosec=345_000_678), frame_id="x"),
                                        vector=Vec(x=1.0, y=2.0, z=3.0)), "geometry_msgs/msg/Vector3Stamped"))
    assert header_stamp_ns(raw) == 12_345_000_678


# ------------------------------------------------------------------------------------------------- layout
def _series(node, out):
    if isinstance(node, dict):
        if node.get("panelType") == "Plot":
            out.append(node)
        for value in node.values():
            _series(value, out)
    elif isinstance(node, list):
        for value in node:
            _series(value, out)
    return out


def _panels(node, out):
    if isinstance(node, dict):
        if node.get("type") == "panel":
            out.append(node)
        for value in node.values():
            _panels(value, out)
    elif isinstance(node, list):
        for value in node:
            _panels(value, out)
    return out


def test_shipped_layout_is_current():
    """layouts/live_comparison.json is what live/view_layout.py builds from msg_configs (regenerate with
    `python -m shell_manipulator_sim.live.view_layout`)."""
    assert SHIPPED.read_text() == layout_json()


def test_layout_series_are_msg_configs_signals_and_cover_sim_against_rig():
    layout = json.loads(SHIPPED.read_text())
    valid = {f"{spec.name}.{sig.field}": (spec.namespace, key)
             for spec in CATALOG.topics() for key, sig in spec.signals.items()}
    plots = _series(layout, [])
    paths = [p for plot in plots for p in plot["config"]["paths"]]
    assert paths and all(p["value"] in valid for p in paths), [p["value"] for p in paths if p["value"] not in valid]
    assert all(p.get("xValuePath", p["value"]) in valid for p in paths)
    shown = {valid[p["value"]] for p in paths} | {valid[p["xValuePath"]] for p in paths if "xValuePath" in p}
    for key in ("hub_angle", "piston_position", "pressure_rodless", "pressure_rod", "strain_beam1", "strain_beam2"):
        assert ("sim", key) in shown and ("rig", key) in shown, key
        overlay = [plot for plot in plots if {valid[p["value"]] for p in plot["config"]["paths"]}
                   == {("sim", key), ("rig", key)}]
        assert len(overlay) == 1, key                                   # sim and rig in one panel
    errors = {key for spec in CATALOG.topics("comparison") for key in spec.signals if key.endswith("_error")}
    assert len(errors) == 8 and errors <= {k for ns, k in shown if ns == "comparison"}
    for joint in ("left", "right"):
        assert {("sim", f"contact_{joint}_x"), ("sim", f"contact_{joint}_y")} <= shown
        locus = [p for p in paths if p.get("xValuePath") == f"/sim/eccentricity_{joint}.vector.x"]
        assert [p["value"] for p in locus] == [f"/sim/eccentricity_{joint}.vector.y"]
    assert all(p["timestampMethod"] == "headerStamp" for p in paths if "xValuePath" not in p)
    diagnostics = {p["config"]["topicToRender"] for p in _panels(layout, []) if "Diagnostics" in p["panelType"]}
    assert diagnostics == {CATALOG.topic("sim", "status").name, CATALOG.topic("comparison", "statistics").name}


# ------------------------------------------------------------------------ errors shown from the batches
def test_error_samples_from_a_batch_are_the_comparisons_own_bytes():
    """The rows of an _error_batch message, re-encoded, are byte for byte what the comparison publishes on its
    per-sample topic for the same samples (its encoder as nodes/comparison.py builds it, live/cdr.py)."""
    from shell_manipulator_sim.live.comparison import make_channel

    from shell_manipulator_sim.live.cdr import RawEncoder, SampleBatchEncoder
    from shell_manipulator_sim.live.view_channels import batch_rows, error_sample_encoder, error_topic_of_batch

    t = 1700000000.0 + np.arange(5) * 5e-4                 # wall-clock stamps: the ns rounding matters
    error, sim = np.linspace(-1e-3, 1e-3, 5), np.linspace(0.1, 0.2, 5)
    batch = SampleBatchEncoder(("stamp_s", "error", "sim", "rig")).encode(t, error, sim, sim - error)
    rows = batch_rows(batch)
    assert rows.shape == (5, 4) and np.array_equal(rows[:, 0], t) and np.array_equal(rows[:, 3], sim - error)
    assert batch_rows(SampleBatchEncoder(("a", "b", "c", "d")).encode(*[np.zeros(0)] * 4)).shape == (0, 4)
    batch_spec = CATALOG.topic("comparison", "piston_position_error_batch")
    spec = error_topic_of_batch(CATALOG, batch_spec)
    assert spec.name == "/comparison/piston_position_error"
    assert error_topic_of_batch(CATALOG, CATALOG.topic("rig", "hub_joint")) is None
    channel = make_channel(CATALOG, "piston_position", 1.0)
    theirs = RawEncoder(channel.out_topic.msg_type, channel.out_topic.frame_id, channel.out_fields)
    ours = error_sample_encoder(CATALOG, spec)
    for k, (stamp_s, e, s, r) in zip(np.rint(t * 1e9).astype(np.int64).tolist(), rows.tolist()):
        assert ours.encode(round(stamp_s * 1e9), e, s, r) == theirs.encode(k, e, s, r)
