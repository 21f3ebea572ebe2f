"""Interop tests against Debian's real ROS 1 tools (``rosbag``, ``rospy``, ``roscore``)."""
