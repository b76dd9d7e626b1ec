//! The sweep directory's bookkeeping: `sweep.json` (what its chunks belong to), `timing.json`
//! (what every invocation took), starting and resuming, and merging shard directories.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::chunks::{ChunkEntry, ChunkIndex, ChunkKind, ChunkState, chunk_path, source_path};
use super::plan::{ChunkPlan, Shard};
use super::spec::SweepFile;
use super::{CHUNKS, FORMAT, MANIFEST, Sweep};
use crate::config::keys::{Layered, Origins};
use crate::error::{Error, Result};
use crate::output::{OutDir, write_atomic};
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
    /// The engine the sweep was started on (as settled: `auto` is already `cpu` or `gpu`),
    /// which also trains its best point's confirmation when shards are merged.
    pub fn backend(&self) -> Backend {
        serde_json::from_value(self.identity["backend"].clone()).unwrap_or(Backend::Auto)
    }

    pub fn new(sweep: &Sweep, backend: Backend, plan: &ChunkPlan, shard: Option<Shard>) -> Self {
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

    /// Writes the manifest to `path` (a directory's `sweep.json`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(path, |out| out.write_all(&json))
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
        // Every value as sweep.json records it, with no override to name.
        Sweep::build(
            spec,
            &Origins::of(&self.config_file),
            Layered::new(&self.base_file, base),
            crate::experiment::DefaultWindows::NONE,
        )
    }
}

/// The directory record's identity of a sweep directory holding `manifest`'s chunks: the sweep,
/// how it is cut into chunks and which shard.
pub fn record_identity(manifest: &Manifest) -> serde_json::Value {
    serde_json::json!({
        "sweep": manifest.identity,
        "chunks": manifest.chunks,
        "source_chunks": manifest.source_chunks,
        "shard": manifest.shard,
    })
}

/// The SHA-256 of the sweep's identity, by which its chunk index is known (`ChunkIndex`).
pub fn sweep_hash(manifest: &Manifest) -> String {
    super::chunks::sha256(manifest.identity.to_string().as_bytes())
}

/// Refuses `theirs` (read from `path`) unless it describes the same sweep as `ours`.
pub fn check_same(path: &Path, theirs: &Manifest, ours: &Manifest) -> Result<()> {
    match crate::output::first_difference(&theirs.identity, &ours.identity) {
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
                "holds a different sweep configuration ({difference}); merge only the shards \
                 of one sweep"
            ),
        )),
    }
}

/// A sweep's shard directories, checked for merging: every chunk found once or in identical
/// copies, none cut short or foreign, no directory named twice, no shard given twice.
pub struct Gathered {
    pub sweep: Sweep,
    pub plan: ChunkPlan,
    pub manifest: Manifest,
    /// Each chunk file (by its path inside a sweep directory), where it is and its entry.
    files: Vec<(PathBuf, Option<(PathBuf, ChunkEntry)>)>,
    timing: Timing,
}

/// Checks the shard directories `dirs` of one sweep for `facl merge`, writing nothing.
pub fn gather_shards(dirs: &[PathBuf]) -> Result<Gathered> {
    let Some(first) = dirs.first() else {
        return Err(Error::bad_input(
            Path::new("."),
            "DIR",
            "name at least one directory",
        ));
    };
    let mut seen: Vec<(PathBuf, &PathBuf)> = Vec::new();
    for dir in dirs {
        let real = dir.canonicalize().map_err(|e| Error::io(dir, e))?;
        if let Some((_, earlier)) = seen.iter().find(|(r, _)| *r == real) {
            return Err(Error::bad_input(
                dir,
                "DIR",
                format!(
                    "is named twice (also as {}); its work would count twice",
                    earlier.display()
                ),
            ));
        }
        seen.push((real, dir));
    }
    let manifest = Manifest::load_shard(first)?;
    let sweep = manifest.sweep(first)?;
    let plan = sweep.plan()?;
    // The chunks as this machine cuts them: every directory (the first one included) must hold
    // the same.
    let merged = Manifest {
        shard: None,
        chunks: plan.chunks.len(),
        source_chunks: plan.source_chunks.len(),
        ..manifest
    };
    let hash = sweep_hash(&merged);
    let names: Vec<(PathBuf, ChunkKind, usize)> = (0..plan.chunks.len())
        .map(|c| (chunk_path(Path::new(""), c), ChunkKind::Target, c))
        .chain(
            (0..plan.source_chunks.len())
                .map(|c| (source_path(Path::new(""), c), ChunkKind::Source, c)),
        )
        .collect();
    let mut files: Vec<(PathBuf, Option<(PathBuf, ChunkEntry)>)> = names
        .iter()
        .map(|(name, _, _)| (name.clone(), None))
        .collect();
    let mut timing = Timing::default();
    let mut shards: Vec<(usize, &PathBuf)> = Vec::new();
    for dir in dirs {
        let theirs = Manifest::load_shard(dir)?;
        check_same(&dir.join(MANIFEST), &theirs, &merged)?;
        match theirs.shard {
            None if dirs.len() > 1 => {
                return Err(Error::bad_input(
                    dir,
                    "DIR",
                    "holds the whole sweep, not a shard: merged with other directories its \
                     work would count twice; merge the shards alone",
                ));
            }
            None => {}
            Some(shard) => {
                if let Some((_, other)) = shards.iter().find(|(i, _)| *i == shard.index) {
                    return Err(Error::bad_input(
                        dir,
                        "DIR",
                        format!(
                            "holds shard {shard}, as {} does; name each shard's directory once",
                            other.display()
                        ),
                    ));
                }
                if let Some(&(_, other)) = shards.first()
                    && Manifest::load_shard(other)?.shard.map(|s| s.count) != Some(shard.count)
                {
                    return Err(Error::bad_input(
                        dir,
                        "DIR",
                        format!(
                            "holds shard {shard}, of another shard count than {}",
                            other.display()
                        ),
                    ));
                }
                shards.push((shard.index, dir));
            }
        }
        timing.invocations.extend(Timing::load(dir)?.invocations);
        let index = ChunkIndex::load(dir, &hash)?;
        for ((name, stage, chunk), (_, found)) in names.iter().zip(files.iter_mut()) {
            let path = dir.join(name);
            match index.state(&path, *stage, *chunk) {
                ChunkState::Absent => {}
                ChunkState::Bad(why) => {
                    return Err(Error::bad_input(
                        &path,
                        "(chunk)",
                        format!(
                            "is not the finished chunk: {why}; run that directory's sweep \
                             command again with --resume, which runs the chunk again"
                        ),
                    ));
                }
                ChunkState::Done => {
                    let entry = index.entry(&path).expect("a done chunk is listed").clone();
                    match found {
                        Some((earlier, theirs)) if theirs.sha256 != entry.sha256 => {
                            return Err(Error::bad_input(
                                &path,
                                "(chunk)",
                                format!("differs from {} of the same chunk", earlier.display()),
                            ));
                        }
                        Some(_) => {}
                        None => *found = Some((path, entry)),
                    }
                }
            }
        }
    }
    let missing: Vec<String> = files[..plan.chunks.len()]
        .iter()
        .enumerate()
        .filter(|(_, (_, found))| found.is_none())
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
    Ok(Gathered {
        sweep,
        plan,
        manifest: merged,
        files,
        timing,
    })
}

impl Gathered {
    /// Episodes the whole sweep trains, its source runs included.
    pub fn episodes(&self) -> u64 {
        self.sweep
            .episodes_of(&self.plan, &(0..self.plan.chunks.len()).collect::<Vec<_>>())
            + self.sweep.source_episodes_of(
                &self.plan,
                &(0..self.plan.source_chunks.len()).collect::<Vec<_>>(),
            )
    }

    /// Bytes the merged directory's chunk files take.
    pub fn chunk_bytes(&self) -> u64 {
        self.files
            .iter()
            .filter_map(|(_, found)| found.as_ref().map(|(_, entry)| entry.bytes))
            .sum()
    }

    /// The manifest, chunk files (checked again as they are copied), chunk index and timing
    /// of the merged sweep, into `dir`.
    pub fn write_into(&self, dir: &OutDir) -> Result<()> {
        self.manifest.save(&dir.file(MANIFEST)?)?;
        let chunks = dir.file(CHUNKS)?;
        std::fs::create_dir_all(&chunks).map_err(|e| Error::io(&chunks, e))?;
        let mut index = ChunkIndex::load(dir.path(), &sweep_hash(&self.manifest))?;
        for (name, found) in &self.files {
            let Some((source, entry)) = found else {
                continue;
            };
            let bytes = std::fs::read(source).map_err(|e| Error::io(source, e))?;
            if super::chunks::sha256(&bytes) != entry.sha256 {
                return Err(Error::Run(format!(
                    "{} changed while it was merged; run the merge again",
                    source.display()
                )));
            }
            let path = dir.path().join(name);
            write_atomic(&path, |w| w.write_all(&bytes))?;
            index.adopt(dir.path(), &path, entry.clone())?;
        }
        self.timing.save(&dir.file(TIMING)?)
    }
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

    /// Writes the timing to `path` (a directory's `timing.json`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::Run(e.to_string()))?;
        write_atomic(path, |out| out.write_all(&json))
    }

    pub fn wall_seconds(&self) -> f64 {
        self.invocations.iter().map(|i| i.wall_seconds).sum()
    }

    pub fn agent_steps(&self) -> u64 {
        self.invocations.iter().map(|i| i.agent_steps).sum()
    }
}
