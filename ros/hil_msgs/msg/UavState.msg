# Telemetry of the simulated (or real) aircraft and its gimbal.

std_msgs/Header header

# Sequence number of this state sample.
uint64 frame_seq

# Position in the world frame (ENU, metres).
geometry_msgs/Point position

# Velocity in the world frame (ENU, m/s).
geometry_msgs/Vector3 velocity

# Heading, degrees counter-clockwise from world +x.
float64 yaw_deg

# Gimbal pitch, DJI convention: 0 level, -90 straight down.
float64 gimbal_pitch_deg

# Height above the ground plane (z = 0), metres.
float64 altitude_m

bool flying
bool landed

# Virtual-stick commands stopped arriving; the aircraft is hovering.
bool hovering_timeout

# A land command was received.
bool land_requested
