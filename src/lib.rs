//! `twin`: a digital twin of the OSIRIS-REx TAGSAM touchdown on asteroid
//! regolith. See README.md for the tour; each module's doc says what it owns.
//!
//! Layers, lowest first. A module imports only from layers below its own,
//! never from its own layer or above, so there is no import cycle
//! (`tests/architecture.rs` reads this list and checks every `crate::` path
//! in `src/` against it):
//!
//! 1. `math`
//! 2. `rng`, `telemetry`, `dem`, `laws`
//! 3. `sensors`, `lander`, `regolith`
//! 4. `scenario`, `bench`
//! 5. `model`
//! 6. `rom`
//! 7. `touchdown`
//! 8. `session`
//! 9. `invert`, `record`
//! 10. `plot`, `ros`
//! 11. `cli`

pub mod bench;
pub mod cli;
pub mod dem;
pub mod invert;
pub mod lander;
pub mod laws;
pub mod math;
pub mod model;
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
