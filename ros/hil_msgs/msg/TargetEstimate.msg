# Geometry of the target seen in one frame (the paper's eqs. 1-8).

std_msgs/Header header

# Sequence number of the camera frame this estimate descends from.
uint64 frame_seq

# False when the target was not found; the other values are then meaningless.
bool valid

# Horizontal angle of the target from the optical axis (eq. 3), degrees.
float64 theta_deg

# Vertical angle of the target from the optical axis (eq. 4), degrees.
float64 phi_deg

# Angle of the line of sight from the vertical, phi + gimbal angle (eq. 5), degrees.
float64 omega_deg

# Ground distance along the camera heading, h * tan(omega) (eq. 6), metres.
float64 d1_m

# Ground distance to the target, d1 / cos(theta) (eq. 7), metres.
float64 d2_m

# Height of the camera above the platform, metres.
float64 h_m

# Estimated platform speed (eq. 8), metres per second.
float64 platform_speed_mps
