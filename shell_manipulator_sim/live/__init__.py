"""ROS-free logic of the nodes (layer 9). Nothing here imports rclpy or `nodes/`, so each piece is tested with
plain numbers; the nodes wire parameters, topics and timers to it."""
