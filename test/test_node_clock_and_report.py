"""Issue 23's node conventions: namespaced valve-driven simulators leave the global /clock alone unless asked
(two rigs in one test, /clock never goes back, another /clock publisher is warned about), use_sim_time set at
run time is refused (not answered "successful" while nothing changes), and the comparison's report carries
every warning it logged (late start, not comparable, incompatible QoS, nothing compared, a WARN saying why),
its statistics list only compared signals and begin before any data."""
from __future__ import annotations

import json

import numpy as np

from shell_manipulator_sim.io.bags import SignalBagWriter
from shell_manipulator_sim.live.config import clock_publishing
from shell_manipulator_sim.topics import load_topics

from node_testing import RawSink, node_output_lines, spin_until_exit, start_node, wait_exit, wait_for_log

CATALOG = load_topics()
HUB, CLOCK = CATALOG.topic("sim", "hub_joint"), CATALOG.clock()
RIG_PISTON, STATS = CATALOG.topic("rig", "piston"), CATALOG.topic("comparison", "statistics")


def test_auto_publishes_the_global_clock_only_without_a_namespace():
    assert clock_publishing(None, pressure=False, sim_time=False, namespace="/") == (True, "")
    off, note = clock_publishing(None, pressure=False, sim_time=False, namespace="/rig_a")
    assert not off and "publish_clock:=true" in note and "/rig_a" in note
    assert clock_publishing(True, pressure=False, sim_time=False, namespace="/rig_a") == (True, "")
    assert clock_publishing(None, pressure=True, sim_time=False, namespace="/") == (False, "")
    assert clock_publishing(None, pressure=False, sim_time=True, namespace="/") == (False, "")


def set_parameter(ros, node_name: str, name: str, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    client = ros.nodes[0].create_client(SetParameters, f"{node_name}/set_parameters")
    assert client.wait_for_service(timeout_sec=30.0), node_name
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
    assert ros.spin_until(future.done, 30.0)
    return future.result().results[0]


def test_two_namespaced_rigs_one_clock_that_never_goes_back(ros):
    """/rig_a (publish_clock auto) and /rig_b (publish_clock:=true), valve-driven at real time: /clock has
    rig_b's publisher only, its stamps only go forward; rig_a says why it does not publish /clock; an idle
    /clock publisher beside rig_b is warned about; use_sim_time set on a running simulator is refused."""
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    observer = ros.node("observer")
    sinks: dict[str, list[bytes]] = {"/rig_a": [], "/rig_b": []}
    for ns, sink in sinks.items():
        observer.create_subscription(JointState, f"{ns}{HUB.name}", sink.append, HUB.qos.to_rclpy(), raw=True)
    clock = RawSink(observer, CLOCK)
    params = {"duration": 2.5, "exit_when_done": True, "wait_for_subscribers": 1, "wait_for_topics": [HUB.name]}
    sims = {"/rig_a": start_node("simulator", params, ros.domain_id, extra=["--ros-args", "-r", "__ns:=/rig_a"]),
            "/rig_b": start_node("simulator", {**params, "publish_clock": True,
                                               "wait_for_topics": [HUB.name, CLOCK.name]},
                                 ros.domain_id, extra=["--ros-args", "-r", "__ns:=/rig_b"])}
    idle_clock = observer.create_publisher(Clock, CLOCK.name, QoSProfile(depth=1))   # never publishes
    try:
        assert wait_for_log(sims["/rig_a"], "simulator ready", 180.0), sims["/rig_a"].output
        refused = set_parameter(ros, "/rig_a/simulator", "use_sim_time", True)
        assert not refused.successful and "restart it with --ros-args -p use_sim_time:=true" in refused.reason
        assert set_parameter(ros, "/rig_a/simulator", "use_sim_time", False).successful      # unchanged: fine
        for ns, proc in sims.items():
            assert spin_until_exit(ros, proc, 120.0) == 0, proc.output
        publishers = {(i.node_namespace, i.node_name) for i in observer.get_publishers_info_by_topic(CLOCK.name)}
    finally:
        for proc in sims.values():
            proc.close()
        observer.destroy_publisher(idle_clock)
    assert publishers <= {("/rig_b", "simulator"), ("/", "observer")} and ("/", "observer") in publishers
    assert all(len(sink) > 1000 for sink in sinks.values()), {ns: len(s) for ns, s in sinks.items()}
    stamps = np.array(clock.stamps_ns())
    assert stamps.size > 1000 and np.all(np.diff(stamps) > 0)            # one source: time never goes back
    assert node_output_lines(sims["/rig_a"], "not publishing the global /clock in namespace /rig_a")
    assert "publishing /clock" in sims["/rig_b"].output
    warned = node_output_lines(sims["/rig_b"], "/clock has other publishers (/observer)")
    assert len(warned) == 1 and "[WARN]" in warned[0], sims["/rig_b"].output
    assert not node_output_lines(sims["/rig_a"], "other publishers")


def write_late_session(path, rig_start=0.0, sim_start=1.0, duration=2.0):
    """Rig hub angle from rig_start, the simulation only from sim_start (a simulator that joined late)."""
    t_rig = np.arange(int(round((duration - rig_start) * 1000))) / 1000.0 + rig_start + 0.001
    t_sim = np.arange(int(round((duration - sim_start) * 500)) + 1) / 500.0 + sim_start
    with SignalBagWriter(path) as bag:
        bag.write_topic("rig", "hub_joint", t_rig, {"hub_angle": 0.2 * np.sin(t_rig), "hub_rate": 0.2 * np.cos(t_rig)})
        bag.write_topic("sim", "hub_joint", t_sim, {"hub_angle": 0.2 * np.sin(t_sim), "hub_rate": 0.2 * np.cos(t_sim)})


def test_report_carries_every_warning_and_statistics_list_compared_signals(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    bag = tmp_path / "late"
    write_late_session(bag)
    observer = ros.node("observer")
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    mismatched = observer.create_publisher(JointState, RIG_PISTON.name, best_effort)   # the reliable input: no match
    statistics = []
    observer.create_subscription(DiagnosticArray, STATS.name, statistics.append, 100)
    reports = {name: tmp_path / f"{name}.json" for name in ("cmp_late", "cmp_none")}
    signals = {"cmp_late": ["hub_angle", "piston_position"], "cmp_none": ["piston_position"]}
    nodes = {name: start_node("comparison", {"tolerance": 0.005, "report_path": path, "signals": signals[name]},
                              ros.domain_id, extra=["--ros-args", "-r", f"__node:={name}"])
             for name, path in reports.items()}
    try:
        for proc in nodes.values():
            assert wait_for_log(proc, "incompatible QoS", 60.0), proc.output
        # before any data each says it is there and what it waits for, and lists no signal
        assert ros.spin_until(lambda: {m.status[0].name for m in statistics} >= {"cmp_late: compared",
                                                                                  "cmp_none: compared"}, 30.0)
        assert all(len(m.status) == 1 and m.status[0].message == "nothing compared yet" for m in statistics)
        player = start_node("bag_player", {"bag_path": bag, "wait_for_subscribers": 2}, ros.domain_id)
        assert wait_exit(player, 60.0) == 0, player.output
        player.close()
        for proc in nodes.values():
            ros.spin_for(0.5)
            proc.stop()
            assert proc.returncode == 0, proc.output
        ros.spin_for(0.5)
    finally:
        for proc in nodes.values():
            proc.close()
        observer.destroy_publisher(mismatched)
    late, none = (json.loads(reports[n].read_text()) for n in ("cmp_late", "cmp_none"))
    assert late["present"] == ["hub_angle"] and late["signals"]["hub_angle"]["count"] > 0
    (late_start,) = [w for w in late["warnings"] if "after the first rig sample" in w]
    assert "not comparable" in late_start and "1.0" in late_start
    assert any(f"{RIG_PISTON.name}: incompatible QoS" in w for w in late["warnings"]), late["warnings"]
    assert not any(w.startswith("nothing compared") for w in late["warnings"])
    (nothing,) = [w for w in none["warnings"] if w.startswith("nothing compared")]
    assert nothing == f"nothing compared: piston_position: no messages on {RIG_PISTON.name}", nothing
    assert any(f"{RIG_PISTON.name}: incompatible QoS" in w for w in none["warnings"])
    warn_lines = [line for line in nodes["cmp_none"].output.splitlines() if "[WARN]" in line]
    assert any("nothing compared: piston_position: no messages on" in line for line in warn_lines)
    for name, proc in nodes.items():            # every warning logged is in the report, once
        report = json.loads(reports[name].read_text())
        logged = [line for line in proc.output.splitlines() if "[WARN]" in line]
        assert len(logged) == len(report["warnings"]) and all(any(w in line for line in logged)
                                                              for w in report["warnings"]), (logged, report)
    tables = [{s.name.split(": ", 1)[1]: s for s in m.status} for m in statistics
              if m.status[0].name == "cmp_late: compared"]
    assert set(tables[-1]) == {"compared", "hub_angle"}                    # piston_position never compared
    assert all(set(t) <= {"compared", "hub_angle"} for t in tables)
    final = {kv.key: kv.value for kv in tables[-1]["compared"].values}
    assert final["compared"] == "hub_angle" and final["final"] == "true"
    assert final["not compared: piston_position"] == f"no messages on {RIG_PISTON.name}"
