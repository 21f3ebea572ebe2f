# foxglove_msgs/msg/PointsAnnotation: an array of points on a 2D image.
# Same fields as the foxglove_msgs ROS 2 package (https://github.com/foxglove/schemas).

uint8 UNKNOWN=0
# Individual points: 0, 1, 2, ...
uint8 POINTS=1
# Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0
uint8 LINE_LOOP=2
# Connected line segments: 0-1, 1-2, ..., (n-1)-n
uint8 LINE_STRIP=3
# Individual line segments: 0-1, 2-3, 4-5, ...
uint8 LINE_LIST=4

builtin_interfaces/Time timestamp

# Type of points annotation to draw.
uint8 type

# Points in image coordinates (pixels), origin at the top-left corner of the
# top-left pixel.
foxglove_msgs/Point2[] points

foxglove_msgs/Color outline_color

# Per-point colors (POINTS) or per-segment stroke colors (LINE_*).
foxglove_msgs/Color[] outline_colors

foxglove_msgs/Color fill_color

# Stroke thickness, pixels.
float64 thickness
