# foxglove_msgs/msg/Color: a color in RGBA format, each value between 0 and 1.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

float64 r
float64 g
float64 b
float64 a
