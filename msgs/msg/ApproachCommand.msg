# A command from GNC software to fly the approach or the back-away.
uint8 MODE_VELOCITY=0
uint8 MODE_FORCE=1
uint8 MODE_COAST=2
std_msgs/Header header
# MODE_VELOCITY: hold the bus velocity; MODE_FORCE: apply a thrust force to the bus; MODE_COAST: no thrust
uint8 mode
# bus velocity to hold, m/s, surface frame (z up)
geometry_msgs/Vector3 velocity_mps
# thrust force on the bus, N, surface frame (z up)
geometry_msgs/Vector3 force_n
