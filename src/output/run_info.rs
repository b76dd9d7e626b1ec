//! `run.json`: what produced a directory's results — the resolved configuration, seed, backend
//! and adapter, crate version, wall time and any diverged trials.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::write_atomic;
use crate::engine::gpu::AdapterReport;
use crate::error::{Error, Result};

/// The file's name in an output directory.
pub const RUN_INFO: &str = "run.json";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DivergedTrial {
    pub condition: Option<String>,
    pub trial: u32,
    pub learner: String,
    pub episode: u32,
    pub step: u32,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunInfo<'a, C: Serialize> {
    pub command: String,
    pub config_file: String,
    /// The configuration as parsed, serialized directly: through a `serde_json::Value` an f32
    /// would be widened to f64 (`0.2` written as `0.20000000298023224`).
    pub config: &'a C,
    pub seed: u64,
    pub backend: String,
    pub adapter: Option<AdapterReport>,
    /// Why `--backend auto` chose or fell back to the CPU path.
    pub backend_note: Option<String>,
    pub crate_version: &'static str,
    pub wall_seconds: f64,
    pub agent_steps: u64,
    pub diverged: Vec<DivergedTrial>,
}

impl<C: Serialize> RunInfo<'_, C> {
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(path, |out| out.write_all(&json))
    }
}
