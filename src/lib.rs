pub mod noise;
pub mod fuzzy;
pub mod facl;
pub mod config;
pub mod error;
pub mod games;
pub mod engine;
pub mod frt;
