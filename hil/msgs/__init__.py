"""ROS 2 message definitions, typestore and CDR encode/decode."""
