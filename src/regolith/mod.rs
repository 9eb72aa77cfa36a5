//! Regolith beds: bed builders (settled, porous at a target P, cohesive),
//! bed files, and bulk measurements (packing, coordination, homogeneity).
//! Owns: reading and writing beds in the LAMMPS data format
//! (`atom_style sphere`: id type diameter density x y z), so the twin and
//! the peer codes (LAMMPS, LIGGGHTS) read the identical bed; the
//! angle-of-repose test and the study's friction calibration table ([`repose`]).
//! May use: `dem`, `math`, `rng`.

pub mod bed;
mod cells;
pub mod deposit;
pub mod grains;
pub mod growth;
pub mod lammps;
mod measure;
pub mod psd;
pub mod repose;
pub mod settle;
pub mod tensile;

pub use bed::{
    build, load_or_build, Bed, BedError, BedKind, BedSpec, Container, Deposit, Measured, Vessel,
};
pub use measure::SURFACE_RING_TOPS;
