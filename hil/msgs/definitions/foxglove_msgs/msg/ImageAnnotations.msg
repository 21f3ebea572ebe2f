# foxglove_msgs/msg/ImageAnnotations: annotations for a 2D image.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

foxglove_msgs/CircleAnnotation[] circles
foxglove_msgs/PointsAnnotation[] points
foxglove_msgs/TextAnnotation[] texts
