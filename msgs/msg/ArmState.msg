# State of the TAGSAM arm's constant-force spring.
std_msgs/Header header
# compression of the arm, m (0 = fully extended, 0.30 = full stroke)
float64 compression_m
# compressive force carried by the arm, N (positive pushes the head down and the bus up)
float64 spring_force_n
# true while the spring is engaged (stroking, or held away from the 0 hard stop)
bool engaged
