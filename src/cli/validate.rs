use super::{Failure, LawsArgs, Outcome};
use crate::laws::lab::LabData;

pub fn laws(a: LawsArgs) -> Outcome {
    let data = match &a.data {
        Some(files) => {
            let read = |p: &std::path::PathBuf| {
                std::fs::read_to_string(p)
                    .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", p.display())))
            };
            LabData::parse(&read(&files[0])?, &read(&files[1])?).map_err(Failure::input)?
        }
        None => LabData::embedded(),
    };
    let cmp = data.comparisons();
    let fit = data.grain_size_fit();
    if a.json {
        let c: Vec<_> = cmp
            .iter()
            .map(|c| serde_json::json!({"a": c.a, "b": c.b, "subset": c.subset, "mean": c.mean, "sd": c.sd, "n": c.n}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"comparisons": c, "grain_size_fit": {"alpha": fit.best.alpha, "slope": fit.best.slope,
                "intercept": fit.best.intercept, "r2": fit.best.r2, "points": fit.n}})
        );
    } else {
        println!("Lab impacts (Ballouz et al. 2021, sec. 3.4): fractional depth difference f = |d_A - d_B| / d_B,");
        println!("mean +- population sd over the cases. KD2013 uses L = impactor diameter.\n");
        println!(
            "{:<16} {:<16} {:<12} {:>4} {:>14}",
            "A", "B", "cases", "n", "f"
        );
        for c in &cmp {
            println!(
                "{:<16} {:<16} {:<12} {:>4} {:>7.2} +- {:.2}",
                c.a, c.b, c.subset, c.n, c.mean, c.sd
            );
        }
        println!("\nPer case (depths in mm):");
        println!(
            "{:>4} {:>6} {:<10} {:<12} {:>7} {:>7} {:>7} {:>7} {:>7}",
            "case", "U m/s", "projectile", "target", "exp", "U2003", "KD2013", "PKDGRAV", "GDC-I"
        );
        for p in data.predictions() {
            let c = &p.case;
            println!(
                "{:>4} {:>6.2} {:<10} {:<12} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1}",
                c.case,
                c.speed,
                c.projectile,
                c.target,
                c.experiment * 1e3,
                p.u2003 * 1e3,
                p.kd2013 * 1e3,
                c.pkdgrav * 1e3,
                c.gdci * 1e3
            );
        }
        println!(
            "\nGrain-size law (dry sand, experiment + PKDGRAV + GDC-I, {} points): d = slope x 0.175 (r/a)^alpha (1/mu) (delta/rho)^(1/2) a^(2/3) (U^2/g)^(1/3) + intercept",
            fit.n
        );
        println!(
            "best alpha {:.2}, slope {:.3} (prefactor {:.3}), intercept {:.2e} m, R^2 {:.4}   [study: alpha 0.25 +- 0.01, slope 1.65, 0.288, R^2 0.98]",
            fit.best.alpha,
            fit.best.slope,
            fit.best.slope * crate::laws::U2003_COEFF,
            fit.best.intercept,
            fit.best.r2
        );
    }
    if let Some(p) = &a.plot {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d)
                .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
        }
        crate::plot::lab_comparison(&data.predictions(), p).map_err(Failure::runtime)?;
        if !a.json {
            println!("\nwrote {}", p.display());
        }
    }
    Ok(0)
}
