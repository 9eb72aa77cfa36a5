//! Bed builders and bed files: the porous growth hits its target and is
//! homogeneous, a small settled bed is at rest with a sensible packing,
//! files round-trip exactly and are cached by spec, the coordination number
//! of a known lattice, errors name the file and line.

use std::cell::Cell;
use twin::dem::{ContactLaw, World, WorldParams};
use twin::math::{Real, Vec3};
use twin::regolith::bed::{
    self, Bed, BedError, BedKind, BedPreset, BedSpec, Container, Deposit, Measured, Vessel,
};

fn small_porous(p: Real, seed: u64) -> BedSpec {
    BedSpec {
        seed,
        target_packing: p,
        box_m: [0.3, 0.3, 0.2],
        ..BedSpec::default_for(BedKind::Porous)
    }
}

fn small_settled() -> BedSpec {
    BedSpec {
        count: 800,
        radius_m: 0.08,
        height_m: 0.3,
        ..BedSpec::default_for(BedKind::Settled)
    }
}

/// The bulk (2 r_max from every wall) must sit near the target, so the
/// walls are neither much denser nor looser than the rest: within 0.01 at
/// P 0.30 and 0.015 at 0.15, where in a box 15 grains across the wall bands
/// hold a third of the grains and the empirical wall correction of the
/// growth leaves the bulk 0.005-0.010 dense (0.006 in the default box); the global P
/// overshoots the target by less than one grain; the 5 cm cells scatter by
/// less than 0.03 (sd; one grain is 0.034 of a cell, see regolith::growth)
/// at P 0.30 (0.024-0.027 measured); at 0.15 the sd is 0.028-0.030, so
/// there the bound is 0.033 (the sd over 144 cells is itself uncertain by 0.002).
#[test]
fn porous_growth_hits_the_target_and_is_homogeneous() {
    for (p, seed, tol, sd) in [(0.15, 1, 0.015, 0.033), (0.30, 2, 0.01, 0.03)] {
        let spec = small_porous(p, seed);
        let b = bed::build(&spec, None).unwrap();
        let vol = 0.3 * 0.3 * 0.2;
        let grain = 4.0 / 3.0 * std::f64::consts::PI * 0.01f64.powi(3);
        let g = b.packing_global();
        assert!(g >= p && g < p + grain / vol, "P {p}: global {g}");
        let bulk = b.packing_fraction();
        assert!((bulk - p).abs() < tol, "P {p}: bulk {bulk}");
        let h = b.measured.homogeneity.clone().unwrap();
        assert_eq!(h.cells, 6 * 6 * 4);
        assert!((h.mean - g).abs() < 0.002, "{h:?} vs {g}");
        assert!(h.sd < sd, "P {p}: {h:?}");
        // no two grains overlap, all inside the box
        for i in 0..b.len() {
            let (x, r) = (b.pos[i], b.radius[i]);
            assert!(x.x.abs() <= 0.15 - r && x.y.abs() <= 0.15 - r);
            assert!(x.z >= r && x.z <= 0.2 - r);
        }
        assert!(b.coordination_number(1e-9) > 1.0);
    }
}

#[test]
fn porous_growth_is_deterministic() {
    let a = bed::build(&small_porous(0.2, 5), None).unwrap();
    let b = bed::build(&small_porous(0.2, 5), None).unwrap();
    let c = bed::build(&small_porous(0.2, 6), None).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.pos, c.pos);
}

/// Settled under 2 m/s^2, unloaded to 7e-5: every grain slower than 1e-4
/// m/s at the end, and the saved positions (velocities zero) stay put in a
/// fresh world at the target gravity. Bulk packing between random loose
/// (~0.55, frictional spheres) and random close packing (~0.64, more for
/// this size spread, less in a narrow cylinder): the study's bed is 0.61.
#[test]
fn small_settled_bed_is_at_rest_with_a_sensible_packing() {
    let spec = small_settled();
    let calls = Cell::new(0usize);
    let last = Cell::new(0.0);
    let progress = |f: Real| {
        assert!(
            f >= last.get() - 1e-12 && f <= 1.0,
            "progress {f} after {}",
            last.get()
        );
        last.set(f);
        calls.set(calls.get() + 1);
    };
    let b = bed::build(&spec, Some(&progress)).unwrap();
    assert!(calls.get() > 3 && last.get() == 1.0);
    let m = &b.measured;
    assert!(m.max_speed_mps.unwrap() < spec.rest_speed_mps, "{m:?}");
    let p = b.packing_fraction();
    assert!((0.55..=0.64).contains(&p), "bulk packing {p}");
    let z = b.coordination_number(0.01);
    assert!((3.0..=7.0).contains(&z), "coordination {z}");
    assert_eq!(b.len(), 800);
    // everything inside the cylinder, above the floor, below the surface band
    for (x, r) in b.pos.iter().zip(&b.radius) {
        assert!(x.x.hypot(x.y) <= 0.08 - r + 1e-3 * r && x.z >= r * (1.0 - 1e-3));
    }
    // the bed as saved stays at rest
    let law = ContactLaw::pkdgrav(&spec.settle.law);
    let params = WorldParams {
        gravity: Vec3::new(0.0, 0.0, -spec.gravity_mps2),
        steps_per_collision: spec.settle.steps_per_collision,
        ..WorldParams::default()
    };
    let mut w = World::new(b.particles(), b.walls(), law, params).unwrap();
    for _ in 0..1000 {
        w.step().unwrap();
    }
    let vmax = w
        .particles
        .vel
        .iter()
        .map(|v| v.norm())
        .fold(0.0, Real::max);
    assert!(
        vmax < spec.rest_speed_mps,
        "fresh world: fastest grain {vmax}"
    );
}

#[test]
fn save_load_round_trip_is_exact_and_the_bytes_are_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_porous(0.2, 3);
    let b = bed::build(&spec, None).unwrap();
    let f = dir.path().join("a.bed");
    b.save(&f).unwrap();
    let c = Bed::load(&f).unwrap();
    assert_eq!(c, b);
    assert_eq!(c.spec, spec);
    let g = dir.path().join("b.bed");
    bed::build(&spec, None).unwrap().save(&g).unwrap();
    assert_eq!(std::fs::read(&f).unwrap(), std::fs::read(&g).unwrap());
    // LIGGGHTS 3.8 needs every header line under 256 characters
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.lines().all(|l| l.len() < 256));
    assert!(text.lines().next().unwrap().starts_with(bed::TITLE_MAGIC));
    // particles carry the spec's density
    let p = c.particles();
    let m = 2800.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.01f64.powi(3);
    assert!((p.mass[0] - m).abs() < 1e-15);
    assert_eq!(c.walls().len(), 5);
}

#[test]
fn load_or_build_caches_by_spec() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("beds").join("p.bed");
    let spec = small_porous(0.2, 4);
    let calls = Cell::new(0usize);
    let progress = |_: Real| calls.set(calls.get() + 1);
    let a = bed::load_or_build(&f, &spec, Some(&progress)).unwrap();
    assert!(calls.get() > 0 && f.exists());
    calls.set(0);
    let b = bed::load_or_build(&f, &spec, Some(&progress)).unwrap();
    assert_eq!(calls.get(), 0, "the second call rebuilt the bed");
    assert_eq!(a, b);
    let other = BedSpec { seed: 9, ..spec };
    let e = bed::load_or_build(&f, &other, Some(&progress)).unwrap_err();
    assert!(matches!(e, BedError::Stale { .. }) && e.is_input());
    let s = e.to_string();
    assert!(
        s.contains(&f.display().to_string())
            && s.contains("seed 4 -> 9")
            && s.contains("twin bed build"),
        "{s}"
    );
    assert_eq!(calls.get(), 0);
    // no temporary file left beside it
    let names: Vec<_> = std::fs::read_dir(f.parent().unwrap()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

fn lattice_bed(n: usize, r: Real, spacing: Real) -> Bed {
    let l = n as Real * spacing;
    let mut pos = vec![];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                pos.push(Vec3::new(
                    -0.5 * l + (i as Real + 0.5) * spacing,
                    -0.5 * l + (j as Real + 0.5) * spacing,
                    (k as Real + 0.5) * spacing,
                ));
            }
        }
    }
    let spec = BedSpec {
        r_min_m: r,
        r_max_m: r,
        box_m: [l, l, l],
        ..BedSpec::default_for(BedKind::Porous)
    };
    bed_of(spec, pos, r)
}

/// A bed of equal grains of radius `r` at `pos` in the spec's container.
fn bed_of(spec: BedSpec, pos: Vec<Vec3>, r: Real) -> Bed {
    Bed {
        container: spec.container(),
        radius: vec![r; pos.len()],
        pos,
        spec,
        measured: Measured::default(),
        twin_version: "test".into(),
    }
}

/// Simple cubic, touching: 6 neighbours in the bulk, P = pi / 6 there.
#[test]
fn coordination_and_packing_of_a_simple_cubic_lattice() {
    let b = lattice_bed(12, 0.01, 0.02);
    assert_eq!(b.coordination_number(1e-9), 6.0);
    let p = b.packing_fraction();
    // point sampling of a lattice partly commensurate with the grid: 2%
    assert!((p - std::f64::consts::PI / 6.0).abs() < 0.01, "{p}");
    // exact per layer: every layer of one lattice spacing holds pi/6
    for (_, q) in b.packing_by_layer(0.02) {
        assert!((q - std::f64::consts::PI / 6.0).abs() < 1e-12, "{q}");
    }
    // 1% apart: no contacts at tol 0.001, all six at tol 0.02
    let c = lattice_bed(12, 0.01, 0.0202);
    assert_eq!(c.coordination_number(1e-3), 0.0);
    assert_eq!(c.coordination_number(0.02), 6.0);
    let h = c.size_histogram(4);
    assert_eq!(h[0].2, 12 * 12 * 12);
}

#[test]
fn spec_defaults_by_kind_and_unknown_keys() {
    let v: toml::Value = toml::from_str("kind = \"settled\"").unwrap();
    assert_eq!(
        BedSpec::from_toml(v).unwrap(),
        BedSpec::default_for(BedKind::Settled)
    );
    let v: toml::Value = toml::from_str("kind = \"porous\"\ntarget_packing = 0.2").unwrap();
    let s = BedSpec::from_toml(v).unwrap();
    assert_eq!(s.target_packing, 0.2);
    assert_eq!(
        s.container(),
        Container::Box {
            lx: 0.6,
            ly: 0.6,
            lz: 0.4
        }
    );
    let v: toml::Value = toml::from_str("kind = \"cohesive\"\n[settle]\neps_n = 0.3").unwrap();
    let s = BedSpec::from_toml(v).unwrap();
    assert_eq!((s.settle.law.mu_s, s.settle.law.eps_n), (0.0, 0.3));
    let v: toml::Value = toml::from_str("kind = \"settled\"\ncuont = 3").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("cuont"), "{e}");
    let v: toml::Value = toml::from_str("kind = \"porous\"\ntarget_packing = 0.6").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("`target_packing`"), "{e}");
    // the JSON a file stores reads back to the same spec
    for k in [BedKind::Settled, BedKind::Porous, BedKind::Cohesive] {
        let s = BedSpec::default_for(k);
        let back: BedSpec = serde_json::from_str(&s.to_json()).unwrap();
        assert_eq!(back, s);
    }
}

#[test]
fn bad_bed_files_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("a.bed");
    bed::build(&small_porous(0.15, 1), None)
        .unwrap()
        .save(&f)
        .unwrap();
    let good = std::fs::read_to_string(&f).unwrap();
    let name = f.display().to_string();
    let check = |text: String, line: usize, what: &str| {
        std::fs::write(&f, text).unwrap();
        let e = Bed::load(&f).unwrap_err();
        let s = e.to_string();
        assert!(e.is_input(), "{s}");
        assert!(s.starts_with(&format!("{name} line {line}: ")), "{s}");
        assert!(s.contains(what), "{s}");
    };
    check(
        good.replacen("twin bed v1", "LAMMPS data", 1),
        1,
        "not a twin bed file",
    );
    let spec_line = good
        .lines()
        .position(|l| l.starts_with("# twin-bed-spec"))
        .unwrap()
        + 1;
    check(
        good.replacen("{\"kind\":\"porous\"", "{\"kind\":\"fluffy\"", 1),
        spec_line,
        "bad bed spec JSON",
    );
    let lines: Vec<&str> = good.lines().collect();
    let row = lines.iter().position(|l| l.starts_with("3 1 ")).unwrap();
    let mut bad: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    bad[row] = bad[row].replacen("3 1 0.02", "3 1 0.05", 1);
    check(bad.join("\n"), row + 1, "outside the spec's");
    let mut bad: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let w: Vec<&str> = lines[row].split(' ').collect();
    bad[row] = format!("{} {} {} {} x {} {}", w[0], w[1], w[2], w[3], w[5], w[6]);
    check(bad.join("\n"), row + 1, "bad x");
    let e = Bed::load(&dir.path().join("missing.bed")).unwrap_err();
    assert!(e.is_input() && e.to_string().contains("missing.bed"));
}

/// A small cohesive bed dropped into a bowl (the study-cohesive preset's
/// protocol, frictionless settling capped at 2 s, at a 210th of its
/// size): at rest, every grain inside the bowl, between the geometric
/// drop's ~0.58 and random close packing (0.64; the bulk here is only a few
/// grains deep, so the bound is wide), and its layers measured against the
/// bowl's own cross-section.
#[test]
fn small_bed_dropped_into_a_bowl_is_at_rest_and_dense() {
    let spec = BedSpec {
        count: 1000,
        vessel: Some(Vessel::Bowl),
        radius_m: 0.10,
        height_m: 0.14,
        r_min_m: 0.004,
        r_max_m: 0.006,
        deposit: Some(Deposit::Drop),
        settle_max_s: Some(2.0),
        settle: bed::SettleLaw {
            steps_per_collision: 10.0,
            ..BedSpec::default_for(BedKind::Cohesive).settle
        },
        ..BedSpec::default_for(BedKind::Cohesive)
    };
    let b = bed::build(&spec, None).unwrap();
    assert_eq!(
        b.container,
        Container::Bowl {
            radius: 0.10,
            height: 0.14
        }
    );
    let m = &b.measured;
    assert!(m.max_speed_mps.unwrap() < spec.rest_speed_mps, "{m:?}");
    for (x, r) in b.pos.iter().zip(&b.radius) {
        assert!(x.z < 0.10, "a grain above the rim at {}", x.z);
        let out = (x - Vec3::new(0.0, 0.0, 0.10)).norm() + r - 0.10;
        assert!(out < 1e-3 * r, "a grain {out} m outside the bowl");
    }
    let p = b.packing_fraction();
    assert!((0.58..=0.66).contains(&p), "bulk packing {p}");
    // layers over the bowl's section: the full ones near the bulk's
    let layers = b.packing_by_layer(0.01);
    let mid = layers[layers.len() / 3].1;
    assert!((mid - p).abs() < 0.08, "layer {mid} vs bulk {p}");
    // the settling stopped at its cap (checked every 5 ms), the
    // deposition left no overlap
    let [a, _, _] = m.settle_phases_s.unwrap();
    assert!(a <= 2.0 + 0.006, "settled for {a} s");
    assert!(m.deposit_max_overlap.unwrap() <= 1e-6, "{m:?}");
}

/// A bowl's volume and section in closed form: the cap pi z^2 (3R - z) / 3,
/// the hemisphere 2/3 pi R^3 at the rim, the rim's disk above.
#[test]
fn bowl_volume_and_section() {
    use std::f64::consts::PI;
    let r = 0.45;
    let c = Container::Bowl {
        radius: r,
        height: 0.55,
    };
    // a collar above the rim: a cylinder's volume on top
    assert!((c.volume_below(0.55) - 2.0 / 3.0 * PI * r.powi(3) - 0.1 * PI * r * r).abs() < 1e-15);
    assert!((c.volume_below(r) - 2.0 / 3.0 * PI * r.powi(3)).abs() < 1e-15);
    assert!((c.area_at(r) - PI * r * r).abs() < 1e-15);
    assert!((c.area_at(2.0 * r) - PI * r * r).abs() < 1e-15);
    assert!(c.area_at(0.0).abs() < 1e-15);
    // d V / d z = section
    let z = 0.2;
    let dv = (c.volume_below(z + 1e-6) - c.volume_below(z - 1e-6)) / 2e-6;
    assert!((dv - c.area_at(z)).abs() < 1e-6, "{dv} vs {}", c.area_at(z));
}

/// The new keys: a bowl needs the drop, they are refused on porous beds,
/// default specs store neither (so every bed built before them still
/// matches its spec), the presets validate and round-trip.
#[test]
fn container_and_deposit_keys() {
    let v: toml::Value = toml::from_str("kind = \"cohesive\"\ncontainer = \"bowl\"").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("`container`") && e.contains("drop"), "{e}");
    let v: toml::Value = toml::from_str("kind = \"porous\"\ndeposit = \"drop\"").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("`deposit`"), "{e}");
    let v: toml::Value = toml::from_str(
        "kind = \"cohesive\"\ncontainer = \"bowl\"\ndeposit = \"drop\"\nradius_m = 0.3\nheight_m = 0.2",
    )
    .unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("`height_m`"), "{e}");
    let v: toml::Value = toml::from_str("kind = \"porous\"\nsettle_max_s = 1.0").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("`settle_max_s`"), "{e}");
    // the defaults written out are the defaults (the same cache key)
    let v: toml::Value =
        toml::from_str("kind = \"settled\"\ncontainer = \"cylinder\"\ndeposit = \"pour\"").unwrap();
    assert_eq!(
        BedSpec::from_toml(v).unwrap(),
        BedSpec::default_for(BedKind::Settled)
    );
    let v: toml::Value = toml::from_str("kind = \"settled\"\ndeposit = \"shake\"").unwrap();
    let e = BedSpec::from_toml(v).unwrap_err().to_string();
    assert!(e.contains("shake"), "{e}");
    for k in [BedKind::Settled, BedKind::Porous, BedKind::Cohesive] {
        let j = BedSpec::default_for(k).to_json();
        assert!(!j.contains("container") && !j.contains("deposit"), "{j}");
    }
    for p in [
        BedPreset::StudyPorous,
        BedPreset::StudySettled,
        BedPreset::StudyCohesive,
    ] {
        let s = BedSpec::from(p.spec());
        s.validate().unwrap();
        let back: BedSpec = serde_json::from_str(&s.to_json()).unwrap();
        assert_eq!(back, s, "{}", p.name());
    }
    let s = BedSpec::from(BedPreset::StudyCohesive.spec());
    assert_eq!(s.count, 210_000);
    assert_eq!(
        s.container(),
        Container::Bowl {
            radius: 0.45,
            height: 0.55
        }
    );
    assert_eq!(
        (s.r_min_m, s.r_max_m, s.grain_density_kgm3),
        (0.004, 0.006, 2500.0)
    );
}

/// Each study scenario builds its bed from the table that `twin bed build
/// --preset` uses, so the scenario and the preset share one cached file
/// (a table that drifted from its preset would be a second bed under the
/// same name, refused as built from another spec).
#[test]
fn study_scenarios_build_the_preset_beds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for (file, preset) in [
        ("study_friction_high.toml", BedPreset::StudySettled),
        ("study_friction_low.toml", BedPreset::StudySettled),
        ("study_porous_p30.toml", BedPreset::StudyPorous),
        ("study_cohesive.toml", BedPreset::StudyCohesive),
    ] {
        let s = twin::scenario::Scenario::from_file(&dir.join(file)).unwrap();
        let table = s.dem.as_ref().and_then(|d| d.bed_build.clone());
        let spec =
            BedSpec::from_toml(table.unwrap_or_else(|| panic!("{file}: no [regolith.build]")))
                .unwrap();
        assert_eq!(
            spec,
            BedSpec::from(preset.spec()),
            "{file} against --preset {}",
            preset.name()
        );
    }
    // `twin study --bed PRESET` takes the bed from this campaign's base
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for preset in [
        BedPreset::StudySettled,
        BedPreset::StudyPorous,
        BedPreset::StudyCohesive,
    ] {
        let file = root.join(twin::study::bed_campaign(preset).base_scenario());
        let s = twin::scenario::Scenario::from_file(&file).unwrap();
        let table = s.dem.as_ref().and_then(|d| d.bed_build.clone()).unwrap();
        assert_eq!(
            BedSpec::from_toml(table).unwrap(),
            BedSpec::from(preset.spec()),
            "{} for --bed {}",
            file.display(),
            preset.name()
        );
    }
}

/// The surface profile of `twin bed info`: per ring about the axis, the
/// mean of the ten highest grain tops in it; an empty ring has none.
#[test]
fn surface_by_ring_averages_the_highest_tops_of_each_ring() {
    let r = 0.01;
    // twelve grains stacked near the axis (tops 0.02 to 0.13 m), one near the wall
    let mut pos: Vec<Vec3> = (1..=12)
        .map(|k| Vec3::new(0.01, 0.0, k as Real * 0.01))
        .collect();
    pos.push(Vec3::new(0.0, 0.26, 0.2));
    let spec = BedSpec {
        r_min_m: r,
        r_max_m: r,
        radius_m: 0.3,
        ..BedSpec::default_for(BedKind::Settled)
    };
    let b = bed_of(spec, pos, r);
    let rings = b.surface_by_ring(0.05);
    assert_eq!(rings.len(), 6);
    // the ten highest of 0.02..0.13: 0.04..0.13, mean 0.085
    assert!((rings[0].2.unwrap() - 0.085).abs() < 1e-12, "{rings:?}");
    assert!(rings[1..5].iter().all(|x| x.2.is_none()), "{rings:?}");
    assert_eq!((rings[5].0, rings[5].1), (0.25, 0.3));
    assert!((rings[5].2.unwrap() - 0.21).abs() < 1e-12, "{rings:?}");
}

/// `settle.bond_cohesion_pa` is opt-in: a spec without it writes the same
/// key as before (a cached bed stays valid), one with it says so in its
/// key, and it is refused without a shape factor to act through.
#[test]
fn bond_cohesion_is_in_the_key_only_when_set() {
    let plain = BedSpec::default_for(BedKind::Cohesive);
    assert!(
        !plain.to_json().contains("bond_cohesion_pa"),
        "{}",
        plain.to_json()
    );
    let toml = |extra: &str| -> toml::Value {
        toml::from_str(&format!("kind = \"cohesive\"\n[settle]\n{extra}")).unwrap()
    };
    let bonded = BedSpec::from_toml(toml("beta = 0.5\nbond_cohesion_pa = 1.0")).unwrap();
    assert_eq!(bonded.settle.bond_cohesion_pa, 1.0);
    assert!(
        bonded.to_json().contains("\"bond_cohesion_pa\":1.0"),
        "{}",
        bonded.to_json()
    );
    assert_ne!(bonded.to_json(), plain.to_json());
    let e = BedSpec::from_toml(toml("bond_cohesion_pa = 1.0"))
        .and_then(|s| s.validate().map(|_| s))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("settle.bond_cohesion_pa") && e.contains("beta"),
        "{e}"
    );
}
