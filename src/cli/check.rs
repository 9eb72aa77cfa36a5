use super::{CheckArgs, Failure, Outcome};
use crate::scenario::Scenario;

pub fn check(a: CheckArgs) -> Outcome {
    for p in &a.scenarios {
        let s = Scenario::from_file(p).map_err(Failure::input)?;
        println!(
            "ok  {}  ({}, {:?}, {} s)",
            p.display(),
            s.name,
            s.law,
            s.duration_s
        );
    }
    Ok(0)
}
