# One DJI gimbal rotation command, pitch axis only.

# mode: DJI RotationMode.
uint8 RELATIVE_ANGLE=0
uint8 ABSOLUTE_ANGLE=1
uint8 SPEED=2

std_msgs/Header header

# Sequence number of the camera frame this command descends from.
uint64 frame_seq

uint8 mode

# ABSOLUTE_ANGLE: degrees, 0 level, -90 straight down; RELATIVE_ANGLE: degrees
# added to the current pitch; SPEED: deg/s.
float64 pitch
