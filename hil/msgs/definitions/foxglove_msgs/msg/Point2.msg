# foxglove_msgs/msg/Point2: a point representing a position in 2D space.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

float64 x
float64 y
