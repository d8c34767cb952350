<!-- The live comparison (simulator, comparison, recorder, live_view, the player of a recorded rig session) in one
     namespace; the same nodes and parameters as live_comparison.launch.py (test/test_launch_files.py compares them):
       ros2 launch shell_manipulator_sim live_comparison.launch.xml namespace:=rig_b port:=8767 -->
<launch>
  <arg name="namespace" default="" description="ROS namespace of every node (empty: none)"/>
  <arg name="bag" default="$(find-pkg-share shell_manipulator_sim)/bags/luffing_load_clean"
       description="rig session played as the rig"/>
  <arg name="record" default="session_1" description="bag the recorder writes (the rig topics)"/>
  <arg name="report" default="live_report.json" description="the comparison's JSON report, written when it stops"/>
  <arg name="host" default="127.0.0.1" description="address live_view serves on"/>
  <arg name="port" default="8765" description="port of live_view's Foxglove WebSocket server"/>
  <arg name="display_rate" default="50.0" description="live_view's per-topic display rate [Hz], 0: every message"/>

  <node pkg="shell_manipulator_sim" exec="simulator" name="simulator" namespace="$(var namespace)" output="screen">
    <param name="drive_mode" value="pressure"/>
    <param name="wait_for_subscribers" value="2"/>
    <param name="wait_for_topics" value="[/sim/hub_joint]"/>
  </node>
  <node pkg="shell_manipulator_sim" exec="comparison" name="comparison" namespace="$(var namespace)" output="screen">
    <param name="report_path" value="$(var report)"/>
  </node>
  <node pkg="shell_manipulator_sim" exec="recorder" name="recorder" namespace="$(var namespace)" output="screen">
    <param name="bag_path" value="$(var record)"/>
    <param name="topics" value="[rig]"/>
  </node>
  <node pkg="shell_manipulator_sim" exec="live_view" name="live_view" namespace="$(var namespace)" output="screen">
    <param name="host" value="$(var host)"/>
    <param name="port" value="$(var port)"/>
    <param name="display_rate" value="$(var display_rate)"/>
  </node>
  <node pkg="shell_manipulator_sim" exec="bag_player" name="bag_player" namespace="$(var namespace)" output="screen">
    <param name="bag_path" value="$(var bag)"/>
    <param name="wait_for_subscribers" value="4"/>
    <!-- the simulator compiles its model on a first start (minutes on a small machine): the session waits -->
    <param name="wait_for_subscribers_timeout" value="900.0"/>
    <param name="wait_for_topics" value="[/rig/pressure_rodless, /rig/pressure_rod]"/>
  </node>
</launch>
