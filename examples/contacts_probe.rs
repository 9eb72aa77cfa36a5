//! How a bed's grain-grain contacts change through a DEM touchdown (a
//! diagnostic): every N steps (rounded up to whole output samples) the
//! contacts per grain (2 x contacts / grains, as `twin bench touchdown`
//! counts them), the neighbour pairs per grain, the fastest grain and
//! the time of first contact.
//!
//!     cargo run --release --example contacts_probe -- SCENARIO STEPS EVERY [KEY=VALUE...]

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (path, steps, every) = (&a[0], a[1].parse::<u64>()?, a[2].parse::<u64>()?);
    let s = twin::cli::scenario_with_sets(std::path::Path::new(path), &a[3..])?;
    let mut t = twin::touchdown::DemTouchdown::new(&s)?;
    let sps = t.steps_per_sample();
    let every = every.div_ceil(sps).max(1) * sps;
    let n = t.world.particles.len() as f64;
    let t0 = std::time::Instant::now();
    for k in 1..=steps {
        t.advance()?;
        if k % every == 0 || k == 1 {
            let p = &t.world.particles;
            let vmax = p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            println!(
                "t {:.4} s  contacts per grain {:.3}  neighbour pairs per grain {:.2}  fastest grain {:.2e} m/s  contact {}  wall {:.0} s",
                t.world.time(),
                2.0 * t.world.contact_count() as f64 / n,
                t.world.pair_count() as f64 / n,
                vmax,
                t.contact_t.map_or("not yet".into(), |c| format!("at {c:.4} s")),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
