//! The discrete element engine and its mechanisms.
//!
//! Owns: mechanisms shared by every model of the lander, starting with the
//! TAGSAM constant-force arm spring ([`spring`]); the soft-sphere engine
//! (particles, contacts, neighbour search, walls) lands here next.
//! Must not do I/O or import serialisation, MCAP or ROS crates
//! (a test in `tests/architecture.rs` keeps it so).

pub mod spring;
