//! `facl merge DIR...`: combine the shard directories of one sweep into one directory.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Deserialize;

use super::print;
use crate::error::{Error, Result};
use crate::output::run_info::{DivergedTrial, RUN_INFO, Ran, RunInfo};
use crate::sweep::{self, Manifest, Timing};

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Shard directories of one sweep (written by `facl sweep --shard I/N`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Directory of the merged sweep (default: runs/<sweep config name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the sweep or files an existing non-empty output directory holds.
    #[arg(long)]
    pub force: bool,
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
    serde_json::from_slice(&bytes)
        .map(Some)
        .map_err(|e| Error::bad_input(&path, "(file)", format!("not a facl run.json: {e}")))
}

/// The merged directory's run.json: the shards' engines, adapters and diverged trials, with the
/// wall time and agent-steps of every invocation on every shard (the merged timing.json).
fn write_run_info(args: &MergeArgs, sweep: &sweep::Sweep, out: &Path) -> Result<()> {
    let mut backends: Vec<String> = Vec::new();
    let mut adapters: Vec<String> = Vec::new();
    let mut without = Vec::new();
    let mut diverged = Vec::new();
    for dir in &args.dirs {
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
    let mut note = format!("merged from {} shard directories", args.dirs.len());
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

pub fn main(args: MergeArgs) -> Result<()> {
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            let manifest = Manifest::load_shard(&args.dirs[0])?;
            let stem = manifest
                .config_file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("sweep")
                .to_string();
            PathBuf::from("runs").join(stem)
        }
    };
    let (sweep, plan) = sweep::merge(&args.dirs, &out, args.force)?;
    let (stats, choice) = sweep::finish(&sweep, &plan, &out)?;
    write_run_info(&args, &sweep, &out)?;
    print(&format!(
        "merged {} directories ({} chunks) → {}\n",
        args.dirs.len(),
        plan.chunks.len(),
        out.display()
    ));
    print(&super::sweep::best_line(&sweep, &stats, &choice));
    Ok(())
}
