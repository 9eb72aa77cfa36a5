//! Where the grains at rest are during a DEM touchdown (a diagnostic for
//! `[dem.rest]`): every N steps (rounded up to whole output samples) the share of grains awake, the share of the
//! step's grain-steps let be, and where the awake grains are (distance
//! from the head's axis, height), with their speeds.
//!
//!     cargo run --release --example rest_probe -- SCENARIO STEPS EVERY [KEY=VALUE...]

use twin::math::Real;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (path, steps, every) = (&a[0], a[1].parse::<u64>()?, a[2].parse::<u64>()?);
    let s = twin::cli::scenario_with_sets(std::path::Path::new(path), &a[3..])?;
    let mut t = twin::touchdown::DemTouchdown::new(&s)?;
    // the grains are read at output samples only (between two they are
    // ahead of the world's time): EVERY rounded up to a whole number of them
    let sps = t.steps_per_sample();
    let every = every.div_ceil(sps).max(1) * sps;
    let n = t.world.particles.len();
    let mut last = t.world.rest_counts();
    for k in 1..=steps {
        t.advance()?;
        if k % every == 0 {
            let c = t.world.rest_counts();
            let gs = (c.0 - last.0).max(1) as Real;
            let p = &t.world.particles;
            let mut bins = [0usize; 6];
            let (mut vmax, mut zmin, mut zmax): (Real, Real, Real) = (0.0, 1e9, -1e9);
            let awake: Vec<usize> = (0..n).filter(|&i| !t.world.at_rest(i)).collect();
            for &i in &awake {
                let x = p.pos[i];
                let r = (x.x * x.x + x.y * x.y).sqrt();
                bins[((r / 0.1) as usize).min(5)] += 1;
                vmax = vmax.max(p.vel[i].norm());
                zmin = zmin.min(x.z);
                zmax = zmax.max(x.z);
            }
            println!(
                "t {:.4} s  awake {:6} ({:.2}%)  let be {:.1}%  at rest {:.1}%  by r/10cm {:?}  z {:.3}..{:.3}  v_max {:.2e}",
                t.world.time(),
                awake.len(),
                100.0 * awake.len() as Real / n as Real,
                100.0 * (c.2 - last.2) as Real / gs,
                100.0 * (c.1 - last.1) as Real / gs,
                bins,
                zmin,
                zmax,
                vmax
            );
            last = c;
        }
    }
    Ok(())
}
