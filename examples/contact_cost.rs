//! Cost of one contact evaluation with the bench law (a profiling aid).
use twin::dem::law::{contact, Geometry, History, Kinematics};
use twin::math::Vec3;

fn main() {
    let law = twin::bench::bench_law().prepare();
    let n = 20_000_000u64;
    let mut h = History::default();
    let t0 = std::time::Instant::now();
    let mut acc = Vec3::zeros();
    for k in 0..n {
        let s = (k % 1000) as f64 * 1e-6;
        let rij = Vec3::new(0.019 + s, 0.001, 0.0005);
        let r = rij.norm();
        let inv_r = 1.0 / r;
        let g = Geometry::pair(
            law.law.lever,
            rij * inv_r,
            r,
            inv_r,
            0.01,
            0.01,
            0.0117,
            0.0118,
        );
        let kin = Kinematics {
            v_i: Vec3::new(1e-3, s, 0.0),
            v_j: Vec3::zeros(),
            w_i: Vec3::new(0.0, 0.1, s),
            w_j: Vec3::zeros(),
        };
        let c = contact(&law, &g, &kin, &mut h, 5e-5);
        acc += c.f + c.t_i;
    }
    let dt = t0.elapsed().as_secs_f64();
    println!("{:.1} ns per contact ({acc:?})", dt / n as f64 * 1e9);
}
