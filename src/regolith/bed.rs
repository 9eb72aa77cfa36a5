//! Regolith beds: what to build ([`BedSpec`]), the built bed ([`Bed`]), its
//! file, and [`build`] / [`load_or_build`], so settling is paid once and
//! scenarios reference the file (`[regolith] bed = "beds/xyz.bed"`).
//!
//! Three kinds (physics.md section 4, scaled to 2 cores, see below):
//! - `settled`: a continuous power-law size distribution (n(r) ~ r^-2.5,
//!   0.5-1.5 cm), inserted at random without overlap in a cylinder and
//!   settled with the DEM ([`super::settle`]);
//! - `porous`: zero gravity, not settled, grown to a target packing fraction
//!   P by the growth algorithm after Ringl et al. 2012 ([`super::growth`]);
//! - `cohesive`: dense (P ~ 0.64) by frictionless settling; the cohesion
//!   itself belongs to the touchdown's contact law, not to the geometry.
//!
//! Coordinates: floor at z = 0; a cylinder's axis is the z axis; a box spans
//! [-lx/2, lx/2] x [-ly/2, ly/2] x [0, lz]. All units SI.
//!
//! Scaled down from the study's beds (physics.md table 4), so that a bed
//! builds in minutes on 2 cores and a DEM touchdown on it stays affordable:
//!
//! | bed | study | default here |
//! | --- | --- | --- |
//! | settled | cylinder r 60 cm, 60 cm high, ~150 000 grains | r 30 cm, 60 cm wall, 25 000 grains (~0.4 m deep) |
//! | porous | box 160 x 160 x 100 cm, r = 1 cm | box 60 x 60 x 40 cm, r = 1 cm (~10 000 grains at P 0.30) |
//! | cohesive | bowl 90 cm across, 210 000 grains of 0.8-1.2 cm diameter, 2.5 g/cm^3, 1 micro-g | cylinder r 30 cm, 30 000 grains of 1.2-1.8 cm diameter (~0.3 m deep), 2.8 g/cm^3, 1 micro-g |
//!
//! The grain sizes of the settled and porous beds are the study's; the
//! cohesive bed's grains are 1.5 times the study's, since its grains at the
//! study's size would need ~90 000 for a 0.25 m deep bed. The TAGSAM head
//! (about 0.3 m across) then sees a narrower bed: wall effects on a
//! touchdown are the price, and the container is the knob to turn back up.

use super::lammps;
use super::psd::PowerLaw;
use crate::dem::{GrainParams, Particles, Shape, Wall};
use crate::math::{Real, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which bed to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BedKind {
    /// power-law grains settled in a cylinder
    #[default]
    Settled,
    /// grown to a target packing fraction in a box, zero gravity
    Porous,
    /// dense (P ~ 0.64) by frictionless settling in a cylinder
    Cohesive,
}

impl BedKind {
    pub fn name(self) -> &'static str {
        match self {
            BedKind::Settled => "settled",
            BedKind::Porous => "porous",
            BedKind::Cohesive => "cohesive",
        }
    }
}

/// How a settled or cohesive bed's grains are put in before the DEM
/// settles them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Deposit {
    /// random sequential insertion at P 0.30 up to about twice the bed's
    /// height, then a damped fall under `settle_gravity_mps2` (the default)
    Pour,
    /// geometric drop and roll ([`super::deposit`]): every grain already
    /// resting on three others, so the DEM only relaxes the pile (several
    /// times fewer steps than a pour)
    Drop,
    /// the same drop and roll, each grain aimed at the lowest of a few
    /// random spots ([`super::deposit::Aim::Lowest`]): a level surface in
    /// a bowl, where a uniform aim leaves it as curved as the bowl
    Level,
}

impl Deposit {
    /// Put in by the geometric drop and roll (not poured).
    pub fn dropped(self) -> bool {
        matches!(self, Deposit::Drop | Deposit::Level)
    }
}

/// The vessel of a settled or cohesive bed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Vessel {
    /// a cylinder of `radius_m`, wall `height_m` (the default)
    Cylinder,
    /// a hemispherical bowl of `radius_m`, its rim at z = radius_m, with a
    /// cylindrical collar above up to `height_m`; needs `deposit = "drop"`
    Bowl,
}

/// The contact law used while settling (the pkdgrav law of `dem::law`, SI).
/// It shapes the bed's packing; the touchdown uses its own law.
/// Its grain parameters are the engine's own type (no cohesion while
/// settling: `cohesion_pa` 0, not written), the keys flat as before.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettleLaw {
    /// k_n, eps_n, eps_t, mu_s, mu_r, mu_t, beta (0: no rolling or
    /// twisting resistance)
    #[serde(flatten, with = "super::grains::GrainParamsDef")]
    pub law: GrainParams,
    /// time step = the shortest contact time / this
    pub steps_per_collision: Real,
    /// the contact law's cohesion c switched on when the unloading starts
    /// (phases 3 and 4), Pa: the contacts of the loaded bed then hold at
    /// their cohesive overlap as its weight is taken off, instead of
    /// opening; needs beta > 0 (f_c = c beta^2 l^2). 0 (the default): none
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bond_cohesion_pa: Real,
}

fn is_zero(x: &Real) -> bool {
    *x == 0.0
}

/// What to build. Every field has a default that depends on `kind`, so
/// `[regolith.build] kind = "settled"` alone is a complete spec.
/// Deserialises through [`RawBedSpec`] (unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "RawBedSpec")]
pub struct BedSpec {
    pub kind: BedKind,
    /// seed of every random choice (same seed, same bed, byte for byte)
    pub seed: u64,
    /// grains (settled, cohesive); for porous the target P decides the
    /// count and this is a cap (the build fails if P needs more)
    pub count: usize,
    pub r_min_m: Real,
    pub r_max_m: Real,
    /// differential exponent of n(r) ~ r^exponent (0: uniform in r)
    pub exponent: Real,
    pub grain_density_kgm3: Real,
    /// cylinder radius (settled, cohesive)
    pub radius_m: Real,
    /// cylinder wall height (settled, cohesive)
    pub height_m: Real,
    /// box [lx, ly, lz] (porous)
    pub box_m: [Real; 3],
    /// global packing fraction to grow to (porous, 0.15 to 0.40)
    pub target_packing: Real,
    /// gravity while settling (settled, cohesive), m/s^2
    pub settle_gravity_mps2: Real,
    /// gravity the bed is relaxed at and meant for (porous: 0), m/s^2
    pub gravity_mps2: Real,
    /// background viscous damping while settling (v *= exp(-c dt) each step), 1/s;
    /// switched off for the final relaxation
    pub settle_damping_per_s: Real,
    /// "at rest": every grain slower than this after the final undamped relaxation, m/s
    pub rest_speed_mps: Real,
    /// the final undamped relaxation at `gravity_mps2`, s
    pub relax_s: Real,
    /// contact law while settling
    pub settle: SettleLaw,
    /// settled, cohesive: the vessel (None: a cylinder); key `container`
    #[serde(rename = "container", default, skip_serializing_if = "Option::is_none")]
    pub vessel: Option<Vessel>,
    /// settled, cohesive: how the grains are put in (None: poured)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deposit: Option<Deposit>,
    /// settled, cohesive: the fall and settle (phase 2) ends after this
    /// simulated time even if grains still move there (None: only when at
    /// rest). Frictionless grains pack within a fraction of a second but
    /// keep flowing over the free surface for many; the unloading's
    /// damping stops them, and the build still fails unless every grain is
    /// at rest at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle_max_s: Option<Real>,
    /// settled, cohesive: the background damping of the unloading (phase
    /// 3: the gravity ramp and the wait at the target gravity until the
    /// fastest grain is below rest_speed / 4), 1/s (None: the settling's
    /// `settle_damping_per_s`). The undamped relaxation after it and its
    /// at-rest check are the same either way.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unload_damping_per_s: Option<Real>,
}

/// A spec as written in a file: every key optional (defaults by kind),
/// unknown keys rejected.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBedSpec {
    pub kind: Option<BedKind>,
    pub seed: Option<u64>,
    pub count: Option<usize>,
    pub r_min_m: Option<Real>,
    pub r_max_m: Option<Real>,
    pub exponent: Option<Real>,
    pub grain_density_kgm3: Option<Real>,
    pub radius_m: Option<Real>,
    pub height_m: Option<Real>,
    pub box_m: Option<[Real; 3]>,
    pub target_packing: Option<Real>,
    pub settle_gravity_mps2: Option<Real>,
    pub gravity_mps2: Option<Real>,
    pub settle_damping_per_s: Option<Real>,
    pub rest_speed_mps: Option<Real>,
    pub relax_s: Option<Real>,
    pub settle: Option<RawSettleLaw>,
    pub container: Option<Vessel>,
    pub deposit: Option<Deposit>,
    pub settle_max_s: Option<Real>,
    pub unload_damping_per_s: Option<Real>,
}

/// [`SettleLaw`] as written in a file (every key optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSettleLaw {
    pub k_n: Option<Real>,
    pub eps_n: Option<Real>,
    pub eps_t: Option<Real>,
    pub mu_s: Option<Real>,
    pub mu_r: Option<Real>,
    pub mu_t: Option<Real>,
    pub beta: Option<Real>,
    pub steps_per_collision: Option<Real>,
    pub bond_cohesion_pa: Option<Real>,
}

/// The study's beds (physics.md table 4) as named presets of `twin bed
/// build --preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BedPreset {
    /// box 160 x 160 x 100 cm of r = 1 cm grains grown to P 0.15-0.40
    /// (default 0.30), zero gravity, not settled
    StudyPorous,
    /// cylinder of 60 cm radius, 150 000 grains of the study's power law
    /// (0.5-1.5 cm, n(r) ~ r^-2.5), settled to Bennu's gravity with the
    /// friction lowered while settling (see [`STUDY_SETTLE_MU_S`])
    StudySettled,
    /// a hemispherical bowl of 90 cm diameter, 210 000 grains of 0.8-1.2 cm
    /// diameter (uniform in r), 2.5 g/cm^3, settled frictionless (random
    /// close packing, P ~0.64) to 1 micro-g
    StudyCohesive,
}

/// Sliding friction while settling the `study-settled` bed. The study's
/// settled bed is at P ~ 0.61; the default settling friction (0.5) gives
/// 0.595 in the bulk and frictionless settling 0.639 (beds/README.md), so
/// the friction is lowered while the grains settle; the touchdown then
/// uses its own, the study's, friction (a bed at rest with less friction
/// stays at rest with more). Measured in beds/README.md.
pub const STUDY_SETTLE_MU_S: Real = 0.3;

/// Steps per collision while settling the study's settled and cohesive
/// beds: half the default 20, for half the steps. Measured on 12 000
/// grains dropped in a 25 cm cylinder (mu_s 0.3): bulk P 0.6079 at 20 and
/// at 10, 64 521 and 35 418 steps (beds/README.md); the touchdown uses its
/// own `[dem] steps_per_collision`.
pub const STUDY_SETTLE_STEPS: Real = 10.0;

/// Background damping of the cohesive preset's unloading, 1/s: the
/// inverse of the gravity ramp's time constant ([`super::settle::UNLOAD_TAU_S`]),
/// so what the unloading stirs is damped as fast as the load comes off.
/// Measured on 30 000 grains in the bowl (beds/README.md): the unloading
/// ends with the ramp (0.62 s simulated against 1.43 s at the settling's
/// 5/s), bulk P 0.6420 against 0.6418, coordination 6.68 against 6.66.
pub const STUDY_UNLOAD_DAMPING_PER_S: Real = 1.0 / super::settle::UNLOAD_TAU_S;

/// The contact law's cohesion switched on when the cohesive preset's
/// unloading starts, Pa (with the shape factor [`STUDY_BOND_BETA`]): the
/// study's cohesive bed is cohesive from the start, so its contacts must
/// hold as its weight is taken off. Without it the 210 000-grain bowl,
/// unloaded from 2 m/s^2 to 1 micro-g, keeps no contact in its top 12 cm
/// (N_c 2.09 per bulk grain, a cube cut under the surface 0.00 contacts
/// per grain and no tensile strength; README "Cohesion"). 1 Pa is the
/// value tried on the 3 000-grain bowl (N_c 5.17 -> 5.70); it is far
/// under the campaign's contact cohesions (0-1 671 Pa), so the bed is the
/// same for every row.
pub const STUDY_BOND_COHESION_PA: Real = 1.0;

/// The shape factor while the cohesive preset settles: the law's cohesion
/// acts over beta^2 l^2, so the bonds need beta > 0; the study's grains'
/// 0.5. Rolling and twisting stay off (their coefficients are 0 while
/// settling), so the packing is the frictionless one.
pub const STUDY_BOND_BETA: Real = 0.5;

impl BedPreset {
    pub fn name(self) -> &'static str {
        match self {
            BedPreset::StudyPorous => "study-porous",
            BedPreset::StudySettled => "study-settled",
            BedPreset::StudyCohesive => "study-cohesive",
        }
    }

    /// The spec (before the command line's `--packing`, `--seed`, `--count`).
    pub fn spec(self) -> RawBedSpec {
        match self {
            BedPreset::StudyPorous => RawBedSpec {
                kind: Some(BedKind::Porous),
                box_m: Some([1.6, 1.6, 1.0]),
                r_min_m: Some(0.01),
                r_max_m: Some(0.01),
                // P 0.40 in 2.56 m^3 is 244 000 grains of 1 cm
                count: Some(300_000),
                ..RawBedSpec::default()
            },
            BedPreset::StudySettled => RawBedSpec {
                kind: Some(BedKind::Settled),
                count: Some(150_000),
                radius_m: Some(0.6),
                height_m: Some(0.6),
                settle: Some(RawSettleLaw {
                    mu_s: Some(STUDY_SETTLE_MU_S),
                    steps_per_collision: Some(STUDY_SETTLE_STEPS),
                    ..RawSettleLaw::default()
                }),
                deposit: Some(Deposit::Drop),
                settle_max_s: Some(1.0),
                ..RawBedSpec::default()
            },
            BedPreset::StudyCohesive => RawBedSpec {
                kind: Some(BedKind::Cohesive),
                count: Some(210_000),
                container: Some(Vessel::Bowl),
                radius_m: Some(0.45),
                // a 10 cm collar: the dropped pile (P ~0.6) stands about a
                // centimetre above the rim before it settles below it
                height_m: Some(0.55),
                r_min_m: Some(0.004),
                r_max_m: Some(0.006),
                exponent: Some(0.0),
                grain_density_kgm3: Some(2500.0),
                settle: Some(RawSettleLaw {
                    steps_per_collision: Some(STUDY_SETTLE_STEPS),
                    beta: Some(STUDY_BOND_BETA),
                    bond_cohesion_pa: Some(STUDY_BOND_COHESION_PA),
                    ..RawSettleLaw::default()
                }),
                // aimed low: a level surface (a uniform aim leaves it as
                // curved as the bowl, 6 cm higher at the wall than on the
                // axis; beds/README.md)
                deposit: Some(Deposit::Level),
                settle_max_s: Some(2.0),
                unload_damping_per_s: Some(STUDY_UNLOAD_DAMPING_PER_S),
                ..RawBedSpec::default()
            },
        }
    }
}

/// The longest `settle_max_s` (the settling gives up there anyway).
const MAX_SETTLE_S_SPEC: Real = super::settle::MAX_SETTLE_S;

/// Bennu's surface gravity, m/s^2 (the settled bed's target).
pub const BENNU_GRAVITY: Real = 7e-5;
/// One micro-g, m/s^2 (the study's cohesive bed).
pub const MICRO_G: Real = 9.81e-6;

impl Default for BedSpec {
    fn default() -> Self {
        BedSpec::default_for(BedKind::Settled)
    }
}

impl From<RawBedSpec> for BedSpec {
    fn from(r: RawBedSpec) -> Self {
        let d = BedSpec::default_for(r.kind.unwrap_or_default());
        let s = r.settle.unwrap_or_default();
        BedSpec {
            kind: d.kind,
            seed: r.seed.unwrap_or(d.seed),
            count: r.count.unwrap_or(d.count),
            r_min_m: r.r_min_m.unwrap_or(d.r_min_m),
            r_max_m: r.r_max_m.unwrap_or(d.r_max_m),
            exponent: r.exponent.unwrap_or(d.exponent),
            grain_density_kgm3: r.grain_density_kgm3.unwrap_or(d.grain_density_kgm3),
            radius_m: r.radius_m.unwrap_or(d.radius_m),
            height_m: r.height_m.unwrap_or(d.height_m),
            box_m: r.box_m.unwrap_or(d.box_m),
            target_packing: r.target_packing.unwrap_or(d.target_packing),
            settle_gravity_mps2: r.settle_gravity_mps2.unwrap_or(d.settle_gravity_mps2),
            gravity_mps2: r.gravity_mps2.unwrap_or(d.gravity_mps2),
            settle_damping_per_s: r.settle_damping_per_s.unwrap_or(d.settle_damping_per_s),
            rest_speed_mps: r.rest_speed_mps.unwrap_or(d.rest_speed_mps),
            relax_s: r.relax_s.unwrap_or(d.relax_s),
            settle: SettleLaw {
                law: GrainParams {
                    k_n: s.k_n.unwrap_or(d.settle.law.k_n),
                    eps_n: s.eps_n.unwrap_or(d.settle.law.eps_n),
                    eps_t: s.eps_t.unwrap_or(d.settle.law.eps_t),
                    mu_s: s.mu_s.unwrap_or(d.settle.law.mu_s),
                    mu_r: s.mu_r.unwrap_or(d.settle.law.mu_r),
                    mu_t: s.mu_t.unwrap_or(d.settle.law.mu_t),
                    beta: s.beta.unwrap_or(d.settle.law.beta),
                    cohesion_pa: 0.0,
                },
                steps_per_collision: s
                    .steps_per_collision
                    .unwrap_or(d.settle.steps_per_collision),
                bond_cohesion_pa: s.bond_cohesion_pa.unwrap_or(d.settle.bond_cohesion_pa),
            },
            // the defaults written out are the defaults: None, so that the
            // spec (and a cached bed's key) is the same either way
            vessel: r.container.filter(|v| *v != Vessel::Cylinder),
            deposit: r.deposit.filter(|v| *v != Deposit::Pour),
            settle_max_s: r.settle_max_s.or(d.settle_max_s),
            unload_damping_per_s: r.unload_damping_per_s.or(d.unload_damping_per_s),
        }
    }
}

/// A [`BedError::Spec`] naming `key`.
fn bad(key: &str, msg: String) -> Result<(), BedError> {
    Err(BedError::Spec {
        key: key.into(),
        msg,
    })
}

impl From<crate::check::FieldError> for BedError {
    fn from(e: crate::check::FieldError) -> Self {
        BedError::Spec {
            key: e.key,
            msg: e.msg,
        }
    }
}

/// `v` must be finite and > 0 (the shared check).
fn pos(key: &str, v: Real) -> Result<(), BedError> {
    crate::check::positive(key, v)?;
    Ok(())
}

/// `v` must be finite and >= 0 (the shared check).
fn nonneg(key: &str, v: Real) -> Result<(), BedError> {
    crate::check::non_negative(key, v)?;
    Ok(())
}

impl BedSpec {
    /// The defaults of a kind (see the module docs for the sizes and why).
    ///
    /// Settling (settled, cohesive): k_n = 5000 N/m keeps the overlaps
    /// under about 5% of the smallest radius at the 0.4 m/s terminal speed
    /// of the damped fall (2 m/s^2 / 5 1/s); eps_n = eps_t = 0.55 (the
    /// study's); mu_s = 0.5 and no rolling friction for the settled bed (a
    /// random packing near the study's 0.61), frictionless for the cohesive
    /// bed (random close packing, ~0.64).
    pub fn default_for(kind: BedKind) -> BedSpec {
        let settle = SettleLaw {
            law: GrainParams {
                k_n: 5000.0,
                eps_n: 0.55,
                eps_t: 0.55,
                mu_s: 0.5,
                mu_r: 0.0,
                mu_t: 0.0,
                beta: 0.0,
                cohesion_pa: 0.0,
            },
            steps_per_collision: 20.0,
            bond_cohesion_pa: 0.0,
        };
        let base = BedSpec {
            kind,
            seed: 1,
            count: 25_000,
            r_min_m: PowerLaw::STUDY.r_min,
            r_max_m: PowerLaw::STUDY.r_max,
            exponent: PowerLaw::STUDY.exponent,
            grain_density_kgm3: 2800.0,
            radius_m: 0.30,
            height_m: 0.60,
            box_m: [0.6, 0.6, 0.4],
            target_packing: 0.30,
            settle_gravity_mps2: 2.0,
            gravity_mps2: BENNU_GRAVITY,
            settle_damping_per_s: 5.0,
            rest_speed_mps: 1e-4,
            relax_s: 0.2,
            settle,
            vessel: None,
            deposit: None,
            settle_max_s: None,
            unload_damping_per_s: None,
        };
        match kind {
            BedKind::Settled => base,
            BedKind::Porous => BedSpec {
                count: 200_000,
                r_min_m: 0.01,
                r_max_m: 0.01,
                gravity_mps2: 0.0,
                settle_gravity_mps2: 0.0,
                ..base
            },
            BedKind::Cohesive => BedSpec {
                count: 30_000,
                r_min_m: 0.006,
                r_max_m: 0.009,
                exponent: 0.0,
                gravity_mps2: MICRO_G,
                settle: SettleLaw {
                    law: GrainParams {
                        mu_s: 0.0,
                        ..base.settle.law
                    },
                    ..base.settle
                },
                ..base
            },
        }
    }

    /// The size distribution.
    pub fn psd(&self) -> PowerLaw {
        PowerLaw {
            r_min: self.r_min_m,
            r_max: self.r_max_m,
            exponent: self.exponent,
        }
    }

    /// The container the spec asks for.
    pub fn container(&self) -> Container {
        match self.kind {
            BedKind::Porous => Container::Box {
                lx: self.box_m[0],
                ly: self.box_m[1],
                lz: self.box_m[2],
            },
            BedKind::Settled | BedKind::Cohesive => match self.vessel {
                Some(Vessel::Bowl) => Container::Bowl {
                    radius: self.radius_m,
                    height: self.height_m,
                },
                _ => Container::Cylinder {
                    radius: self.radius_m,
                    height: self.height_m,
                },
            },
        }
    }

    /// Checks every field; the error names the key (as in `[regolith.build]`).
    pub fn validate(&self) -> Result<(), BedError> {
        self.validate_grains()?;
        match self.kind {
            BedKind::Porous => self.validate_porous(),
            BedKind::Settled | BedKind::Cohesive => {
                self.validate_vessel()?;
                self.validate_settle_law()
            }
        }
    }

    /// The grains: size distribution, density and count.
    fn validate_grains(&self) -> Result<(), BedError> {
        pos("r_min_m", self.r_min_m)?;
        pos("r_max_m", self.r_max_m)?;
        if self.r_max_m < self.r_min_m {
            return bad(
                "r_max_m",
                format!("must be >= r_min_m ({} < {})", self.r_max_m, self.r_min_m),
            );
        }
        if self.r_max_m > 3.0 * self.r_min_m + 1e-12 {
            return bad(
                "r_max_m",
                format!(
                    "at most 3 r_min_m (got {} and {}): wider distributions need a smaller time step than the settling law's rule assumes",
                    self.r_max_m, self.r_min_m
                ),
            );
        }
        if !self.exponent.is_finite() {
            return bad("exponent", "must be finite".into());
        }
        pos("grain_density_kgm3", self.grain_density_kgm3)?;
        if self.count == 0 || self.count > 2_000_000 {
            return bad(
                "count",
                format!("must be 1 to 2 000 000 (got {})", self.count),
            );
        }
        Ok(())
    }

    /// A porous bed: no settling keys, its box and its target packing.
    fn validate_porous(&self) -> Result<(), BedError> {
        if self.vessel.is_some() {
            return bad(
                "container",
                "applies to settled and cohesive beds (a porous bed grows in its box_m)".into(),
            );
        }
        if self.deposit.is_some() {
            return bad(
                "deposit",
                "applies to settled and cohesive beds (a porous bed is grown)".into(),
            );
        }
        if self.settle_max_s.is_some() {
            return bad(
                "settle_max_s",
                "applies to settled and cohesive beds (a porous bed is not settled)".into(),
            );
        }
        if self.unload_damping_per_s.is_some() {
            return bad(
                "unload_damping_per_s",
                "applies to settled and cohesive beds (a porous bed is not settled)".into(),
            );
        }
        for (k, v) in self.box_m.iter().enumerate() {
            pos("box_m", *v)?;
            if *v < 6.0 * self.r_max_m {
                return bad(
                    "box_m",
                    format!(
                        "side {k} ({v} m) must be at least 6 r_max_m (the 3 r neighbourhood of the growth)"
                    ),
                );
            }
        }
        if !(0.15..=0.40).contains(&self.target_packing) {
            return bad(
                "target_packing",
                format!(
                    "must be 0.15 to 0.40, the study's range (growth by attachment jams near 0.40; got {})",
                    self.target_packing
                ),
            );
        }
        nonneg("gravity_mps2", self.gravity_mps2)?;
        Ok(())
    }

    /// A settled or cohesive bed's vessel, gravities, damping and settling
    /// time.
    fn validate_vessel(&self) -> Result<(), BedError> {
        pos("radius_m", self.radius_m)?;
        pos("height_m", self.height_m)?;
        if self.radius_m < 4.0 * self.r_max_m {
            return bad(
                "radius_m",
                format!("must be at least 4 r_max_m (got {})", self.radius_m),
            );
        }
        if self.vessel == Some(Vessel::Bowl) && self.height_m < self.radius_m {
            return bad(
                "height_m",
                format!(
                    "a bowl's walls reach its rim at radius_m ({}) and a collar above it up to height_m: height_m must be >= radius_m (got {})",
                    self.radius_m, self.height_m
                ),
            );
        }
        if self.vessel == Some(Vessel::Bowl) && !self.deposit.is_some_and(Deposit::dropped) {
            return bad(
                "container",
                "a bowl needs deposit = \"drop\" or \"level\" (a pour is inserted above the rim, where the bowl has no wall)".into(),
            );
        }
        pos("settle_gravity_mps2", self.settle_gravity_mps2)?;
        nonneg("gravity_mps2", self.gravity_mps2)?;
        if self.gravity_mps2 > self.settle_gravity_mps2 {
            return bad(
                "gravity_mps2",
                format!(
                    "must not exceed settle_gravity_mps2 ({} > {})",
                    self.gravity_mps2, self.settle_gravity_mps2
                ),
            );
        }
        nonneg("settle_damping_per_s", self.settle_damping_per_s)?;
        if let Some(c) = self.unload_damping_per_s {
            nonneg("unload_damping_per_s", c)?;
        }
        if let Some(t) = self.settle_max_s {
            if !(t >= 0.2 && t <= MAX_SETTLE_S_SPEC) {
                return bad(
                    "settle_max_s",
                    format!("must be 0.2 to {MAX_SETTLE_S_SPEC} s (got {t})"),
                );
            }
        }
        pos("rest_speed_mps", self.rest_speed_mps)?;
        nonneg("relax_s", self.relax_s)?;
        Ok(())
    }

    /// The settling contact law (`settle.*`).
    fn validate_settle_law(&self) -> Result<(), BedError> {
        let l = &self.settle;
        super::grains::check(&l.law, "settle")?;
        nonneg("settle.bond_cohesion_pa", l.bond_cohesion_pa)?;
        if l.bond_cohesion_pa > 0.0 && l.law.beta == 0.0 {
            return bad(
                "settle.bond_cohesion_pa",
                "needs settle.beta > 0: the law's cohesion is c beta^2 l^2".into(),
            );
        }
        if !(l.steps_per_collision >= 5.0 && l.steps_per_collision.is_finite()) {
            return bad(
                "settle.steps_per_collision",
                format!("must be >= 5 (got {})", l.steps_per_collision),
            );
        }
        Ok(())
    }

    /// A spec from a TOML table such as `[regolith.build]`.
    pub fn from_toml(v: toml::Value) -> Result<BedSpec, BedError> {
        let raw: RawBedSpec = v.try_into().map_err(|e: toml::de::Error| BedError::Spec {
            key: "regolith.build".into(),
            msg: e.to_string().trim_end().to_string(),
        })?;
        let s = BedSpec::from(raw);
        s.validate()?;
        Ok(s)
    }

    /// The canonical one-line JSON of the spec (what a bed file stores and
    /// [`load_or_build`] compares).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a spec serialises")
    }
}

/// The container, floor at z = 0, open top.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Container {
    /// axis = z through (0, 0)
    Cylinder { radius: Real, height: Real },
    /// [-lx/2, lx/2] x [-ly/2, ly/2] x [0, lz]
    Box { lx: Real, ly: Real, lz: Real },
    /// a hemispherical bowl: the lower half of the sphere of `radius`
    /// centred at (0, 0, radius), its bottom at the origin, its rim at
    /// z = radius; above the rim a cylindrical collar of the same radius up
    /// to `height` (where a dropped pile, looser than the settled bed, may
    /// stand before it settles into the bowl)
    Bowl { radius: Real, height: Real },
}

impl Container {
    /// Floor and side walls (open top) as fixed DEM walls.
    pub fn walls(&self) -> Vec<Wall> {
        let plane = |point: Vec3, normal: Vec3| Wall::fixed(Shape::Plane { point, normal });
        if let Container::Bowl { radius, height } = *self {
            let mut w = vec![Wall::fixed(Shape::Bowl {
                center: Vec3::new(0.0, 0.0, radius),
                axis: Vec3::z(),
                radius,
            })];
            if height > radius {
                w.push(Wall::fixed(Shape::Cylinder {
                    center: Vec3::new(0.0, 0.0, 0.5 * (radius + height)),
                    axis: Vec3::z(),
                    radius,
                    half_length: 0.5 * (height - radius),
                    inside: true,
                }));
            }
            return w;
        }
        let mut w = vec![plane(Vec3::zeros(), Vec3::z())];
        match *self {
            Container::Cylinder { radius, height } => w.push(Wall::fixed(Shape::Cylinder {
                center: Vec3::new(0.0, 0.0, 0.5 * height),
                axis: Vec3::z(),
                radius,
                half_length: 0.5 * height,
                inside: true,
            })),
            Container::Box { lx, ly, .. } => {
                let (hx, hy) = (0.5 * lx, 0.5 * ly);
                w.push(plane(Vec3::new(-hx, 0.0, 0.0), Vec3::x()));
                w.push(plane(Vec3::new(hx, 0.0, 0.0), -Vec3::x()));
                w.push(plane(Vec3::new(0.0, -hy, 0.0), Vec3::y()));
                w.push(plane(Vec3::new(0.0, hy, 0.0), -Vec3::y()));
            }
            Container::Bowl { .. } => unreachable!("returned above"),
        }
        w
    }

    /// Horizontal cross-section at height z, m^2 (a bowl's widens up to
    /// its rim; above the rim, the rim's).
    pub fn area_at(&self, z: Real) -> Real {
        use std::f64::consts::PI;
        match *self {
            Container::Cylinder { radius, .. } => PI * radius * radius,
            Container::Box { lx, ly, .. } => lx * ly,
            Container::Bowl { radius, .. } => {
                let t = z.clamp(0.0, radius);
                PI * t * (2.0 * radius - t)
            }
        }
    }

    /// The container's volume below height z, m^3 (a bowl's: the
    /// spherical cap pi z^2 (3R - z) / 3 up to the rim, a cylinder of the
    /// rim's section above).
    pub fn volume_below(&self, z: Real) -> Real {
        use std::f64::consts::PI;
        let z = z.max(0.0);
        match *self {
            Container::Bowl { radius, .. } => {
                let t = z.min(radius);
                PI * t * t * (3.0 * radius - t) / 3.0 + (z - t) * PI * radius * radius
            }
            _ => self.area_at(z) * z,
        }
    }

    /// The same container with its side wall at least `h` high (a box as it is).
    pub fn raised_to(self, h: Real) -> Container {
        match self {
            Container::Cylinder { radius, height } => Container::Cylinder {
                radius,
                height: height.max(h),
            },
            Container::Bowl { radius, height } => Container::Bowl {
                radius,
                height: height.max(h),
            },
            c => c,
        }
    }

    /// Wall height (box: lz).
    pub fn height(&self) -> Real {
        match *self {
            Container::Cylinder { height, .. } | Container::Bowl { height, .. } => height,
            Container::Box { lz, .. } => lz,
        }
    }

    /// (lo, hi) per axis of the bounding box.
    pub fn bounds(&self) -> [(Real, Real); 3] {
        match *self {
            Container::Cylinder { radius, height } | Container::Bowl { radius, height } => {
                [(-radius, radius), (-radius, radius), (0.0, height)]
            }
            Container::Box { lx, ly, lz } => {
                [(-0.5 * lx, 0.5 * lx), (-0.5 * ly, 0.5 * ly), (0.0, lz)]
            }
        }
    }
}

/// Per-cell packing of a bed (cubes of `cell_m` fully inside the bulk region).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Homogeneity {
    pub cell_m: Real,
    pub cells: usize,
    pub mean: Real,
    /// population standard deviation of the cell packing fractions
    pub sd: Real,
    /// largest |cell P - mean|
    pub max_dev: Real,
}

/// What was measured on a bed when it was built (stored in its file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Measured {
    /// bulk packing fraction ([`Bed::packing_fraction`])
    pub packing: Real,
    /// solid volume over the container's volume up to the surface (box: the whole box)
    pub packing_global: Real,
    /// mean contacts per bulk grain at `contact_tol`
    pub coordination: Real,
    pub contact_tol: Real,
    pub surface_z_m: Real,
    /// settled kinds: the largest grain speed at the end of the undamped relaxation, m/s
    pub max_speed_mps: Option<Real>,
    /// settled kinds: kinetic energy (translation + rotation) per grain then, J
    pub kinetic_energy_per_grain_j: Option<Real>,
    /// settled kinds: simulated time of the whole settling, s
    pub settle_sim_s: Option<Real>,
    pub settle_steps: Option<u64>,
    /// dropped beds: the largest overlap the deposition left (over the
    /// smaller radius) and the grains it left still rolling (at its step
    /// cap), before the DEM settled them
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deposit_max_overlap: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deposit_unsettled: Option<usize>,
    /// settled kinds: simulated time of the fall and settle, the unloading
    /// and the undamped relaxation, s
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settle_phases_s: Option<[Real; 3]>,
    /// porous: per-cell packing (5 cm cells)
    pub homogeneity: Option<Homogeneity>,
}

/// A built bed: the grains in input order, their container and what was measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Bed {
    pub spec: BedSpec,
    pub pos: Vec<Vec3>,
    pub radius: Vec<Real>,
    pub container: Container,
    pub measured: Measured,
    /// the twin version that built it
    pub twin_version: String,
}

/// A problem with a bed: its spec, its file, or its build.
#[derive(Debug, thiserror::Error)]
pub enum BedError {
    #[error("{file}: cannot read: {err}")]
    Read { file: String, err: std::io::Error },
    #[error("{file}: cannot write: {err}")]
    Write { file: String, err: std::io::Error },
    #[error("{file} line {line}: {msg}")]
    Format {
        file: String,
        line: usize,
        msg: String,
    },
    #[error("`{key}`: {msg}")]
    Spec { key: String, msg: String },
    #[error(
        "{file} was built from a different spec ({diff}); rebuild it with `twin bed build [SCENARIO] --force --out {file}`, or delete it"
    )]
    Stale { file: String, diff: String },
    #[error("building the {kind} bed: {msg}")]
    Build { kind: &'static str, msg: String },
}

impl BedError {
    /// True for bad input (a spec, or a file that is missing, unreadable or
    /// malformed): exit code 2 in the CLI; false for a failed build or write.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            BedError::Read { .. }
                | BedError::Format { .. }
                | BedError::Spec { .. }
                | BedError::Stale { .. }
        )
    }
}

impl From<lammps::BedError> for BedError {
    fn from(e: lammps::BedError) -> Self {
        match e {
            lammps::BedError::Io { file, err } => BedError::Read { file, err },
            lammps::BedError::Format { file, line, msg } => BedError::Format { file, line, msg },
        }
    }
}

/// The title line of every twin bed file starts with this.
pub const TITLE_MAGIC: &str = "twin bed v1";
const META_SPEC: &str = "# twin-bed-spec ";
const META_MEASURED: &str = "# twin-bed-measured ";
const META_VERSION: &str = "# twin-bed-version ";
/// LIGGGHTS 3.8 aborts on header lines of 256 characters or more (tried):
/// the metadata JSON is split over comment lines of at most this many.
const META_CHUNK: usize = 180;

/// The twin version stamped into bed files.
pub const TWIN_VERSION: &str = env!("CARGO_PKG_VERSION");

impl Bed {
    /// Grains as DEM particles (input order, density from the spec).
    pub fn particles(&self) -> Particles {
        let mut p = Particles::with_capacity(self.pos.len());
        for (x, r) in self.pos.iter().zip(&self.radius) {
            p.push_sphere(*x, *r, self.spec.grain_density_kgm3);
        }
        p
    }

    /// The container's floor and side walls (open top).
    pub fn walls(&self) -> Vec<Wall> {
        self.container.walls()
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Write the bed: LAMMPS data (`atom_style sphere`, readable by LAMMPS
    /// and LIGGGHTS as is) with the spec, the measurements and the twin
    /// version as JSON in `# twin-bed-*` header comments. Atomic: written
    /// to a temporary file beside it, then renamed.
    pub fn save(&self, path: &Path) -> Result<(), BedError> {
        let file = path.display().to_string();
        let werr = |err| BedError::Write {
            file: file.clone(),
            err,
        };
        let title = format!(
            "{TITLE_MAGIC} (twin {}): {} bed, {} grains, P {:.4}; metadata in the twin-bed comments below",
            self.twin_version,
            self.spec.kind.name(),
            self.len(),
            self.measured.packing
        );
        let mut comments = vec![];
        let mut chunks = |prefix: &str, json: &str| {
            let mut rest = json;
            while !rest.is_empty() {
                let mut k = rest.len().min(META_CHUNK);
                while !rest.is_char_boundary(k) {
                    k -= 1;
                }
                comments.push(format!("{prefix}{}", &rest[..k]));
                rest = &rest[k..];
            }
        };
        chunks(META_VERSION, &self.twin_version);
        chunks(META_SPEC, &self.spec.to_json());
        chunks(
            META_MEASURED,
            &serde_json::to_string(&self.measured).expect("serialises"),
        );
        let rho = self.spec.grain_density_kgm3;
        let rows: Vec<(Real, Real, Vec3)> = self
            .pos
            .iter()
            .zip(&self.radius)
            .map(|(x, r)| (2.0 * r, rho, *x))
            .collect();
        let mut bounds = self.container.bounds();
        // LAMMPS wants every atom inside the box: raise its top over the grains
        let top = self
            .pos
            .iter()
            .zip(&self.radius)
            .map(|(x, r)| x.z + r)
            .fold(bounds[2].1, Real::max);
        bounds[2].1 = top;
        if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(werr)?;
        }
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bed".into());
        let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        let r = lammps::write_spheres(&tmp, &title, &comments, bounds, &rows)
            .and_then(|_| std::fs::rename(&tmp, path));
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r.map_err(werr)
    }

    /// Read a bed file written by [`Bed::save`]; errors name the file and line.
    pub fn load(path: &Path) -> Result<Bed, BedError> {
        Ok(read_bed(path)?.0)
    }

    /// Parse bed file text; `file` names it in errors. Also returns the
    /// stored spec JSON exactly as written (what caching compares).
    pub fn parse(text: &str, file: &str) -> Result<(Bed, String), BedError> {
        let bad = |line: usize, msg: String| BedError::Format {
            file: file.into(),
            line,
            msg,
        };
        let title = text.lines().next().unwrap_or("").trim();
        if !title.starts_with(TITLE_MAGIC) {
            return Err(bad(
                1,
                format!(
                    "not a twin bed file: the title does not start with `{TITLE_MAGIC}` (got `{}`); build one with `twin bed build`",
                    title.chars().take(60).collect::<String>()
                ),
            ));
        }
        let (mut spec_s, mut meas_s, mut ver) = (String::new(), String::new(), String::new());
        let (mut spec_at, mut meas_at) = (0, 0);
        for (i, l) in text.lines().enumerate().skip(1) {
            let l = l.trim_end_matches('\r');
            if l.trim_start().starts_with("Atoms") {
                break;
            }
            if let Some(c) = l.strip_prefix(META_SPEC) {
                spec_at = if spec_at == 0 { i + 1 } else { spec_at };
                spec_s.push_str(c);
            } else if let Some(c) = l.strip_prefix(META_MEASURED) {
                meas_at = if meas_at == 0 { i + 1 } else { meas_at };
                meas_s.push_str(c);
            } else if let Some(c) = l.strip_prefix(META_VERSION) {
                ver.push_str(c);
            }
        }
        if spec_at == 0 {
            return Err(bad(
                2,
                format!(
                    "no `{}` header lines: the bed's spec is missing",
                    META_SPEC.trim()
                ),
            ));
        }
        let spec: BedSpec = serde_json::from_str(&spec_s)
            .map_err(|e| bad(spec_at, format!("bad bed spec JSON: {e}")))?;
        spec.validate()
            .map_err(|e| bad(spec_at, format!("stored spec: {e}")))?;
        let measured: Measured = if meas_at == 0 {
            Measured::default()
        } else {
            serde_json::from_str(&meas_s)
                .map_err(|e| bad(meas_at, format!("bad measurements JSON: {e}")))?
        };
        let data = lammps::parse_data(text, file)?;
        let p = &data.particles;
        // line of the k-th atom row, for messages
        let row_line = |k: usize| -> usize {
            let mut in_atoms = false;
            let mut n = 0;
            for (i, l) in text.lines().enumerate() {
                let t = l.split('#').next().unwrap_or("").trim();
                if !in_atoms {
                    in_atoms = t.starts_with("Atoms");
                    continue;
                }
                if t.is_empty() {
                    continue;
                }
                if n == k {
                    return i + 1;
                }
                n += 1;
            }
            0
        };
        let container = spec.container();
        let (rlo, rhi) = (spec.r_min_m, spec.r_max_m);
        let rho = spec.grain_density_kgm3;
        for k in 0..p.len() {
            let r = p.radius[k];
            if r < rlo * (1.0 - 1e-12) || r > rhi * (1.0 + 1e-12) {
                return Err(bad(
                    row_line(k),
                    format!("radius {r} m outside the spec's {rlo} to {rhi} m"),
                ));
            }
            let rho_k = p.mass[k] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
            if ((rho_k - rho) / rho).abs() > 1e-9 {
                return Err(bad(
                    row_line(k),
                    format!("density {rho_k} differs from the spec's grain_density_kgm3 {rho}"),
                ));
            }
        }
        if spec.kind != BedKind::Porous && p.len() != spec.count {
            let at = text
                .lines()
                .position(|l| l.split('#').next().unwrap_or("").trim().ends_with(" atoms"))
                .map_or(1, |i| i + 1);
            return Err(bad(
                at,
                format!("{} atoms, the spec's count is {}", p.len(), spec.count),
            ));
        }
        Ok((
            Bed {
                spec,
                pos: p.pos.clone(),
                radius: p.radius.clone(),
                container,
                measured,
                twin_version: ver,
            },
            spec_s,
        ))
    }
}

fn read_bed(path: &Path) -> Result<(Bed, String), BedError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|err| BedError::Read {
        file: file.clone(),
        err,
    })?;
    Bed::parse(&text, &file)
}

/// Build a bed from its spec (deterministic for a seed, whatever the
/// number of threads). `progress` receives the fraction done, 0 to 1.
pub fn build(spec: &BedSpec, progress: Option<&dyn Fn(Real)>) -> Result<Bed, BedError> {
    spec.validate()?;
    let (pos, radius, mut measured) = match spec.kind {
        BedKind::Porous => {
            let (pos, radius) = super::growth::grow(spec, progress)?;
            (pos, radius, Measured::default())
        }
        BedKind::Settled | BedKind::Cohesive => {
            let s = super::settle::settle(spec, progress)?;
            let m = Measured {
                max_speed_mps: Some(s.max_speed),
                kinetic_energy_per_grain_j: Some(s.ke_per_grain),
                settle_sim_s: Some(s.sim_time),
                settle_steps: Some(s.steps),
                settle_phases_s: Some(s.phase_s),
                deposit_max_overlap: s.deposit.map(|d| d.0),
                deposit_unsettled: s.deposit.map(|d| d.1),
                ..Measured::default()
            };
            (s.pos, s.radius, m)
        }
    };
    let mut bed = Bed {
        spec: spec.clone(),
        pos,
        radius,
        container: spec.container(),
        measured: Measured::default(),
        twin_version: TWIN_VERSION.to_string(),
    };
    measured.surface_z_m = bed.surface_z();
    measured.packing = bed.packing_fraction();
    measured.packing_global = bed.packing_global();
    measured.contact_tol = DEFAULT_CONTACT_TOL;
    measured.coordination = bed.coordination_number(DEFAULT_CONTACT_TOL);
    if spec.kind == BedKind::Porous {
        measured.homogeneity = Some(bed.homogeneity(HOMOGENEITY_CELL));
    }
    bed.measured = measured;
    if let Some(f) = progress {
        f(1.0);
    }
    Ok(bed)
}

/// Two grains count as touching when their gap is below this fraction of
/// the sum of their radii (beds relaxed at micro-gravity barely overlap).
pub const DEFAULT_CONTACT_TOL: Real = 0.01;
/// Cell edge of the homogeneity check, m (physics.md section 4: 5 cm).
pub const HOMOGENEITY_CELL: Real = 0.05;

/// The bed at `path` if its stored spec equals `spec`; an error naming the
/// file if it was built from another spec; else build it, save it
/// (creating the directory, atomically) and return it.
pub fn load_or_build(
    path: &Path,
    spec: &BedSpec,
    progress: Option<&dyn Fn(Real)>,
) -> Result<Bed, BedError> {
    if path.exists() {
        let (bed, stored) = read_bed(path)?;
        let want = spec.to_json();
        if stored == want {
            return Ok(bed);
        }
        return Err(BedError::Stale {
            file: path.display().to_string(),
            diff: spec_diff(&stored, &want),
        });
    }
    let bed = build(spec, progress)?;
    bed.save(path)?;
    Ok(bed)
}

/// The keys where two spec JSON texts differ, "key stored -> wanted".
fn spec_diff(stored: &str, want: &str) -> String {
    let (a, b) = match (
        serde_json::from_str::<serde_json::Value>(stored),
        serde_json::from_str::<serde_json::Value>(want),
    ) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return "the stored spec does not parse".into(),
    };
    let out = crate::state::json_diff(&a, &b);
    if out.is_empty() {
        "the stored spec text differs in formatting only".into()
    } else {
        out.join(", ")
    }
}
