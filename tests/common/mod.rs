//! Fixtures shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A DEM touchdown small enough for a test: the open TAGSAM head at 0.3
/// m/s into a porous box of about 1 000 grains (zero gravity, grown: no
/// settling), with sensor noise on so the noise generator is checkpointed too.
pub fn tiny_dem(dir: &Path) -> PathBuf {
    let urdf = root().join("urdf/osiris_rex.urdf");
    let text = format!(
        r#"name = "tiny-dem"
model = "dem"
duration_s = 0.06
gravity_mps2 = 0.0
seed = 3
[lander]
urdf = "{}"
[approach]
speed_mps = 0.3
[regolith]
packing_fraction = 0.30
grain_density_kg_m3 = 2800
friction_angle_deg = 31.1
grain_radius_m = 0.01
bed = "tiny.bed"
[regolith.build]
kind = "porous"
box_m = [0.36, 0.36, 0.08]
r_min_m = 0.01
r_max_m = 0.01
target_packing = 0.30
count = 5000
seed = 1
[grains]
k_n = 5.0e5
eps_n = 0.55
eps_t = 0.55
mu_s = 1.0
mu_r = 1.05
mu_t = 1.3
beta = 0.3
[dem]
grains_hz = 100
[output]
rate_hz = 500
[sensors]
velocity_noise_mps = 1e-4
accel_noise_mps2 = 1e-4
"#,
        urdf.display()
    );
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A cohesive bed small enough for a test: 1 400 grains of the study's
/// cohesive preset (0.8-1.2 cm diameter, 2.5 g/cm^3) dropped level into a
/// bowl of 9 cm radius at 1 micro-g, bonded as they settle
/// (`bond_cohesion_pa`), and the head at 0.3 m/s for 0.05 s. Built in
/// about 10 s (release) on first use into DIR/tiny-coh.bed.
pub fn tiny_cohesive(dir: &Path) -> PathBuf {
    let urdf = root().join("urdf/osiris_rex.urdf");
    let text = format!(
        r#"name = "tiny-cohesive"
model = "dem"
duration_s = 0.05
gravity_mps2 = 9.81e-6
seed = 1
[lander]
urdf = "{}"
[approach]
speed_mps = 0.3
[regolith]
packing_fraction = 0.64
grain_density_kg_m3 = 2500
friction_angle_deg = 34.4
cohesion_pa = 100.0
grain_radius_m = 0.005
bed = "tiny-coh.bed"
[regolith.build]
kind = "cohesive"
seed = 1
count = 1400
container = "bowl"
radius_m = 0.09
height_m = 0.12
r_min_m = 0.004
r_max_m = 0.006
exponent = 0.0
grain_density_kgm3 = 2500
deposit = "level"
settle_max_s = 2.0
unload_damping_per_s = 20.0
[regolith.build.settle]
steps_per_collision = 10
beta = 0.5
bond_cohesion_pa = 1
[grains]
k_n = 1.0e5
eps_n = 0.55
eps_t = 0.55
mu_s = 1.0
mu_r = 1.05
mu_t = 1.3
beta = 0.5
cohesion_pa = 100.0
[output]
rate_hz = 500
"#,
        urdf.display()
    );
    let p = dir.join("tiny_cohesive.toml");
    std::fs::write(&p, text).unwrap();
    p
}
