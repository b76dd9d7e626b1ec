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
pub struct RunInfo<'a> {
    pub command: String,
    pub config_file: String,
    pub config: &'a serde_json::Value,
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

impl RunInfo<'_> {
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(path, |out| out.write_all(&json))
    }
}
