//! Checkpoint files (`twin run --checkpoint`, `--resume`): a run's state
//! (the bytes [`crate::session`] takes at an output sample) with a header
//! that says which run it belongs to, written atomically, with a checksum.
//!
//! Format, version [`FORMAT_VERSION`], little-endian:
//!
//! | bytes | what |
//! | --- | --- |
//! | 8 | magic `TWINCKPT` |
//! | 4 | format version (u32) |
//! | 8 + n | header length (u64), header as JSON ([`Header`]) |
//! | 8 + m | state length (u64), the state ([`crate::state`] sections: session, summary, model with its grains, contacts and neighbour lists, observers with the bag's position and the sensor noise generator) |
//! | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! A checkpoint is refused, with the reason named, when the magic, the
//! version or the checksum is wrong, or when it comes from another twin
//! version, another build of the same version (the executable's CRC-32),
//! or another scenario (the resolved scenario, key by key).

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"TWINCKPT";

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{file}: {msg}")]
    Io { file: String, msg: String },
    #[error("{file}: not a twin checkpoint ({msg})")]
    Format { file: String, msg: String },
    #[error("{file}: from another run: {msg}")]
    Mismatch { file: String, msg: String },
}

/// Which run a checkpoint belongs to, and where it stood.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// the twin version that wrote it
    pub twin: String,
    /// CRC-32 of the executable that wrote it
    pub build: String,
    /// the scenario file as given on the command line
    pub scenario_file: String,
    /// its `--set KEY=VALUE` overrides, as given
    pub set: Vec<String>,
    /// the resolved scenario (as the bag's `/twin/scenario`, less where it
    /// was read from)
    pub scenario: serde_json::Value,
    /// the bag the run writes
    pub bag: String,
    /// steps done and simulated time at the checkpoint
    pub step: u64,
    pub t_s: f64,
    /// wall seconds between checkpoints the run was asked for
    pub every_s: f64,
    /// wall seconds the run has taken up to the checkpoint, over all its resumes
    #[serde(default)]
    pub wall_s: f64,
    pub threads: usize,
    /// when it was written, s since the Unix epoch
    pub written_unix_s: u64,
}

/// The resolved scenario as a checkpoint (and a finished study row)
/// compares it: all but the file it was read from, the bed path spelled
/// through it, and the rate of the grains' point clouds.
pub fn comparable(s: &crate::scenario::Scenario) -> serde_json::Value {
    comparable_json(&serde_json::to_value(s).expect("a scenario serialises"))
}

/// [`comparable`] of a resolved scenario already as JSON (a stored record's).
pub fn comparable_json(scenario: &serde_json::Value) -> serde_json::Value {
    let mut v = scenario.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("source");
        if let Some(d) = o.get_mut("dem").and_then(|d| d.as_object_mut()) {
            d.remove("bed_path");
            // how often the bag shows the grains: a view of the run, not
            // the run (finished study rows from before the key stay theirs)
            d.remove("grains_hz");
        }
    }
    v
}

/// CRC-32 of the running executable, hex (computed once): two builds of
/// the same version are told apart.
pub fn build_id() -> String {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        // streamed: the executable is ~100 MB with its line tables
        let crc = || -> std::io::Result<u32> {
            let mut f = std::fs::File::open(std::env::current_exe()?)?;
            let mut h = crc32fast::Hasher::new();
            let mut buf = vec![0u8; 1 << 20];
            loop {
                let n = std::io::Read::read(&mut f, &mut buf)?;
                if n == 0 {
                    return Ok(h.finalize());
                }
                h.update(&buf[..n]);
            }
        };
        crc()
            .map(|c| format!("{c:08x}"))
            .unwrap_or_else(|_| "unknown".into())
    })
    .clone()
}

/// Write a checkpoint atomically: a temporary file beside it, synced, then
/// renamed over it (a crash leaves the previous checkpoint whole).
pub fn write(path: &Path, header: &Header, state: &[u8]) -> Result<(), CheckpointError> {
    let io = |e: &dyn std::fmt::Display| CheckpointError::Io {
        file: path.display().to_string(),
        msg: e.to_string(),
    };
    let h = serde_json::to_vec(header).map_err(|e| io(&e))?;
    let mut buf = Vec::with_capacity(32 + h.len() + state.len());
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    buf.extend_from_slice(&(h.len() as u64).to_le_bytes());
    buf.extend_from_slice(&h);
    buf.extend_from_slice(&(state.len() as u64).to_le_bytes());
    buf.extend_from_slice(state);
    let crc = crc32fast::hash(&buf);
    buf.extend_from_slice(&crc.to_le_bytes());
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| io(&e))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(|e| io(&e))?;
    f.write_all(&buf).map_err(|e| io(&e))?;
    f.sync_all().map_err(|e| io(&e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| io(&e))
}

/// Read a checkpoint: its header and state, the checksum verified.
pub fn read(path: &Path) -> Result<(Header, Vec<u8>), CheckpointError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        file: file.clone(),
        msg: e.to_string(),
    })?;
    let bad = |msg: String| CheckpointError::Format {
        file: file.clone(),
        msg,
    };
    if bytes.len() < 32 || &bytes[..8] != MAGIC {
        return Err(bad("no TWINCKPT magic".into()));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != crc {
        return Err(bad(
            "checksum mismatch: the file is damaged or cut short".into()
        ));
    }
    check_version(&body[8..12]).map_err(bad)?;
    let mut at = 12usize;
    let mut chunk = || -> Result<&[u8], CheckpointError> {
        let n = body
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
            .ok_or_else(|| bad("cut short".into()))?;
        let s = body
            .get(at + 8..at + 8 + n)
            .ok_or_else(|| bad("cut short".into()))?;
        at += 8 + n;
        Ok(s)
    };
    let header = parse_header(chunk()?).map_err(bad)?;
    let state = chunk()?.to_vec();
    Ok((header, state))
}

/// A checkpoint's header alone, for a listing: the file's first bytes
/// only (a checkpoint of a study-size bed is tens of MB), so the state and
/// the checksum are not read or verified; [`read`] does both.
pub fn read_header(path: &Path) -> Result<Header, CheckpointError> {
    use std::io::Read;
    let file = path.display().to_string();
    let io = |e: std::io::Error| CheckpointError::Io {
        file: file.clone(),
        msg: e.to_string(),
    };
    let bad = |msg: String| CheckpointError::Format {
        file: file.clone(),
        msg,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut head = [0u8; 20];
    f.read_exact(&mut head)
        .map_err(|_| bad("cut short".into()))?;
    if &head[..8] != MAGIC {
        return Err(bad("no TWINCKPT magic".into()));
    }
    check_version(&head[8..12]).map_err(bad)?;
    let n = u64::from_le_bytes(head[12..20].try_into().expect("8 bytes")) as usize;
    if n > 1 << 26 {
        return Err(bad(format!("a header of {n} bytes: not a checkpoint")));
    }
    let mut h = vec![0u8; n];
    f.read_exact(&mut h).map_err(|_| bad("cut short".into()))?;
    parse_header(&h).map_err(bad)
}

/// The format version in the 4 bytes after the magic: this build's, or why not.
fn check_version(b: &[u8]) -> Result<(), String> {
    let version = u32::from_le_bytes(b.try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}; this twin reads version {FORMAT_VERSION}"
        ));
    }
    Ok(())
}

/// The header's JSON.
fn parse_header(h: &[u8]) -> Result<Header, String> {
    serde_json::from_slice(h).map_err(|e| format!("header does not parse: {e}"))
}

impl Header {
    /// The header of a checkpoint taken now, at `step` and `t_s`, by this
    /// build; `wall_s` counts the run's wall time over all its resumes.
    #[allow(clippy::too_many_arguments)]
    pub fn now(
        scenario_file: String,
        set: Vec<String>,
        scenario: serde_json::Value,
        bag: String,
        (step, t_s): (u64, f64),
        every_s: f64,
        wall_s: f64,
    ) -> Header {
        Header {
            twin: crate::VERSION.into(),
            build: build_id(),
            scenario_file,
            set,
            scenario,
            bag,
            step,
            t_s,
            every_s,
            wall_s,
            threads: rayon::current_num_threads(),
            written_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }

    /// Refuse the checkpoint for a run other than the one at hand: another
    /// twin version or build, or another resolved scenario (the keys that
    /// differ named).
    pub fn check(&self, file: &Path, scenario: &serde_json::Value) -> Result<(), CheckpointError> {
        let mismatch = |msg: String| CheckpointError::Mismatch {
            file: file.display().to_string(),
            msg,
        };
        if self.twin != crate::VERSION {
            return Err(mismatch(format!(
                "written by twin {}, this is twin {}",
                self.twin,
                crate::VERSION
            )));
        }
        let build = build_id();
        if self.build != build {
            return Err(mismatch(format!(
                "written by another build of twin {} (executable CRC {} against this one's {build}); \
                 rerun the scenario, or resume with the build that wrote it",
                self.twin, self.build
            )));
        }
        let diff = crate::state::json_diff(&self.scenario, scenario);
        if !diff.is_empty() {
            let mut shown: Vec<String> = diff.iter().take(5).cloned().collect();
            if diff.len() > 5 {
                shown.push(format!("and {} more", diff.len() - 5));
            }
            return Err(mismatch(format!(
                "the scenario differs: {}",
                shown.join("; ")
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header alone is the header `read` gives, without the state.
    #[test]
    fn the_header_reads_alone() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.ckpt");
        let h = Header::now(
            "s.toml".into(),
            vec!["seed=2".into()],
            serde_json::json!({"name": "x"}),
            "a.mcap".into(),
            (7, 0.25),
            60.0,
            12.0,
        );
        write(&p, &h, &[1u8; 4096]).unwrap();
        assert_eq!(read_header(&p).unwrap(), h);
        assert_eq!(read(&p).unwrap().0, h);
        std::fs::write(&p, b"not a checkpoint at all").unwrap();
        assert!(read_header(&p).unwrap_err().to_string().contains("magic"));
    }

    #[test]
    fn the_cloud_rate_is_no_part_of_the_run() {
        let a = serde_json::json!({"source": "a.toml", "seed": 1,
            "dem": {"bed_path": "x.bed", "grains_hz": 5.0, "steps_per_collision": 20.0}});
        let b = serde_json::json!({"source": "b.toml", "seed": 1,
            "dem": {"bed_path": "y.bed", "steps_per_collision": 20.0}});
        let c = serde_json::json!({"source": "b.toml", "seed": 1,
            "dem": {"bed_path": "y.bed", "grains_hz": 0.0, "steps_per_collision": 30.0}});
        assert_eq!(comparable_json(&a), comparable_json(&b));
        assert_ne!(comparable_json(&a), comparable_json(&c));
    }

    fn header() -> Header {
        Header {
            twin: crate::VERSION.into(),
            build: build_id(),
            scenario_file: "s.toml".into(),
            set: vec!["duration_s=1".into()],
            scenario: serde_json::json!({"name": "a", "duration_s": 1.0}),
            bag: "out/a.mcap".into(),
            step: 10,
            t_s: 0.01,
            every_s: 600.0,
            wall_s: 1.5,
            threads: 2,
            written_unix_s: 0,
        }
    }

    #[test]
    fn a_checkpoint_reads_back_and_damage_is_caught() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("c.ckpt");
        write(&p, &header(), b"state bytes").unwrap();
        let (h, s) = read(&p).unwrap();
        assert_eq!(h, header());
        assert_eq!(s, b"state bytes");
        let mut b = std::fs::read(&p).unwrap();
        let k = b.len() - 10;
        b[k] ^= 1;
        std::fs::write(&p, &b).unwrap();
        assert!(read(&p).unwrap_err().to_string().contains("checksum"));
        std::fs::write(&p, &b[..b.len() / 2]).unwrap();
        assert!(read(&p).unwrap_err().to_string().contains("checksum"));
        std::fs::write(&p, b"not at all a checkpoint file, just text").unwrap();
        assert!(read(&p).unwrap_err().to_string().contains("magic"));
    }

    #[test]
    fn another_run_is_refused_by_name() {
        let h = header();
        let f = Path::new("c.ckpt");
        h.check(f, &h.scenario).unwrap();
        let e = h
            .check(f, &serde_json::json!({"name": "a", "duration_s": 2.0}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s 1.0 -> 2.0"), "{e}");
        let mut old = header();
        old.twin = "0.0.1".into();
        assert!(old
            .check(f, &h.scenario)
            .unwrap_err()
            .to_string()
            .contains("twin 0.0.1"));
        let mut other = header();
        other.build = "deadbeef".into();
        assert!(other
            .check(f, &h.scenario)
            .unwrap_err()
            .to_string()
            .contains("another build"));
    }
}
