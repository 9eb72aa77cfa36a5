# Regolith properties inverted from touchdown telemetry (twin replay).
# Each quantity: posterior median and the 5% / 95% quantiles.
std_msgs/Header header
float64 packing_fraction_median
float64 packing_fraction_lo
float64 packing_fraction_hi
float64 friction_angle_deg_median
float64 friction_angle_deg_lo
float64 friction_angle_deg_hi
float64 cohesion_pa_median
float64 cohesion_pa_lo
float64 cohesion_pa_hi
# "loose", "dense-frictional" or "cohesive"
string regime
