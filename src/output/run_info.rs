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
    /// The task, experiment or sweep file, as an absolute path.
    pub config_file: String,
    /// When the file was written, UTC (RFC 3339).
    pub written_at: String,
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

/// What trained the results: the engine, its adapter, why `auto` chose it, the time and work.
#[derive(Clone, Debug)]
pub struct Ran {
    pub backend: String,
    pub adapter: Option<AdapterReport>,
    pub backend_note: Option<String>,
    pub wall_seconds: f64,
    pub agent_steps: u64,
}

impl<'a, C: Serialize> RunInfo<'a, C> {
    /// The `run.json` of this command: its command line, `config_file` made absolute, the crate
    /// version and the time now, beside what the caller resolved and ran.
    pub fn of_this_command(
        config_file: &Path,
        config: &'a C,
        seed: u64,
        ran: Ran,
        diverged: Vec<DivergedTrial>,
    ) -> Self {
        let config_file = std::path::absolute(config_file).unwrap_or_else(|_| config_file.into());
        Self {
            command: std::env::args().collect::<Vec<_>>().join(" "),
            config_file: config_file.display().to_string(),
            written_at: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            config,
            seed,
            backend: ran.backend,
            adapter: ran.adapter,
            backend_note: ran.backend_note,
            crate_version: env!("CARGO_PKG_VERSION"),
            wall_seconds: ran.wall_seconds,
            agent_steps: ran.agent_steps,
            diverged,
        }
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(path, |out| out.write_all(&json))
    }
}
