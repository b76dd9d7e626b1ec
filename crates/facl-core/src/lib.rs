//! facl-core: the engine of Fuzzy Actor-Critic Learning in differential games. Fuzzy
//! controllers and the FACL update, the games, Fuzzy Rule Transfer, and the two engines that step
//! many independent trials at once: the CPU reference (SIMD lanes on all cores) and the WGSL
//! compute kernels, twins file for file. Studies, reports and the command line build on it in the
//! `facl` crate; docs/design.md maps both.
#![warn(missing_docs)]

pub mod bench;
pub mod config;
pub mod engine;
pub mod error;
pub mod facl;
pub mod frt;
pub mod fuzzy;
pub mod games;
pub mod math;
pub mod noise;
pub mod text;
pub mod train;

/// The shipped task file `name` for unit tests: in `configs/` of the working directory where it
/// has one (a test binary run elsewhere with the configs beside it), else the repository's.
#[cfg(test)]
fn shipped_config(name: &str) -> std::path::PathBuf {
    let here = std::path::Path::new("configs");
    match here.is_dir() {
        true => here.join(name),
        false => std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs")
            .join(name),
    }
}
