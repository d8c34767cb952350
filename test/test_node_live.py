"""The live path as a ROS 2 user meets it (issue 16): a pressure-driven run that never integrates missing
input, statistics that end with the final values when /clock stops, parameters (int/float either way,
typed empty lists that `ros2 param get/dump` answer, read-only or applied at once), Ctrl-C while numba
compiles, QoS that best-effort publishers can meet and incompatibilities logged once by every node, topics
relative to the node namespace (two rigs side by side), time bases, --help on every node."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shell_manipulator_sim.topics import load_topics

from node_testing import (RawSink, error_lines, node_output_lines, shifted_messages, spin_until_exit, spin_until_quiet,
                          start_node, wait_exit, wait_for_log, write_session)

CATALOG = load_topics()
ROOT = Path(__file__).resolve().parent.parent
LUFFING = ROOT / "bags" / "luffing_load_clean"
HUB = CATALOG.topic("sim", "hub_joint")
STATUS = CATALOG.topic("sim", "status")
RIG_HUB = CATALOG.topic("rig", "hub_joint")
RIG_PA, RIG_PB = CATALOG.topic("rig", "pressure_rodless"), CATALOG.topic("rig", "pressure_rod")
STATS = CATALOG.topic("comparison", "statistics")
CLOCK = CATALOG.clock()
NODES = ("simulator", "comparison", "bag_player", "recorder", "friction_identification")


def raw_publisher(node, spec, name=None, qos=None):
    from shell_manipulator_sim.nodes._common import message_class

    return node.create_publisher(message_class(spec.msg_type), name or spec.name, qos or spec.qos.to_rclpy())


def statistics_tables(messages) -> list[dict[str, dict[str, str]]]:
    return [{s.name.split(": ", 1)[1]: {kv.key: kv.value for kv in s.values} for s in m.status} for m in messages]


# ------------------------------------------------------------------------------ 1. missing input
def test_pressure_run_never_integrates_missing_input(ros):
    """time_origin 0 s while the pressures start at 1.0 s, then a 0.3 s gap in them: nothing is simulated
    before the first sample or inside the gap (the run ends at it, a new one starts after it), both said."""
    node = ros.node("feeder")
    hub = RawSink(node, HUB)
    pubs = {spec.name: raw_publisher(node, spec) for spec in (RIG_PA, RIG_PB)}
    first = {n: shifted_messages(LUFFING, n, 0.0, 0.3, shift=1.0) for n in pubs}       # 1.001 .. 1.3 s
    after = {n: shifted_messages(LUFFING, n, 0.6, 0.8, shift=1.0) for n in pubs}       # 1.6 .. 1.8 s
    sim = start_node("simulator", {"drive_mode": "pressure", "time_origin": 0.0, "input_gap": 0.1,
                                   "input_timeout": 1.0, "wait_for_subscribers": 1, "wait_for_topics": [HUB.name]},
                     ros.domain_id)
    try:
        assert ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())
                              and hub.sub.get_publisher_count() >= 1, 60.0), sim.output
        for name, msgs in first.items():
            for raw in msgs:
                pubs[name].publish(raw)
        assert ros.spin_until(lambda: len(hub) and hub.stamps_ns()[-1] >= 1_299_000_000, 20.0), sim.output
        for name, msgs in after.items():
            for raw in msgs:
                pubs[name].publish(raw)
        assert wait_for_log(sim, r"run 2 ended with its input", 30.0), sim.output
        assert spin_until_quiet(ros, hub)
    finally:
        sim.close()
    stamps = np.array(hub.stamps_ns()) * 1e-9
    assert stamps.min() >= 1.001 - 1e-9, stamps[:3]                 # nothing simulated before the input
    assert not np.any((stamps > 1.3 + 1e-9) & (stamps < 1.6 - 1e-9)), stamps[(stamps > 1.3) & (stamps < 1.6)]
    runs = np.split(stamps, np.nonzero(np.diff(stamps) > 0.01)[0] + 1)
    assert [round(r[0], 4) for r in runs] == [1.001, 1.6] and round(runs[0][-1], 4) == 1.3
    assert round(runs[1][-1], 4) == 1.8
    assert node_output_lines(sim, "after time_origin 0 s"), sim.output
    assert node_output_lines(sim, "is not integrated across"), sim.output
    assert not error_lines(sim.output)


# -------------------------------------------------------------- 3, 10. statistics: final, session stamps
def test_statistics_end_with_the_final_values_on_session_stamps(ros, tmp_path):
    """With use_sim_time the statistics go on when /clock stops: the last one has the final count; they are
    stamped with rig stamps (the session's time base, as the error topics), and not repeated while idle."""
    from diagnostic_msgs.msg import DiagnosticArray

    from shell_manipulator_sim.compare import compare_sessions
    from shell_manipulator_sim.io.bags import read_signals

    bag = tmp_path / "session"
    write_session(bag, duration=1.0, rig_rate=1000.0, sim_rate=500.0, signals=["hub_angle", "piston_position"])
    offline = compare_sessions(read_signals(bag, "sim"), read_signals(bag, "rig"), offset=0.0, tolerance=0.005)
    # a period that does not divide the session: a timer on the player's /clock ticks last before the end
    common = {"tolerance": 0.005, "statistics_period": 0.3}
    nodes = {"cmp_sim_time": start_node("comparison", {**common, "use_sim_time": True}, ros.domain_id,
                                        extra=["--ros-args", "-r", "__node:=cmp_sim_time"]),
             "cmp_wall": start_node("comparison", common, ros.domain_id,
                                    extra=["--ros-args", "-r", "__node:=cmp_wall"])}
    observer = ros.node("observer")
    received = []
    sub = observer.create_subscription(DiagnosticArray, STATS.name, received.append, STATS.qos.to_rclpy())

    def of(node_name):
        return [m for m in received if m.status and m.status[0].name.startswith(node_name + ":")]

    player = None
    try:
        assert ros.spin_until(lambda: sub.get_publisher_count() >= 2, 30.0), [p.output for p in nodes.values()]
        player = start_node("bag_player", {"bag_path": bag, "clock": True, "wait_for_subscribers": 2,
                                           "wait_for_topics": [RIG_HUB.name, HUB.name]}, ros.domain_id)
        assert spin_until_exit(ros, player, 40.0) == 0, player.output
        expected = {k: v["count"] for k, v in offline.signals.items()}

        def has_final(node_name):
            return any({k: int(table[k]["count"]) for k in expected if k in table} == expected
                       for table in statistics_tables(of(node_name)))

        # the final counts arrive although /clock has stopped, without stopping a node
        assert ros.spin_until(lambda: all(has_final(n) for n in nodes), 10.0), \
            [statistics_tables(of(n))[-1:] for n in nodes]
        ros.spin_for(2.0)          # idle: time for a statistics timer to republish (it must not)
    finally:
        if player is not None:
            player.close()
        for proc in nodes.values():
            proc.close()
    rig_t = read_signals(bag, "rig")["hub_angle"].t
    for name in nodes:
        # published on change only: no message repeats the values of the one before it (a loaded machine may
        # deliver some late, or drop some of a burst: neither makes two equal neighbours)
        tables = statistics_tables(of(name))
        repeats = [i for i in range(1, len(tables)) if tables[i] == tables[i - 1]]
        assert len(tables) >= 2 and not repeats, (name, repeats, len(tables))
        messages = [m for m in of(name) if "hub_angle" in statistics_tables([m])[0]]      # compared ones only
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in messages])
        # the session's time base (rig stamps), not the wall clock
        assert stamps.size and np.all((stamps >= rig_t[0] - 1e-6) & (stamps <= rig_t[-1] + 1e-6)), (name, stamps)
        assert np.all(np.diff(stamps) > 0), name
    for proc in nodes.values():
        assert not error_lines(proc.output), proc.output


# ------------------------------------------------------------------------ 4, 5, 6. parameters
def test_numbers_given_either_way_and_one_line_errors(domain_id, tmp_path):
    """10 for a float parameter and 10.0 for an integer one are taken (each node gets past its parameters to
    the next problem, a missing bag or a bad choice); a wrong type is one error line and exit code 2."""
    missing = str(tmp_path / "no_such_bag")
    cases = {
        "simulator": ({"duration": 10, "rate": 2, "drive_mode": "turbo"}, "parameter drive_mode='turbo'"),
        "bag_player": ({"rate": 2, "start_offset": 0, "bag_path": missing}, "no_such_bag"),
        "comparison": ({"offset": 0, "skip_before": 1, "interp": "cubic"}, "parameter interp='cubic'"),
        "friction_identification": ({"particles": 10.0, "runs": 1.0, "bag_path": missing}, "no_such_bag"),
        "recorder": ({"type_check_period": 1, "topics": ["/nope"], "bag_path": missing}, "/nope"),
    }
    wrong = {"simulator": ({"duration": "long"}, "parameter duration='long': must be a number"),
             "comparison": ({"offset": True}, "parameter offset=True: must be a number"),
             "friction_identification": ({"particles": 10.5, "bag_path": missing},
                                         "parameter particles=10.5: must be an integer")}
    procs = {}
    for label, table in (("either", cases), ("wrong", wrong)):
        for module, (params, text) in table.items():
            procs[(label, module)] = (start_node(module, params, domain_id), text)
    try:
        for (label, module), (proc, text) in procs.items():
            assert wait_exit(proc, 60.0) == 2, (label, module, proc.output)
            errors = error_lines(proc.output)
            assert len(errors) == 1 and text in errors[0], (label, module, proc.output)
            assert "Traceback" not in proc.output and "InvalidParameter" not in proc.output, proc.output
    finally:
        for proc, _ in procs.values():
            proc.close()


def call_service(ros, client, request, timeout=10.0):
    future = client.call_async(request)
    assert ros.spin_until(future.done, timeout), "no answer"
    return future.result()


def test_parameters_answer_get_and_dump_and_set_is_applied_or_refused(ros):
    """`ros2 param dump` (list + get of everything) answers every parameter, the empty lists as typed empty
    arrays; a read-only one is refused; rate is applied at once (the status follows it), a bad value refused."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rclpy.qos import DurabilityPolicy

    observer = ros.node("operator")
    hub = RawSink(observer, HUB)
    statuses = []
    qos = STATUS.qos.to_rclpy()
    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    observer.create_subscription(DiagnosticArray, STATUS.name, statuses.append, qos)
    sim = start_node("simulator", {}, ros.domain_id)
    clients = {kind: observer.create_client(srv, f"/simulator/{name}")
               for kind, srv, name in (("list", ListParameters, "list_parameters"),
                                       ("get", GetParameters, "get_parameters"),
                                       ("set", SetParameters, "set_parameters"))}
    try:
        assert all(c.wait_for_service(timeout_sec=60.0) for c in clients.values()), sim.output
        names = call_service(ros, clients["list"], ListParameters.Request()).result.names
        assert {"overrides", "wait_for_topics", "rate", "drive_mode", "time_origin"} <= set(names)
        request = GetParameters.Request()
        request.names = list(names)
        values = call_service(ros, clients["get"], request).values
        assert len(values) == len(names) and all(v.type != ParameterType.PARAMETER_NOT_SET for v in values)
        by_name = dict(zip(names, values))
        for empty in ("overrides", "wait_for_topics"):
            assert by_name[empty].type == ParameterType.PARAMETER_STRING_ARRAY
            assert list(by_name[empty].string_array_value) == []

        def set_one(name, value):
            request = SetParameters.Request()
            request.parameters = [ParameterMsg(name=name, value=value)]
            return call_service(ros, clients["set"], request).results[0]

        refused = set_one("drive_mode", ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="pressure"))
        assert not refused.successful and "read-only" in refused.reason
        assert ros.spin_until(lambda: len(hub) >= 200, 30.0), sim.output
        applied = set_one("rate", ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=2))
        assert applied.successful, applied.reason
        bad = set_one("rate", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0))
        assert not bad.successful and "rate" in bad.reason
        # applied: the node paces by the new rate (its status reports the value the pacing uses; the pace
        # itself is the benchmark's business, not a timed assert)
        assert ros.spin_until(lambda: statuses and float({kv.key: kv.value for kv in statuses[-1].status[0].values}
                                                         .get("rate", "nan")) == 2.0, 5.0)
        assert wait_for_log(sim, "parameter rate set to 2", 5.0)
    finally:
        sim.close()
    assert not error_lines(sim.output)


# ------------------------------------------------------------------------------ 7. Ctrl-C on start-up
def test_a_stop_whose_interrupt_a_library_swallows_while_starting_is_sent_again():
    """A KeyboardInterrupt raised where Python ignores it (llvmlite's __del__ during numba's compilation:
    "Exception ignored in ...", seen in CI: the node then compiled on for 30 s) is not the end: the stop is sent
    again until the build is left."""
    from shell_manipulator_sim.nodes._common import EXIT_OK, RESEND_PERIOD, run_node

    swallowed = []

    def build_that_swallows_the_first_interrupt(context):
        deadline = time.monotonic() + 10 * RESEND_PERIOD
        while time.monotonic() < deadline:
            try:
                if not swallowed:
                    os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)
            except KeyboardInterrupt:
                if swallowed:
                    raise
                swallowed.append(time.monotonic())      # as a __del__ would: ignored, the build goes on
        raise AssertionError("the stop was not sent again")

    started = time.monotonic()
    assert run_node(build_that_swallows_the_first_interrupt, ["test_node"], "test_node") == EXIT_OK
    assert swallowed and time.monotonic() - started < 4 * RESEND_PERIOD


def test_a_stop_that_a_library_turns_into_its_own_error_while_starting_is_a_stop():
    """The Ctrl-C while compiling, deterministically: the signal's KeyboardInterrupt lands inside numba, which
    raises its own error instead ("no compiled object yet", seen on a loaded machine); the node still ends
    with the stop (exit code 0). Without a signal the same error is a crash."""
    from shell_manipulator_sim.nodes._common import EXIT_OK, run_node

    def interrupted_build(context):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)                        # the handler raises here
        except KeyboardInterrupt:
            raise RuntimeError("no compiled object yet for <Library 'dot_row'>") from None
        raise AssertionError("no signal arrived")

    assert run_node(interrupted_build, ["test_node"], "test_node") == EXIT_OK

    def broken_build(context):
        raise RuntimeError("a real failure")

    with pytest.raises(RuntimeError, match="a real failure"):
        run_node(broken_build, ["test_node"], "test_node")


def test_ctrl_c_while_the_model_compiles(domain_id, tmp_path):
    """An empty numba cache: the node says it is compiling, and SIGINT ends it at once (exit code 0) instead
    of after the compilation, when it would start running."""
    sim = start_node("simulator", {"duration": 1.0}, domain_id, env={"NUMBA_CACHE_DIR": str(tmp_path / "cache")})
    try:
        assert wait_for_log(sim, "preparing the model", 60.0), sim.output
        time.sleep(1.0)
        assert sim.running(), sim.output                 # still compiling
        sent = time.monotonic()
        os.kill(sim.pid, signal.SIGINT)
        code = wait_exit(sim, 30.0)
        took = time.monotonic() - sent
    finally:
        sim.close()
    assert code == 0 and took < 10.0, (code, took, sim.output)
    assert "while starting" in sim.output and "simulator ready" not in sim.output, sim.output


# ------------------------------------------------------------------------------------------ 8. QoS
def test_best_effort_publishers(ros, tmp_path):
    """A rig driver publishing best effort (the usual sensor-data QoS): qos_profile sensor_data takes it;
    with the default every subscribing node logs the incompatibility once, naming topic and peer."""
    from rclpy.qos import ReliabilityPolicy

    node = ros.node("rig_driver")
    specs = (RIG_PA, RIG_PB, RIG_HUB, CATALOG.topic("rig", "piston"))
    pubs = {}
    for spec in specs:
        qos = spec.qos.to_rclpy()
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
        pubs[spec.name] = raw_publisher(node, spec, qos=qos)
    hub = RawSink(node, HUB)
    procs = {
        "simulator": start_node("simulator", {"drive_mode": "pressure", "input_timeout": 1.0,
                                              "qos_profile": "sensor_data"}, ros.domain_id),
        "comparison": start_node("comparison", {}, ros.domain_id),
        "recorder": start_node("recorder", {"bag_path": tmp_path / "rec", "topics": ["rig"]}, ros.domain_id),
        "friction_identification": start_node("friction_identification", {"window": 30.0}, ros.domain_id),
        "simulator_reliable": start_node("simulator", {"drive_mode": "pressure"}, ros.domain_id,
                                         extra=["--ros-args", "-r", "__node:=simulator_reliable"]),
    }
    try:
        def warned(name):
            return [line for line in procs[name].output.splitlines() if "incompatible QoS" in line]

        assert ros.spin_until(lambda: all(warned(n) for n in procs if n != "simulator"), 60.0), \
            {n: p.output[-1500:] for n, p in procs.items()}
        assert ros.spin_until(lambda: pubs[RIG_PA.name].get_subscription_count() >= 1, 10.0)
        msgs = {name: shifted_messages(LUFFING, name, 0.0, 0.3) for name in (RIG_PA.name, RIG_PB.name)}
        for i in range(len(msgs[RIG_PA.name])):          # paced a little: best effort drops what overflows
            for name in msgs:
                pubs[name].publish(msgs[name][i])
            if i % 50 == 0:
                ros.spin_for(0.005)
        assert ros.spin_until(lambda: len(hub) >= 250, 30.0), procs["simulator"].output
        ros.spin_for(2.5)                                   # a further graph check: no second line
    finally:
        for proc in procs.values():
            proc.close()
    assert not [line for line in procs["simulator"].output.splitlines() if "incompatible QoS" in line]
    for name in ("comparison", "recorder", "friction_identification", "simulator_reliable"):
        lines = [line for line in procs[name].output.splitlines() if "incompatible QoS" in line]
        topics = [re.search(r"\]: (/\S+): incompatible", line).group(1) for line in lines]
        assert len(topics) == len(set(topics)) and topics, (name, lines)      # once per topic
        assert all("/rig_driver" in line and "best-effort" in line and "sensor_data" in line for line in lines)


# ------------------------------------------------------------------------------- 9. namespaces
def test_two_rigs_side_by_side_by_namespace(ros, tmp_path):
    """Two simulators in /rig_a and /rig_b with a comparison node each, fed different lengths of a session:
    each compares only its own rig's samples with its own simulator's; nothing on the global /sim, /rig."""
    import json

    from rclpy.duration import Duration

    node = ros.node("two_rigs")
    sent = {"rig_a": 0.5, "rig_b": 0.35}            # s of session per rig
    pubs, reports, procs = {}, {}, {}
    for ns in sent:
        for spec in (RIG_PA, RIG_PB, RIG_HUB):
            pubs[(ns, spec.name)] = raw_publisher(node, spec, name=f"/{ns}{spec.name}")
        reports[ns] = tmp_path / f"{ns}.json"
        procs[f"sim_{ns}"] = start_node("simulator", {"drive_mode": "pressure", "input_timeout": 1.0,
                                                      "exit_when_done": True, "wait_for_subscribers": 1,
                                                      "wait_for_topics": [HUB.name]},
                                        ros.domain_id, extra=["--ros-args", "-r", f"__ns:=/{ns}"])
        procs[f"cmp_{ns}"] = start_node("comparison", {"report_path": reports[ns], "signals": ["hub_angle"]},
                                        ros.domain_id, extra=["--ros-args", "-r", f"__ns:=/{ns}"])
    global_sim = RawSink(node, HUB)
    try:
        assert ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 60.0), \
            {n: p.output[-800:] for n, p in procs.items()}
        for (ns, name), pub in pubs.items():
            for raw in shifted_messages(LUFFING, name, 0.0, sent[ns]):
                pub.publish(raw)
        for ns in sent:
            assert spin_until_exit(ros, procs[f"sim_{ns}"], 60.0) == 0, procs[f"sim_{ns}"].output
        # every rig sample in the comparison's reader (acknowledged, the simulator's outputs too: it exits once
        # they are) before it is stopped: what was delivered, not how much arrived in some time
        for pub in pubs.values():
            assert pub.wait_for_all_acked(Duration(seconds=20)), pub.topic_name
        for ns in sent:
            procs[f"cmp_{ns}"].stop()
    finally:
        for proc in procs.values():
            proc.close()
    assert len(global_sim) == 0 and global_sim.sub.get_publisher_count() == 0
    for ns, seconds in sent.items():
        report = json.loads(reports[ns].read_text())
        entry = report["signals"]["hub_angle"]
        rig_sent = len(shifted_messages(LUFFING, RIG_HUB.name, 0.0, seconds))
        assert report["namespace"] == f"/{ns}"
        assert entry["rig_samples"] == rig_sent, (ns, entry)
        # its own simulator only: one sample per ms of its input (0.001 .. `seconds`)
        assert entry["sim_samples"] == int(round((seconds - 0.001) * 1000)) + 1, (ns, entry)
        assert report["messages"] == {"/rig/hub_joint": rig_sent, "/sim/hub_joint": entry["sim_samples"]}
        assert entry["count"] > 0 and entry["rmse"] < 1e-3
    for proc in procs.values():
        assert not error_lines(proc.output), proc.output


# --------------------------------------------------------------- 10, 11. time bases, default run
def test_default_run_is_usable_with_its_own_clock(ros):
    """`simulator` with no parameters: valve-driven at real time, publishing /clock (the node is the time
    source of its stamps), running past the 2 s swing until stopped; the status says the rigid frame does not
    model strain, is latched and never repeats a stamp (idle: not republished)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import DurabilityPolicy

    observer = ros.node("user")
    hub = RawSink(observer, HUB)
    clocks = []
    observer.create_subscription(Clock, CLOCK.name, clocks.append, CLOCK.qos.to_rclpy())
    statuses = []
    qos = STATUS.qos.to_rclpy()
    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    observer.create_subscription(DiagnosticArray, STATUS.name, statuses.append, qos)
    sim = start_node("simulator", {}, ros.domain_id)

    def stamp_ns(msg):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def past_the_swing():
        # what the node did, not how much of it arrived here in some time: the hub past 2.1 s, a tick of /clock
        # and a status from beyond 2 s of simulated time (the last status at start-up has t = 0: a later one is
        # the periodic republishing of a running model)
        return (len(hub) and hub.stamps_ns()[-1] >= 2_100_000_000 and clocks
                and clocks[-1].clock.sec >= 2 and statuses and stamp_ns(statuses[-1]) >= 2_000_000_000)
    try:
        assert ros.spin_until(past_the_swing, 60.0), sim.output
    finally:
        sim.close()
    assert sim.returncode == 0, sim.output
    ticks = np.array([m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in clocks])
    # every tick on the 1 ms grid of simulated time, in order (the clock QoS keeps the last 100: a subscriber that
    # falls behind may miss ticks, never get one twice or out of order)
    period = round(1e9 / CLOCK.rate_hz)
    assert np.all(ticks % period == 0) and np.all(np.diff(ticks) > 0) and ticks.max() >= 2_000_000_000
    assert set(ticks.tolist()) & set(hub.stamps_ns())               # /clock on the stamps' time base
    tables = [{kv.key: kv.value for kv in m.status[0].values} for m in statuses]
    assert tables[-1]["frame"] == "rigid" and "strain_beam1" in tables[-1]["not_modelled"]
    stamps = [stamp_ns(m) for m in statuses]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), stamps    # never repeated, never back
    # stamped with the simulated time they report (a state change at an unchanged time: 1 ns after the last
    # status; idle, waiting and running at t = 0 are 0, 1 and 2 ns)
    for stamp, table in zip(stamps, tables):
        assert 0 <= stamp - round(float(table["sim_time_s"]) * 1e9) <= 2, (stamp, table["sim_time_s"])
    assert tables[-1]["state"] == "running"
    order = ["idle", "waiting", "running"]                           # states only go forward in one run
    seen = [order.index(table["state"]) for table in tables]
    assert seen == sorted(seen), [table["state"] for table in tables]
    assert "are 0 by construction" in sim.output and "until stopped" in sim.output


def node_parameters(module: str) -> set[str]:
    source = (ROOT / "shell_manipulator_sim" / "nodes" / f"{module}.py").read_text()
    names = set(re.findall(r'declare\(self, "(\w+)"', source))
    if "qos_profile_parameter(self)" in source:
        names.add("qos_profile")
    if "realtime_priority_parameter(" in source:
        names.add("realtime_priority")
    return names


@pytest.mark.parametrize("module", NODES)
def test_help_prints_every_parameter(module):
    result = subprocess.run([sys.executable, "-m", f"shell_manipulator_sim.nodes.{module}", "--help"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    text = result.stdout
    documented = {n for n in node_parameters(module) if re.search(rf"\b{n}\b", text)}
    assert len(node_parameters(module)) > 5 and documented == node_parameters(module), \
        node_parameters(module) - documented
    assert "--ros-args" in text and "[INFO]" not in text and "[ERROR]" not in text
