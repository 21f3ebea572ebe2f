# The detector's answer for one camera frame: the helipad's bounding box.

std_msgs/Header header

# Sequence number of the camera frame this detection was made on.
uint64 frame_seq

# False when no target was seen; the box and confidence are then meaningless.
bool found

# Bounding box in pixels (u right, v down, origin at the image's top-left corner).
float64 xmin
float64 ymin
float64 xmax
float64 ymax

# Detector confidence in [0, 1].
float64 confidence
