//! Regolith beds: bed files, and (with the DEM touchdown) bed builders and
//! bulk tests. Owns: reading and writing beds in the LAMMPS data format
//! (`atom_style sphere`: id type diameter density x y z), so the twin and
//! the peer codes (LAMMPS, LIGGGHTS) read the identical bed; the
//! angle-of-repose test and the study's friction calibration table ([`repose`]).
//! May use: `dem`, `math`.

pub mod lammps;
pub mod psd;

/// A bed ready for the DEM touchdown, from its file (built first from
/// `build` when the file is absent). Placeholder until the bed builders land.
pub fn bed_input(
    path: &std::path::Path,
    _build: Option<&toml::Value>,
) -> Result<crate::touchdown::BedInput, String> {
    Err(format!(
        "{}: bed files are not supported yet",
        path.display()
    ))
}
pub mod repose;
