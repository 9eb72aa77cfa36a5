//! The soft-sphere discrete element engine and its mechanisms.
//!
//! Owns: grains as flat arrays ([`particles`]), the pkdgrav-family contact
//! law composed by physical axis ([`law`]; on batches of contacts, [`lanes`]), rigid walls ([`walls`]), the
//! world with neighbour lists, history and the deterministic parallel step
//! ([`world`]), rigid bodies ([`body`]) and grains at rest ([`rest`]).
//! Must not do I/O or import serialisation, MCAP or ROS crates
//! (a test in `tests/architecture.rs` keeps it so).

pub mod body;
pub mod lanes;
pub mod law;
pub mod particles;
pub mod rest;
pub mod team;
pub mod walls;
pub mod world;

pub use body::{Assembly, RigidBody};
pub use law::{ContactLaw, Damping, GrainParams, Lever, Rolling, Sliding, SlipReset, Twisting};
pub use particles::Particles;
pub use rest::Rest;
pub use walls::{Shape, Wall};
pub use world::{DemError, StepReport, WallLoad, World, WorldParams};
