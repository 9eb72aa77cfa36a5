//! The DEM engine against closed forms, and determinism across thread counts.

use twin::dem::law::{ContactLaw, Damping, GrainParams, Lever, Rolling, Sliding, SlipReset};
use twin::dem::{Particles, Rest, Shape, Wall, WallLoad, World, WorldParams};
use twin::math::{Real, Vec3};

const R: Real = 0.01;
const RHO: Real = 2800.0;
const KN: Real = 5000.0;

fn grains(eps: Real, mu_s: Real) -> ContactLaw {
    ContactLaw::pkdgrav(&GrainParams {
        k_n: KN,
        eps_n: eps,
        eps_t: eps,
        mu_s,
        mu_r: 0.0,
        mu_t: 0.0,
        beta: 0.0,
        cohesion_pa: 0.0,
    })
}

fn mass() -> Real {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * R * R * R
}

/// Two equal spheres head-on: the restitution is eps_n, the contact lasts
/// t_c = pi sqrt((m / (2 k_n)) (1 + 1/b^2)). The dashpot sees the half-step
/// velocity (as in LAMMPS and LIGGGHTS `nve/sphere`), an O(dt) error in eps:
/// 1000 steps per collision keep it below 1e-3 for eps >= 0.3.
#[test]
fn head_on_collision_restitution_and_duration() {
    for eps in [0.3, 0.55, 0.9] {
        let law = grains(eps, 0.0);
        let mut p = Particles::default();
        let u = 0.05;
        p.push(
            Vec3::new(-R - 1e-4, 0.0, 0.0),
            Vec3::new(u, 0.0, 0.0),
            R,
            mass(),
        );
        p.push(
            Vec3::new(R + 1e-4, 0.0, 0.0),
            Vec3::new(-u, 0.0, 0.0),
            R,
            mass(),
        );
        let params = WorldParams {
            steps_per_collision: 1000.0,
            ..Default::default()
        };
        let mut w = World::new(p, vec![], law, params).unwrap();
        let tc = law.contact_time(mass());
        let (mut in_contact, mut t_in, mut t_out) = (false, 0.0, 0.0);
        for _ in 0..10_000 {
            let r = w.step().unwrap();
            if r.contacts > 0 && !in_contact {
                in_contact = true;
                t_in = r.time;
            }
            if r.contacts == 0 && in_contact {
                t_out = r.time;
                break;
            }
        }
        let (a, b) = (w.index_of(0).unwrap(), w.index_of(1).unwrap());
        let v_rel = (w.particles.vel[b] - w.particles.vel[a]).x;
        let e = v_rel / (2.0 * u);
        assert!((e - eps).abs() < 1e-3, "eps {eps}: measured {e}");
        let dur = t_out - t_in;
        assert!(
            (dur - tc).abs() / tc < 0.01,
            "eps {eps}: duration {dur} vs {tc}"
        );
    }
}

/// eps = 1, no friction: kinetic energy is conserved across a collision.
#[test]
fn elastic_collision_conserves_energy() {
    let law = grains(1.0, 0.0);
    let mut p = Particles::default();
    p.push(
        Vec3::new(-R - 1e-4, 0.0, 0.0),
        Vec3::new(0.05, 0.0, 0.0),
        R,
        mass(),
    );
    p.push(
        Vec3::new(R + 1e-4, 0.002, 0.0),
        Vec3::new(-0.05, 0.0, 0.0),
        R,
        mass(),
    );
    let mut w = World::new(
        p,
        vec![],
        law,
        WorldParams {
            steps_per_collision: 200.0,
            ..Default::default()
        },
    )
    .unwrap();
    let e0 = w.particles.kinetic_energy();
    let mut touched = false;
    for _ in 0..5000 {
        let r = w.step().unwrap();
        touched |= r.contacts > 0;
        if touched && r.contacts == 0 {
            break;
        }
    }
    assert!(touched);
    let e1 = w.particles.kinetic_energy() + w.particles.rotational_energy();
    assert!(
        ((e1 - e0) / e0).abs() < 1e-6,
        "relative energy change {}",
        (e1 - e0) / e0
    );
}

fn floor() -> Wall {
    Wall::fixed(Shape::Plane {
        point: Vec3::zeros(),
        normal: Vec3::z(),
    })
}

/// A sphere resting on a plane under gravity settles to overlap m g / k_n.
#[test]
fn resting_sphere_overlap_is_mg_over_kn() {
    let g = 9.81;
    let mut p = Particles::default();
    p.push(Vec3::new(0.0, 0.0, R), Vec3::zeros(), R, mass());
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -g),
        ..Default::default()
    };
    let mut w = World::new(p, vec![floor()], grains(0.3, 0.5), params).unwrap();
    for _ in 0..20_000 {
        w.step().unwrap();
    }
    let d = R - w.particles.pos[0].z;
    let expect = mass() * g / KN;
    assert!(
        (d - expect).abs() / expect < 1e-6,
        "overlap {d} vs {expect}"
    );
    // and the floor carries the weight
    assert!((w.wall_loads[0].force.z + mass() * g).abs() < 1e-9 * mass() * g + 1e-15);
}

/// One grain resting at its equilibrium overlap on the floor, moving at v0 along x.
fn launched_on_floor(g: Real, v0: Real) -> (Particles, WorldParams) {
    let mut p = Particles::default();
    p.push(
        Vec3::new(0.0, 0.0, R - mass() * g / KN),
        Vec3::new(v0, 0.0, 0.0),
        R,
        mass(),
    );
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -g),
        steps_per_collision: 50.0,
        ..Default::default()
    };
    (p, params)
}

/// On a smooth wall a launched grain keeps its speed and never spins (no
/// tangential force at all); on the same wall, rough, friction slows it.
#[test]
fn a_smooth_wall_has_no_friction() {
    let (g, v0) = (9.81, 0.1);
    let run = |wall: Wall| {
        let (p, params) = launched_on_floor(g, v0);
        let mut w = World::new(p, vec![wall], grains(0.5, 0.5), params).unwrap();
        for _ in 0..2000 {
            w.step().unwrap();
        }
        (w.particles.vel[0].x, w.particles.omega[0].norm())
    };
    let (v, spin) = run(floor().smooth());
    assert!((v - v0).abs() < 1e-12 && spin == 0.0, "v {v}, spin {spin}");
    let (v, _) = run(floor());
    assert!(v < 0.9 * v0, "rough floor: v {v}");
}

/// A sphere launched sliding (no spin) decelerates at mu_s g until it rolls
/// without slipping at 5/7 of its initial speed.
#[test]
fn sliding_sphere_at_the_friction_cap() {
    let (g, mu, v0) = (9.81, 0.3, 0.5);
    let (p, params) = launched_on_floor(g, v0);
    let mut w = World::new(p, vec![floor()], grains(0.3, mu), params).unwrap();
    let dt = w.dt();
    // measure over the sliding phase: 0.02 s (sliding lasts 2 v0 / (7 mu g) = 0.049 s)
    let n = (0.02 / dt) as usize;
    let mut v_prev = w.particles.vel[0].x;
    for _ in 0..200 {
        w.step().unwrap();
        v_prev = w.particles.vel[0].x;
    }
    let t_prev = w.time();
    for _ in 0..n {
        w.step().unwrap();
    }
    let a = (w.particles.vel[0].x - v_prev) / (w.time() - t_prev);
    assert!(
        (a + mu * g).abs() / (mu * g) < 0.01,
        "sliding deceleration {a} vs {}",
        -mu * g
    );
    for _ in 0..(0.1 / dt) as usize {
        w.step().unwrap();
    }
    let v = w.particles.vel[0].x;
    assert!(
        (v - 5.0 / 7.0 * v0).abs() / v0 < 0.01,
        "rolling speed {v} vs {}",
        5.0 / 7.0 * v0
    );
    let wy = w.particles.omega[0].y;
    assert!(
        (wy * R - v).abs() / v < 0.01,
        "rolls without slipping: w r = {} v = {v}",
        wy * R
    );
}

/// A sphere rolling on a plane with a saturated rolling spring feels the
/// moment mu_r |f_n| R and slows at a = mu_r g / (1 + I/(m R^2)) = mu_r g / 1.4.
#[test]
fn rolling_sphere_slows_at_the_rolling_cap() {
    let (g, mu_r, v0) = (9.81, 0.05, 0.3);
    let law = ContactLaw {
        k_n: KN,
        damping: Damping::Restitution {
            eps_n: 0.3,
            eps_t: 0.3,
        },
        sliding: Some(Sliding {
            k_s: KN * 2.0 / 7.0,
            mu_s: 1.0,
        }),
        rolling: Some(Rolling {
            k_r: KN / 4.0,
            mu: mu_r,
            damping_scale: 0.25,
        }),
        twisting: None,
        cohesion: None,
        lever: Lever::ReducedRadius,
        slip: SlipReset::Spring,
    };
    let (p, params) = launched_on_floor(g, v0);
    let mut w = World::new(p, vec![floor()], law, params).unwrap();
    w.particles.omega[0] = Vec3::new(0.0, v0 / R, 0.0);
    let dt = w.dt();
    for _ in 0..(0.05 / dt) as usize {
        w.step().unwrap();
    }
    let (v1, t1) = (w.particles.vel[0].x, w.time());
    for _ in 0..(0.1 / dt) as usize {
        w.step().unwrap();
    }
    let a = (w.particles.vel[0].x - v1) / (w.time() - t1);
    let expect = -mu_r * g / 1.4;
    assert!(
        (a - expect).abs() / expect.abs() < 0.01,
        "rolling deceleration {a} vs {expect}"
    );
}

/// A grain hanging under a cohesive ceiling stays while its weight is below
/// the pull-off force sigma beta^2 l_ij^2 (l_ij -> 2 R against a wall) and
/// falls off above it.
#[test]
fn cohesive_contact_holds_below_pull_off_and_breaks_above() {
    let sigma = 50.0;
    let beta = 0.5;
    let law = ContactLaw::pkdgrav(&GrainParams {
        k_n: KN,
        eps_n: 0.3,
        eps_t: 0.3,
        mu_s: 0.0,
        mu_r: 0.0,
        mu_t: 0.0,
        beta,
        cohesion_pa: sigma,
    });
    let pull_off = sigma * beta * beta * (2.0 * R) * (2.0 * R);
    let ceiling = Wall::fixed(Shape::Plane {
        point: Vec3::new(0.0, 0.0, 0.1),
        normal: -Vec3::z(),
    });
    for (ratio, stays) in [(0.9, true), (1.1, false)] {
        let g = ratio * pull_off / mass();
        // start at rest at the equilibrium overlap (or barely touching when there is none)
        let d0 = ((pull_off - mass() * g) / KN).max(1e-9);
        let mut p = Particles::default();
        p.push(Vec3::new(0.0, 0.0, 0.1 - R + d0), Vec3::zeros(), R, mass());
        let params = WorldParams {
            gravity: Vec3::new(0.0, 0.0, -g),
            steps_per_collision: 50.0,
            ..Default::default()
        };
        let mut w = World::new(p, vec![ceiling.clone()], law, params).unwrap();
        for _ in 0..20_000 {
            w.step().unwrap();
        }
        let gap = 0.1 - w.particles.pos[0].z - R;
        assert_eq!(gap < 0.0, stays, "weight {ratio} x pull-off: gap {gap}");
    }
}

fn pile(n: usize) -> (Particles, Vec<Wall>) {
    // deterministic pseudo-random positions on a loose lattice
    let mut s: u64 = 0x9E3779B97F4A7C15;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as Real / (1u64 << 53) as Real
    };
    let mut p = Particles::default();
    let side = 13;
    for k in 0..n {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let r = R * (0.6 + 0.4 * rnd());
        let pos = Vec3::new(
            0.011 + 0.022 * x as Real,
            0.011 + 0.022 * y as Real,
            0.011 + 0.0215 * z as Real,
        );
        let i = p.push_sphere(pos, r, RHO);
        p.vel[i] = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.05;
    }
    (p, Wall::open_box(0.3, 0.3))
}

/// Run `f` in a rayon pool of `threads` (a world takes its thread count from
/// the pool it is made in).
fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// A block of `n` grains of radius R on a cubic lattice 16 wide, each just
/// touching its neighbours, resting on the floor of an open box.
fn block(n: usize) -> (Particles, Vec<Wall>) {
    let mut p = Particles::default();
    let (side, a) = (16, 1.999 * R);
    for k in 0..n {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let pos = Vec3::new(x as Real, y as Real, z as Real) * a + Vec3::repeat(R);
        p.push_sphere(pos, R, RHO);
    }
    (p, Wall::open_box(0.4, 0.4))
}

/// A pile of `n` grains falling into an open box, cohesive, with all the
/// springs of the pkdgrav law.
fn pile_world(n: usize) -> World {
    law_world(pile(n))
}

/// The pile's law: all the springs of the pkdgrav law, with `cohesion_pa`.
fn pile_law(cohesion_pa: Real) -> ContactLaw {
    ContactLaw::pkdgrav(&GrainParams {
        k_n: KN,
        eps_n: 0.5,
        eps_t: 0.5,
        mu_s: 0.8,
        mu_r: 1.05,
        mu_t: 1.3,
        beta: 0.5,
        cohesion_pa,
    })
}

/// The grains and walls with the pile's law and gravity.
fn law_world((p, walls): (Particles, Vec<Wall>)) -> World {
    let law = pile_law(10.0);
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -9.81),
        ..Default::default()
    };
    World::new(p, walls, law, params).unwrap()
}

/// `World::run` (the end of one step fused with the start of the next) gives
/// the same bits as `step` after `step`: grains, per-step contacts and wall
/// loads, across neighbour rebuilds, with several chunks and pairs across
/// them (so the j-side slots and the team's parallel path are used).
#[test]
fn run_is_step_by_step_to_the_bit() {
    with_threads(2, || {
        let mut a = law_world(block(3000));
        let mut b = law_world(block(3000));
        let mut seen_a = vec![];
        for _ in 0..600 {
            let r = a.step().unwrap();
            seen_a.push((r.contacts, r.rebuilt, a.wall_loads.clone()));
        }
        let mut seen_b = vec![];
        for seg in [1, 249, 350] {
            b.run(seg, |r, loads| {
                seen_b.push((r.contacts, r.rebuilt, loads.to_vec()))
            })
            .unwrap();
        }
        assert!(
            a.timings.rebuilds > 2,
            "the lists were rebuilt ({})",
            a.timings.rebuilds
        );
        assert!(
            a.cross_pair_count() > 100,
            "pairs across chunks ({})",
            a.cross_pair_count()
        );
        let touching = seen_a.last().unwrap().0;
        assert!(touching > 3000, "the block is in contact ({touching})");
        assert_eq!(b.steps(), 600);
        assert_eq!(seen_a, seen_b);
        let bits = |v: &[Vec3]| -> Vec<u64> {
            v.iter()
                .flat_map(|x| x.iter().map(|c| c.to_bits()))
                .collect()
        };
        assert_eq!(bits(&a.particles.pos), bits(&b.particles.pos));
        assert_eq!(bits(&a.particles.vel), bits(&b.particles.vel));
        assert_eq!(bits(&a.particles.omega), bits(&b.particles.omega));
        assert_eq!(bits(&a.particles.force), bits(&b.particles.force));
    });
}

/// Newton's third law over the whole world, every step: the grains' forces
/// sum to their weight plus what the walls push with (each wall's load is
/// minus what it gives), so no pair force is lost, counted twice or left
/// over from an earlier step. A block that settles, with pairs across
/// chunks and contacts opening and closing.
#[test]
fn grain_forces_balance_weight_and_walls() {
    with_threads(2, || {
        let mut w = law_world(block(3000));
        let g = w.params.gravity;
        let weight: Vec3 = w.particles.mass.iter().map(|m| g * *m).sum();
        let mut worst: Real = 0.0;
        w.run(600, |_, _| {}).unwrap();
        for _ in 0..300 {
            w.step().unwrap();
            let grains: Vec3 = w.particles.force.iter().sum();
            let walls: Vec3 = w.wall_loads.iter().map(|l| l.force).sum();
            let scale: Real = w.particles.force.iter().map(|f| f.norm()).sum();
            worst = worst.max((grains + walls - weight).norm() / scale);
        }
        // summing 3000 forces rounds by up to about N eps = 3e-13 of the
        // summed |F| (seen: 2.7e-13); a lost or stale pair force is ~1e-4
        assert!(
            worst < 1e-11,
            "force balance off by {worst:e} of the summed |F|"
        );
    });
}

fn run_pile(threads: usize) -> Vec<Vec3> {
    with_threads(threads, || {
        let mut w = pile_world(2000);
        let mut contacts = 0;
        for _ in 0..1000 {
            contacts = w.step().unwrap().contacts;
        }
        assert!(contacts > 200, "the pile is in contact ({contacts})");
        let mut out = vec![Vec3::zeros(); w.particles.len()];
        for (k, &id) in w.particles.id.iter().enumerate() {
            out[id as usize] = w.particles.pos[k];
        }
        out
    })
}

/// Two vectors equal to the bit.
fn same_vec(x: &Vec3, y: &Vec3) -> bool {
    x.iter()
        .zip(y.iter())
        .all(|(u, v)| u.to_bits() == v.to_bits())
}

/// Two lists of vectors equal to the bit, pair by pair.
fn same_bits(a: &[Vec3], b: &[Vec3]) -> bool {
    a.iter().zip(b).all(|(x, y)| same_vec(x, y))
}

/// The same input gives bit-identical trajectories with 1, 2 and 3 threads
/// (3: more threads than this machine kind has cores).
#[test]
fn one_and_two_threads_are_bit_identical() {
    let a = run_pile(1);
    for threads in [2, 3] {
        let b = run_pile(threads);
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                same_vec(x, y),
                "{threads} threads, particle {i}: {x:?} vs {y:?}"
            );
        }
    }
}

/// `World::digest` is the grains' state to the bit: the same for the same
/// steps with 1 and 2 threads, another once one grain's velocity is one
/// ulp off.
#[test]
fn the_digest_is_the_state_to_the_bit() {
    let run = |threads| {
        with_threads(threads, || {
            let mut w = pile_world(300);
            for _ in 0..200 {
                w.step().unwrap();
            }
            w
        })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.digest(), b.digest());
    let mut c = run(1);
    let v = &mut c.particles.vel[7].x;
    *v = f64::from_bits(v.to_bits() ^ 1);
    assert_ne!(a.digest(), c.digest());
    let mut d = run(1);
    d.particles.pos.swap(3, 4);
    assert_ne!(
        a.digest(),
        d.digest(),
        "the digest follows the grains' order"
    );
}

/// The phases' AVX2 copies (pair scan and law, gap test by eights, walls,
/// gather and kick) give the bits of the portable code, 2 threads: a
/// settling block over its rebuilds (dense chunks, cross-chunk pairs,
/// walls), a pile falling into its box (sparse chunks, the eights, with
/// the grains moving), and the lattice pushed in with grains at rest (the
/// resting paths). On a CPU without AVX2 both runs are the portable code.
#[test]
fn avx2_and_portable_code_give_the_same_bits() {
    let bits = |l: &[WallLoad]| -> Vec<u64> {
        l.iter()
            .flat_map(|l| [l.force, l.torque])
            .flat_map(|v| [v.x, v.y, v.z])
            .map(Real::to_bits)
            .collect()
    };
    with_threads(2, || {
        // the pile has few contacts (49 at 600 steps): its chunks are sparse
        for (what, make, contacts) in [
            (
                "the settling block",
                (|| law_world(block(3000))) as fn() -> World,
                1000,
            ),
            ("the falling pile", || pile_world(2000), 20),
        ] {
            let run = |simd: bool| {
                let mut w = make();
                w.set_simd(simd);
                let mut loads = vec![];
                w.run(600, |_, l| loads.push(bits(l))).unwrap();
                assert!(
                    w.timings.rebuilds > 2 && w.contact_count() > contacts,
                    "{what}: {} rebuilds, {} contacts",
                    w.timings.rebuilds,
                    w.contact_count()
                );
                (w.digest(), loads)
            };
            let (a, b) = (run(true), run(false));
            assert_eq!(a.0, b.0, "{what}: the grains");
            assert!(a.1 == b.1, "{what}: the wall loads");
        }
        let push = |simd: bool| {
            let mut w = rest_world(1500, Some(REST));
            w.set_simd(simd);
            let load: Vec<u64> = push_block(&mut w, 60, 500, |_| {})
                .iter()
                .map(|f| f.to_bits())
                .collect();
            assert!(w.resting() > 0, "grains at rest");
            (w.digest(), load)
        };
        let (a, b) = (push(true), push(false));
        assert_eq!(a.0, b.0, "the pushed lattice's grains");
        assert!(a.1 == b.1, "the impactor's load");
    });
}

/// Too large a step is caught with the particle and the likely cause named.
#[test]
fn overlap_error_names_particle_and_cause() {
    let mut p = Particles::default();
    p.push(Vec3::new(-R, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), R, mass());
    p.push(
        Vec3::new(R + 1e-4, 0.0, 0.0),
        Vec3::new(-2.0, 0.0, 0.0),
        R,
        mass(),
    );
    let params = WorldParams {
        dt: Some(2e-4),
        ..Default::default()
    };
    let mut w = World::new(p, vec![], grains(0.5, 0.0), params).unwrap();
    let mut err = None;
    for _ in 0..100 {
        if let Err(e) = w.step() {
            err = Some(e.to_string());
            break;
        }
    }
    let e = err.expect("overlap detected");
    assert!(
        e.contains("particle") && e.contains("time step is likely too large"),
        "{e}"
    );
}

/// `n` grains of radius R at rest on a cubic lattice 16 wide, 1 um apart
/// (none touching), in an open box without gravity, the pile's law
/// without cohesion, grains at rest let be by `rest` (None: the full
/// run), and a sphere impactor of 6 cm parked far above (the last wall).
fn rest_world(n: usize, rest: Option<Rest>) -> World {
    let mut p = Particles::default();
    let (side, a) = (16, 2.0 * R + 1e-6);
    for k in 0..n {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let pos = Vec3::new(x as Real, y as Real, z as Real) * a + Vec3::repeat(R);
        p.push_sphere(pos, R, RHO);
    }
    let mut walls = Wall::open_box(0.4, 0.4);
    walls.push(Wall::fixed(Shape::Sphere {
        center: Vec3::new(0.16, 0.16, 2.0),
        radius: 0.06,
        inside: false,
    }));
    let law = pile_law(0.0);
    let params = WorldParams {
        rest,
        ..Default::default()
    };
    World::new(p, walls, law, params).unwrap()
}

/// 1e-4 of the impactor's speed
const REST: Rest = Rest {
    speed: 5e-6,
    steps: 50,
    far: None,
};

/// Let the lattice be for `settle` steps, then bring the impactor down
/// onto its top and push it in at 5 cm/s for `push` steps, calling `each`
/// after every step: the impactor's vertical load per step.
fn push_block(
    w: &mut World,
    settle: usize,
    push: usize,
    mut each: impl FnMut(&World),
) -> Vec<Real> {
    w.run(settle as u64, |_, _| {}).unwrap();
    let top = w.particles.pos.iter().map(|x| x.z).fold(0.0, Real::max);
    let k = w.walls.len() - 1;
    if let Shape::Sphere { center, .. } = &mut w.walls[k].shape {
        *center = Vec3::new(0.16, 0.16, top + R + 0.06 + 0.002);
    }
    w.walls[k].velocity = Vec3::new(0.0, 0.0, -0.05);
    let mut load = vec![];
    for _ in 0..push {
        w.step().unwrap();
        load.push(w.wall_loads[k].force.z);
        each(w);
    }
    load
}

/// Grains at rest (`WorldParams::rest`): the still lattice comes to rest
/// and is let be; the impactor wakes the grains its push reaches (through
/// their loads: a grain beside an awake one is computed every step); every
/// step the grains' forces and the walls' loads still sum to zero (no
/// gravity: a grain let be keeps a force that is still right, its pairs'
/// j sides count, nothing is counted twice); the impactor's load follows
/// the full run's: the peak and the mean over the push within 1% (the
/// issue's tolerance; here the two agree to every printed digit, since
/// the lattice's still grains are exactly still in the full run too: what
/// this checks is that nothing kept is stale. The approximation itself is
/// measured on the touchdowns by `twin bench rest`).
#[test]
fn grains_at_rest_are_let_be_and_the_answer_holds() {
    with_threads(2, || {
        let n = 3000;
        let mut full = rest_world(n, None);
        let mut w = rest_world(n, Some(REST));
        let a = push_block(&mut full, 60, 2500, |_| {});
        let mut worst: Real = 0.0;
        let mut before = None;
        let b = push_block(&mut w, 60, 2500, |w| {
            before.get_or_insert(w.rest_counts());
            let grains: Vec3 = w.particles.force.iter().sum();
            let walls: Vec3 = w.wall_loads.iter().map(|l| l.force).sum();
            let scale: Real = w.particles.force.iter().map(|f| f.norm()).sum();
            if scale > 0.0 {
                worst = worst.max((grains + walls).norm() / scale);
            }
        });
        let (g0, r0, k0) = before.unwrap();
        let (g1, r1, k1) = w.rest_counts();
        let at_rest = (r1 - r0) as f64 / (g1 - g0) as f64;
        let kept = (k1 - k0) as f64 / (g1 - g0) as f64;
        let woke = n - w.resting();
        eprintln!("during the push: {at_rest:.3} of grain-steps at rest, {kept:.3} kept; {woke} awake at the end");
        // the keeping engaged (0.27 seen: the push wakes most of the
        // lattice, and from a quarter awake on every grain is computed)
        assert!(
            kept > 0.2,
            "part of the lattice kept during the push ({kept:.3})"
        );
        assert!(
            woke > 30,
            "the impactor woke the grains it reached ({woke})"
        );
        assert!(
            worst < 1e-11,
            "force balance off by {worst:e} of the summed |F|"
        );
        let peak = |v: &[Real]| v.iter().cloned().fold(0.0, Real::max);
        let mean = |v: &[Real]| v.iter().sum::<Real>() / v.len() as Real;
        let (pa, pb) = (peak(&a), peak(&b));
        eprintln!(
            "peak {pa} N full, {pb} N at rest; mean {} N, {} N",
            mean(&a),
            mean(&b)
        );
        assert!(pa > 0.1, "the impactor pushed into the lattice ({pa} N)");
        assert!(
            (pb / pa - 1.0).abs() < 0.01,
            "peak load {pb} N at rest, {pa} N in full"
        );
        let (ma, mb) = (mean(&a), mean(&b));
        assert!(
            (mb / ma - 1.0).abs() < 0.01,
            "mean load {mb} N at rest, {ma} N in full"
        );
    });
}

/// With grains at rest the step is still bit-identical for 1, 2 and 3
/// threads (rests and wakes included), and a state saved mid-push and put
/// back onto a new world goes on to the same bits.
#[test]
fn grains_at_rest_are_deterministic_and_resume_to_the_bit() {
    let run = |threads: usize| {
        with_threads(threads, || {
            let mut w = rest_world(1500, Some(REST));
            push_block(&mut w, 60, 800, |_| {});
            let mut s = twin::state::StateWriter::new();
            w.save_state(&mut s);
            let head = w.walls.last().unwrap().clone();
            for _ in 0..300 {
                w.step().unwrap();
            }
            (w.particles.pos.clone(), w.resting(), s.into_bytes(), head)
        })
    };
    let (a, rest_a, state, head) = run(1);
    assert!(
        rest_a > 0 && rest_a < 1500,
        "some grains at rest, some not ({rest_a})"
    );
    for threads in [2, 3] {
        let (b, _, _, _) = run(threads);
        assert!(same_bits(&a, &b), "{threads} threads differ");
    }
    // a new world, the state put back, the moving wall where it was
    goes_on_to_the_bit(REST, &state, head, &a);
}

/// A new lattice world under `rest`, `state` put back onto it and the
/// moving wall placed as `head`: 300 steps end at `end`, to the bit.
fn goes_on_to_the_bit(rest: Rest, state: &[u8], head: Wall, end: &[Vec3]) {
    let mut w = rest_world(1500, Some(rest));
    w.restore_state(&mut twin::state::StateReader::new(state))
        .unwrap();
    *w.walls.last_mut().unwrap() = head;
    for _ in 0..300 {
        w.step().unwrap();
    }
    assert!(
        same_bits(end, &w.particles.pos),
        "the restored world went another way"
    );
}

/// With grains at rest, `World::run` (the fused kick and drift) still gives
/// the same bits as `step` after `step`, rests, wakes and rebuilds included.
#[test]
fn grains_at_rest_run_is_step_by_step_to_the_bit() {
    with_threads(2, || {
        let mut a = rest_world(1500, Some(REST));
        let mut b = rest_world(1500, Some(REST));
        push_block(&mut a, 60, 10, |_| {});
        push_block(&mut b, 60, 10, |_| {});
        a.run(700, |_, _| {}).unwrap();
        for _ in 0..700 {
            b.step().unwrap();
        }
        assert!(a.resting() > 0 && a.resting() < 1500);
        assert_eq!(a.resting(), b.resting());
        for (x, y) in a.particles.pos.iter().zip(&b.particles.pos) {
            assert!(same_vec(x, y));
        }
    });
}

/// A far field (`Rest::far`) beyond the whole lattice pins no grain and
/// lets none rest (every grain is near the impactor): the push gives the
/// same bits as the full run, every grain computed. One of four grain
/// diameters from the impactor pins the lattice's far part: those grains
/// do not move while the impactor pushes, their pairs with each other are
/// not listed, the grains near the impactor are never at rest, a grain
/// flying off the lattice's far corner is not pinned (it flies on), and the
/// run is still bit-identical for 1, 2 and 3 threads and goes on to the bit
/// from a saved state.
#[test]
fn a_far_field_is_held_still_and_changes_nothing_beyond_the_bed() {
    let far = |m: Real| Rest {
        far: Some(m),
        ..REST
    };
    with_threads(2, || {
        // a far field beyond the whole lattice: every grain near the
        // impactor, computed in full, never at rest: the full run's bits
        let mut a = rest_world(1500, None);
        let mut b = rest_world(1500, Some(far(10.0)));
        let la = push_block(&mut a, 60, 600, |_| {});
        let lb = push_block(&mut b, 60, 600, |_| {});
        assert_eq!(b.pinned_count(), 0);
        assert!((0..1500).all(|k| b.near(k) && !b.at_rest(k)));
        assert!(la.iter().zip(&lb).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(same_bits(&a.particles.pos, &b.particles.pos));
    });
    let run = |threads: usize| {
        with_threads(threads, || {
            let mut w = rest_world(1500, Some(far(8.0 * R)));
            let free_pairs = rest_world(1500, Some(REST)).pair_count();
            // the top layer's first grain, at the corner far from the impactor
            let flier = w.index_of(1280).unwrap();
            let (z0, up) = (w.particles.pos[flier].z, 1e-3);
            w.particles.vel[flier] = Vec3::new(0.0, 0.0, up);
            let mut at_start: Option<Vec<Vec3>> = None;
            // every step: no grain near the impactor at rest
            let mut near_steps = 0;
            let load = push_block(&mut w, 60, 800, |w| {
                at_start.get_or_insert_with(|| w.particles.pos.clone());
                let near = (0..1500).filter(|&k| w.near(k)).count();
                near_steps += (near > 0) as usize;
                assert!(
                    (0..1500).all(|k| !(w.near(k) && w.at_rest(k))),
                    "a grain near the impactor at rest at step {}",
                    w.steps()
                );
            });
            assert!(
                near_steps >= 400,
                "grains near the impactor in {near_steps} of 800 steps"
            );
            let x0 = at_start.unwrap();
            let flown = w.particles.pos[flier].z - z0;
            let t = w.steps() as Real * w.dt();
            assert!(!w.pinned(flier), "the flier was pinned");
            assert!(
                (flown - up * t).abs() < 1e-9 * up * t,
                "the flier flew {flown} m, not {} m",
                up * t
            );
            let near: Vec<usize> = (0..1500).filter(|&k| w.near(k)).collect();
            assert!(near.len() > 50, "grains near the impactor ({})", near.len());
            assert!(
                near.iter().all(|&k| !w.at_rest(k)),
                "a grain near the impactor at rest"
            );
            let pinned: Vec<usize> = (0..1500).filter(|&k| w.pinned(k)).collect();
            assert!(
                pinned.len() > 300 && pinned.len() < 1400,
                "part of the lattice pinned ({})",
                pinned.len()
            );
            for &k in &pinned {
                assert_eq!(w.particles.vel[k], Vec3::zeros());
                assert!(
                    same_bits(&[w.particles.pos[k]], &[x0[k]]),
                    "pinned grain {k} moved"
                );
            }
            assert!(
                w.pair_count() < free_pairs,
                "pairs of pinned grains dropped ({} of {free_pairs})",
                w.pair_count()
            );
            let peak = load.iter().cloned().fold(0.0, Real::max);
            assert!(
                peak > 0.1,
                "the impactor pushed into the lattice ({peak} N)"
            );
            let mut s = twin::state::StateWriter::new();
            w.save_state(&mut s);
            // each grain's place as the state holds it: 0 near, 1 held, 2 beyond
            let places: Vec<u8> = (0..1500)
                .map(|k| match (w.near(k), w.pinned(k)) {
                    (true, _) => 0,
                    (_, true) => 1,
                    _ => 2,
                })
                .collect();
            let head = w.walls.last().unwrap().clone();
            for _ in 0..300 {
                w.step().unwrap();
            }
            (w.particles.pos.clone(), s.into_bytes(), head, places)
        })
    };
    let (a, state, head, places) = run(1);
    for threads in [2, 3] {
        let (b, _, _, _) = run(threads);
        assert!(same_bits(&a, &b), "{threads} threads differ");
    }
    goes_on_to_the_bit(far(8.0 * R), &state, head, &a);
    // a state whose place byte is none of the three is refused, naming it
    let mut held = (places.len() as u64).to_le_bytes().to_vec();
    held.extend_from_slice(&places);
    let at = state
        .windows(held.len())
        .rposition(|w| w == &held[..])
        .expect("the places in the state");
    let mut bad = state.clone();
    bad[at + 8 + 17] = 7;
    let mut w = rest_world(1500, Some(far(8.0 * R)));
    let e = w
        .restore_state(&mut twin::state::StateReader::new(&bad))
        .unwrap_err()
        .to_string();
    assert!(e.contains("grain 17's place") && e.contains("is 7"), "{e}");
}

/// A pile of 2000 grains falling into its box through a paddle turning
/// end over end at `spin` rad/s about its centre (the rim moves at 0.06
/// `spin` m/s, the centre stands still), with the Verlet skin `skin`
/// (None: the default).
fn paddle_pile(skin: Option<Real>, spin: Real) -> World {
    let (p, mut walls) = pile(2000);
    walls.push(Wall {
        velocity: Vec3::zeros(),
        angular_velocity: Vec3::new(spin, 0.0, 0.0),
        shape: Shape::Disk {
            // between two layers of the lattice
            center: Vec3::new(0.15, 0.15, 0.10775),
            normal: Vec3::z(),
            radius: 0.06,
        },
        smooth: false,
    });
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -9.81),
        skin,
        ..Default::default()
    };
    World::new(p, walls, pile_law(10.0), params).unwrap()
}

/// Every grain's position, velocity and spin, by grain id (a world stores
/// its grains in its own order).
fn state_by_id(w: &World) -> Vec<[Vec3; 3]> {
    let p = &w.particles;
    let mut state = vec![[Vec3::zeros(); 3]; p.len()];
    for (k, &id) in p.id.iter().enumerate() {
        state[id as usize] = [p.pos[k], p.vel[k], p.omega[k]];
    }
    state
}

/// How [`skin_run`] steps the paddle pile.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stepping {
    /// `step`, one at a time
    Step,
    /// `run`: fused, whole between calls
    Fused,
    /// `step_driven` (the walls where they are)
    Driven,
    /// `step_driven_ahead`, the last step `step_driven`: ahead between steps
    Ahead,
}

/// The paddle pile 400 steps, the skin times `later` if given, 600 steps
/// more: every grain's state by id and the rebuilds after step 400.
fn skin_run(later: Option<Real>, how: Stepping) -> (Vec<[Vec3; 3]>, u64) {
    with_threads(2, || {
        let mut w = paddle_pile(None, 3.0);
        let s0 = w.skin();
        let steps = |w: &mut World, n: u64, last: bool| match how {
            Stepping::Fused => w.run(n, |_, _| {}).unwrap(),
            _ => {
                for k in 0..n {
                    match how {
                        Stepping::Step => w.step(),
                        Stepping::Ahead if !(last && k + 1 == n) => w.step_driven_ahead(),
                        _ => w.step_driven(),
                    }
                    .unwrap();
                }
            }
        };
        steps(&mut w, 400, false);
        assert_eq!(w.is_whole(), how != Stepping::Ahead);
        let r400 = w.timings.rebuilds;
        if let Some(f) = later {
            w.set_skin(f * s0).unwrap();
        }
        steps(&mut w, 600, true);
        assert!(w.is_whole());
        (state_by_id(&w), w.timings.rebuilds - r400)
    })
}

/// A skin set while the grains are half a kick and a drift ahead (between
/// two `step_driven_ahead` calls, as a driver of rigid bodies steps) takes
/// the same steps to the bit as the whole-step run with the skin it had:
/// the lists are rebuilt at the positions the next force computation
/// uses, the displacement since the build counted from there, and the
/// world stays ahead (a rebuild that made it whole would kick and drift
/// it twice: with that change this test fails).
#[test]
fn a_skin_set_while_ahead_changes_no_bits() {
    let (a, n0) = skin_run(None, Stepping::Driven);
    for later in [Some(0.5), Some(2.0)] {
        let (b, n) = skin_run(later, Stepping::Ahead);
        let same = a.iter().zip(&b).all(|(x, y)| same_bits(x, y));
        assert!(
            same,
            "skin x {later:?} set ahead at step 400: not the same bits"
        );
        // the set itself rebuilds once; half the skin rebuilds more after it
        match later {
            Some(f) if f < 1.0 => assert!(n > n0 + n0 / 2, "{n} rebuilds against {n0}"),
            _ => assert!(n <= n0, "{n} rebuilds against {n0}"),
        }
    }
}

/// A wall that turns about its centre is not run into unseen: the lists
/// are rebuilt when its rim, not only its centre, has moved a skin
/// (`Shape::sweep`). The paddle's rim moves 0.03 mm a step (8 rad/s); with
/// the centre's move alone as the rule (before this test) the run with
/// half the skin found a grain 22% of its radius inside the paddle at step
/// 105 (the limit is 10%) where the default skin's run stayed under it.
/// Now half, one and twice the default skin give the same largest overlap
/// within a fifth (the runs differ in the grains' storage order, hence in
/// rounding, not in contacts).
#[test]
fn a_turning_wall_is_not_run_into_unseen() {
    let worst = |skin: Option<Real>| {
        with_threads(2, || {
            let mut w = paddle_pile(skin, 8.0);
            let s0 = w.skin();
            let (mut worst, mut touched) = (0.0 as Real, 0);
            for _ in 0..600 {
                worst = worst.max(w.step().unwrap().max_overlap_fraction);
                touched = touched.max(w.wall_loads[5].contacts);
            }
            assert!(touched >= 5, "the paddle meets grains ({touched})");
            (worst, s0)
        })
    };
    let (base, s0) = worst(None);
    for f in [0.5, 2.0] {
        let (o, _) = worst(Some(f * s0));
        assert!(
            (o / base - 1.0).abs() < 0.2,
            "skin {f} x default: largest overlap {o:.4} against {base:.4}"
        );
    }
}

/// The Verlet skin is a speed setting: the same pile with its paddle
/// (grains moving, contacts opening and closing, histories carried across
/// rebuilds, a wall turning) takes the same steps to the bit when the skin
/// is halved or doubled mid-run ([`World::set_skin`]), step by step and
/// in fused runs, with more rebuilds at the smaller skin and fewer at the
/// larger.
#[test]
fn the_skin_changes_the_rebuilds_not_the_bits() {
    let run = |later: Option<Real>, fused: bool| {
        skin_run(
            later,
            if fused {
                Stepping::Fused
            } else {
                Stepping::Step
            },
        )
    };
    let (a, n0) = run(None, false);
    for (later, fused) in [
        (Some(0.5), false),
        (Some(0.5), true),
        (Some(2.0), false),
        (None, true),
    ] {
        let (b, n) = run(later, fused);
        let same = a.iter().zip(&b).all(|(x, y)| same_bits(x, y));
        assert!(
            same,
            "skin x {later:?} from step 400, fused {fused}: not the same bits"
        );
        match later {
            Some(f) if f < 1.0 => assert!(n > n0 + n0 / 2, "{n} rebuilds against {n0}"),
            Some(_) => assert!(n < n0, "{n} rebuilds against {n0}"),
            None => assert_eq!(n, n0),
        }
    }
}
