//! `weights.safetensors`: tensors `<learner>.actor` and `<learner>.critic`, f32, shape
//! `[trials, rules]`, rows in trial order. The metadata key `schema` holds the rule-base schema
//! as JSON (game, trials, and per learner its inputs with MF counts and ranges, strides, rule
//! count), so FRT, resuming and Python (`safetensors.numpy.load_file`) can read it.
//!
//! Files are written and read a trial at a time, never whole in memory: `WeightWriter` puts the
//! header that `safetensors::serialize` would make first, then each trial's rows at their offsets
//! in the tensors (so the bytes are those of serialising everything at once), and `WeightReader`
//! checks the header and schema, then reads the rows of one trial when asked.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use safetensors::Dtype;
use safetensors::tensor::{Metadata, TensorInfo};
use serde::{Deserialize, Serialize};

use super::AtomicFile;
use super::positioned::{read_exact_at, write_all_at};
use crate::config::{self, InputSection, Task};
use crate::engine::{LearnerWeights, StartWeights};
use crate::error::{Error, NamedBy, Result};
use crate::fuzzy::RuleBase;
use crate::games::ActionMode;

// safetensors stores little-endian values; rows go to and from the file as they lie in memory.
const _: () = assert!(cfg!(target_endian = "little"));

pub const FORMAT: &str = "facl-weights/1";
/// The conventions a reader needs to interpret rule indices and inputs.
pub const CONVENTIONS: &str = "rules are row-major over the inputs (last input fastest): index = sum(mf_index[i] * strides[i]); \
dx = x_other - x_self, dy = y_other - y_self; angles in radians w.r.t. the x-axis";

/// The largest header safetensors reads (its `MAX_HEADER_SIZE`).
const MAX_HEADER_BYTES: u64 = 100_000_000;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSchema {
    pub inputs: Vec<InputSection>,
    pub strides: Vec<u32>,
    pub rules: usize,
    /// What the actor's output drives (its unit): absent in files of earlier versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action: Option<ActionMode>,
}

impl LearnerSchema {
    pub fn rule_base(&self) -> RuleBase {
        RuleBase::new(self.inputs.iter().map(InputSection::grid).collect())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schema {
    pub format: String,
    pub conventions: String,
    pub game: String,
    pub trials: usize,
    pub learners: BTreeMap<String, LearnerSchema>,
}

impl Schema {
    /// The schema of `trials` trials of `task`, and for each of its learners (in name order)
    /// where that learner is in the task's learner order.
    pub fn of(task: &Task, trials: usize) -> (Self, Vec<usize>) {
        let learners: BTreeMap<String, LearnerSchema> = task
            .learners
            .iter()
            .map(|l| {
                let section = &task.spec.learners[&l.name];
                (
                    l.name.clone(),
                    LearnerSchema {
                        inputs: section.inputs.clone(),
                        strides: l.rule_base.strides.clone(),
                        rules: l.rule_base.rules,
                        action: Some(l.action),
                    },
                )
            })
            .collect();
        let order = learners
            .keys()
            .map(|name| {
                task.learners
                    .iter()
                    .position(|l| &l.name == name)
                    .expect("the schema's learners are the task's")
            })
            .collect();
        let schema = Self {
            format: FORMAT.into(),
            conventions: CONVENTIONS.into(),
            game: task.game.kind().into(),
            trials,
            learners,
        };
        (schema, order)
    }

    /// Index of a learner in `learners` order.
    pub fn learner_index(&self, name: &str) -> Option<usize> {
        self.learners.keys().position(|n| n == name)
    }

    pub fn learner_names(&self) -> String {
        self.learners.keys().cloned().collect::<Vec<_>>().join(", ")
    }

    /// Where each of `task`'s learners is in this schema's learner order (`path` names the file
    /// in errors). Every learner must match by name and inputs.
    pub fn columns_for(&self, path: &Path, task: &Task) -> Result<Vec<usize>> {
        let mut columns = Vec::new();
        for learner in &task.learners {
            let Some(index) = self.learner_index(&learner.name) else {
                return Err(Error::bad_input(
                    path,
                    "schema.learners",
                    format!(
                        "has no learner `{}` (holds: {})",
                        learner.name,
                        self.learner_names()
                    ),
                ));
            };
            let ours = &self.learners[&learner.name].inputs;
            if ours != &task.spec.learners[&learner.name].inputs {
                return Err(Error::bad_input(
                    path,
                    format!("schema.learners.{}.inputs", learner.name),
                    format!(
                        "do not match the inputs of [learners.{}] in {}; use `facl transfer` to map between rule bases",
                        learner.name,
                        task.file.display()
                    ),
                ));
            }
            columns.push(index);
        }
        Ok(columns)
    }

    /// Bytes of the file that holds this schema's weights, header included.
    pub fn file_bytes(&self) -> Result<u64> {
        Ok(header(self)?.len() as u64 + self.data_bytes())
    }

    fn data_bytes(&self) -> u64 {
        self.learners
            .values()
            .map(|l| 8 * (self.trials * l.rules) as u64)
            .sum()
    }
}

/// The file's first bytes for `schema`: the header's length and the header, as
/// `safetensors::serialize` writes them (tensors in name order, the only dtype being F32; data
/// offsets one after another; JSON padded with spaces to a multiple of 8 bytes), made without
/// the tensors' bytes.
fn header(schema: &Schema) -> Result<Vec<u8>> {
    let mut names: Vec<(String, usize)> = schema
        .learners
        .iter()
        .flat_map(|(name, learner)| {
            ["actor", "critic"].map(|p| (format!("{name}.{p}"), learner.rules))
        })
        .collect();
    names.sort();
    let mut offset = 0;
    let tensors = names
        .into_iter()
        .map(|(name, rules)| {
            let bytes = 4 * schema.trials * rules;
            let info = TensorInfo {
                dtype: Dtype::F32,
                shape: vec![schema.trials, rules],
                data_offsets: (offset, offset + bytes),
            };
            offset += bytes;
            (name, info)
        })
        .collect();
    let json = serde_json::to_string(schema).map_err(|e| Error::Run(e.to_string()))?;
    let metadata = HashMap::from([("schema".to_string(), json)]);
    let header = Metadata::new(Some(metadata), tensors)
        .and_then(|m| serde_json::to_string(&m).map_err(Into::into))
        .map_err(|e| Error::Run(format!("weight file header: {e}")))?;
    let mut bytes = header.into_bytes();
    bytes.resize(bytes.len().next_multiple_of(8), b' ');
    Ok([(bytes.len() as u64).to_le_bytes().as_slice(), &bytes].concat())
}

/// Byte offsets in the file of each learner's (actor, critic) tensor, in schema order.
fn tensor_offsets(schema: &Schema, metadata: &Metadata, data_start: u64) -> Vec<[u64; 2]> {
    schema
        .learners
        .keys()
        .map(|name| {
            ["actor", "critic"].map(|part| {
                let info = metadata
                    .info(&format!("{name}.{part}"))
                    .expect("checked against the schema");
                data_start + info.data_offsets.0 as u64
            })
        })
        .collect()
}

/// Writes a weight file a trial at a time, in any trial order; `commit` puts it in place.
pub struct WeightWriter {
    file: AtomicFile,
    /// Per schema learner: its rule count and its tensors' byte offsets.
    learners: Vec<(usize, [u64; 2])>,
    /// For each schema learner, its index in the weights given to `write_trial`.
    order: Vec<usize>,
}

impl WeightWriter {
    /// A file for `schema`; `write_trial` takes each trial's weights with schema learner `s` at
    /// `order[s]`.
    pub fn create(path: &Path, schema: &Schema, order: Vec<usize>) -> Result<Self> {
        let header = header(schema)?;
        let metadata: Metadata = serde_json::from_slice(&header[8..])
            .map_err(|e| Error::Run(format!("weight file header: {e}")))?;
        let file = AtomicFile::create(path)?;
        let io = |e| Error::io(path, e);
        let total = header.len() as u64 + schema.data_bytes();
        file.file().set_len(total).map_err(io)?;
        write_all_at(file.file(), &header, 0).map_err(io)?;
        let offsets = tensor_offsets(schema, &metadata, header.len() as u64);
        let learners = schema.learners.values().map(|l| l.rules).zip(offsets);
        Ok(Self {
            file,
            learners: learners.collect(),
            order,
        })
    }

    /// Writes trial `t`'s rows, each trial once (blocks of zeros stay holes of the new file).
    pub fn write_trial(&self, t: usize, weights: &[LearnerWeights]) -> Result<()> {
        for (&(rules, [actor_at, critic_at]), &l) in self.learners.iter().zip(&self.order) {
            let row = 4 * (t * rules) as u64;
            let weights = &weights[l];
            let file = &self.file;
            file.write_new_at(bytemuck::cast_slice(&weights.actor), actor_at + row)
                .and_then(|()| {
                    file.write_new_at(bytemuck::cast_slice(&weights.critic), critic_at + row)
                })
                .map_err(|e| Error::io(self.file.path(), e))?;
            // The disk takes these rows while the next are copied (commit syncs the rest).
            for at in [actor_at, critic_at] {
                self.file.start_writeback(at + row, 4 * rules as u64);
            }
        }
        Ok(())
    }

    pub fn commit(self) -> Result<()> {
        self.file.commit()
    }
}

/// Writes the final weights of a run's trials (`trials[k]` in `task`'s learner order) to `path`.
pub fn write(path: &Path, task: &Task, trials: &[&[LearnerWeights]]) -> Result<()> {
    let (schema, order) = Schema::of(task, trials.len());
    let writer = WeightWriter::create(path, &schema, order)?;
    for (t, weights) in trials.iter().enumerate() {
        writer.write_trial(t, weights)?;
    }
    writer.commit()
}

/// A weight file opened for reading: header, schema and every tensor's dtype and shape checked;
/// a trial's rows are read when asked. The file's size bounds every allocation.
pub struct WeightReader {
    path: PathBuf,
    file: File,
    pub schema: Schema,
    /// Per schema learner: its tensors' (actor, critic) byte offsets.
    tensors: Vec<[u64; 2]>,
    /// Whether every row read must be finite (`open_input`).
    finite: bool,
}

impl WeightReader {
    /// A weight file the user gave, named by `named_by` where it cannot be read: one of no
    /// trials is refused, and so is every row read that holds a value that is not finite (a
    /// diverged trial's), naming its tensor, trial and rule, so that no NaN is transferred,
    /// exported, drawn or trained from. Other trials of the file stay usable.
    pub fn open_input(path: &Path, named_by: NamedBy) -> Result<Self> {
        let mut reader = Self::open(path).map_err(|e| e.named_by(named_by))?;
        if reader.schema.trials == 0 {
            return Err(Error::bad_input(
                path,
                "schema.trials",
                "holds no trials, so no weights to read; give the weights of a run of at least one trial",
            ));
        }
        reader.finite = true;
        Ok(reader)
    }

    /// The weights of a file that facl wrote itself (a checkpoint's, a sweep chunk's), read as
    /// they are: a diverged trial's are kept as it left them.
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let bad = |key: &str, message: String| Error::bad_input(path, key, message);
        let unreadable = |why: String| {
            bad(
                crate::error::WHOLE_FILE,
                format!("not a readable safetensors file: {why}"),
            )
        };
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let mut length = [0u8; 8];
        read_exact_at(&file, &mut length, 0).map_err(|_| unreadable("no header length".into()))?;
        let header_len = u64::from_le_bytes(length);
        if length.iter().all(|b| b.is_ascii_graphic() || *b == b' ') {
            return Err(unreadable(format!(
                "it starts with text (`{}…`); give the weights.safetensors of a run or of facl transfer",
                String::from_utf8_lossy(&length)
            )));
        }
        if header_len > MAX_HEADER_BYTES || 8 + header_len > file_len {
            return Err(unreadable(format!(
                "a header of {} in a file of {}",
                crate::text::bytes(header_len),
                crate::text::bytes(file_len)
            )));
        }
        let mut header = vec![0u8; header_len as usize];
        read_exact_at(&file, &mut header, 8).map_err(|e| Error::io(path, e))?;
        let metadata: Metadata =
            serde_json::from_slice(&header).map_err(|e| unreadable(e.to_string()))?;
        if 8 + header_len + metadata.data_len() as u64 != file_len {
            return Err(unreadable(format!(
                "its tensors end at byte {} of a file of {file_len}",
                8 + header_len + metadata.data_len() as u64
            )));
        }
        let schema_json = metadata
            .metadata()
            .as_ref()
            .and_then(|m| m.get("schema"))
            .ok_or_else(|| {
                bad(
                    "schema",
                    "metadata has no `schema` entry (not written by facl?)".into(),
                )
            })?;
        let schema: Schema = serde_json::from_str(schema_json)
            .map_err(|e| bad("schema", format!("unreadable schema JSON: {e}")))?;
        if schema.format != FORMAT {
            return Err(bad(
                "schema.format",
                format!("expected `{FORMAT}`, got `{}`", schema.format),
            ));
        }
        if schema.learners.is_empty() {
            return Err(bad("schema.learners", "holds no learner".into()));
        }
        for (name, learner) in &schema.learners {
            let key = format!("schema.learners.{name}");
            let rule_base = config::rule_base_of(&format!("{key}.inputs"), &learner.inputs)
                .map_err(|e| Error::bad_input(path, e.key, e.message))?;
            if rule_base.rules != learner.rules || rule_base.strides != learner.strides {
                return Err(bad(
                    &key,
                    "rule count or strides disagree with the inputs' MF counts".into(),
                ));
            }
            for part in ["actor", "critic"] {
                let key = format!("{name}.{part}");
                let info = metadata
                    .info(&key)
                    .ok_or_else(|| bad(&key, "tensor missing".into()))?;
                if info.dtype != Dtype::F32 {
                    return Err(bad(
                        &key,
                        format!("dtype must be F32, got {:?}", info.dtype),
                    ));
                }
                if info.shape != [schema.trials, learner.rules] {
                    return Err(bad(
                        &key,
                        format!(
                            "shape must be [{}, {}] (trials, rules), got {:?}",
                            schema.trials, learner.rules, info.shape
                        ),
                    ));
                }
            }
        }
        let tensors = tensor_offsets(&schema, &metadata, 8 + header_len);
        Ok(Self {
            path: path.to_path_buf(),
            file,
            schema,
            tensors,
            finite: false,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Schema learner `s`'s weights in trial `t`.
    pub fn read(&self, t: usize, s: usize) -> Result<LearnerWeights> {
        let rules = self
            .schema
            .learners
            .values()
            .nth(s)
            .expect("a schema learner")
            .rules;
        let row = 4 * (t * rules) as u64;
        let [actor_at, critic_at] = self.tensors[s];
        let mut weights = LearnerWeights::zeros(rules);
        read_exact_at(
            &self.file,
            bytemuck::cast_slice_mut(&mut weights.actor),
            actor_at + row,
        )
        .and_then(|()| {
            read_exact_at(
                &self.file,
                bytemuck::cast_slice_mut(&mut weights.critic),
                critic_at + row,
            )
        })
        .map_err(|e| Error::io(&self.path, e))?;
        if self.finite {
            self.check_finite(t, s, &weights)?;
        }
        Ok(weights)
    }

    /// Refuses schema learner `s`'s weights of trial `t` if one is not finite, naming the first.
    fn check_finite(&self, t: usize, s: usize, weights: &LearnerWeights) -> Result<()> {
        let name = self
            .schema
            .learners
            .keys()
            .nth(s)
            .expect("a schema learner");
        for (part, values) in [("actor", &weights.actor), ("critic", &weights.critic)] {
            if let Some(rule) = values.iter().position(|v| !v.is_finite()) {
                return Err(Error::bad_input(
                    &self.path,
                    format!("{name}.{part}"),
                    format!(
                        "trial {t}, rule {rule} is {}, not a finite weight (the trial diverged?); \
                         give another trial or file",
                        values[rule]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Trial `t`'s weights of the learners at `columns` (schema indices), in that order.
    pub fn read_trial(&self, t: usize, columns: &[usize]) -> Result<Vec<LearnerWeights>> {
        columns.iter().map(|&s| self.read(t, s)).collect()
    }

    /// The rows that start each of `task`'s trials (trial k from row k), for `--init`.
    pub fn starts_for(self, task: &Task) -> Result<FileStarts> {
        let trials = task.run().trials as usize;
        self.starts(task, trials)
    }

    /// The first `trials` rows as starts of `task`'s jobs.
    pub fn starts(self, task: &Task, trials: usize) -> Result<FileStarts> {
        if self.schema.trials < trials {
            return Err(Error::bad_input(
                &self.path,
                "schema.trials",
                format!(
                    "holds {} trials; the run needs {trials}",
                    self.schema.trials
                ),
            ));
        }
        let columns = self.schema.columns_for(&self.path, task)?;
        // A user's file is read through once now, so that a run refuses a row that is not
        // finite before it makes its directory rather than when that trial starts.
        if self.finite {
            for t in 0..trials {
                self.read_trial(t, &columns)?;
            }
        }
        Ok(FileStarts {
            reader: self,
            columns,
        })
    }
}

/// Starting weights read from a weight file, a trial at a time, in a task's learner order.
pub struct FileStarts {
    reader: WeightReader,
    columns: Vec<usize>,
}

impl FileStarts {
    /// The start of the run's trial `row`.
    pub fn row(&self, row: usize) -> FileRow<'_> {
        FileRow { starts: self, row }
    }
}

/// One trial's starting weights in a weight file.
pub struct FileRow<'a> {
    starts: &'a FileStarts,
    row: usize,
}

impl StartWeights for FileRow<'_> {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        let starts = self.starts;
        Ok(Cow::Owned(
            starts.reader.read_trial(self.row, &starts.columns)?,
        ))
    }
}

/// Weights of every trial of every learner, with their schema, all in memory: for small files
/// (tests, inspection); runs write and read a trial at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightFile {
    pub schema: Schema,
    /// `per_trial[t][l]`: trial `t`, learner `l` in the order of `schema.learners`.
    pub per_trial: Vec<Vec<LearnerWeights>>,
}

impl WeightFile {
    /// The weights of `trials` (each holding one `LearnerWeights` per learner of `task`, in the
    /// task's learner order).
    pub fn from_trials(task: &Task, trials: Vec<Vec<LearnerWeights>>) -> Self {
        let (schema, order) = Schema::of(task, trials.len());
        let per_trial = trials
            .into_iter()
            .map(|w| order.iter().map(|&l| w[l].clone()).collect())
            .collect();
        Self { schema, per_trial }
    }

    /// Index of a learner in `schema.learners` order.
    pub fn learner_index(&self, name: &str) -> Option<usize> {
        self.schema.learner_index(name)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let identity = (0..self.schema.learners.len()).collect();
        let writer = WeightWriter::create(path, &self.schema, identity)?;
        for (t, weights) in self.per_trial.iter().enumerate() {
            writer.write_trial(t, weights)?;
        }
        writer.commit()
    }

    pub fn load(path: &Path) -> Result<Self> {
        let reader = WeightReader::open(path)?;
        let every: Vec<usize> = (0..reader.schema.learners.len()).collect();
        let per_trial = (0..reader.schema.trials)
            .map(|t| reader.read_trial(t, &every))
            .collect::<Result<_>>()?;
        Ok(Self {
            schema: reader.schema,
            per_trial,
        })
    }
}
