//! facl: a batched trial engine for Fuzzy Actor-Critic Learning in differential games, with
//! Fuzzy Rule Transfer. See docs/design.md for the layout.

pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod controller;
pub mod controls;
pub mod engine;
pub mod error;
pub mod experiment;
pub mod facl;
pub mod frt;
pub mod fuzzy;
pub mod games;
pub mod math;
pub mod metrics;
pub mod noise;
pub mod output;
pub mod report;
pub mod runs;
pub mod study;
pub mod summary;
pub mod sweep;
pub mod text;
pub mod train;
