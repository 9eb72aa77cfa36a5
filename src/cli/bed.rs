//! `twin bed build` and `twin bed info`.

use super::{BedBuildArgs, BedInfoArgs, BedKindArg, Failure, Outcome};
use crate::math::Real;
use crate::regolith::bed::{self, Bed, BedError, BedKind, BedPreset, BedSpec, RawBedSpec};
use std::path::{Path, PathBuf};

fn fail(e: BedError) -> Failure {
    Failure::classed(e.is_input(), e)
}

/// The spec and the bed path a scenario's `[regolith]` gives (`build`, `bed`).
fn from_scenario(path: &Path) -> Result<(RawBedSpec, Option<PathBuf>), Failure> {
    let file = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::input(anyhow::anyhow!("{file}: cannot read: {e}")))?;
    let v: toml::Value = toml::from_str(&text)
        .map_err(|e| Failure::input(anyhow::anyhow!("{file}: {}", e.to_string().trim_end())))?;
    let reg = v.get("regolith");
    let out = match reg.and_then(|r| r.get("bed")) {
        None => None,
        // relative to the scenario's directory, as `twin run` resolves it
        Some(toml::Value::String(s)) => Some(crate::lander::resolve_relative(
            path.parent().unwrap_or(Path::new(".")),
            s,
        )),
        Some(_) => {
            return Err(Failure::input(anyhow::anyhow!(
                "{file}: `regolith.bed` must be a path string"
            )))
        }
    };
    let Some(b) = reg.and_then(|r| r.get("build")) else {
        return Err(Failure::input(anyhow::anyhow!(
            "{file}: no [regolith.build] table: say what to build, e.g.\n  [regolith.build]\n  kind = \"settled\""
        )));
    };
    let raw: RawBedSpec = b.clone().try_into().map_err(|e: toml::de::Error| {
        Failure::input(anyhow::anyhow!(
            "{file}: `regolith.build`: {}",
            e.to_string().trim_end()
        ))
    })?;
    Ok((raw, out))
}

fn kind_of(k: BedKindArg) -> BedKind {
    match k {
        BedKindArg::Settled => BedKind::Settled,
        BedKindArg::Porous => BedKind::Porous,
        BedKindArg::Cohesive => BedKind::Cohesive,
    }
}

/// `beds/<kind>[-n<count>][-p<P>][-s<seed>].bed`, naming what differs from the kind's defaults.
fn default_out(spec: &BedSpec) -> PathBuf {
    let d = BedSpec::default_for(spec.kind);
    let mut name = spec.kind.name().to_string();
    if spec.kind != BedKind::Porous && spec.count != d.count {
        name += &format!("-n{}", spec.count);
    }
    if spec.kind == BedKind::Porous && spec.target_packing != d.target_packing {
        name += &format!("-p{}", spec.target_packing);
    }
    if spec.seed != d.seed {
        name += &format!("-s{}", spec.seed);
    }
    PathBuf::from("beds").join(format!("{name}.bed"))
}

/// `beds/<preset>[-n<N>][-p<P>][-s<seed>].bed` (-n when --count changes
/// the preset's count).
fn preset_out(p: BedPreset, spec: &BedSpec) -> PathBuf {
    let mut name = p.name().to_string();
    if spec.kind == BedKind::Porous {
        name += &format!("-p{}", spec.target_packing);
    } else if p.spec().count.is_some_and(|n| n != spec.count) {
        name += &format!("-n{}", spec.count);
    }
    if spec.seed != 1 {
        name += &format!("-s{}", spec.seed);
    }
    PathBuf::from("beds").join(format!("{name}.bed"))
}

pub fn build(a: BedBuildArgs) -> Outcome {
    // RUST_LOG=twin=info prints where the settling's time goes
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn"))
        .try_init()
        .ok();
    let preset = a.preset.map(BedPreset::from);
    let (mut raw, scen_out, origin) = match (&a.scenario, preset) {
        (Some(s), _) => {
            let (raw, out) = from_scenario(s)?;
            (raw, out, Some(s.display().to_string()))
        }
        (None, Some(p)) => (p.spec(), None, None),
        (None, None) => (RawBedSpec::default(), None, None),
    };
    if let Some(k) = a.kind {
        raw.kind = Some(kind_of(k));
    }
    let flags: [(&str, &str, bool); 4] = [
        ("count", "--count", a.count.is_some()),
        ("seed", "--seed", a.seed.is_some()),
        ("target_packing", "--packing", a.packing.is_some()),
        ("kind", "--kind", a.kind.is_some()),
    ];
    raw.count = a.count.or(raw.count);
    raw.seed = a.seed.or(raw.seed);
    raw.target_packing = a.packing.or(raw.target_packing);
    let spec = BedSpec::from(raw);
    if let Err(e) = spec.validate() {
        let flag = |key: &str| flags.iter().find(|f| f.0 == key && f.2).map(|f| f.1);
        return Err(Failure::input(match e {
            BedError::Spec { key, msg } => match (flag(&key), &origin) {
                (Some(f), _) => anyhow::anyhow!("{f}: {msg}"),
                (None, Some(file)) => anyhow::anyhow!("{file}: `regolith.build.{key}`: {msg}"),
                (None, None) => anyhow::anyhow!("`{key}`: {msg}"),
            },
            e => anyhow::anyhow!(e),
        }));
    }
    let out = a.out.clone().or(scen_out).unwrap_or_else(|| match preset {
        Some(p) => preset_out(p, &spec),
        None => default_out(&spec),
    });
    let existed = out.exists();
    if existed && !a.force {
        // up to date, or an error naming the file and how to rebuild
        let bed = bed::load_or_build(&out, &spec, None).map_err(fail)?;
        return report(&a, &bed, &out, None, false);
    }
    let t0 = std::time::Instant::now();
    let quiet = a.json;
    let label = format!(
        "{} bed{}",
        spec.kind.name(),
        if spec.kind == BedKind::Porous {
            format!(" at P {}", spec.target_packing)
        } else {
            format!(", {} grains", spec.count)
        }
    );
    if !a.json {
        eprintln!("building the {label} -> {}", out.display());
    }
    let last = std::cell::Cell::new(-1.0);
    let progress = |f: Real| {
        if !quiet && f >= last.get() + 0.05 {
            last.set(f);
            eprintln!(
                "  {:>3.0}%  {:>6.1} s",
                100.0 * f,
                t0.elapsed().as_secs_f64()
            );
        }
    };
    let b = bed::build(&spec, Some(&progress)).map_err(fail)?;
    let wall = t0.elapsed().as_secs_f64();
    b.save(&out).map_err(fail)?;
    report(&a, &b, &out, Some(wall), true)
}

fn report(a: &BedBuildArgs, b: &Bed, out: &Path, wall: Option<f64>, built: bool) -> Outcome {
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    let m = &b.measured;
    if a.json {
        let v = serde_json::json!({
            "bed": out.display().to_string(),
            "built": built,
            "build_wall_s": wall,
            "file_bytes": size,
            "grains": b.len(),
            "spec": b.spec,
            "measured": m,
        });
        println!("{v}");
    } else {
        if built {
            println!(
                "built {} ({} grains, {:.1} MB) in {:.1} s",
                out.display(),
                b.len(),
                size as f64 / 1e6,
                wall.unwrap_or(0.0)
            );
        } else {
            println!(
                "{} is up to date ({} grains, built by twin {}); --force rebuilds it",
                out.display(),
                b.len(),
                b.twin_version
            );
        }
        print!("{}", summary(b));
    }
    Ok(0)
}

/// What `twin bed info` and `build` print about a bed's stored measurements.
fn summary(b: &Bed) -> String {
    let m = &b.measured;
    let mut s = String::new();
    s += &format!(
        "packing fraction        {:.4} bulk, {:.4} global\n",
        m.packing, m.packing_global
    );
    s += &format!(
        "coordination number     {:.3} (bulk grains, gap < {} (r_i + r_j))\n",
        m.coordination, m.contact_tol
    );
    s += &format!("free surface            z = {:.4} m\n", m.surface_z_m);
    if let (Some(v), Some(e)) = (m.max_speed_mps, m.kinetic_energy_per_grain_j) {
        s += &format!(
            "at rest                 fastest grain {v:.2e} m/s (threshold {:e}), KE {e:.2e} J per grain, after {:.2} s simulated in {} steps\n",
            b.spec.rest_speed_mps,
            m.settle_sim_s.unwrap_or(0.0),
            m.settle_steps.unwrap_or(0)
        );
    }
    if let Some([a, u, r]) = m.settle_phases_s {
        s += &format!(
            "settling phases         {a:.2} s settling, {u:.2} s unloading, {r:.2} s relaxing (simulated)\n"
        );
    }
    if let Some(h) = &m.homogeneity {
        s += &format!(
            "homogeneity             {} cells of {} m: mean {:.4}, sd {:.4}, max deviation {:.4}\n",
            h.cells, h.cell_m, h.mean, h.sd, h.max_dev
        );
    }
    s
}

/// Ring width of `twin bed info`'s surface profile, m.
const SURFACE_RING_M: Real = 0.05;

pub fn info(a: BedInfoArgs) -> Outcome {
    let b = Bed::load(&a.bed).map_err(fail)?;
    let dz = a.layer.unwrap_or(2.0 * b.spec.r_max_m);
    if !(dz > 0.0 && dz.is_finite()) {
        return Err(Failure::input(anyhow::anyhow!(
            "--layer must be > 0 (got {dz})"
        )));
    }
    if !(a.tol >= 0.0 && a.tol.is_finite()) {
        return Err(Failure::input(anyhow::anyhow!(
            "--tol must be >= 0 (got {})",
            a.tol
        )));
    }
    let layers = b.packing_by_layer(dz);
    let hist = b.size_histogram(10);
    let z = b.coordination_number(a.tol);
    let p = b.packing_fraction();
    let hom = b.homogeneity(bed::HOMOGENEITY_CELL);
    let rings = b.surface_by_ring(SURFACE_RING_M);
    if a.json {
        let v = serde_json::json!({
            "bed": a.bed.display().to_string(),
            "grains": b.len(),
            "kind": b.spec.kind,
            "container": b.container,
            "twin_version": b.twin_version,
            "packing": p,
            "packing_global": b.packing_global(),
            "surface_z_m": b.surface_z(),
            "surface_by_ring": rings.iter().map(|(lo, hi, t)| serde_json::json!({"rho_lo_m": lo, "rho_hi_m": hi, "top_m": t})).collect::<Vec<_>>(),
            "coordination": z,
            "contact_tol": a.tol,
            "layers": layers.iter().map(|(z, p)| serde_json::json!({"z_m": z, "packing": p})).collect::<Vec<_>>(),
            "size_histogram": hist.iter().map(|(lo, hi, n)| serde_json::json!({"r_lo_m": lo, "r_hi_m": hi, "count": n})).collect::<Vec<_>>(),
            "homogeneity": hom,
            "spec": b.spec,
            "measured": b.measured,
        });
        println!("{v}");
    } else {
        println!("bed                     {}", a.bed.display());
        println!(
            "kind                    {} (seed {}), built by twin {}",
            b.spec.kind.name(),
            b.spec.seed,
            b.twin_version
        );
        println!("grains                  {}", b.len());
        println!("container               {:?}", b.container);
        println!(
            "packing fraction        {:.4} bulk (2 r_max from walls, floor and top), {:.4} global",
            p,
            b.packing_global()
        );
        println!(
            "coordination number     {z:.3} (bulk grains, gap < {} (r_i + r_j))",
            a.tol
        );
        println!("free surface            z = {:.4} m", b.surface_z());
        if !rings.is_empty() {
            let cells: Vec<String> = rings
                .iter()
                .map(|(_, _, t)| t.map_or("-".into(), |t| format!("{t:.3}")))
                .collect();
            println!(
                "surface by ring         {} m (rings of {SURFACE_RING_M} m from the axis out; mean of the {} highest grain tops)",
                cells.join(" "),
                crate::regolith::SURFACE_RING_TOPS
            );
        }
        if let (Some(v), Some(e)) = (
            b.measured.max_speed_mps,
            b.measured.kinetic_energy_per_grain_j,
        ) {
            println!("at rest (when built)    fastest grain {v:.2e} m/s, KE {e:.2e} J per grain");
        }
        println!(
            "homogeneity             {} cells of {} m: mean {:.4}, sd {:.4}, max deviation {:.4}",
            hom.cells, hom.cell_m, hom.mean, hom.sd, hom.max_dev
        );
        println!("packing by layer ({dz} m, whole cross-section):");
        for (z, p) in &layers {
            println!("  z {:>7.4} m   {:.4}  {}", z, p, bar(*p, 0.8, 40));
        }
        println!("grain radii:");
        let most = hist.iter().map(|h| h.2).max().unwrap_or(1).max(1);
        for (lo, hi, n) in &hist {
            println!(
                "  {:>6.2}-{:<6.2} mm {:>7}  {}",
                lo * 1e3,
                hi * 1e3,
                n,
                bar(*n as Real, most as Real, 40)
            );
        }
    }
    if let Some(png) = &a.plot {
        if let Some(d) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d)
                .map_err(|e| Failure::runtime(anyhow::anyhow!("{}: {e}", d.display())))?;
        }
        crate::plot::bed(&layers, &hist, &a.bed.display().to_string(), png)
            .map_err(Failure::runtime)?;
        if !a.json {
            println!("wrote {}", png.display());
        }
    }
    Ok(0)
}

fn bar(v: Real, full: Real, width: usize) -> String {
    let n = ((v / full).clamp(0.0, 1.0) * width as Real).round() as usize;
    "#".repeat(n)
}
