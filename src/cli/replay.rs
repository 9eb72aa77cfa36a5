//! `twin replay BAG`: read the bag, decide what is known about the lander and
//! the site, run the inversion, report.

use super::{CohesionPriorArg, Failure, InversionArgs, Outcome, ReplayArgs, SiteArgs};
use crate::invert::data::{Channel, Telemetry};
use crate::invert::forward::Site;
use crate::invert::prior::{CohesionPrior, Priors};
use crate::invert::{self, estimate::sig, Burn, Options, Posterior};
use crate::lander::LanderModel;
use crate::record::{read_bag, topics, BagData};
use crate::rom::RomParams;
use crate::scenario::{Backaway, Impactor, Law, Scenario};
use anyhow::anyhow;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// A prior's range as a flag gives it, `LO,HI`: both finite, LO < HI
/// (a clap value parser: checked when the command line is read).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub lo: f64,
    pub hi: f64,
}

impl std::str::FromStr for Bounds {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{e} (expected LO,HI)"))?;
        match v[..] {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => Ok(Bounds { lo, hi }),
            _ => Err("expected LO,HI with LO < HI".into()),
        }
    }
}

impl std::fmt::Display for Bounds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{}", self.lo, self.hi)
    }
}

/// `--packing-prior`: within (0, the densest packing].
pub(super) fn packing_bounds(s: &str) -> Result<Bounds, String> {
    let b: Bounds = s.parse()?;
    if b.lo <= 0.0 || b.hi > crate::scenario::MAX_PACKING {
        return Err(format!("must lie in (0, {}]", crate::scenario::MAX_PACKING));
    }
    Ok(b)
}

/// `--friction-prior`: within (0, 90) degrees.
pub(super) fn friction_bounds(s: &str) -> Result<Bounds, String> {
    let b: Bounds = s.parse()?;
    if b.lo <= 0.0 || b.hi >= 90.0 {
        return Err("must lie in (0, 90) degrees".into());
    }
    Ok(b)
}

/// `--noise CH=SIGMA,...`: the sensor noise given instead of estimated.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseArg(pub BTreeMap<Channel, f64>);

impl std::str::FromStr for NoiseArg {
    type Err = String;
    fn from_str(n: &str) -> Result<Self, String> {
        let mut noise = BTreeMap::new();
        for part in n.split(',').filter(|p| !p.trim().is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}` is not CHANNEL=SIGMA"))?;
            let ch = Channel::ALL
                .into_iter()
                .find(|c| c.name() == k.trim())
                .ok_or_else(|| {
                    format!("unknown channel `{k}` (velocity, accel, compression, force)")
                })?;
            let v: f64 = v
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("`{v}` is not a sigma >= 0"))?;
            noise.insert(ch, v);
        }
        Ok(NoiseArg(noise))
    }
}

/// The inversion's options from the command line, checked.
pub fn options(a: &InversionArgs) -> Result<Options, Failure> {
    let packing = (a.packing_prior.lo, a.packing_prior.hi);
    let friction_deg = (a.friction_prior.lo, a.friction_prior.hi);
    let (clo, chi) = (a.cohesion_range.lo, a.cohesion_range.hi);
    let cohesion = match a.cohesion_prior {
        CohesionPriorArg::LogUniform | CohesionPriorArg::PointMass if clo <= 0.0 => {
            return Err(Failure::input(anyhow!(
                "--cohesion-range {}: a log-uniform prior needs LO > 0 (use --cohesion-prior point-mass or uniform for 0)",
                a.cohesion_range
            )))
        }
        CohesionPriorArg::LogUniform => CohesionPrior::LogUniform { lo: clo, hi: chi },
        CohesionPriorArg::PointMass => {
            if !(a.point_mass_weight > 0.0 && a.point_mass_weight < 1.0) {
                return Err(Failure::input(anyhow!(
                    "--point-mass-weight {}: must be in (0, 1)",
                    a.point_mass_weight
                )));
            }
            CohesionPrior::PointMass {
                lo: clo,
                hi: chi,
                weight: a.point_mass_weight,
            }
        }
        CohesionPriorArg::Uniform => CohesionPrior::Uniform { hi: chi },
    };
    let noise = a.noise.clone().map(|n| n.0).unwrap_or_default();
    if !(a.dt > 0.0 && a.dt <= 0.01) {
        return Err(Failure::input(anyhow!(
            "--dt {}: must be in (0, 0.01] s",
            a.dt
        )));
    }
    if a.walkers < 10 || a.walkers % 2 != 0 {
        return Err(Failure::input(anyhow!(
            "--walkers {}: must be even and at least 10 (twice the 5 sampled coordinates)",
            a.walkers
        )));
    }
    if a.samples == 0 {
        return Err(Failure::input(anyhow!("--samples must be at least 1")));
    }
    if a.max_samples < a.samples {
        return Err(Failure::input(anyhow!(
            "--max-samples {} is below --samples {}: the cap must allow the first block",
            a.max_samples,
            a.samples
        )));
    }
    let mut o = Options {
        priors: Priors {
            packing,
            friction_deg,
            cohesion,
        },
        seed: a.seed,
        samples: a.samples,
        max_samples: a.max_samples,
        walkers: a.walkers,
        burn_in: a.burn_in,
        dt: a.dt,
        noise,
        ..Options::default()
    };
    if let Some(t) = a.threads {
        o.threads = t.max(1);
    }
    Ok(o)
}

/// The telemetry the inversion can use, from whichever topics are present
/// (the conversion `twin estimate` uses on what it receives).
pub use crate::ros::estimate::telemetry;

/// What is known: lander and site, with a line for each assumption. `bag`
/// names where `d` came from (in messages).
pub fn site(a: &SiteArgs, bag: &str, d: &BagData) -> Result<(Site, Vec<String>), Failure> {
    let mut said = vec![];
    let mut s = Scenario::default_embedded();
    s.approach.backaway = None;
    let mut site_from = "assumed (the embedded bennu_nightingale site)".to_string();
    if let Some(p) = &a.scenario {
        s = Scenario::from_file(p).map_err(Failure::input)?;
        site_from = format!("from {}", p.display());
    } else if let Some(text) = &d.scenario {
        apply_bag_scenario(bag, text, &mut s)?;
        site_from = format!(
            "from the bag's {} (its regolith is not used)",
            topics::SCENARIO
        );
    }
    if s.law != Law::Ballouz2021 {
        return Err(Failure::input(anyhow!(
            "{}: replay inverts the TAGSAM law (ballouz2021) only",
            s.source
        )));
    }
    // lander: --urdf, else the bag's, else the scenario's
    let lander = given_lander(a, d, bag, &mut said)?;
    match lander {
        Some((model, urdf_text, urdf_path)) => {
            s.impactor = Impactor::Lander {
                urdf_path,
                model,
                urdf_text,
            }
        }
        None => match &s.impactor {
            Impactor::Lander { urdf_path, .. } => said.push(format!(
                "lander    assumed: {urdf_path} (no /robot_description in the bag, no --urdf)"
            )),
            Impactor::Sphere { .. } => {
                return Err(Failure::input(anyhow!(
                    "{}: the impactor is a sphere: replay inverts lander touchdowns only",
                    s.source
                )))
            }
        },
    }
    apply_site_flags(a, &mut s, &mut site_from)?;
    let Impactor::Lander { model, .. } = &s.impactor else {
        unreachable!("checked above")
    };
    said.insert(
        0,
        format!(
            "site      {site_from}: gravity {:e} m/s^2, grain density {} kg/m^3, gamma {}, sigma_bulk/sigma_c {}",
            s.gravity_mps2,
            s.regolith.grain_density_kg_m3,
            s.regolith.compressive_ratio,
            s.regolith.bulk_cohesion_ratio
        ),
    );
    said.push(format!(
        "          bus {:.0} kg, head {:.0} kg, head area {} m^2, spring {} N",
        model.bus_mass, model.head_mass, model.contact_area, model.spring.threshold_n
    ));
    said.push(match s.approach.backaway {
        Some(b) => format!(
            "burn      known: {} s after contact, {} m/s^2 net, until {}",
            b.after_s,
            b.accel_mps2,
            b.departure_speed_mps
                .map(|v| format!("{v} m/s up"))
                .unwrap_or_else(|| "the end".into())
        ),
        None => "burn      not known: looked for in the data".into(),
    });
    let site = Site {
        area: model.contact_area,
        base: RomParams::from_scenario(&s),
        grain_density: s.regolith.grain_density_kg_m3,
        compressive_ratio: s.regolith.compressive_ratio,
        bulk_cohesion_ratio: s.regolith.bulk_cohesion_ratio,
    };
    Ok((site, said))
}

/// What the replay reads of a bag's own scenario (`/twin/scenario`, the
/// resolved scenario as JSON): the site, not the regolith. Other keys are
/// ignored; a missing one is an error naming it.
#[derive(serde::Deserialize)]
struct BagScenario {
    #[serde(default)]
    law: Option<String>,
    #[serde(default)]
    impactor: Option<BagImpactor>,
    gravity_mps2: f64,
    regolith: BagRegolith,
    approach: BagApproach,
}

/// The impactor's kind (its fields are not read).
#[derive(serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum BagImpactor {
    Lander(serde::de::IgnoredAny),
    Sphere(serde::de::IgnoredAny),
}

#[derive(serde::Deserialize)]
struct BagRegolith {
    grain_density_kg_m3: f64,
    compressive_ratio: f64,
    bulk_cohesion_ratio: f64,
}

#[derive(serde::Deserialize)]
struct BagApproach {
    speed_mps: f64,
    #[serde(default)]
    backaway: Option<BagBackaway>,
}

#[derive(serde::Deserialize)]
struct BagBackaway {
    after_s: f64,
    accel_mps2: f64,
    #[serde(default)]
    departure_speed_mps: Option<f64>,
}

/// The site of the bag's own scenario (its JSON `text`) into `s`: gravity,
/// grain density, gamma, sigma_bulk/sigma_c, approach speed and burn (its
/// regolith is not used); a law other than the TAGSAM one or a sphere
/// impactor is refused.
fn apply_bag_scenario(bag: &str, text: &str, s: &mut Scenario) -> Result<(), Failure> {
    let v: BagScenario = serde_json::from_str(text)
        .map_err(|e| Failure::input(anyhow!("{bag}: {}: {e}", topics::SCENARIO)))?;
    if let Some(l) = v.law.as_deref().filter(|&l| l != "ballouz2021") {
        return Err(Failure::input(anyhow!(
            "{bag}: {}: law `{l}`: replay inverts the TAGSAM law (ballouz2021) only",
            topics::SCENARIO,
        )));
    }
    if matches!(v.impactor, Some(BagImpactor::Sphere(_))) {
        return Err(Failure::input(anyhow!(
            "{bag}: {}: the impactor is a sphere: replay inverts lander touchdowns only",
            topics::SCENARIO
        )));
    }
    s.gravity_mps2 = v.gravity_mps2;
    s.regolith.grain_density_kg_m3 = v.regolith.grain_density_kg_m3;
    s.regolith.compressive_ratio = v.regolith.compressive_ratio;
    s.regolith.bulk_cohesion_ratio = v.regolith.bulk_cohesion_ratio;
    s.approach.speed_mps = v.approach.speed_mps;
    s.approach.backaway = v.approach.backaway.map(|b| Backaway {
        after_s: b.after_s,
        accel_mps2: b.accel_mps2,
        departure_speed_mps: b.departure_speed_mps,
    });
    Ok(())
}

/// The lander given (`--urdf`, else the bag's /robot_description) as its
/// model, URDF text and path, with a line saying which; None for neither.
fn given_lander(
    a: &SiteArgs,
    d: &BagData,
    bag: &str,
    said: &mut Vec<String>,
) -> Result<Option<(LanderModel, String, String)>, Failure> {
    Ok(if let Some(u) = &a.urdf {
        let m = LanderModel::from_file(u).map_err(Failure::input)?;
        said.push(format!("lander    {} (--urdf)", u.display()));
        Some((
            m,
            std::fs::read_to_string(u).unwrap_or_default(),
            u.display().to_string(),
        ))
    } else if let Some(text) = &d.robot_description {
        let m = LanderModel::from_urdf(text, &format!("{bag}: {}", topics::ROBOT_DESCRIPTION))
            .map_err(Failure::input)?;
        said.push(format!("lander    the bag's {}", topics::ROBOT_DESCRIPTION));
        Some((m, text.clone(), topics::ROBOT_DESCRIPTION.to_string()))
    } else {
        None
    })
}

/// `--gravity` (m/s^2, >= 0) and `--grain-density` (kg/m^3, > 0) over the
/// site, noted in `site_from`.
fn apply_site_flags(a: &SiteArgs, s: &mut Scenario, site_from: &mut String) -> Result<(), Failure> {
    if let Some(g) = a.gravity {
        if !(g.is_finite() && g >= 0.0) {
            return Err(Failure::input(anyhow!("--gravity {g}: must be >= 0")));
        }
        s.gravity_mps2 = g;
        *site_from += "; gravity from --gravity";
    }
    if let Some(r) = a.grain_density {
        if !(r.is_finite() && r > 0.0) {
            return Err(Failure::input(anyhow!("--grain-density {r}: must be > 0")));
        }
        s.regolith.grain_density_kg_m3 = r;
        *site_from += "; grain density from --grain-density";
    }
    Ok(())
}

fn est(e: &invert::Estimate) -> Value {
    json!({"median": e.median, "lo": e.lo, "hi": e.hi})
}

/// The sampler's diagnostics as `--json` gives them.
fn diagnostics_json(p: &Posterior) -> Value {
    let dg = &p.diagnostics;
    let map = |v: &[(String, f64)]| {
        v.iter()
            .map(|(k, x)| (k.clone(), json!(x)))
            .collect::<serde_json::Map<_, _>>()
    };
    json!({
        "sampler": dg.sampler, "walkers": dg.walkers, "burn_in_steps": dg.burn_in_steps,
        "steps": dg.steps, "evaluations": dg.evaluations,
        "acceptance_mean": dg.acceptance_mean, "acceptance_min": dg.acceptance_min,
        "independence_acceptance": dg.independence_acceptance,
        "autocorr_steps": map(&dg.autocorr_steps),
        "split_rhat": map(&dg.split_rhat),
        "effective_samples": dg.effective_samples,
        "effective_samples_per": map(&dg.effective_samples_per),
        "steps_over_tau": dg.steps_over_tau,
        "converged": dg.converged, "forward_dt_s": p.prepared.dt,
    })
}

fn render_json(p: &Posterior, a: &ReplayArgs, d: &BagData, said: &[String]) -> Value {
    let pr = &p.prepared;
    let corr: Vec<Vec<f64>> = p.correlation.iter().map(|r| r.to_vec()).collect();
    json!({
        "bag": a.bag.display().to_string(),
        "regime": p.regime.as_str(),
        "packing_fraction": est(&p.packing_fraction),
        "friction_angle_deg": est(&p.friction_angle_deg),
        "cohesion_pa": est(&p.cohesion_pa),
        "drag_product_kg_m3": est(&p.drag_product_kg_m3),
        "grain_density_kg_m3": p.grain_density,
        "samples": p.points.len(),
        "seconds": p.seconds,
        "seed": a.inversion.seed,
        "contact_time_s": est(&p.contact_time_s),
        "approach_speed_mps": est(&p.approach_speed_mps),
        "imu_offset_mps2": p.accel_offset,
        "p_cohesion_zero": p.p_cohesion_zero,
        "p_dense": p.p_dense,
        "p_cohesive": p.p_cohesive,
        "correlation": {"names": crate::invert::estimate::CORR_NAMES, "matrix": corr},
        "constrained": p.constrained.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "statements": p.statements,
        "warnings": p.warnings,
        "notes": pr.notes,
        "assumed": said,
        "damage": d.damage,
        "channels": pr.channels.iter().map(|c| json!({
            "channel": c.kind.name(), "unit": c.kind.unit(), "samples": c.data.len(),
            "noise": c.noise, "noise_given": c.noise_given, "sigma": c.sigma,
        })).collect::<Vec<_>>(),
        "window_s": [pr.window.0, pr.window.1],
        "burn": match pr.burn {
            Burn::Known { after_s } => json!({"known": true, "after_s": after_s}),
            Burn::Detected { t, step } => json!({"known": false, "detected_at_s": t, "step_mps2": step}),
            Burn::None => Value::Null,
        },
        "diagnostics": diagnostics_json(p),
        "ppc": p.ppc.iter().map(|c| (c.channel.name().to_string(), json!({"p_value": c.p_value, "mean_z2": c.mean_z2}))).collect::<serde_json::Map<_, _>>(),
    })
}

fn render_text(p: &Posterior, a: &ReplayArgs, d: &BagData, said: &[String]) -> String {
    let pr = &p.prepared;
    let dg = &p.diagnostics;
    let mut o = String::new();
    let lib = if d.library.is_empty() {
        "?"
    } else {
        &d.library
    };
    o += &format!(
        "bag       {} (profile {}, written by {lib})\n",
        a.bag.display(),
        d.profile
    );
    let used: Vec<String> = pr
        .channels
        .iter()
        .map(|c| format!("{} {} samples", c.kind.name(), c.data.len()))
        .collect();
    o += &format!("telemetry {}\n", used.join(", "));
    for s in said {
        o += s;
        o.push('\n');
    }
    o += &format!(
        "contact   at {:.3} s ({}); approach {:.4} m/s\n",
        pr.contact_t, pr.contact_by, pr.approach_speed
    );
    for c in &pr.channels {
        o += &format!(
            "noise     {:<12} {:.2e} {} ({}; likelihood sigma {:.2e} with the model floor)\n",
            c.kind.name(),
            c.noise,
            c.kind.unit(),
            if c.noise_given {
                "given"
            } else {
                "estimated from the data"
            },
            c.sigma
        );
    }
    for n in &pr.notes {
        o += &format!("note      {n}\n");
    }
    o += &format!("fitted    {:.3}-{:.3} s\n\n", pr.window.0, pr.window.1);
    o += &format!(
        "regime    {} (Pr cohesion-dominated {:.2}, Pr P >= 0.6 {:.2})\n",
        p.regime.as_str(),
        p.p_cohesive,
        p.p_dense
    );
    o += "          median   [5%, 95%]\n";
    let row = |name: &str, e: &invert::Estimate, unit: &str| {
        format!(
            "{name:<9} {:>8} [{}, {}] {unit}\n",
            sig(e.median),
            sig(e.lo),
            sig(e.hi)
        )
    };
    o += &row("P", &p.packing_fraction, "");
    o += &row("phi", &p.friction_angle_deg, "deg");
    o += &row("sigma_c", &p.cohesion_pa, "Pa");
    o += &row("D", &p.drag_product_kg_m3, "kg/m^3  (tan(phi) P rho_g)");
    o += &row("t_c", &p.contact_time_s, "s");
    o += &row("U", &p.approach_speed_mps, "m/s");
    if let Some(b) = p.accel_offset {
        o += &format!(
            "IMU bias  {} m/s^2 (at the best fit; profiled out)\n",
            sig(b)
        );
    }
    o += &format!(
        "corr      P-phi {:+.2}, P-log sigma_c {:+.2}, phi-log sigma_c {:+.2}, D-log sigma_c {:+.2}\n",
        p.correlation[0][1], p.correlation[0][2], p.correlation[1][2], p.correlation[3][2]
    );
    for s in &p.statements {
        o += &format!("says      {s}\n");
    }
    let taus: Vec<String> = dg
        .autocorr_steps
        .iter()
        .map(|(k, v)| format!("{k} {v:.0}"))
        .collect();
    let rh = dg.split_rhat.iter().map(|x| x.1).fold(0.0, f64::max);
    o += &format!(
        "sampler   {} walkers x {} steps after {} burn-in ({} model runs, {:.2} s); acceptance {:.2} (min {:.2}); tau {} steps; ESS {:.0}; max split R-hat {:.3}{}\n",
        dg.walkers,
        dg.steps,
        dg.burn_in_steps,
        dg.evaluations,
        p.seconds,
        dg.acceptance_mean,
        dg.acceptance_min,
        taus.join(", "),
        dg.effective_samples,
        rh,
        if dg.converged { "" } else { " (NOT converged)" }
    );
    if !p.ppc.is_empty() {
        let checks: Vec<String> = p
            .ppc
            .iter()
            .map(|c| format!("{} p {:.2}", c.channel.name(), c.p_value))
            .collect();
        o += &format!(
            "check     {} (posterior predictive; near 0: the model does not fit that channel)\n",
            checks.join(", ")
        );
    }
    for w in &p.warnings {
        o += &format!("warning   {w}\n");
    }
    o
}

pub fn replay(a: ReplayArgs) -> Outcome {
    if a.play {
        return play(&a);
    }
    let opts = options(&a.inversion)?;
    let d = read_bag(&a.bag).map_err(Failure::input)?;
    let bag = a.bag.display().to_string();
    let tel = telemetry(&d);
    if tel.channels().is_empty() {
        return Err(Failure::input(anyhow!(
            "{bag}: no telemetry: looked for {} (nav_msgs/msg/Odometry), {} (sensor_msgs/msg/Imu), {} (twin_msgs/msg/ArmState), {} (geometry_msgs/msg/WrenchStamped); topics: {}{}",
            topics::ODOM,
            topics::IMU,
            topics::ARM_STATE,
            topics::WRENCH,
            if d.topics.is_empty() {
                "none".to_string()
            } else {
                d.topics
                    .iter()
                    .map(|t| match &t.error {
                        Some(e) => format!("{} ({}: {e})", t.topic, t.msg_type),
                        None => format!("{} ({})", t.topic, t.msg_type),
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            d.damage.as_ref().map(|x| format!("; damage: {x}")).unwrap_or_default()
        )));
    }
    if let Some(x) = &d.damage {
        eprintln!("warning: {bag}: {x}; inverting what was complete");
    }
    if let Some(r) = d.resets_s.iter().copied().reduce(f64::max) {
        eprintln!(
            "note: {bag}: the touchdown was reset {} time(s), last at {r:.3} s: only the telemetry after it is inverted",
            d.resets_s.len()
        );
    }
    for t in &d.topics {
        if let Some(e) = &t.error {
            eprintln!(
                "warning: {bag}: {} ({}): {} of {} messages not decoded: {e}",
                t.topic,
                t.msg_type,
                t.count - t.decoded,
                t.count
            );
        }
    }
    let (site, said) = site(&a.site, &bag, &d)?;
    if let Some(every) = a.every {
        check_every(every, &tel)?;
    }
    let post = invert::invert(&tel, &site, &opts).map_err(|e| match e {
        invert::InvertError::Options(_) => Failure::input(e),
        _ => Failure::input(anyhow!("{bag}: {e}")),
    })?;
    // the ticks after the final estimate, so a bag it cannot invert fails at once
    let ticks = match a.every {
        Some(every) => progressive(&a, &tel, &site, &opts, every)?,
        None => vec![],
    };
    if let Some(fig) = &a.plot {
        if let Some(dir) = fig.parent().filter(|x| !x.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| Failure::runtime(anyhow!("{}: {e}", dir.display())))?;
        }
        let pred = invert::predictive(&site, &post, 60, a.inversion.seed);
        crate::plot::replay(&post, &pred, &format!("twin replay {bag}"), fig)
            .map_err(Failure::runtime)?;
    }
    let prog_fig = a
        .plot
        .as_ref()
        .filter(|_| a.every.is_some())
        .map(|f| progressive_figure_path(f));
    if let Some(f) = &prog_fig {
        crate::plot::replay_progressive(
            &ticks,
            &post,
            &format!("twin replay {bag} --every {}", a.every.unwrap_or(0.0)),
            f,
        )
        .map_err(Failure::runtime)?;
    }
    if a.json {
        let mut v = render_json(&post, &a, &d, &said);
        if let Some(f) = &a.plot {
            v["plot"] = json!(f.display().to_string());
        }
        if a.every.is_some() {
            v["progressive"] = json!(ticks.iter().map(tick_json).collect::<Vec<_>>());
        }
        if let Some(f) = &prog_fig {
            v["progressive_plot"] = json!(f.display().to_string());
        }
        println!("{v}");
    } else {
        print!("{}", render_text(&post, &a, &d, &said));
        if let Some(f) = &a.plot {
            println!("plot      {}", f.display());
        }
        if let Some(f) = &prog_fig {
            println!("plot      {} (the estimate tick by tick)", f.display());
        }
    }
    if a.publish {
        return publish(&a, &post, &tel);
    }
    Ok(0)
}

/// `--publish`: the estimate, latched, until Ctrl-C.
fn publish(a: &ReplayArgs, post: &Posterior, tel: &Telemetry) -> Outcome {
    super::node::init_log();
    let domain_id = super::node::ros_setup()?;
    let until = tel.span(&tel.channels()).map_or(0.0, |s| s.1);
    let m = crate::ros::estimate::message(post, until, true, 0.0);
    let cancel = super::node::cancel_on_ctrl_c();
    eprintln!(
        "publishing the estimate on {} (transient local, domain {domain_id}) until Ctrl-C",
        topics::REGOLITH_ESTIMATE
    );
    crate::ros::play::publish_estimate(m, domain_id, a.localhost_only, &cancel)
        .map_err(Failure::runtime)?;
    Ok(130)
}

/// `--play`: the bag's topics again, in time.
fn play(a: &ReplayArgs) -> Outcome {
    if !(a.rate.is_finite() && (1e-3..=1e3).contains(&a.rate)) {
        return Err(Failure::input(anyhow!(
            "--rate {}: must be in [0.001, 1000] (bag seconds per wall second)",
            a.rate
        )));
    }
    if !(a.delay.is_finite() && (0.0..=3600.0).contains(&a.delay)) {
        return Err(Failure::input(anyhow!(
            "--delay {}: must be in [0, 3600] s",
            a.delay
        )));
    }
    let bag = crate::record::read_raw(&a.bag).map_err(Failure::input)?;
    let name = a.bag.display().to_string();
    if let Some(x) = &bag.damage {
        eprintln!("warning: {name}: {x}; playing what was complete");
    }
    if bag.messages.is_empty() {
        return Err(Failure::input(anyhow!("{name}: no messages to play")));
    }
    super::node::init_log();
    let domain_id = super::node::ros_setup()?;
    let cfg = crate::ros::play::PlayConfig {
        domain_id,
        localhost_only: a.localhost_only,
        rate: a.rate,
        looped: a.looped,
        clock: a.clock,
        delay_s: a.delay,
    };
    let cancel = super::node::cancel_on_ctrl_c();
    let span = (bag.messages.last().map_or(0, |m| m.1) - bag.messages[0].1) as f64 * 1e-9;
    let json = a.json;
    let r = crate::ros::play::play(&bag, &cfg, &cancel, |pass| {
        let l = format!(
            "playing   {name}: {} messages, {span:.2} s of bag time at {}x{}",
            bag.messages.len(),
            a.rate,
            if a.looped {
                format!(" (pass {})", pass + 1)
            } else {
                String::new()
            }
        );
        if json {
            eprintln!("{l}");
        } else {
            println!("{l}");
        }
    })
    .map_err(Failure::runtime)?;
    if json {
        println!("{}", serde_json::to_value(&r).map_err(Failure::runtime)?);
    } else {
        for s in &r.skipped {
            println!("skipped   {s}");
        }
        println!(
            "played    {} messages on {} topics{} in {:.2} s wall; {} publish errors",
            r.messages,
            r.per_topic.len(),
            if a.clock {
                format!(", {} /clock", r.clock_messages)
            } else {
                String::new()
            },
            r.wall_s,
            r.publish_errors
        );
    }
    Ok(if r.interrupted { 130 } else { 0 })
}

/// FIG.png -> FIG-progressive.png
fn progressive_figure_path(f: &std::path::Path) -> std::path::PathBuf {
    let stem = f
        .file_stem()
        .map_or("replay".into(), |s| s.to_string_lossy());
    let ext = f.extension().map_or("png".into(), |s| s.to_string_lossy());
    f.with_file_name(format!("{stem}-progressive.{ext}"))
}

/// `--every S`: a positive number of seconds, at most [`MAX_TICKS`] ticks
/// over the bag (checked before any inversion runs).
fn check_every(every: f64, tel: &Telemetry) -> Result<(), Failure> {
    if !(every.is_finite() && every > 0.0) {
        return Err(Failure::input(anyhow!(
            "--every {every}: must be a positive number of seconds"
        )));
    }
    if let Some((t0, t1)) = tel.span(&tel.channels()) {
        let n = ((t1 - t0) / every).ceil();
        if n > MAX_TICKS as f64 {
            return Err(Failure::input(anyhow!(
                "--every {every}: {n} ticks over the bag's {:.1} s; at most {MAX_TICKS} (a longer --every)",
                t1 - t0
            )));
        }
    }
    Ok(())
}

/// The estimate from the data up to every `every` seconds (checked by
/// [`check_every`]): a line per tick (to stdout, or to stderr with --json),
/// as it is made.
fn progressive(
    a: &ReplayArgs,
    tel: &Telemetry,
    site: &Site,
    opts: &Options,
    every: f64,
) -> Result<Vec<invert::progressive::Tick>, Failure> {
    let json = a.json;
    let budget = invert::progressive::Budget::default();
    let head = format!(
        "tick      data up to each {every} s, {} samples each (at most {}, burn-in {}): D = tan(phi) P rho_g and sigma_c, median [5%, 95%]",
        budget.samples, budget.max_samples, budget.burn_in
    );
    if json {
        eprintln!("{head}");
    } else {
        println!("{head}");
    }
    Ok(invert::progressive::ticks(
        tel,
        site,
        opts,
        budget,
        every,
        |t| {
            let line = tick_line(t, every);
            if json {
                eprintln!("{line}");
            } else {
                println!("{line}");
            }
        },
    ))
}

/// Most ticks `--every` may ask for.
const MAX_TICKS: usize = 1000;

fn tick_line(t: &invert::progressive::Tick, every: f64) -> String {
    match &t.result {
        Ok(p) => format!(
            "  {:>7.2} s  D {} [{}, {}] kg/m^3  sigma_c {} [{}, {}] Pa  {}{}  ({:.2} s{})",
            t.until,
            sig(p.drag_product_kg_m3.median),
            sig(p.drag_product_kg_m3.lo),
            sig(p.drag_product_kg_m3.hi),
            sig(p.cohesion_pa.median),
            sig(p.cohesion_pa.lo),
            sig(p.cohesion_pa.hi),
            p.regime.as_str(),
            if p.diagnostics.converged {
                ""
            } else {
                ", not converged"
            },
            p.seconds,
            if p.seconds > every {
                ", slower than the ticks"
            } else {
                ""
            }
        ),
        Err(e) => format!("  {:>7.2} s  no estimate: {e}", t.until),
    }
}

fn tick_json(t: &invert::progressive::Tick) -> Value {
    match &t.result {
        Ok(p) => json!({
            "until_s": t.until,
            "regime": p.regime.as_str(),
            "packing_fraction": est(&p.packing_fraction),
            "friction_angle_deg": est(&p.friction_angle_deg),
            "cohesion_pa": est(&p.cohesion_pa),
            "drag_product_kg_m3": est(&p.drag_product_kg_m3),
            "contact_time_s": est(&p.contact_time_s),
            "converged": p.diagnostics.converged,
            "max_split_rhat": p.diagnostics.split_rhat.iter().map(|x| x.1).fold(1.0, f64::max),
            "effective_samples": p.diagnostics.effective_samples,
            "seconds": p.seconds,
        }),
        Err(e) => json!({"until_s": t.until, "error": e.to_string()}),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bag's scenario JSON (as the writer puts it on /twin/scenario)
    /// gives its site back; a sphere, another law or a missing key is
    /// refused, the key named.
    #[test]
    fn a_bags_scenario_gives_its_site() {
        let mut want = Scenario::default_embedded();
        want.gravity_mps2 = 7.5e-5;
        want.regolith.grain_density_kg_m3 = 2800.0;
        want.approach.speed_mps = 0.12;
        want.approach.backaway = Some(Backaway {
            after_s: 4.0,
            accel_mps2: 0.2,
            departure_speed_mps: Some(0.3),
        });
        let text = want.header().resolved_json;
        let mut got = Scenario::default_embedded();
        got.approach.backaway = None;
        apply_bag_scenario("b.mcap", &text, &mut got).unwrap();
        assert_eq!(got.gravity_mps2, 7.5e-5);
        assert_eq!(got.regolith.grain_density_kg_m3, 2800.0);
        assert_eq!(got.approach.speed_mps, 0.12);
        assert_eq!(got.approach.backaway, want.approach.backaway);

        let mut v: Value = serde_json::from_str(&text).unwrap();
        v["approach"]["backaway"] = Value::Null;
        apply_bag_scenario("b.mcap", &v.to_string(), &mut got).unwrap();
        assert_eq!(got.approach.backaway, None);

        let refused = |v: &Value| {
            let mut s = Scenario::default_embedded();
            let f = apply_bag_scenario("b.mcap", &v.to_string(), &mut s).unwrap_err();
            assert_eq!(f.code, 2, "bad input");
            f.error.to_string()
        };
        let mut sphere = v.clone();
        sphere["impactor"] = json!({"sphere": {"radius_m": 0.1, "density_kg_m3": 1000.0}});
        assert!(
            refused(&sphere).contains("is a sphere"),
            "{}",
            refused(&sphere)
        );
        let mut law = v.clone();
        law["law"] = json!("pkdgrav");
        assert!(refused(&law).contains("law `pkdgrav`"), "{}", refused(&law));
        let mut missing = v.clone();
        missing["regolith"]
            .as_object_mut()
            .unwrap()
            .remove("compressive_ratio");
        let e = refused(&missing);
        assert!(
            e.starts_with("b.mcap: /twin/scenario: missing field `compressive_ratio`"),
            "{e}"
        );
    }
}
