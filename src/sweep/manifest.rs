//! The sweep directory's bookkeeping: `sweep.json` (what its chunks belong to), `timing.json`
//! (what every invocation took), starting and resuming, and merging shard directories.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::chunks::{chunk_path, source_path};
use super::plan::{Plan, Shard};
use super::spec::SweepFile;
use super::{CHUNKS, FORMAT, MANIFEST, Sweep};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::train::Backend;

pub const TIMING: &str = "timing.json";

/// `sweep.json`: what a directory's chunks belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    /// The sweep file as given (for messages; its content is in `identity`).
    pub config_file: PathBuf,
    pub base_file: PathBuf,
    pub identity: serde_json::Value,
    pub chunks: usize,
    /// Source chunks of an experiment sweep.
    #[serde(default)]
    pub source_chunks: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

impl Manifest {
    pub fn new(sweep: &Sweep, backend: Backend, plan: &Plan, shard: Option<Shard>) -> Self {
        Self {
            format: FORMAT.into(),
            config_file: sweep.file.clone(),
            base_file: sweep.base_file.clone(),
            identity: sweep.identity(backend),
            chunks: plan.chunks.len(),
            source_chunks: plan.source_chunks.len(),
            shard,
        }
    }

    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST);
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let manifest: Self = serde_json::from_slice(&bytes).map_err(|e| {
            Error::bad_input(
                &path,
                crate::error::WHOLE_FILE,
                format!("not a sweep manifest: {e}"),
            )
        })?;
        if manifest.format != FORMAT {
            return Err(Error::bad_input(
                &path,
                "format",
                format!("expected `{FORMAT}`, got `{}`", manifest.format),
            ));
        }
        Ok(manifest)
    }

    /// The manifest of a directory named as one of a sweep's shard directories (`facl merge`).
    pub fn load_shard(dir: &Path) -> Result<Self> {
        if !dir.join(MANIFEST).is_file() {
            return Err(Error::bad_input(
                dir,
                "DIR",
                format!("not a sweep shard directory (no {MANIFEST})"),
            ));
        }
        Self::load(dir)
    }

    /// The shard directories of this manifest's sweep beside `dir` (the directories of its
    /// parent holding a manifest of the same sweep and shard count), `dir` included, by shard.
    pub fn sibling_shards(&self, dir: &Path) -> Vec<PathBuf> {
        let Some(count) = self.shard.map(|s| s.count) else {
            return Vec::new();
        };
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty());
        let parent = parent.unwrap_or(Path::new("."));
        let Ok(entries) = std::fs::read_dir(parent) else {
            return Vec::new();
        };
        let mut found: Vec<(usize, PathBuf)> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|path| path.join(MANIFEST).is_file())
            .filter_map(|path| {
                let theirs = Self::load(&path).ok()?;
                let shard = theirs.shard.filter(|s| s.count == count)?;
                let name = path.file_name()?;
                (theirs.identity == self.identity && theirs.chunks == self.chunks)
                    .then(|| (shard.index, parent.join(name)))
            })
            .collect();
        found.sort();
        found.dedup_by_key(|(index, _)| *index);
        found.into_iter().map(|(_, path)| path).collect()
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(MANIFEST), |out| out.write_all(&json))
    }

    /// Rebuilds the sweep this manifest describes, without its original files.
    pub fn sweep(&self, dir: &Path) -> Result<Sweep> {
        let path = dir.join(MANIFEST);
        let part = |key: &str| {
            self.identity.get(key).cloned().ok_or_else(|| {
                Error::bad_input(&path, format!("identity.{key}"), "missing".to_string())
            })
        };
        let spec: SweepFile = serde_json::from_value(part("sweep")?)
            .map_err(|e| Error::bad_input(&path, "identity.sweep", e.to_string()))?;
        let base: toml::Table = serde_json::from_value(part("base")?)
            .map_err(|e| Error::bad_input(&path, "identity.base", e.to_string()))?;
        Sweep::build(&self.config_file, spec, &self.base_file, base)
    }
}

/// The first place two JSON values differ, as `path: a vs b`.
pub fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: &str,
) -> Option<String> {
    use serde_json::Value;
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &join(k)),
                (u, v) => Some(format!(
                    "{}: {} vs {}",
                    join(k),
                    u.map_or("(absent)".into(), Value::to_string),
                    v.map_or("(absent)".into(), Value::to_string)
                )),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, &format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some(format!("{path}: {a} vs {b}")),
    }
}
/// How a sweep starts in its directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new sweep; an existing non-empty directory is refused unless `force`.
    Fresh { force: bool },
    /// Continue the sweep the directory holds, which must be this one.
    Resume,
}

/// Makes `dir` ready for `manifest`'s chunks: a fresh start writes the manifest (clearing the
/// chunks of an overwritten sweep); a resume checks that the directory holds the same sweep and
/// names the first difference when it does not.
pub fn open_dir(dir: &Path, manifest: &Manifest, start: Start) -> Result<()> {
    let manifest_path = dir.join(MANIFEST);
    match start {
        // Nothing to resume yet (e.g. a requeued job that never started): start fresh.
        Start::Resume if !manifest_path.is_file() => {
            crate::output::prepare_dir(dir, false).map_err(|_| {
                Error::bad_input(
                    dir,
                    "--resume",
                    format!("holds files but no {MANIFEST}: not a sweep directory"),
                )
            })?;
        }
        Start::Resume => {
            let existing = Manifest::load(dir)?;
            check_same(&manifest_path, &existing, manifest)?;
            remove_partial_chunks(&dir.join(CHUNKS))?;
            if existing.shard != manifest.shard {
                let show = |s: Option<Shard>| s.map_or("none".to_string(), |s| s.to_string());
                return Err(Error::bad_input(
                    &manifest_path,
                    "shard",
                    format!(
                        "the directory holds shard {}, this command runs shard {}",
                        show(existing.shard),
                        show(manifest.shard)
                    ),
                ));
            }
        }
        Start::Fresh { force } => {
            if manifest_path.is_file() && !force {
                return Err(Error::bad_input(
                    dir,
                    "--out",
                    "holds a sweep already: pass --resume to continue it or --force to start over",
                ));
            }
            // With --force this empties the directory, the chunks of an earlier sweep included.
            crate::output::prepare_dir(dir, force)?;
        }
    }
    let chunks = dir.join(CHUNKS);
    std::fs::create_dir_all(&chunks).map_err(|e| Error::io(&chunks, e))?;
    manifest.save(dir)
}

/// Refuses `theirs` (read from `path`) unless it describes the same sweep as `ours`.
pub fn check_same(path: &Path, theirs: &Manifest, ours: &Manifest) -> Result<()> {
    match first_difference(&theirs.identity, &ours.identity, "") {
        None if (theirs.chunks, theirs.source_chunks) == (ours.chunks, ours.source_chunks) => {
            Ok(())
        }
        None => Err(Error::bad_input(
            path,
            "chunks",
            format!(
                "{} (+{} source) chunks there, {} (+{}) here (available memory changed the chunk \
                 size); lower sweep.chunk_trials so the chunks agree",
                theirs.chunks, theirs.source_chunks, ours.chunks, ours.source_chunks
            ),
        )),
        Some(difference) => Err(Error::bad_input(
            path,
            "identity",
            format!(
                "holds a different sweep configuration: {difference} (there vs here); \
                 use another --out, or the same configuration and overrides"
            ),
        )),
    }
}

/// Combines shard directories into `out`: every directory must hold the same sweep, and together
/// they must hold every chunk (a chunk found twice must be the same bytes). Source chunks are
/// copied where present; the invocations of every directory's `timing.json` are kept.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<(Sweep, Plan)> {
    let Some(first) = dirs.first() else {
        return Err(Error::bad_input(
            Path::new("."),
            "DIR",
            "name at least one directory",
        ));
    };
    // --force empties the output directory: it must not be, or hold, a directory being merged.
    if dirs.iter().any(|d| lies_within(d, out)) {
        return Err(Error::bad_input(
            out,
            "--out",
            "is, or holds, one of the directories being merged; name a new directory",
        ));
    }
    if out.join(MANIFEST).is_file() && !force {
        return Err(Error::bad_input(
            out,
            "--out",
            "holds a sweep already: name another --out, or pass --force to replace it",
        ));
    }
    let manifest = Manifest::load_shard(first)?;
    let sweep = manifest.sweep(first)?;
    let plan = sweep.plan()?;
    // The chunks as this machine cuts them: every directory (the first one included, checked
    // first in the loop below) must hold the same.
    let merged = Manifest {
        shard: None,
        chunks: plan.chunks.len(),
        source_chunks: plan.source_chunks.len(),
        ..manifest
    };
    let files: Vec<PathBuf> = (0..plan.chunks.len())
        .map(|c| chunk_path(Path::new(""), c))
        .chain((0..plan.source_chunks.len()).map(|c| source_path(Path::new(""), c)))
        .collect();
    let mut found: Vec<Option<PathBuf>> = vec![None; files.len()];
    let mut timing = Timing::default();
    for dir in dirs {
        let theirs = Manifest::load_shard(dir)?;
        check_same(&dir.join(MANIFEST), &theirs, &merged)?;
        timing.invocations.extend(Timing::load(dir)?.invocations);
        for (file, source) in files.iter().zip(found.iter_mut()) {
            let path = dir.join(file);
            if !path.is_file() {
                continue;
            }
            match source {
                Some(earlier) => {
                    let same = std::fs::read(&path).map_err(|e| Error::io(&path, e))?
                        == std::fs::read(&*earlier).map_err(|e| Error::io(earlier, e))?;
                    if !same {
                        return Err(Error::bad_input(
                            &path,
                            "(chunk)",
                            format!("differs from {} of the same chunk", earlier.display()),
                        ));
                    }
                }
                None => *source = Some(path),
            }
        }
    }
    let missing: Vec<String> = found[..plan.chunks.len()]
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(c, _)| c.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Error::bad_input(
            first,
            "chunks",
            format!(
                "the directories lack chunks {} of {}; run the missing shards (or --resume them) first",
                missing.join(", "),
                merged.chunks
            ),
        ));
    }
    open_dir(out, &merged, Start::Fresh { force })?;
    for (file, source) in files.iter().zip(&found) {
        if let Some(source) = source {
            let bytes = std::fs::read(source).map_err(|e| Error::io(source, e))?;
            write_atomic(&out.join(file), |w| w.write_all(&bytes))?;
        }
    }
    timing.save(out)?;
    Ok((sweep, plan))
}

/// Whether `inner` is `outer` or lies inside it.
fn lies_within(inner: &Path, outer: &Path) -> bool {
    match (inner.canonicalize(), outer.canonicalize()) {
        (Ok(inner), Ok(outer)) => inner.starts_with(outer),
        _ => inner.starts_with(outer),
    }
}

/// Removes the temporary files of chunks a killed sweep was writing (never a finished chunk).
fn remove_partial_chunks(chunks: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(chunks) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let chunk = name
            .to_str()
            .is_some_and(|n| n.starts_with("chunk-") || n.starts_with("source-"));
        let partial = chunk && crate::output::is_temporary(&name);
        if partial {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

/// What one invocation of `facl sweep` on a directory took (updated as its chunks finish, so a
/// killed invocation's finished work counts).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Invocation {
    pub wall_seconds: f64,
    pub agent_steps: u64,
    pub chunks: usize,
}

/// `timing.json`: every invocation on a directory (and, after `facl merge`, on its shards), so
/// a resumed sweep reports the time of all of its work, not only of its last start.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub invocations: Vec<Invocation>,
}

impl Timing {
    /// The directory's timing; none yet when it has no `timing.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(TIMING);
        if !path.is_file() {
            return Ok(Self::default());
        }
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| {
            Error::bad_input(
                &path,
                crate::error::WHOLE_FILE,
                format!("not a sweep timing file: {e}"),
            )
        })
    }

    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(&dir.join(TIMING), |out| out.write_all(&json))
    }

    pub fn wall_seconds(&self) -> f64 {
        self.invocations.iter().map(|i| i.wall_seconds).sum()
    }

    pub fn agent_steps(&self) -> u64 {
        self.invocations.iter().map(|i| i.agent_steps).sum()
    }
}
