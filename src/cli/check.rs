use super::{CheckArgs, Failure, Outcome};
use crate::scenario::Scenario;

pub fn check(a: CheckArgs) -> Outcome {
    for p in &a.scenarios {
        let s = Scenario::from_file(p).map_err(Failure::input)?;
        match &s.dem {
            None => println!(
                "ok  {}  ({}, rom {:?}, {} s)",
                p.display(),
                s.name,
                s.law,
                s.duration_s
            ),
            Some(d) => println!(
                "ok  {}  ({}, dem, {} s, bed {} {})",
                p.display(),
                s.name,
                s.duration_s,
                d.bed_path.display(),
                if d.bed_path.exists() {
                    "(built)"
                } else if d.bed_build.is_some() {
                    "(built on first run)"
                } else {
                    "(MISSING: no [regolith.build] to make it)"
                }
            ),
        }
    }
    Ok(0)
}
