# foxglove_msgs/msg/TextAnnotation: a text label on a 2D image.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

builtin_interfaces/Time timestamp

# Bottom-left origin of the text label in image coordinates (pixels).
foxglove_msgs/Point2 position

string text

# Font size, pixels.
float64 font_size

foxglove_msgs/Color text_color
foxglove_msgs/Color background_color
