//! `cargo bench`: the impact bench (shared/bench/) on the DEM engine, short
//! form (1000 steps), with 1 and 2 threads. Prints particle-steps per second
//! and the time split; `twin bench impact` runs the full bench with the
//! physics checks against the peers.

use std::path::Path;
use twin::bench::{impact_world, run_impact};
use twin::math::Vec3;
use twin::regolith::lammps::{read_data, read_vars};

fn main() {
    let bed_path =
        std::env::var("TWIN_BENCH_BED").unwrap_or_else(|_| "../shared/bench/bed_20k.data".into());
    let bed_path = Path::new(&bed_path);
    if !bed_path.exists() {
        eprintln!(
            "impact bench: {} not found (set TWIN_BENCH_BED); nothing to measure",
            bed_path.display()
        );
        return;
    }
    let bed = read_data(bed_path).expect("bed");
    let vars = read_vars(&bed_path.with_extension("data.vars")).expect("vars");
    let c = Vec3::new(vars["xc"], vars["yc"], vars["zc"]);
    let steps = std::env::var("TWIN_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let r = pool.install(|| {
            let mut w = impact_world(bed.clone(), vars["L"], c).expect("world");
            run_impact(&mut w, steps, threads, &|_| {}).expect("run")
        });
        println!(
            "impact {} grains, {} steps, {} thread(s): {:.3e} particle-steps/s ({:.2} s; pairs {:.2} s, gather {:.2} s, walls {:.2} s, integrate {:.2} s, neighbours {:.2} s)",
            r.particles, r.steps, threads, r.particle_steps_per_s, r.wall_s, r.pairs_s, r.gather_s, r.walls_s, r.integrate_s, r.neighbours_s
        );
    }
}
