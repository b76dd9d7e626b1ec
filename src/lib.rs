//! facl: a batched trial engine for Fuzzy Actor-Critic Learning in differential games, with
//! Fuzzy Rule Transfer. See docs/design.md for the layout.
//!
//! The engine (fuzzy controllers, FACL, games, FRT, the CPU and GPU engines) is the crate
//! `facl-core`; its modules are re-exported here under their own names. This crate holds what
//! builds on the engine: studies (run, experiment, sweep), their outputs and reports, the CLI.

pub use facl_core::{
    bench, config, engine, error, facl, frt, fuzzy, games, math, noise, text, train,
};

pub mod checkpoint;
pub mod cli;
pub mod controller;
pub mod controls;
pub mod experiment;
pub mod metrics;
pub mod output;
pub mod report;
pub mod runs;
pub mod study;
pub mod summary;
pub mod sweep;
