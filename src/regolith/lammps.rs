//! LAMMPS data files with `atom_style sphere` columns (id type diameter
//! density x y z), as the impact bench ships them, and their `.vars` side files.

use crate::dem::Particles;
use crate::math::{Real, Vec3};
use std::collections::BTreeMap;
use std::path::Path;

/// A bed read from a data file.
#[derive(Debug, Clone)]
pub struct Bed {
    /// the first line of the file
    pub title: String,
    /// box bounds (lo, hi) per axis
    pub bounds: [(Real, Real); 3],
    pub particles: Particles,
}

/// A problem with a bed file, naming the file and line.
#[derive(Debug, thiserror::Error)]
pub enum BedError {
    #[error("{file}: cannot read: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{file} line {line}: {msg}")]
    Format {
        file: String,
        line: usize,
        msg: String,
    },
}

/// Read a LAMMPS data file (atom_style sphere).
pub fn read_data(path: &Path) -> Result<Bed, BedError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|err| BedError::Io {
        file: file.clone(),
        err,
    })?;
    parse_data(&text, &file)
}

/// Parse LAMMPS data text; `file` names it in errors.
pub fn parse_data(text: &str, file: &str) -> Result<Bed, BedError> {
    let bad = |line: usize, msg: String| BedError::Format {
        file: file.into(),
        line,
        msg,
    };
    let mut lines = text.lines().enumerate();
    let title = lines
        .next()
        .map(|(_, l)| l.trim().to_string())
        .unwrap_or_default();
    let mut n_atoms: Option<usize> = None;
    let mut bounds = [(0.0, 0.0); 3];
    let mut seen = [false; 3];
    let mut atoms_at = None;
    for (i, l) in lines.by_ref() {
        let l = l.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() >= 2 && w[1] == "atoms" {
            n_atoms = Some(
                w[0].parse()
                    .map_err(|_| bad(i + 1, format!("bad atom count `{}`", w[0])))?,
            );
        } else if w.len() >= 4 && ["xlo", "ylo", "zlo"].contains(&w[2]) {
            let k = ["xlo", "ylo", "zlo"]
                .iter()
                .position(|x| *x == w[2])
                .unwrap();
            let lo: Real = w[0]
                .parse()
                .map_err(|_| bad(i + 1, format!("bad bound `{}`", w[0])))?;
            let hi: Real = w[1]
                .parse()
                .map_err(|_| bad(i + 1, format!("bad bound `{}`", w[1])))?;
            bounds[k] = (lo, hi);
            seen[k] = true;
        } else if w[0] == "Atoms" {
            if let Some(style) = l.split('#').nth(1) {
                if !style.contains("sphere") {
                    return Err(bad(
                        i + 1,
                        format!("atom style `{}` is not `sphere`", style.trim()),
                    ));
                }
            }
            atoms_at = Some(i + 1);
            break;
        }
    }
    let n = n_atoms.ok_or_else(|| bad(1, "no `N atoms` line in the header".into()))?;
    if !seen.iter().all(|s| *s) {
        return Err(bad(1, "missing xlo/ylo/zlo box bounds".into()));
    }
    let at = atoms_at.ok_or_else(|| bad(1, "no `Atoms` section".into()))?;
    let mut rows: Vec<(u64, Real, Real, Vec3)> = Vec::with_capacity(n);
    for (i, l) in lines {
        let l = l.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            if rows.is_empty() {
                continue;
            }
            if rows.len() == n {
                break;
            }
            continue;
        }
        if l.chars().next().is_some_and(|c| c.is_alphabetic()) {
            break; // next section (Velocities, ...)
        }
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() < 7 {
            return Err(bad(
                i + 1,
                format!(
                    "{} columns, need 7 (id type diameter density x y z)",
                    w.len()
                ),
            ));
        }
        let num = |k: usize, what: &str| -> Result<Real, BedError> {
            w[k].parse::<Real>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(i + 1, format!("bad {what} `{}`", w[k])))
        };
        let id: u64 = w[0]
            .parse()
            .map_err(|_| bad(i + 1, format!("bad id `{}`", w[0])))?;
        let d = num(2, "diameter")?;
        let rho = num(3, "density")?;
        if !(d > 0.0 && rho > 0.0) {
            return Err(bad(
                i + 1,
                format!("diameter {d} and density {rho} must be > 0"),
            ));
        }
        rows.push((
            id,
            d,
            rho,
            Vec3::new(num(4, "x")?, num(5, "y")?, num(6, "z")?),
        ));
        if rows.len() > n {
            return Err(bad(i + 1, format!("more atoms than the {n} announced")));
        }
    }
    if rows.len() != n {
        return Err(bad(
            at,
            format!("{} atoms in the Atoms section, header says {n}", rows.len()),
        ));
    }
    rows.sort_by_key(|r| r.0);
    let mut particles = Particles::with_capacity(n);
    for (_, d, rho, x) in rows {
        particles.push_sphere(x, 0.5 * d, rho);
    }
    Ok(Bed {
        title,
        bounds,
        particles,
    })
}

/// Write a bed in the same format (shortest round-trip floats, ids from 1).
pub fn write_data(
    path: &Path,
    title: &str,
    bounds: [(Real, Real); 3],
    p: &Particles,
) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{title}\n\n{} atoms\n1 atom types\n", p.len())?;
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        writeln!(w, "{:?} {:?} {name}lo {name}hi", bounds[k].0, bounds[k].1)?;
    }
    writeln!(w, "\nAtoms # sphere\n")?;
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&k| p.id[k]);
    for (n, k) in order.into_iter().enumerate() {
        let r = p.radius[k];
        let rho = p.mass[k] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
        let x = p.pos[k];
        writeln!(
            w,
            "{} 1 {:?} {:?} {:?} {:?} {:?}",
            n + 1,
            2.0 * r,
            rho,
            x.x,
            x.y,
            x.z
        )?;
    }
    w.flush()
}

/// Write spheres in the same format with header comment lines (each
/// written as is, so each should start with `#`; keep lines under 256
/// characters, which LIGGGHTS 3.8 needs). Rows: (diameter, density, position),
/// ids from 1 in row order.
pub fn write_spheres(
    path: &Path,
    title: &str,
    comments: &[String],
    bounds: [(Real, Real); 3],
    rows: &[(Real, Real, Vec3)],
) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{title}")?;
    for c in comments {
        writeln!(w, "{c}")?;
    }
    writeln!(w, "\n{} atoms\n1 atom types\n", rows.len())?;
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        writeln!(w, "{:?} {:?} {name}lo {name}hi", bounds[k].0, bounds[k].1)?;
    }
    writeln!(w, "\nAtoms # sphere\n")?;
    for (n, (d, rho, x)) in rows.iter().enumerate() {
        writeln!(w, "{} 1 {d:?} {rho:?} {:?} {:?} {:?}", n + 1, x.x, x.y, x.z)?;
    }
    w.flush()
}

/// Read a `.vars` side file (`key=value` lines).
pub fn read_vars(path: &Path) -> Result<BTreeMap<String, Real>, BedError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|err| BedError::Io {
        file: file.clone(),
        err,
    })?;
    let mut out = BTreeMap::new();
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let (k, v) = l.split_once('=').ok_or_else(|| BedError::Format {
            file: file.clone(),
            line: i + 1,
            msg: format!("expected key=value, got `{l}`"),
        })?;
        let v: Real = v.trim().parse().map_err(|_| BedError::Format {
            file: file.clone(),
            line: i + 1,
            msg: format!("`{}` is not a number", v.trim()),
        })?;
        out.insert(k.trim().to_string(), v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "Settled bed\n\n2 atoms\n1 atom types\n\n0 0.6 xlo xhi\n0 0.6 ylo yhi\n0 1.2 zlo zhi\n\nAtoms\n\n2 1 0.02 2800.0 0.1 0.2 0.3\n1 1 0.01 2800.0 0.4 0.5 0.6\n";

    #[test]
    fn parses_and_round_trips() {
        let b = parse_data(SAMPLE, "s.data").unwrap();
        assert_eq!(b.particles.len(), 2);
        assert_eq!(b.particles.radius[0], 0.005); // sorted by id
        assert_eq!(b.bounds[2], (0.0, 1.2));
        let m = 2800.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.005f64.powi(3);
        assert!((b.particles.mass[0] - m).abs() < 1e-18);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.data");
        write_data(&p, "copy", b.bounds, &b.particles).unwrap();
        let c = read_data(&p).unwrap();
        assert_eq!(c.particles.pos, b.particles.pos);
        assert_eq!(c.particles.radius, b.particles.radius);
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse_data(&SAMPLE.replace("0.4 0.5 0.6", "0.4 x 0.6"), "s.data")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.data line 13") && e.contains("bad y"),
            "{e}"
        );
        let e = parse_data(&SAMPLE.replace("2 atoms", "3 atoms"), "s.data")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("2 atoms in the Atoms section, header says 3"),
            "{e}"
        );
    }
}
