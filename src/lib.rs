//! `twin`: a digital twin of the OSIRIS-REx TAGSAM touchdown on asteroid
//! regolith. See README.md for the tour; each module's doc says what it owns.
//!
//! Layers, lowest first. A module imports only from layers below its own,
//! never from its own layer or above, so there is no import cycle
//! (`tests/architecture.rs` reads this list and checks every `crate::` path
//! in `src/` against it):
//!
//! 1. `math`
//! 2. `state`, `check`
//! 3. `rng`, `telemetry`, `dem`, `laws`
//! 4. `sensors`, `lander`, `regolith`, `record`
//! 5. `scenario`, `bench`
//! 6. `model`
//! 7. `rom`
//! 8. `touchdown`
//! 9. `session`
//! 10. `invert`, `study`, `checkpoint`
//! 11. `plot`, `ros`
//! 12. `cli`

pub mod bench;
pub mod check;
pub mod checkpoint;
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
pub mod state;
pub mod study;
pub mod telemetry;
pub mod touchdown;

/// The twin's version, stamped into every bag.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
