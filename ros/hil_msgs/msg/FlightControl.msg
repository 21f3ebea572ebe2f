# One DJI virtual-stick command (FlightControlData) with its four modes and the
# controller phase that produced it.

# roll_pitch_mode: DJI VirtualStickRollPitchControlMode.
uint8 ROLL_PITCH_ANGLE=0
uint8 ROLL_PITCH_VELOCITY=1

# yaw_mode: DJI VirtualStickYawControlMode.
uint8 YAW_ANGLE=0
uint8 YAW_ANGULAR_VELOCITY=1

# vertical_mode: DJI VirtualStickVerticalControlMode.
uint8 VERTICAL_VELOCITY=0
uint8 VERTICAL_POSITION=1

# coordinate_system: DJI VirtualStickFlightCoordinateSystem.
uint8 COORDINATE_GROUND=0
uint8 COORDINATE_BODY=1

# phase: the controller state that produced the command.
uint8 PHASE_TRACKING=0
uint8 PHASE_LOST_HOVER=1
uint8 PHASE_LOST_CLIMB=2
uint8 PHASE_FINAL_PAUSE=3
uint8 PHASE_FINAL_DESCENT=4
uint8 PHASE_LANDING=5
uint8 PHASE_LANDED=6
uint8 PHASE_SEARCH=7

std_msgs/Header header

# Sequence number of the camera frame this command descends from.
uint64 frame_seq

# In VELOCITY + BODY mode: rightward velocity, m/s (DJI swaps the axes).
float64 pitch

# In VELOCITY + BODY mode: forward velocity, m/s (DJI swaps the axes).
float64 roll

# In ANGULAR_VELOCITY mode: deg/s, positive clockwise seen from above.
float64 yaw

# In VELOCITY mode: m/s, positive up.
float64 vertical_throttle

uint8 roll_pitch_mode
uint8 yaw_mode
uint8 vertical_mode
uint8 coordinate_system

# The controller asks the aircraft to finish the landing.
bool land

uint8 phase
