//! Rigid bodies driven by grains, and the DEM lander's arm spring.

use twin::dem::body::{Assembly, RigidBody};
use twin::dem::law::{ContactLaw, GrainParams};
use twin::dem::{Particles, Shape, World, WorldParams};
use twin::lander::arm::ArmMode;
use twin::lander::{LanderModel, OSIRIS_REX_CLOSED_URDF, OSIRIS_REX_URDF};
use twin::math::{Real, Vec3};
use twin::model::CommandLimits;
use twin::touchdown::{head_shapes, BedInput, DemTouchdown, TouchdownParams};

fn law(mu_s: Real) -> ContactLaw {
    ContactLaw::pkdgrav(&GrainParams {
        k_n: 5000.0,
        eps_n: 0.5,
        eps_t: 0.5,
        mu_s,
        mu_r: 0.0,
        mu_t: 0.0,
        beta: 0.0,
        cohesion_pa: 0.0,
    })
}

/// A grain strikes a free plate off its axis: the plate picks up spin
/// about its centre of mass, and grain + plate conserve linear momentum and
/// angular momentum about a fixed point (the torques are summed from the
/// contacts with the moment arm from the centre of mass). Velocity-Verlet
/// coupling: the body gets the same forces at the same half kicks as the
/// grain, so linear momentum holds to round-off; angular momentum to the
/// discretisation of the contact point, O(dt^2).
#[test]
fn off_axis_impact_spins_the_body_and_conserves_momentum() {
    for mu_s in [0.0, 0.5] {
        let mut p = Particles::default();
        let r = 0.01;
        let rho = 2800.0;
        p.push_sphere(Vec3::new(0.06, 0.01, 0.0105), r, rho);
        p.vel[0] = Vec3::new(0.02, 0.0, -0.1);
        let m_g = p.mass[0];
        let mut body = RigidBody::new(0.05, Vec3::new(1e-4, 2e-4, 2.5e-4), Vec3::zeros());
        let asm = Assembly {
            shapes: vec![Shape::Disk {
                center: Vec3::zeros(),
                normal: Vec3::z(),
                radius: 0.1,
            }],
            first_wall: 0,
        };
        let walls = asm.walls(&body);
        let mut w = World::new(
            p,
            walls,
            law(mu_s),
            WorldParams {
                steps_per_collision: 200.0,
                ..WorldParams::default()
            },
        )
        .unwrap();
        let dt = w.dt();
        let momentum = |w: &World, b: &RigidBody| {
            let (x, v, om, i) = (
                w.particles.pos[0],
                w.particles.vel[0],
                w.particles.omega[0],
                w.particles.inertia[0],
            );
            let p = v * m_g + b.v * b.mass;
            let l =
                x.cross(&(v * m_g)) + om * i + b.x.cross(&(b.v * b.mass)) + b.angular_momentum();
            (p, l)
        };
        let (p0, l0) = momentum(&w, &body);
        let (mut f, mut t, _) = asm.load(&body, &w.walls, &w.wall_loads);
        let mut touched = false;
        for _ in 0..4000 {
            body.kick(f, t, 0.5 * dt);
            body.drift(dt);
            asm.place(&body, &mut w.walls);
            w.step_driven().unwrap();
            let (f1, t1, n) = asm.load(&body, &w.walls, &w.wall_loads);
            touched |= n > 0;
            f = f1;
            t = t1;
            body.kick(f, t, 0.5 * dt);
        }
        assert!(touched && w.wall_loads[0].contacts == 0, "hit and left");
        let (p1, l1) = momentum(&w, &body);
        assert!(
            (p1 - p0).norm() < 1e-12 * p0.norm().max(1e-9),
            "{p0:?} -> {p1:?}"
        );
        let spin = body.omega();
        // the blow at +x from the centre, pushing down, spins the plate about -y
        assert!(spin.y > 1e-3, "spin {spin:?}");
        assert!(
            (l1 - l0).norm() < 1e-6 * l0.norm(),
            "mu_s {mu_s}: L {l0:?} -> {l1:?}"
        );
    }
}

fn lander() -> LanderModel {
    LanderModel::from_urdf(OSIRIS_REX_URDF, "osiris_rex.urdf").unwrap()
}

/// A lander with one far-away grain: only the scripted force acts.
fn free_lander(g: Real) -> DemTouchdown {
    let mut p = Particles::default();
    p.push_sphere(Vec3::new(50.0, 50.0, -50.0), 0.01, 2800.0);
    DemTouchdown::build(
        &lander(),
        BedInput {
            particles: p,
            walls: vec![],
            surface_z: 0.0,
            center_xy: [0.0, 0.0],
        },
        TouchdownParams {
            law: law(0.0),
            world: WorldParams {
                dt: Some(1e-4),
                ..WorldParams::default()
            },
            gravity: g,
            interval_s: 0.01,
            approach_speed: 0.0,
            start_height: 1.0,
            backaway: None,
            command_limits: CommandLimits::default(),
            head_only_constant_velocity: false,
        },
    )
    .unwrap()
}

/// The closed head's primitives from its URDF: the closed outer shell
/// (lateral surface and two caps); the inner cylinder and the cone sections
/// inside it are unreachable and dropped.
#[test]
fn closed_head_is_the_outer_shell() {
    let shapes = head_shapes(&closed_lander()).unwrap();
    assert_eq!(shapes.len(), 3, "{shapes:?}");
    let radii: Vec<Real> = shapes
        .iter()
        .map(|s| match s {
            Shape::Cylinder { radius, .. } | Shape::Disk { radius, .. } => *radius,
            _ => 0.0,
        })
        .collect();
    assert!(radii.iter().all(|r| (r - 0.15).abs() < 1e-12));
}

/// Grains that enter the open head load the parts they meet: the head
/// comes down (at a held 0.5 m/s, no gravity) over a free grain on its axis
/// and one under the annular chamber; the first meets the deflector cone's
/// tip disk 0.10 m above the rim, the second the roof 0.34 m above it; both
/// are counted in the head, and the outer wall, which neither touched,
/// carried nothing.
#[test]
fn grains_inside_the_open_head_load_the_cone_and_the_roof() {
    let mut p = Particles::default();
    p.push_sphere(Vec3::new(0.0, 0.0, 0.0), 0.01, 2800.0);
    p.push_sphere(Vec3::new(0.125, 0.0, 0.0), 0.01, 2800.0);
    let mass = p.mass[0] + p.mass[1];
    let mut t = DemTouchdown::build(
        &lander(),
        BedInput {
            particles: p,
            walls: vec![],
            surface_z: 0.01,
            center_xy: [0.0, 0.0],
        },
        TouchdownParams {
            law: law(0.5),
            world: WorldParams::default(),
            gravity: 0.0,
            interval_s: 0.01,
            approach_speed: 0.5,
            start_height: 0.002,
            backaway: None,
            command_limits: CommandLimits::default(),
            head_only_constant_velocity: true,
        },
    )
    .unwrap();
    let part = |t: &DemTouchdown, name: &str| {
        t.head_report()
            .parts
            .into_iter()
            .find(|p| p.name == name)
            .unwrap()
    };
    while t.t() < 0.8 && part(&t, "roof").peak_force_z_n == 0.0 {
        t.advance().unwrap();
    }
    let (tip, roof, outer) = (
        part(&t, "cone_tip"),
        part(&t, "roof"),
        part(&t, "outer_wall"),
    );
    // the tip reached the axis grain after ~0.2 s (0.10 m at 0.5 m/s), the roof the other at ~0.68 s
    assert!(tip.peak_force_z_n > 0.0 && tip.max_contacts == 1, "{tip:?}");
    assert!(
        roof.peak_force_z_n > 0.0 && roof.max_contacts == 1,
        "{roof:?}"
    );
    assert!((t.t() - 0.68).abs() < 0.03, "roof met at {}", t.t());
    assert_eq!(outer.max_contacts, 0);
    let r = t.head_report();
    assert_eq!(r.grains_in_head, 2);
    assert!((r.mass_in_head_kg - mass).abs() < 1e-15);
}

/// A scripted force ramp on the head: the arm stays rigid until it carries
/// 67 N, then strokes pushing F(c); at full stroke it is rigid again; with
/// the push lowered below 48 N it re-expands at 48 N to the stop at 0.
#[test]
fn scripted_force_ramp_reproduces_the_spring() {
    let mut t = free_lander(0.0);
    let s = lander().spring;
    let (big_m, m) = (t.bus.mass, t.head.mass);
    let push = |time: Real| -> Real {
        if time < 2.0 {
            50.0 * time // up to 100 N
        } else if time < 6.0 {
            100.0
        } else {
            30.0
        }
    };
    let (mut engaged_at, mut full_at, mut expanding_at, mut back_at) = (None, None, None, None);
    let mut last_mode = ArmMode::Locked;
    let mut last_required = 0.0;
    for _ in 0..100_000 {
        let time = t.t();
        t.head_external_force = Vec3::new(0.0, 0.0, push(time));
        t.advance().unwrap();
        match t.arm.mode {
            ArmMode::Compressing => {
                if last_mode == ArmMode::Locked && engaged_at.is_none() {
                    engaged_at = Some((time, last_required));
                }
                // the arm pushes with F(c) at the compression of the step's start
                assert!(
                    (t.arm_force - s.compression_force(t.arm.c - t.c_dot * t.dt())).abs() < 1e-9,
                    "{} vs F({})",
                    t.arm_force,
                    t.arm.c
                );
            }
            ArmMode::Expanding => {
                expanding_at.get_or_insert(time);
                assert_eq!(t.arm_force, s.expansion_n);
            }
            ArmMode::Locked => {
                if t.arm.c >= s.stroke_m && full_at.is_none() {
                    full_at = Some(time);
                }
                if expanding_at.is_some() && t.arm.c == 0.0 && back_at.is_none() {
                    back_at = Some(time);
                }
            }
        }
        last_mode = t.arm.mode;
        last_required = t.arm_force;
        if back_at.is_some() {
            break;
        }
    }
    let (t_eng, arm_at_eng) = engaged_at.expect("the spring engaged");
    // locked: the arm carries M R / (M + m) of the push R; it gives way past 67 N
    let r_eng = 67.0 * (big_m + m) / big_m;
    assert!(
        (push(t_eng) - r_eng).abs() < 0.01,
        "engaged at R = {} N",
        push(t_eng)
    );
    assert!(arm_at_eng <= 67.0 && arm_at_eng > 66.99, "{arm_at_eng}");
    let t_full = full_at.expect("reached the stop at full stroke");
    assert!(t_full < 6.0);
    let t_exp = expanding_at.expect("re-expanded");
    assert!((t_exp - 6.0).abs() < 0.01, "expansion started at {t_exp}");
    eprintln!(
        "engaged {t_eng} full {t_full} expanding {t_exp} back {back_at:?} steps {}",
        t.steps()
    );
    back_at.expect("back at the stop at 0");
    // the head never went past either stop
    assert!(t.arm.c == 0.0);
}

/// A small lattice bed in an open box: 14 x 14 x 4 grains of 1 cm, 0.4 m wide.
fn lattice_bed() -> BedInput {
    let mut p = Particles::default();
    let (n, gap) = (14, 0.0205);
    for k in 0..4 {
        for j in 0..n {
            for i in 0..n {
                let jitter = 1e-4 * (((i * 7 + j * 13 + k * 29) % 11) as Real - 5.0);
                p.push_sphere(
                    Vec3::new(
                        0.057 + i as Real * gap + jitter,
                        0.057 + j as Real * gap,
                        0.0101 + k as Real * gap,
                    ),
                    0.01,
                    2800.0,
                );
            }
        }
    }
    BedInput {
        particles: p,
        walls: twin::dem::Wall::open_box(0.4, 0.4),
        surface_z: 0.0101 + 3.0 * gap + 0.01,
        center_xy: [0.2, 0.2],
    }
}

fn closed_lander() -> LanderModel {
    LanderModel::from_urdf(OSIRIS_REX_CLOSED_URDF, "osiris_rex_closed.urdf").unwrap()
}

/// The open head on the lattice: its rims carry the locked lander on a few
/// grains, so the springs are ten times stiffer than the closed head's
/// (5e4 N/m: overlaps stay under the 10% stop).
fn lattice_touchdown(threads: usize, steps: usize) -> (Vec<Vec3>, twin::telemetry::Sample) {
    lattice_touchdown_with(threads, steps, false, &lander(), 5e4)
}

fn lattice_touchdown_with(
    threads: usize,
    steps: usize,
    head_only: bool,
    model: &LanderModel,
    k_n: Real,
) -> (Vec<Vec3>, twin::telemetry::Sample) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut t = DemTouchdown::build(
            model,
            lattice_bed(),
            TouchdownParams {
                law: ContactLaw::pkdgrav(&GrainParams {
                    k_n,
                    eps_n: 0.55,
                    eps_t: 0.55,
                    mu_s: 1.0,
                    mu_r: 1.05,
                    mu_t: 1.3,
                    beta: 0.5,
                    cohesion_pa: 0.0,
                }),
                world: WorldParams::default(),
                gravity: 7e-5,
                interval_s: 0.01,
                approach_speed: 0.1,
                start_height: 0.002,
                backaway: None,
                command_limits: CommandLimits::default(),
                head_only_constant_velocity: head_only,
            },
        )
        .unwrap();
        for _ in 0..steps {
            t.advance().unwrap();
        }
        // on to the next output sample: between two the grains are ahead
        while !t.world.is_whole() {
            t.advance().unwrap();
        }
        (t.world.particles.pos.clone(), t.sample())
    })
}

/// The coupled lander and grains give bit-identical trajectories with 1
/// and 2 threads (the open head: its surfaces go through parry's mesh
/// queries); the head is in contact and feels the grains.
#[test]
fn dem_touchdown_is_deterministic_across_threads() {
    let (p1, s1) = lattice_touchdown(1, 2500);
    let (p2, s2) = lattice_touchdown(2, 2500);
    assert_eq!(s1, s2);
    assert!(p1 == p2, "positions differ");
    assert!(s1.ground_force_n > 1.0, "{s1:?}");
    assert!(s1.head_z_m < 0.0, "{s1:?}");
}

/// The drag experiment's mode: the head ploughs on at the approach speed
/// whatever the grains push, and the arm never strokes.
#[test]
fn head_only_mode_holds_the_approach_speed() {
    // (an unstoppable head squeezes the 4-layer lattice against the floor: keep it short)
    let (_, s) = lattice_touchdown_with(2, 400, true, &closed_lander(), 5000.0);
    assert_eq!(s.head_vz_mps, -0.1);
    assert!(s.ground_force_n > 1.0 && s.compression_m == 0.0, "{s:?}");
}
