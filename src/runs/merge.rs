//! A sweep's shard directories into one directory: the chunks, `timing.json`, `run.json` and
//! the finished sweep's results.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::engine::gpu::GpuOptions;
use crate::error::{Error, Result};
use crate::output::run_info::{DivergedTrial, RUN_INFO, Ran, RunInfo};
use crate::output::{self, Command, Opened, OutDir, Request, Start};
use crate::study::Outputs;
use crate::sweep::{self, Choice, Manifest, PointStats, Sweep, Timing};
use crate::train::Backend;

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
fn write_run_info(dirs: &[PathBuf], sweep: &sweep::Sweep, out: &OutDir) -> Result<()> {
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
    let manifest = Manifest::load(out.path())?;
    if backends.is_empty() {
        // No shard says what ran it: the backend the sweep was started with.
        backends.extend(manifest.identity["backend"].as_str().map(String::from));
    }
    let timing = Timing::load(out.path())?;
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
    .save(&out.file(RUN_INFO)?)
}

/// Merges the shard directories `dirs` of one sweep into `out` (default: `runs/<sweep config
/// name>`), replacing what facl wrote there with `force`. Every input is checked before anything
/// is written, and the merged directory is built beside `out` and put in its place whole, so a
/// merge that fails leaves `out` as it was.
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
    // --force empties the output directory: it must not be, or hold, a directory being merged.
    if dirs.iter().any(|d| lies_within(d, &out)) {
        return Err(Error::bad_input(
            &out,
            "--out",
            "is, or holds, one of the directories being merged; name a new directory",
        ));
    }
    let gathered = sweep::gather_shards(dirs)?;
    let mut outputs = Outputs::new();
    outputs.add(sweep::CHUNKS, gathered.chunk_bytes());
    // The target chunks' rows again: at most the bytes of every chunk file.
    outputs.add("episodes.csv", gathered.chunk_bytes());
    outputs.figures(4 + gathered.sweep.points.len() as u64);
    outputs.check_space(&out, force)?;
    let request = |start| Request {
        command: Command::Merge,
        identity: sweep::record_identity(&gathered.manifest),
        total_episodes: gathered.episodes(),
        start,
        entries: &[],
        work_missing: false,
    };
    let open = |dir: &Path, start| match OutDir::open(dir, request(start))? {
        Opened::Ready { dir, .. } => Ok(*dir),
        // Only a resume finds its work complete; a merge starts fresh.
        Opened::Complete => Err(Error::Run(format!("{}: already complete", dir.display()))),
    };
    // An existing directory is opened (locked, and emptied of facl's files with --force) first.
    let empty = std::fs::read_dir(&out).map_or(true, |mut entries| entries.next().is_none());
    let existing = match empty {
        true => None,
        false => Some(open(&out, Start::Fresh { force })?),
    };
    let name = out
        .file_name()
        .map_or("merged".into(), |n| n.to_string_lossy());
    let staging_path = out.with_file_name(format!(".{name}.merging-{}", std::process::id()));
    let staging = open(&staging_path, Start::Fresh { force: false })?;
    let written = (|| {
        gathered.write_into(&staging)?;
        // The best point's confirmation trains on the engine the sweep was started on, so the
        // merged report is the whole sweep's; a GPU sweep merged where there is no GPU (a login
        // node) confirms on the CPU path instead of failing.
        let backend = match gathered.manifest.backend() {
            Backend::Gpu => Backend::Auto,
            other => other,
        };
        let found = super::sweep::finish(
            &gathered.sweep,
            &gathered.plan,
            &staging,
            backend,
            &GpuOptions::default(),
        )?;
        write_run_info(dirs, &gathered.sweep, &staging)?;
        Ok(found)
    })();
    let (stats, choice) = match staging.close(written, None) {
        Ok(found) => found,
        Err(e) => {
            // Nothing of it is the user's: the inputs are untouched and `out` as it was.
            let _ = std::fs::remove_dir_all(&staging_path);
            return Err(e);
        }
    };
    put_in_place(&staging_path, &out, existing)?;
    Ok(Merged {
        dir: out,
        chunks: gathered.plan.chunks.len(),
        sweep: gathered.sweep,
        stats,
        choice,
    })
}

/// Moves the merged directory `staging` to `out`: renamed whole where `out` is missing or empty;
/// else entry by entry into `existing`, the opened `out`, each listed in its record first.
fn put_in_place(staging: &Path, out: &Path, existing: Option<OutDir>) -> Result<()> {
    let Some(existing) = existing else {
        if out.exists() {
            std::fs::remove_dir(out).map_err(|e| Error::io(out, e))?;
        }
        return std::fs::rename(staging, out).map_err(|e| Error::io(out, e));
    };
    let entries = std::fs::read_dir(staging).map_err(|e| Error::io(staging, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(staging, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == output::STATUS || name == output::LOCK {
            continue;
        }
        let to = existing.file(&name)?;
        std::fs::rename(entry.path(), &to).map_err(|e| Error::io(&to, e))?;
    }
    existing.close(Ok(()), None)?;
    std::fs::remove_dir_all(staging).map_err(|e| Error::io(staging, e))
}

/// Whether `inner` is `outer` or lies inside it.
fn lies_within(inner: &Path, outer: &Path) -> bool {
    match (inner.canonicalize(), outer.canonicalize()) {
        (Ok(inner), Ok(outer)) => inner.starts_with(outer),
        _ => inner.starts_with(outer),
    }
}
