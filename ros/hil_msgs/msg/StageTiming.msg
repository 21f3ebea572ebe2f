# Wall-clock timing of one processed frame through the pipeline stages.

std_msgs/Header header

# Sequence number of the camera frame that was processed.
uint64 frame_seq

# Stream time of the frame's capture, nanoseconds.
int64 capture_ns

# One entry per pipeline stage, in order (decode, detect, geometry, ...).
string[] stage

# Start of each stage on the runner host's monotonic clock (perf_counter_ns), ns:
# an origin for the durations, comparable between the stages of one run on one
# host; not an instant on the log's timeline (the header stamp and log time are).
int64[] start_ns

# Wall-clock duration of each stage, nanoseconds.
int64[] duration_ns
