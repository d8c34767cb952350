"""ROS-free logic of the nodes (layer 9): parameter values, message bytes, pairing of pressure samples, pacing
and the time origin of a live run, the sim outputs, the live comparison, the live view's channels, thinning and
Foxglove layout. Nothing here imports rclpy or `nodes/`, so each piece is tested with plain numbers; the nodes
wire parameters, topics and timers to it."""
