//! rigscope: from sensor to fitted model of a shaker rig or a vehicle with
//! electromagnetic energy harvesters.
//!
//! The library is the pure core: rig descriptions (`rig`), base excitations
//! (`excitation`) and the linear electromechanical model with its frequency
//! and time responses (`model`). It owns no files, sockets or clocks; the
//! binary in `src/main.rs` and the `cli` module are the edges that read and
//! write them, through `pipeline` (sources, one runner, sinks) and
//! `session` (a run as a command makes one: the source factory, the
//! runtime, signals and the exit code).

pub mod acquire;
pub mod analysis;
pub mod excitation;
pub mod font;
pub mod format;
pub mod identify;
pub mod model;
pub mod pipeline;
pub mod recording;
pub mod rig;
pub mod session;
pub mod simulation;
pub mod study;
pub mod viewer;
