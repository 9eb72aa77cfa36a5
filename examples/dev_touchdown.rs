use twin::dem::law::{ContactLaw, GrainParams};
use twin::dem::{Wall, WorldParams};
use twin::lander::{LanderModel, OSIRIS_REX_URDF};
use twin::rom::CommandLimits;
use twin::touchdown::{BedInput, DemTouchdown, TouchdownParams};
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (mu_s, beta, dur, kn) = (args[0], args[1], args[2], args[3]);
    let bed = twin::regolith::lammps::read_data("../shared/bench/bed_20k.data".as_ref()).unwrap();
    let mut p = bed.particles;
    for v in p.vel.iter_mut() {
        *v = twin::math::Vec3::zeros();
    }
    let top = (0..p.len())
        .filter(|&i| {
            let x = p.pos[i];
            (x.x - 0.3).hypot(x.y - 0.3) < 0.15
        })
        .map(|i| p.pos[i].z + p.radius[i])
        .fold(0.0, f64::max);
    let model = LanderModel::from_urdf(OSIRIS_REX_URDF, "u").unwrap();
    let mut t = DemTouchdown::build(
        &model,
        BedInput {
            particles: p,
            walls: Wall::open_box(0.6, 0.6),
            surface_z: top,
            center_xy: [0.3, 0.3],
        },
        TouchdownParams {
            law: ContactLaw::pkdgrav(&GrainParams {
                k_n: kn,
                eps_n: 0.55,
                eps_t: 0.55,
                mu_s,
                mu_r: 1.05,
                mu_t: 1.3,
                beta,
                cohesion_pa: 0.0,
            }),
            world: WorldParams {
                steps_per_collision: 20.0,
                max_overlap_fraction: 0.3,
                ..WorldParams::default()
            },
            gravity: 7e-5,
            interval_s: 0.01,
            approach_speed: 0.1,
            start_height: 0.002,
            backaway: None,
            command_limits: CommandLimits::default(),
            head_only_constant_velocity: false,
        },
    )
    .unwrap();
    eprintln!("dt {} steps/sample {}", t.dt(), t.steps_per_sample());
    let t0 = std::time::Instant::now();
    let n = (dur / t.dt()) as u64;
    for k in 0..n {
        t.advance().unwrap();
        if k % (t.steps_per_sample() * 5) == 0 {
            let s = t.sample();
            println!(
                "{:.3} F {:8.2} c {:.4} mode {:?} headz {:.4} busv {:.4} contacts {} wall {:.1}",
                s.t,
                s.ground_force_n,
                s.compression_m,
                t.mode,
                s.head_z_m,
                s.bus_vz_mps,
                t.head_contacts(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
}
