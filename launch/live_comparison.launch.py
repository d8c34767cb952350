"""The live comparison of README "Live comparison in six commands" in one launch: simulator (driven by the
rig's chamber pressures), comparison, recorder, live_view (Foxglove on ws://127.0.0.1:<port>) and the player
of a recorded rig session, all in `namespace` (two rigs side by side: two launches, two namespaces, two ports).

    ros2 launch shell_manipulator_sim live_comparison.launch.py namespace:=rig_a port:=8766 bag:=/path/to/session

The simulator waits until the comparison and live_view take its outputs, the player until the simulator, the
comparison, the recorder and live_view take the pressures; stop with Ctrl-C when the simulator logs "ended
with its input" (the comparison then writes `report`).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "shell_manipulator_sim"
# (name, default, description); the bag default is the sample session installed with the package
ARGUMENTS = (
    ("namespace", "", "ROS namespace of every node (empty: none)"),
    ("bag", os.path.join(get_package_share_directory(PACKAGE), "bags", "luffing_load_clean"),
     "rig session played as the rig"),
    ("record", "session_1", "bag the recorder writes (the rig topics)"),
    ("report", "live_report.json", "the comparison's JSON report, written when it stops"),
    ("host", "127.0.0.1", "address live_view serves on"),
    ("port", "8765", "port of live_view's Foxglove WebSocket server"),
    ("display_rate", "50.0", "live_view's per-topic display rate [Hz], 0: every message"),
)


def generate_launch_description():
    arg = {name: LaunchConfiguration(name) for name, _, _ in ARGUMENTS}
    ns = arg["namespace"]

    def node(executable, parameters):
        return Node(package=PACKAGE, executable=executable, name=executable, namespace=ns, output="screen",
                    emulate_tty=True, parameters=[parameters])

    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=text) for name, default, text in ARGUMENTS],
        node("simulator", {"drive_mode": "pressure", "wait_for_subscribers": 2, "wait_for_topics": ["/sim/hub_joint"]}),
        node("comparison", {"report_path": arg["report"]}),
        node("recorder", {"bag_path": arg["record"], "topics": ["rig"]}),
        node("live_view", {"host": arg["host"], "port": arg["port"], "display_rate": arg["display_rate"]}),
        # the simulator compiles its model on a first start (minutes on a small machine): the session waits
        node("bag_player", {"bag_path": arg["bag"], "wait_for_subscribers": 4, "wait_for_subscribers_timeout": 900.0,
                            "wait_for_topics": ["/rig/pressure_rodless", "/rig/pressure_rod"]}),
    ])
