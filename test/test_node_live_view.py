"""live_view as the Foxglove app meets it: a plain WebSocket client (websocket-client, subprotocol
foxglove.sdk.v1) sees every sim, rig and comparison topic advertised with its ROS 2 schema, subscribes, and
receives exactly the bytes that were published (values and stamps read back); thinning to the display rate on
stamps; two namespaced rigs, each with its own live_view on its own port, side by side."""
from __future__ import annotations

import json
import re


from shell_manipulator_sim.live.view_channels import message_definition
from shell_manipulator_sim.topics import load_topics

from foxglove_client import FoxgloveClient
from node_testing import start_node, wait_for_log



CATALOG = load_topics()
SIM_HUB, RIG_HUB = CATALOG.topic("sim", "hub_joint"), CATALOG.topic("rig", "hub_joint")
ERROR = CATALOG.topic("comparison", "hub_angle_error")
STATUS = CATALOG.topic("sim", "status")
BRIDGED = [s for ns in ("sim", "rig", "comparison") for s in CATALOG.topics(ns)]
URL = re.compile(r"Foxglove WebSocket server on ws://127\.0\.0\.1:(\d+)")


def start_view(ros, params: dict, namespace: str = ""):
    """A live_view on a free port; reliable subscriptions here (qos_profile msg_configs), so a loaded machine
    cannot lose a message of the exact comparisons (the default, best effort, is in test_node_readme_live)."""
    extra = ["--ros-args", "-r", f"__ns:={namespace}"] if namespace else []
    proc = start_node("live_view", {"port": 0, "qos_profile": "msg_configs", **params}, ros.domain_id, extra=extra)
    assert wait_for_log(proc, URL.pattern, 60.0), proc.output
    return proc, int(URL.search(proc.output).group(1))


def joint_state(t_ns: int, position: float, frame: str = "hub2"):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = frame
    msg.name, msg.position, msg.velocity = ["luffing_hub"], [position], [0.5 * position]
    return msg


def decode(raw: bytes, cls):
    from rclpy.serialization import deserialize_message

    return deserialize_message(raw, cls)


def publish_until_seen(ros, client, pub, topic, make, start_ns) -> int:
    """Publish warm-up messages (stamps 25 s .. 5 s before start_ns, 50 ms apart: never thinned) until one reaches
    the client: the subscription is then live in the server, so what follows is not lost to a subscribe still
    in flight. Returns how many."""
    sent = 0
    while not client.count(topic):
        pub.publish(make(start_ns - 25_000_000_000 + sent * 50_000_000, -1.0))
        sent += 1
        ros.spin_for(0.05)
        assert sent < 400, "no warm-up message reached the client"
    return sent


def test_client_sees_channels_subscribes_and_receives_the_published_values(ros):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from sensor_msgs.msg import JointState

    node = ros.node("feeder")
    pubs = {spec.name: node.create_publisher(cls, spec.name, spec.qos.to_rclpy())
            for spec, cls in ((SIM_HUB, JointState), (RIG_HUB, JointState), (STATUS, DiagnosticArray))}
    view, port = start_view(ros, {"display_rate": 0.0})
    client = FoxgloveClient(port)
    try:
        assert client.wait_advertised(len(BRIDGED))
        assert sorted(client.channels) == sorted(s.name for s in BRIDGED)
        for spec in BRIDGED:
            channel = client.channels[spec.name]
            assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == \
                   ("cdr", spec.msg_type, "ros2msg")
            assert channel["schema"] == message_definition(spec.msg_type)
        assert ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30.0)
        client.subscribe([SIM_HUB.name, RIG_HUB.name, STATUS.name])
        start = 50_000_000_000
        for spec in (SIM_HUB, RIG_HUB):
            publish_until_seen(ros, client, pubs[spec.name], spec.name, joint_state, start)
        warm = {name: client.count(name) for name in (SIM_HUB.name, RIG_HUB.name)}
        sim = [(start + k * 1_000_000, 0.001 * k) for k in range(200)]
        rig = [(start + k * 500_000, -0.002 * k) for k in range(400)]
        status = DiagnosticArray(status=[DiagnosticStatus(name="simulator: run", message="running",
                                                          values=[KeyValue(key="run", value="1")])])
        status.header.stamp.sec = 50
        for i in range(400):
            if i < len(sim):
                pubs[SIM_HUB.name].publish(joint_state(*sim[i]))
            pubs[RIG_HUB.name].publish(joint_state(*rig[i]))
            if i % 50 == 0:
                ros.spin_once(0.0)
        pubs[STATUS.name].publish(status)

        def complete():
            return (client.count(SIM_HUB.name) >= warm[SIM_HUB.name] + len(sim)
                    and client.count(RIG_HUB.name) >= warm[RIG_HUB.name] + len(rig) and client.count(STATUS.name))
        assert client.wait(complete), {k: len(v) for k, v in client.received.items()}
    finally:
        client.close()
        view.close()
    for name, sent in ((SIM_HUB.name, sim), (RIG_HUB.name, rig)):
        got = [decode(raw, JointState) for raw in client.received[name][warm[name]:]]
        assert [(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.position[0]) for m in got] == sent
        assert all(list(m.velocity) == [0.5 * m.position[0]] and list(m.name) == ["luffing_hub"] for m in got)
    (shown,) = [decode(raw, DiagnosticArray) for raw in client.received[STATUS.name]]
    assert shown.status[0].values[0].value == "1" and shown.header.stamp.sec == 50
    assert "messages shown" in view.output and "[ERROR]" not in view.output


def test_display_rate_thins_on_stamps(ros):
    """1 kHz over 1 s of stamps at display_rate 50: exactly the 50 on the 20 ms grid are shown."""
    from sensor_msgs.msg import JointState

    node = ros.node("feeder")
    pub = node.create_publisher(JointState, SIM_HUB.name, SIM_HUB.qos.to_rclpy())
    view, port = start_view(ros, {"display_rate": 50})
    client = FoxgloveClient(port)
    try:
        assert client.wait_advertised(len(BRIDGED))
        assert ros.spin_until(lambda: pub.get_subscription_count() >= 1, 30.0)
        client.subscribe([SIM_HUB.name])
        start = 50_000_000_000
        publish_until_seen(ros, client, pub, SIM_HUB.name, joint_state, start)
        warm = client.count(SIM_HUB.name)
        for k in range(1000):
            pub.publish(joint_state(start + k * 1_000_000, float(k)))
            if k % 50 == 0:
                ros.spin_once(0.0)
        # a last one well after the run ends it: the client has everything before it once this arrives
        pub.publish(joint_state(start + 2_000_000_000, 1e6))
        assert client.wait(lambda: decode(client.messages(SIM_HUB.name)[-1], JointState).position[0] == 1e6)
    finally:
        client.close()
        view.close()
    got = [decode(raw, JointState).position[0] for raw in client.received[SIM_HUB.name][warm:-1]]
    assert got == [float(20 * k) for k in range(50)]


def wrench(t_ns: int, value: float):
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.wrench.force.x = value
    return msg


def test_two_rigs_side_by_side_each_with_its_own_view(ros, tmp_path):
    """/rig_a and /rig_b, each a rig session played into a comparison and a live_view on its own port (the
    msg_configs channel names: one layout fits both): each client gets its own rig's bytes exactly, and the
    error samples the view makes from the comparison's batches are the bytes of the comparison's own
    per-sample topic."""
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped

    from node_testing import bag_messages, spin_until_exit, spin_until_quiet, write_session

    cylinder = CATALOG.topic("sim", "cylinder_force")      # not compared: the warm-up goes there
    rigs = {"/rig_a": 3, "/rig_b": 5}
    bags, procs, views, sinks, warm_pubs = {}, [], {}, {}, {}
    node = ros.node("observer")
    for ns, seed in rigs.items():
        bags[ns] = tmp_path / ns.strip("/")
        write_session(bags[ns], duration=1.0, rig_rate=1000.0, sim_rate=500.0, seed=seed, lag=0.002 * seed,
                      signals=["hub_angle", "piston_position"])
        procs.append(start_node("comparison", {"tolerance": 0.005, "report_path": tmp_path / f"{seed}.json"},
                                ros.domain_id, extra=["--ros-args", "-r", f"__ns:={ns}"]))
        views[ns] = start_view(ros, {"display_rate": 0.0}, namespace=ns)
        sink: list[bytes] = []
        sinks[ns] = (sink, node.create_subscription(Vector3Stamped, f"{ns}{ERROR.name}", sink.append,
                                                    ERROR.qos.to_rclpy(), raw=True))
        warm_pubs[ns] = node.create_publisher(WrenchStamped, f"{ns}{cylinder.name}", cylinder.qos.to_rclpy())
    assert views["/rig_a"][1] != views["/rig_b"][1]
    clients = {ns: FoxgloveClient(port) for ns, (_, port) in views.items()}
    players = []
    try:
        for ns, client in clients.items():
            assert client.wait_advertised(len(BRIDGED))
            client.subscribe([RIG_HUB.name, ERROR.name, cylinder.name])
            assert ros.spin_until(lambda p=warm_pubs[ns], s=sinks[ns][1]: p.get_subscription_count() >= 1
                                  and s.get_publisher_count() >= 1, 60.0)
            publish_until_seen(ros, client, warm_pubs[ns], cylinder.name, wrench, 50_000_000_000)
        for ns in rigs:
            players.append(start_node("bag_player", {"bag_path": bags[ns], "wait_for_subscribers": 2},
                                      ros.domain_id, extra=["--ros-args", "-r", f"__ns:={ns}"]))
        for player in players:
            assert spin_until_exit(ros, player, 60.0) == 0, player.output
        for proc in procs:
            proc.stop()                                         # the comparisons end: the last pass is out
            assert proc.returncode == 0, proc.output
        for sink, _ in sinks.values():
            assert spin_until_quiet(ros, sink)
        expected = {ns: [raw for _, raw in bag_messages(bags[ns], RIG_HUB.name)] for ns in rigs}
        for ns, client in clients.items():
            assert client.wait(lambda c=client, n=ns: c.count(RIG_HUB.name) >= len(expected[n])
                               and c.count(ERROR.name) >= len(sinks[n][0]))
    finally:
        for client in clients.values():
            client.close()
        for proc in [*procs, *players, *(p for p, _ in views.values())]:
            proc.close()
    for ns, seed in rigs.items():
        client = clients[ns]
        assert client.received[RIG_HUB.name] == expected[ns], ns
        report = json.loads((tmp_path / f"{seed}.json").read_text())
        assert len(sinks[ns][0]) == report["signals"]["hub_angle"]["count"] > 700   # 0.8 s after skip_before
        assert client.received[ERROR.name] == sinks[ns][0], ns
        assert set(client.channels) == {s.name for s in BRIDGED}
    assert clients["/rig_a"].received[ERROR.name] != clients["/rig_b"].received[ERROR.name]
    assert all("[ERROR]" not in proc.output for proc in [*procs, *(p for p, _ in views.values())])


def test_ctrl_c_under_ros2_launch_twice_is_one_clean_stop(ros):
    """Ctrl-C on `ros2 launch`: the terminal's SIGINT reaches every node of the process group and launch sends
    each another one; the second, during the teardown, must not become a traceback (found with ros2 launch)."""
    import os
    import signal

    view, _ = start_view(ros, {"display_rate": 0.0})
    try:
        os.kill(view.pid, signal.SIGINT)
        assert wait_for_log(view, "stopped by SIGINT", 30.0), view.output     # stopping: the teardown follows
        try:
            os.kill(view.pid, signal.SIGINT)                                   # as launch forwards Ctrl-C
        except ProcessLookupError:
            pass
        assert view.wait(30.0) == 0, view.output
    finally:
        view.close()
    assert "Traceback" not in view.output and "KeyboardInterrupt" not in view.output, view.output
    assert "stopped by SIGINT" in view.output
