# foxglove_msgs/msg/CircleAnnotation: a circle annotation on a 2D image.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

builtin_interfaces/Time timestamp

# Centre in image coordinates (pixels), origin at the top-left corner of the
# top-left pixel.
foxglove_msgs/Point2 position

# Diameter and line thickness, pixels.
float64 diameter
float64 thickness

foxglove_msgs/Color fill_color
foxglove_msgs/Color outline_color
