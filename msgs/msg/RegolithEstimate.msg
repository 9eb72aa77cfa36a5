# Regolith properties inverted from touchdown telemetry (twin replay, twin estimate).
# Each quantity: posterior median and the 5% / 95% quantiles.
# header.stamp: the time of the last telemetry sample used (the touchdown's clock);
# header.frame_id: the surface frame.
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
# --- added for twin estimate (issue #17) ---
# the drag product tan(phi) P rho_g, kg/m^3: what a loose bed's telemetry constrains best
float64 drag_product_kg_m3_median
float64 drag_product_kg_m3_lo
float64 drag_product_kg_m3_hi
# what the data constrain, per quantity: "constrained", "weakly constrained",
# "not constrained" or "upper bound only" (the names as in twin replay --json)
string packing_fraction_constraint
string friction_angle_constraint
string cohesion_constraint
string drag_product_constraint
# detected first contact, s on the touchdown's clock
float64 contact_time_s
# posterior probability that sigma_c = 0 (point-mass prior; NaN for other priors)
float64 p_cohesion_zero
# sampler diagnostics: every parameter with split R-hat <= 1.01 and ESS >= 400
bool converged
float64 max_split_rhat
uint32 effective_samples
# true for the estimate on all the data (twin replay's budget); false for a live tick
bool is_final
# wall-clock seconds from the arrival of the last sample used to this message
float64 latency_s
