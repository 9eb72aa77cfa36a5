//! `twin`: a digital twin of the OSIRIS-REx TAGSAM touchdown on asteroid
//! regolith. See README.md for the tour; each module's doc says what it owns
//! and what it may import (dependencies point downwards only):
//!
//! `math` <- `laws`, `dem` <- `lander` <- `scenario` <- `rom` <- `session`;
//! `telemetry` <- `record`, `plot`; `session`, `record` <- `ros`; `cli` uses everything.

pub mod bench;
pub mod cli;
pub mod dem;
pub mod invert;
pub mod lander;
pub mod laws;
pub mod math;
pub mod plot;
pub mod record;
pub mod regolith;
pub mod rng;
pub mod rom;
pub mod ros;
pub mod scenario;
pub mod sensors;
pub mod session;
pub mod telemetry;
pub mod touchdown;

/// The twin's version, stamped into every bag.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
