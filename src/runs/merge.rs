//! A sweep's shard directories into one directory: the chunks, `timing.json`, `run.json` and
//! the finished sweep's results.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::output::run_info::{DivergedTrial, RUN_INFO, Ran, RunInfo};
use crate::sweep::{self, Choice, Manifest, PointStats, Sweep, Timing};

/// The merged sweep and what it found.
pub struct Merged {
    pub dir: PathBuf,
    pub sweep: Sweep,
    pub chunks: usize,
    pub stats: Vec<PointStats>,
    pub choice: Choice,
}

/// What the merged run.json takes from a shard's.
#[derive(Deserialize)]
struct ShardRun {
    backend: String,
    adapter: Option<AdapterName>,
    diverged: Vec<DivergedTrial>,
}

#[derive(Deserialize, PartialEq)]
struct AdapterName {
    name: String,
}

/// A shard's run.json; `None` where the shard's last invocation was killed before writing it.
fn shard_run(dir: &Path) -> Result<Option<ShardRun>> {
    let path = dir.join(RUN_INFO);
    if !path.is_file() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_slice(&bytes).map(Some).map_err(|e| {
        Error::bad_input(
            &path,
            crate::error::WHOLE_FILE,
            format!("not a facl run.json: {e}"),
        )
    })
}

/// The merged directory's run.json: the shards' engines, adapters and diverged trials, with the
/// wall time and agent-steps of every invocation on every shard (the merged timing.json).
fn write_run_info(dirs: &[PathBuf], sweep: &sweep::Sweep, out: &Path) -> Result<()> {
    let mut backends: Vec<String> = Vec::new();
    let mut adapters: Vec<String> = Vec::new();
    let mut without = Vec::new();
    let mut diverged = Vec::new();
    for dir in dirs {
        let Some(run) = shard_run(dir)? else {
            without.push(dir.display().to_string());
            continue;
        };
        if !backends.contains(&run.backend) {
            backends.push(run.backend);
        }
        if let Some(adapter) = run.adapter
            && !adapters.contains(&adapter.name)
        {
            adapters.push(adapter.name);
        }
        diverged.extend(run.diverged);
    }
    let mut note = format!("merged from {} shard directories", dirs.len());
    if !adapters.is_empty() {
        note += &format!(" on adapters {}", adapters.join(", "));
    }
    if !without.is_empty() {
        note += &format!(
            "; {} hold no {RUN_INFO} (their diverged trials are not listed)",
            without.join(", ")
        );
    }
    let manifest = Manifest::load(out)?;
    if backends.is_empty() {
        // No shard says what ran it: the backend the sweep was started with.
        backends.extend(manifest.identity["backend"].as_str().map(String::from));
    }
    let timing = Timing::load(out)?;
    RunInfo::of_this_command(
        &manifest.config_file,
        &manifest.identity,
        sweep.points[0].task.run().seed,
        Ran {
            backend: backends.join("+"),
            // Each shard's own run.json holds its adapter's full report.
            adapter: None,
            backend_note: Some(note),
            wall_seconds: timing.wall_seconds(),
            agent_steps: timing.agent_steps(),
        },
        diverged,
    )
    .save(&out.join(RUN_INFO))
}

/// Merges the shard directories `dirs` of one sweep into `out` (default: `runs/<sweep config
/// name>`), replacing what it holds with `force`.
pub fn merge_shards(dirs: &[PathBuf], out: Option<&Path>, force: bool) -> Result<Merged> {
    let out = match out {
        Some(out) => out.to_path_buf(),
        None => {
            let first = dirs.first().ok_or_else(|| {
                Error::bad_input(Path::new("."), "DIR", "name at least one directory")
            })?;
            let manifest = Manifest::load_shard(first)?;
            let stem = manifest
                .config_file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("sweep")
                .to_string();
            PathBuf::from("runs").join(stem)
        }
    };
    let (sweep, plan) = sweep::merge(dirs, &out, force)?;
    let (stats, choice) = sweep::finish(&sweep, &plan, &out)?;
    write_run_info(dirs, &sweep, &out)?;
    Ok(Merged {
        dir: out,
        sweep,
        chunks: plan.chunks.len(),
        stats,
        choice,
    })
}
