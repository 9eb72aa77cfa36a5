//! The cohesive strength of a bed: sigma_c as the study defines it, and a
//! tensile test that measures what a sample of the bed actually holds.
//!
//! **sigma_c** (physics.md 3, after Sanchez & Scheeres 2014): the bed's
//! grain-grain cohesive strength sigma_c = P N_c f_c / (4 r^2), with P the
//! packing fraction, N_c the coordination number and f_c the cohesive
//! force of one contact. In the twin's contact law (pkdgrav's, physics.md
//! 3.1) a contact pulls with f_c = c beta^2 l_ij^2, where c is the law's
//! parameter (`grains.cohesion_pa`), beta the shape factor and l_ij = 2 R_i
//! R_j / (R_i + R_j) for touching grains: so sigma_c = c * S with S = P N_c
//! beta^2 <l_ij^2> / (4 <r>^2), measured on the bed ([`bond_stats`]): P in
//! its bulk, N_c and <l_ij^2> over the contacts (overlap > 0) of its bulk
//! grains, <r> their mean radius. A target sigma_c then needs c = sigma_c / S.
//!
//! **The tensile test** ([`tensile`]): a cube of side L cut from the bed
//! below its surface, in zero gravity; the grains whose centres lie within
//! `clamp` of the bottom and of the top are clamps (made 1e9 times heavier,
//! so they move as prescribed); after a rest with the cohesion on (the
//! contacts settle to their cohesive overlap f_c / k_n), the top clamp
//! rises (after a ramp of 20 contact times) at a speed slow enough that the
//! normal dashpot of a grain on a clamp grain carries 2% of a bond's
//! strength (`pull = 0.02 f_c / C_n`, C_n of m_ij = 2 m), until the sample
//! has parted or the clamp has risen 20 times the column's bond stretch.
//! The tension is the force of the sample on the top clamp; its peak over
//! L^2 is the sample's tensile strength sigma_t. Rumpf's relation for
//! isotropic bonds gives sigma_t = P N_c f_c / (pi (2r)^2) = sigma_c / pi,
//! exact for a simple cubic lattice (tests); friction and rolling
//! resistance at oblique bonds can add to it. The test reports what it
//! measures, not what the relation says.

use crate::dem::{ContactLaw, DemError, GrainParams, Particles, World, WorldParams};
use crate::math::{Real, Vec3};

/// What the bonds of a bed give: the terms of sigma_c = P N_c f_c / (4 r^2).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BondStats {
    /// bulk grains counted
    pub grains: usize,
    /// packing fraction of the bulk
    pub packing: Real,
    /// contacts (overlap > 0) per bulk grain
    pub coordination: Real,
    /// mean of l_ij^2 over those contacts, m^2
    pub mean_arm2_m2: Real,
    /// mean radius of the bulk grains, m
    pub mean_radius_m: Real,
    /// neighbours per bulk grain closer than (1 + tol)(R_i + R_j), for the
    /// tolerances of [`GAP_TOLERANCES`]: how many more grains nearly touch
    pub coordination_within: Vec<(Real, Real)>,
}

/// The gap tolerances of [`BondStats::coordination_within`], fractions of
/// R_i + R_j.
pub const GAP_TOLERANCES: [Real; 4] = [1e-8, 1e-6, 1e-4, 1e-2];

impl BondStats {
    /// sigma_c per unit of the law's cohesion parameter c, for shape
    /// factor `beta`: S = P N_c beta^2 <l_ij^2> / (4 <r>^2).
    pub fn sigma_c_per_pa(&self, beta: Real) -> Real {
        self.packing * self.coordination * beta * beta * self.mean_arm2_m2
            / (4.0 * self.mean_radius_m * self.mean_radius_m)
    }
}

/// Bond statistics of the grains for which `bulk` holds (their contacts
/// with any grain count), with the bulk's packing fraction `packing`
/// measured by the caller.
pub fn bond_stats(
    pos: &[Vec3],
    radius: &[Real],
    bulk: impl Fn(Vec3) -> bool,
    packing: Real,
) -> BondStats {
    let r_max = radius.iter().copied().fold(0.0, Real::max);
    // every pair within the largest tolerance lies in the 27 cells around
    let cell = 2.0 * r_max * (1.0 + GAP_TOLERANCES[GAP_TOLERANCES.len() - 1]);
    let key = |p: Vec3| {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    };
    let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> = Default::default();
    for (i, p) in pos.iter().enumerate() {
        grid.entry(key(*p)).or_default().push(i);
    }
    let (mut grains, mut contacts, mut arm2, mut rsum) = (0usize, 0usize, 0.0, 0.0);
    let mut near = [0usize; GAP_TOLERANCES.len()];
    for (i, p) in pos.iter().enumerate() {
        if !bulk(*p) {
            continue;
        }
        grains += 1;
        rsum += radius[i];
        let (cx, cy, cz) = key(*p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = grid.get(&(cx + dx, cy + dy, cz + dz)) else {
                        continue;
                    };
                    for &j in list {
                        if j == i {
                            continue;
                        }
                        let (ri, rj) = (radius[i], radius[j]);
                        let dist = (pos[j] - p).norm();
                        for (k, tol) in GAP_TOLERANCES.iter().enumerate() {
                            if dist < (ri + rj) * (1.0 + tol) {
                                near[k] += 1;
                            }
                        }
                        if dist < ri + rj {
                            contacts += 1;
                            let l = 2.0 * ri * rj / (ri + rj);
                            arm2 += l * l;
                        }
                    }
                }
            }
        }
    }
    BondStats {
        grains,
        packing,
        coordination: contacts as Real / grains.max(1) as Real,
        mean_arm2_m2: arm2 / contacts.max(1) as Real,
        mean_radius_m: rsum / grains.max(1) as Real,
        coordination_within: GAP_TOLERANCES
            .iter()
            .zip(near)
            .map(|(t, c)| (*t, c as Real / grains.max(1) as Real))
            .collect(),
    }
}

/// Settings of the tensile test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensileSetup {
    /// the grains, cohesion included (c = `cohesion_pa` > 0)
    pub grains: GrainParams,
    /// grain density, kg/m^3
    pub density_kgm3: Real,
    /// clamp thickness: grains whose centres are this close to the lowest
    /// (highest) centre are the bottom (top) clamp, m
    pub clamp_m: Real,
    /// the pull speed as a fraction of f_c / C_n (a bond's strength over
    /// the normal dashpot of a mean pair)
    pub quasi_static: Real,
    /// rest before the pull, in contact times
    pub rest_contact_times: Real,
    /// steps per collision of the time step
    pub steps_per_collision: Real,
}

impl TensileSetup {
    /// The defaults for `grains` of `density` with clamps `clamp_m` thick:
    /// pull at 2% of f_c / C_n after a rest of 40 contact times.
    pub fn new(grains: GrainParams, density_kgm3: Real, clamp_m: Real) -> Self {
        TensileSetup {
            grains,
            density_kgm3,
            clamp_m,
            quasi_static: 0.02,
            rest_contact_times: 40.0,
            steps_per_collision: 20.0,
        }
    }
}

/// What the tensile test measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Tensile {
    /// grains in the sample, clamps included
    pub grains: usize,
    /// the sample's cross-section, m^2
    pub area_m2: Real,
    /// the largest tension, N
    pub peak_force_n: Real,
    /// peak tension over the area, Pa
    pub strength_pa: Real,
    /// the top clamp's rise at the peak, m
    pub peak_at_m: Real,
    /// the pull speed, m/s
    pub pull_mps: Real,
    /// f_c of a pair of mean grains, N
    pub bond_n: Real,
    /// contacts (overlap > 0) between the top clamp and the rest of the
    /// sample as cut: the bonds the first pull meets
    pub clamp_bonds: usize,
    /// contacts (overlap > 0) per grain of the sample as cut
    pub sample_coordination: Real,
    /// the sample parted: the tension fell below 5% of its peak
    pub parted: bool,
    pub dt_s: Real,
    pub steps: u64,
    pub wall_s: Real,
    /// (rise of the top clamp m, tension N), a point per 1% of the run
    pub trace: Vec<(Real, Real)>,
}

/// The grains of `pos`/`radius` whose centres lie in the axis-aligned cube
/// of side `side` centred at `centre`.
pub fn cut_cube(pos: &[Vec3], radius: &[Real], centre: Vec3, side: Real) -> (Vec<Vec3>, Vec<Real>) {
    let h = 0.5 * side;
    pos.iter()
        .zip(radius)
        .filter(|(p, _)| (0..3).all(|k| (p[k] - centre[k]).abs() <= h))
        .map(|(p, r)| (*p, *r))
        .unzip()
}

/// Pull the sample (`pos`, `radius`, cross-section `area`) apart along z;
/// `progress` gets the fraction done now and then.
pub fn tensile(
    pos: &[Vec3],
    radius: &[Real],
    area_m2: Real,
    setup: &TensileSetup,
    progress: &mut dyn FnMut(Real),
) -> Result<Tensile, DemError> {
    let t0 = std::time::Instant::now();
    let g = setup.grains;
    if !(g.cohesion_pa > 0.0 && g.beta > 0.0) {
        return Err(DemError::Setup(
            "the tensile test needs cohesion: grains.cohesion_pa > 0 and beta > 0".into(),
        ));
    }
    if pos.len() < 8 {
        return Err(DemError::Setup(format!(
            "the sample has {} grains: too few for a tensile test",
            pos.len()
        )));
    }
    let z_lo = pos.iter().map(|p| p.z).fold(Real::INFINITY, Real::min);
    let z_hi = pos.iter().map(|p| p.z).fold(Real::NEG_INFINITY, Real::max);
    const HEAVY: Real = 1e9;
    let mut p = Particles::with_capacity(pos.len());
    let mut top_by_id = vec![false; pos.len()];
    for (i, (x, r)) in pos.iter().zip(radius).enumerate() {
        let k = p.push_sphere(*x, *r, setup.density_kgm3);
        let (bottom, top) = (x.z <= z_lo + setup.clamp_m, x.z >= z_hi - setup.clamp_m);
        if bottom || top {
            p.mass[k] *= HEAVY;
            p.inv_mass[k] /= HEAVY;
            p.inertia[k] *= HEAVY;
            p.inv_inertia[k] /= HEAVY;
        }
        top_by_id[i] = top;
    }
    let (mut clamp_bonds, mut touching) = (0usize, 0usize);
    for i in 0..pos.len() {
        for j in 0..pos.len() {
            if i != j && (pos[i] - pos[j]).norm() < radius[i] + radius[j] {
                touching += 1;
                if top_by_id[i] && !top_by_id[j] {
                    clamp_bonds += 1;
                }
            }
        }
    }
    let law = ContactLaw::pkdgrav(&g);
    let mut w = World::new(
        p,
        vec![],
        law,
        WorldParams {
            gravity: Vec3::zeros(),
            dt: None,
            steps_per_collision: setup.steps_per_collision,
            skin: None,
            max_overlap_fraction: 0.5,
            rest: None,
        },
    )?;
    let top: Vec<usize> = (0..w.particles.len())
        .filter(|&i| top_by_id[w.particles.id[i] as usize])
        .collect();
    // a mean pair: its bond and its normal dashpot
    let n = radius.len() as Real;
    let r_mean = radius.iter().sum::<Real>() / n;
    let m_mean = setup.density_kgm3 * 4.0 / 3.0 * std::f64::consts::PI * r_mean.powi(3);
    let bond_n = g.cohesion_pa * g.beta * g.beta * r_mean * r_mean;
    let b = std::f64::consts::PI / g.eps_n.ln();
    // a grain against a (heavy) clamp grain: m_ij = 2 m, the largest dashpot
    let c_n = (2.0 * m_mean * 2.0 * g.k_n / (1.0 + b * b)).sqrt();
    let pull = setup.quasi_static * bond_n / c_n;
    let t_c = std::f64::consts::PI * (m_mean / (2.0 * g.k_n) * (1.0 + 1.0 / (b * b))).sqrt();
    let dt = w.dt();
    let rest_steps = (setup.rest_contact_times * t_c / dt).ceil() as u64;
    // a bond parts after f_c / k_n of stretch; the column has about
    // `layers` bonds in series: pull to 20 times the column's stretch
    let layers = ((z_hi - z_lo) / (2.0 * r_mean)).max(1.0);
    let travel = 20.0 * layers * bond_n / g.k_n;
    let pull_steps = (travel / pull / dt).ceil() as u64;
    let tension =
        |w: &World| -> Real { -top.iter().map(|&i| w.particles.force[i].z).sum::<Real>() };
    for s in 0..rest_steps {
        w.step()?;
        if s % 1000 == 0 {
            progress(0.5 * s as Real / (rest_steps + pull_steps) as Real);
        }
    }
    for &i in &top {
        w.particles.omega[i] = Vec3::zeros();
    }
    // the pull starts smoothly: the clamp's speed ramps up over 20 contact times
    let ramp = ((20.0 * t_c / dt).ceil() as u64).max(1);
    let set_speed = |w: &mut World, s: u64| {
        let v = pull * (s as Real / ramp as Real).min(1.0);
        for &i in &top {
            w.particles.vel[i] = Vec3::new(0.0, 0.0, v);
        }
    };
    set_speed(&mut w, 0);
    let z_top0: Real = top.iter().map(|&i| w.particles.pos[i].z).sum::<Real>() / top.len() as Real;
    let rise = |w: &World| -> Real {
        top.iter().map(|&i| w.particles.pos[i].z).sum::<Real>() / top.len() as Real - z_top0
    };
    let (mut peak, mut peak_at) = (0.0, 0.0);
    let mut trace = vec![(0.0, tension(&w))];
    let every = (pull_steps / 100).max(1);
    let mut parted = false;
    let mut steps = rest_steps;
    for s in 1..=pull_steps {
        if s <= ramp {
            set_speed(&mut w, s);
        }
        w.step()?;
        steps += 1;
        let f = tension(&w);
        if f > peak {
            peak = f;
            peak_at = rise(&w);
        }
        if s % every == 0 {
            trace.push((rise(&w), f));
            progress((rest_steps + s) as Real / (rest_steps + pull_steps) as Real);
        }
        // parted: well past the peak, the tension gone
        if peak > 0.0 && f < 0.05 * peak && rise(&w) > 2.0 * peak_at && s > pull_steps / 10 {
            parted = true;
            trace.push((rise(&w), f));
            break;
        }
    }
    Ok(Tensile {
        grains: pos.len(),
        area_m2,
        peak_force_n: peak,
        strength_pa: peak / area_m2,
        peak_at_m: peak_at,
        pull_mps: pull,
        bond_n,
        clamp_bonds,
        sample_coordination: touching as Real / pos.len() as Real,
        parted,
        dt_s: dt,
        steps,
        wall_s: t0.elapsed().as_secs_f64(),
        trace,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grains(c: Real) -> GrainParams {
        GrainParams {
            k_n: 1e6,
            eps_n: 0.55,
            eps_t: 0.55,
            mu_s: 1.0,
            mu_r: 1.05,
            mu_t: 1.3,
            beta: 0.5,
            cohesion_pa: c,
        }
    }

    /// A simple cubic lattice of touching spheres (each bond at its
    /// cohesive overlap f_c / k_n), `n` x `n` columns of `nz` grains.
    fn lattice(n: usize, nz: usize, r: Real, g: &GrainParams) -> (Vec<Vec3>, Vec<Real>) {
        let d0 = g.cohesion_pa * g.beta * g.beta * r * r / g.k_n;
        let a = 2.0 * r - d0;
        let mut pos = vec![];
        for i in 0..n {
            for j in 0..n {
                for k in 0..nz {
                    pos.push(Vec3::new(i as Real * a, j as Real * a, k as Real * a));
                }
            }
        }
        let rad = vec![r; pos.len()];
        (pos, rad)
    }

    /// Closed forms on a simple cubic lattice: interior grains have N_c 6
    /// and P pi/6, so S = (pi/6) 6 beta^2 / 4; the tensile strength is one
    /// bond per column, sigma_t = f_c / (2r)^2 = sigma_c / pi (Rumpf exact).
    #[test]
    fn a_cubic_lattice_holds_one_bond_per_column() {
        let r = 0.005;
        let g = grains(200.0);
        let (pos, rad) = lattice(5, 8, r, &g);
        let a = 2.0 * r;
        let inner = |p: Vec3| {
            (p.x > 0.5 * a && p.x < 3.5 * a)
                && (p.y > 0.5 * a && p.y < 3.5 * a)
                && (p.z > 0.5 * a && p.z < 6.5 * a)
        };
        let s = bond_stats(&pos, &rad, inner, std::f64::consts::PI / 6.0);
        assert_eq!(s.grains, 3 * 3 * 6);
        assert!((s.coordination - 6.0).abs() < 1e-12, "{s:?}");
        assert!((s.mean_arm2_m2 - r * r).abs() < 1e-15, "{s:?}");
        let want = std::f64::consts::PI / 6.0 * 6.0 * 0.25 / 4.0;
        assert!((s.sigma_c_per_pa(0.5) - want).abs() < 1e-12);
        let setup = TensileSetup::new(g, 2500.0, 0.5 * r);
        let t = tensile(&pos, &rad, 25.0 * a * a, &setup, &mut |_| {}).unwrap();
        let f_c = 200.0 * 0.25 * r * r;
        let sigma_t = f_c / (a * a);
        assert!(t.parted, "{t:?}");
        // one bond per column between the top layer (the clamp) and the next
        assert_eq!(t.clamp_bonds, 25);
        // 200 grains: 4x5x8 + 5x4x8 + 5x5x7 = 495 bonds, each counted from both ends
        assert!((t.sample_coordination - 2.0 * 495.0 / 200.0).abs() < 1e-12);
        // the dashpots carry 2% of a bond at the pull speed
        let err = t.strength_pa / sigma_t - 1.0;
        eprintln!(
            "lattice: sigma_t {:.3} Pa vs f_c/(2r)^2 {sigma_t:.3} Pa ({err:+.4}), {} steps, peak at {:.2e} m",
            t.strength_pa, t.steps, t.peak_at_m
        );
        assert!(
            err.abs() < 0.025,
            "sigma_t {} vs {sigma_t} Pa ({err:+.3})",
            t.strength_pa
        );
        let sigma_c = s.sigma_c_per_pa(0.5) * 200.0;
        assert!((t.strength_pa * std::f64::consts::PI / sigma_c - 1.0).abs() < 0.025);
    }

    /// The strength follows the law's parameter: twice c, twice sigma_t.
    #[test]
    fn strength_scales_with_the_cohesion_parameter() {
        let r = 0.005;
        let mut out = vec![];
        for c in [100.0, 200.0] {
            let g = grains(c);
            let (pos, rad) = lattice(3, 5, r, &g);
            let setup = TensileSetup::new(g, 2500.0, 0.5 * r);
            let a = 2.0 * r;
            out.push(
                tensile(&pos, &rad, 9.0 * a * a, &setup, &mut |_| {})
                    .unwrap()
                    .strength_pa,
            );
        }
        assert!((out[1] / out[0] - 2.0).abs() < 0.04, "{out:?}");
    }

    #[test]
    fn no_cohesion_no_test() {
        let g = grains(0.0);
        let (pos, rad) = lattice(3, 3, 0.005, &g);
        let setup = TensileSetup::new(g, 2500.0, 0.0025);
        assert!(tensile(&pos, &rad, 1.0, &setup, &mut |_| {}).is_err());
    }
}
