//! Task files (TOML): serde structs with defaults, then validation that names the file, the key
//! path and what is allowed. Every key is documented in `configs/pursuit_1v1.toml`.

pub mod keys;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, KeyError, NamedBy, Result, WHOLE_FILE, check};
use crate::facl::Hyper;
use crate::fuzzy::{InputGrid, MAX_INPUTS, RuleBase};
pub use crate::games::registry::{GameInstance, GameSection};
use crate::games::{ActionMode, BodySpec, Drive, Feature, Game, Reference, Role};

/// What a configuration file describes, by its top-level tables: a sweep has `[sweep]`, an
/// experiment `[experiment]`, anything else is a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A task file: one game, its bodies and learners.
    Task,
    /// An experiment file: a source and a target task and FRT between them.
    Experiment,
    /// A sweep file: a grid over the keys of a task or experiment base.
    Sweep,
}

impl FileKind {
    /// The kind of the file whose top-level tables are `table`.
    pub fn of(table: &toml::Table) -> Self {
        if table.contains_key("sweep") {
            Self::Sweep
        } else if table.contains_key("experiment") {
            Self::Experiment
        } else {
            Self::Task
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Task => "a task file",
            Self::Experiment => "an experiment file",
            Self::Sweep => "a sweep file",
        }
    }

    fn evidence(self) -> &'static str {
        match self {
            Self::Task => "(no [experiment] or [sweep])",
            Self::Experiment => "(it has [experiment])",
            Self::Sweep => "(it has [sweep])",
        }
    }

    fn command(self) -> &'static str {
        match self {
            Self::Task => "facl run",
            Self::Experiment => "facl experiment",
            Self::Sweep => "facl sweep",
        }
    }

    /// Reads `command`'s CONFIG, which must be of the kind `self`: weights or a file of another
    /// kind are refused naming what the file is and the command that takes it.
    pub fn read_config(self, path: &Path, command: &str) -> Result<toml::Table> {
        let table = read_table_of(path, &[self]).map_err(|e| e.named_by(CONFIG_ARG))?;
        let kind = Self::of(&table);
        if kind == self {
            return Ok(table);
        }
        Err(Error::bad_input(
            path,
            CONFIG,
            format!(
                "is {} {}, and `{command}` takes {}; run it with `{} {}`",
                kind.name(),
                kind.evidence(),
                self.name(),
                kind.command(),
                path.display()
            ),
        ))
    }

    /// Reads a file that `by` names (`experiment.source`, `sweep.base`, `--target`), which must
    /// be of one of `kinds`: weights or a file of another kind are refused naming what the file
    /// is and what `by` takes, before any of its keys is judged as a task's.
    pub fn read(kinds: &[Self], path: &Path, by: NamedBy) -> Result<toml::Table> {
        let table = read_table_of(path, kinds).map_err(|e| e.named_by(by))?;
        let kind = Self::of(&table);
        if kinds.contains(&kind) {
            return Ok(table);
        }
        let message = format!(
            "is {} {}, not {}",
            kind.name(),
            kind.evidence(),
            Self::names(kinds)
        );
        Err(Error::bad_input(path, WHOLE_FILE, message).named_by(by))
    }

    /// "a task file or an experiment file".
    fn names(kinds: &[Self]) -> String {
        let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
        names.join(" or ")
    }
}

/// The argument name of a command's configuration file.
const CONFIG: &str = "CONFIG";
/// How a command names its configuration file in an error about reading it.
pub const CONFIG_ARG: NamedBy = NamedBy::Arg(CONFIG);

/// Reads a configuration file of one of `kinds` into a table, as [`read_table`].
fn read_table_of(path: &Path, kinds: &[FileKind]) -> Result<toml::Table> {
    read_toml(path, &FileKind::names(kinds))
}

/// A safetensors file begins with its JSON header's length (8 bytes, little-endian), then `{`.
fn is_safetensors(path: &Path) -> bool {
    use std::io::Read;
    let mut start = [0u8; 9];
    let read = std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut start));
    let length = u64::from_le_bytes(start[..8].try_into().expect("8 bytes"));
    read.is_ok() && start[8] == b'{' && std::fs::metadata(path).is_ok_and(|m| m.len() >= 8 + length)
}

/// Largest rule base of one controller: 2^24 rules (64 MiB of f32 per controller and trial,
/// 14× the paper's largest).
pub const MAX_RULES: usize = 1 << 24;

/// `[run]`: how many trials of how many episodes, and the seed of the trials' random stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Independent learning trials; trial k draws the random stream of (`seed`, k), in every
    /// task and condition alike.
    pub trials: u32,
    /// Episodes each trial trains.
    pub episodes: u32,
    /// Step cap of an episode; reaching it is the outcome `cap`, never an escape.
    pub max_steps: u32,
    /// Integration time step in seconds.
    pub dt: f32,
    /// Key of the counter-based random stream (Philox4x32-10) every trial draws from.
    pub seed: u64,
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            trials: 10,
            episodes: 1000,
            max_steps: 1000,
            dt: 0.1,
            seed: 1,
        }
    }
}

/// `[learning]`: learning hyperparameters; any key left out takes the value of the enclosing
/// level (`[learners.NAME.learning]` → `[learning]` → the paper's values). Generated with
/// [`Hyper`] from one list (`facl.rs`).
pub type LearningSection = crate::facl::HyperOverrides;

/// What an input measures, from the learner's own body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// `x_other − x_self`.
    Dx,
    /// `y_other − y_self`.
    Dy,
    /// Euclidean distance to the other body or landmark.
    Distance,
    /// Polar angle of the line of sight to the other, in [−π, π].
    Bearing,
    /// The learner's own heading, in [−π, π] (no `of`).
    Heading,
    /// The line of sight to `of` w.r.t. the learner's own heading, wrapped to [−π, π].
    RelativeBearing,
    /// Where the body `of` sees the learner, w.r.t. `of`'s heading, wrapped to [−π, π]: the
    /// learner's polar angle in `of`'s own frame (the aspect angle; a body only).
    Aspect,
}

impl FeatureKind {
    /// Whether the feature is an angle (radians, wrapped to [−π, π]), which an input may treat as
    /// periodic.
    pub fn is_angle(self) -> bool {
        matches!(
            self,
            Self::Bearing | Self::Heading | Self::RelativeBearing | Self::Aspect
        )
    }
}

/// One input of a learner: what it measures, against which body or landmark, and its MF grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSection {
    /// The variable's name; FRT matches variables between tasks by it.
    pub name: String,
    /// What the input measures.
    pub feature: FeatureKind,
    /// The body or landmark measured against (not for `heading`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub of: Option<String>,
    /// Triangular membership functions over the range (the grid's points, ends included).
    pub mfs: u32,
    /// `[lo, hi]`: the ends of the MF grid; a state outside is clamped to it (unless periodic).
    pub range: [f32; 2],
    /// An angle whose range is one turn: the state wraps into `[lo, hi)` instead of being clamped
    /// and the MFs lie on a ring (centres `lo + k·(hi − lo)/mfs`, the last next to the first).
    /// Written only when true, so files without it read and write as before.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub periodic: bool,
}

impl InputSection {
    /// The input's MF grid.
    pub fn grid(&self) -> InputGrid {
        InputGrid {
            name: self.name.clone(),
            mfs: self.mfs,
            lo: self.range[0],
            hi: self.range[1],
            periodic: self.periodic,
        }
    }
}

/// How far a periodic input's range may be from one turn, `hi − lo = 2π`, in radians: the f32
/// rounding of the ends as a config writes them (`[-3.141592653589793, 3.141592653589793]` is
/// 2π to 2e-7) with room for ends written to six digits.
pub const PERIODIC_SPAN_TOLERANCE: f64 = 1e-5;

/// `[learners.NAME]`: one learning body's controllers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSection {
    /// What the actor's output drives: a heading or a turn rate.
    pub action: ActionMode,
    /// Limit on a turn-rate action, in rad/s; unlimited when left out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_turn_rate: Option<f32>,
    /// The controllers' inputs, in rule-grid order (the last varies fastest).
    pub inputs: Vec<InputSection>,
    /// Hyperparameters of this learner, over the task's `[learning]`.
    #[serde(default)]
    pub learning: LearningSection,
}

/// A whole task file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    /// `[run]`: trials, episodes, step cap, time step and seed.
    #[serde(default)]
    pub run: RunSection,
    /// `[game]`: which game and its parameters.
    pub game: GameSection,
    /// `[learning]`: hyperparameters every learner takes unless its own section sets them.
    #[serde(default)]
    pub learning: LearningSection,
    /// `[learners.NAME]`: the learning bodies, by the game's body names.
    pub learners: BTreeMap<String, LearnerSection>,
}

/// One learning body, resolved: its observation features, rule base and hyperparameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Learner {
    /// The body's name in the game (`evader`, `guard1`, …).
    pub name: String,
    /// Index of the body among the game's bodies.
    pub body: usize,
    /// What the actor's output drives.
    pub action: ActionMode,
    /// The observation features of its inputs, in input order.
    pub features: Vec<Feature>,
    /// Its rule base: the MF grids of its inputs and the 2^n rules fired at a state.
    pub rule_base: RuleBase,
    /// Its resolved hyperparameters.
    pub hyper: Hyper,
}

/// A validated task, ready for an engine.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// The file it was read from (named in errors and reports).
    pub file: PathBuf,
    /// The file's contents after every override, as written back to `run.json`.
    pub spec: TaskFile,
    /// The game with its validated parameters.
    pub game: GameInstance,
    /// One per body, in body order.
    pub drives: Vec<Drive>,
    /// In body order.
    pub learners: Vec<Learner>,
}

impl Task {
    /// The task file with every value the task uses written out: `[learning]` and each
    /// learner's `learning` hold the resolved hyperparameters (the paper's where none was
    /// given), so that `run.json` says what ran, not what was left to defaults.
    pub fn resolved_spec(&self) -> TaskFile {
        let mut spec = self.spec.clone();
        spec.learning = self.spec.learning.over(Hyper::default()).into();
        for learner in &self.learners {
            if let Some(section) = spec.learners.get_mut(&learner.name) {
                section.learning = learner.hyper.into();
            }
        }
        spec
    }

    /// Reads, parses and validates a task file.
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_table(path, read_table(path)?)
    }

    /// Refuses a task file that is invalid as written, before command-line overrides or a
    /// sweep's grid replace any of its keys: `run.trials = "text"` is an error even where
    /// `--trials 1` would replace it.
    pub fn check_as_written(path: &Path, table: &toml::Table) -> Result<()> {
        Self::from_table(path, table.clone()).map(|_| ())
    }

    /// Validates a parsed table (after any overrides were applied to it).
    pub fn from_table(path: &Path, table: toml::Table) -> Result<Self> {
        if let Some(toml::Value::Table(game)) = table.get("game") {
            let game = GameSection::parse(game.clone()).map_err(|e| e.in_file(path))?;
            // Before the learners' tables are read: a misspelt learner of `--set` is unknown,
            // not a new learner missing its inputs.
            if let Some(toml::Value::Table(learners)) = table.get("learners") {
                check_learner_names(&game.instance(), learners.keys())
                    .map_err(|e| e.in_file(path))?;
            }
        }
        let spec: TaskFile = deserialize(path, table)?;
        Self::from_spec(path, spec)
    }

    /// Validates `spec` (read from `path`) into a task; errors name `path` and the key.
    pub fn from_spec(path: &Path, spec: TaskFile) -> Result<Self> {
        resolve(spec)
            .map_err(|e| e.in_file(path))
            .map(|(game, drives, learners, spec)| Self {
                file: path.to_path_buf(),
                spec,
                game,
                drives,
                learners,
            })
    }

    /// The `[run]` table.
    pub fn run(&self) -> &RunSection {
        &self.spec.run
    }

    /// The learner on the body named `name`.
    pub fn learner(&self, name: &str) -> Option<&Learner> {
        self.learners.iter().find(|l| l.name == name)
    }
}

/// Reads a TOML file into a table, with syntax errors named by file, line and column.
pub fn read_table(path: &Path) -> Result<toml::Table> {
    read_toml(path, "a TOML file")
}

/// Reads a TOML file that should be `wanted`; a safetensors file (weights given where a
/// configuration was wanted) is refused as one, not as text that is not UTF-8.
fn read_toml(path: &Path, wanted: &str) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::InvalidData && is_safetensors(path) {
            let message =
                format!("is safetensors weights (a run's weights.safetensors), not {wanted}");
            return Error::bad_input(path, WHOLE_FILE, message);
        }
        Error::io(path, e)
    })?;
    text.parse::<toml::Table>().map_err(|e| {
        let key = match e.span() {
            Some(span) => {
                let line = text[..span.start].lines().count().max(1);
                format!("line {line}")
            }
            None => "(syntax)".into(),
        };
        Error::bad_input(path, key, e.message().trim())
    })
}

/// Refuses a `[learners.NAME]` whose NAME is none of the game's learning bodies.
fn check_learner_names<'a>(
    game: &GameInstance,
    names: impl IntoIterator<Item = &'a String>,
) -> Result<(), KeyError> {
    let bodies = game.as_game().bodies();
    let learners: Vec<&str> = bodies
        .iter()
        .filter(|b| b.role == Role::Learner)
        .map(|b| b.name.as_str())
        .collect();
    match names.into_iter().find(|n| !learners.contains(&n.as_str())) {
        Some(name) => Err(KeyError::new(
            format!("learners.{name}"),
            format!(
                "no learning body of that name; this game's learners are: {}",
                learners.join(", ")
            ),
        )),
        None => Ok(()),
    }
}

/// Deserializes a table, naming the key path of the first problem.
pub fn deserialize<T: serde::de::DeserializeOwned>(path: &Path, table: toml::Table) -> Result<T> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." {
            "(top level)".to_string()
        } else {
            key
        };
        Error::bad_input(
            path,
            key,
            crate::error::plain_types(e.into_inner().message().trim()),
        )
    })
}

/// Sets `dotted.key = value` in a table, creating tables on the way (for CLI and sweep
/// overrides); a number names an item of a list (`learners.evader.inputs.0.mfs`).
pub fn set_key(table: &mut toml::Table, dotted: &str, value: toml::Value) -> Result<(), KeyError> {
    let parts: Vec<&str> = dotted.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(KeyError::new(dotted, "a key has no empty parts"));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_in(&mut root, &parts, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_in(root: &mut toml::Value, parts: &[&str], value: toml::Value) -> Result<(), KeyError> {
    let mut value = Some(value);
    let mut current = root;
    for (i, part) in parts.iter().enumerate() {
        let above = parts[..i].join(".");
        let here = parts[..=i].join(".");
        let last = i + 1 == parts.len();
        current = match current {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value.take().expect("set once"));
                    return Ok(());
                }
                t.entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(items) => {
                let count = items.len();
                let index = part.parse::<usize>().ok().filter(|&i| i < count);
                let Some(item) = index.and_then(|i| items.get_mut(i)) else {
                    return Err(KeyError::new(
                        here,
                        format!(
                            "`{above}` is a list of {count} items: name one by its index, 0 to {}",
                            count.saturating_sub(1)
                        ),
                    ));
                };
                if last {
                    *item = value.take().expect("set once");
                    return Ok(());
                }
                item
            }
            _ => {
                return Err(KeyError::new(
                    here,
                    format!("`{above}` is a value, not a table or a list"),
                ));
            }
        };
    }
    unreachable!("the last part returns")
}

/// Parses `key=value` with a TOML value (`0.4`, `"heading"`, `[1.0, 2.0]`); a bare word that is
/// no TOML value (`heading`) is the string it spells, so a shell user needs no nested quotes.
pub fn parse_assignment(text: &str) -> Result<(String, toml::Value), KeyError> {
    let (key, value) = text.split_once('=').ok_or_else(|| {
        KeyError::new(
            "--set",
            format!("expected KEY=VALUE, got `{}`", crate::text::echo(text)),
        )
    })?;
    let key = key.trim().to_string();
    let value = value.trim();
    let parsed = format!("value = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("value"));
    let bare_word = !value.is_empty()
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    match parsed {
        Some(value) => Ok((key, value)),
        None if bare_word => Ok((key, toml::Value::String(value.to_string()))),
        None => Err(KeyError::new(
            &key,
            format!(
                "`{value}` is not a TOML value (a number, true/false, a \"quoted string\" or a \
                 [list]) nor a bare word"
            ),
        )),
    }
}

fn check_run(run: &RunSection) -> Result<(), KeyError> {
    for (key, value) in [
        ("run.trials", run.trials),
        ("run.episodes", run.episodes),
        ("run.max_steps", run.max_steps),
    ] {
        if value == 0 {
            return Err(KeyError::new(key, "must be at least 1"));
        }
    }
    check::positive("run.dt", run.dt)
}

fn prefixed(prefix: &str) -> impl Fn(KeyError) -> KeyError + '_ {
    move |e| KeyError::new(format!("{prefix}.{}", e.key), e.message)
}

type Resolved = (GameInstance, Vec<Drive>, Vec<Learner>, TaskFile);

fn resolve(spec: TaskFile) -> Result<Resolved, KeyError> {
    check_run(&spec.run)?;
    let game = spec.game.instance();
    let g = game.as_game();
    g.validate().map_err(prefixed("game"))?;
    let global = spec.learning.over(Hyper::default());
    global.check("learning")?;

    check_learner_names(&game, spec.learners.keys())?;
    let bodies = g.bodies();
    let mut learners = Vec::new();
    let mut drives = Vec::new();
    for (b, body) in bodies.iter().enumerate() {
        match body.role {
            Role::PurePursuit { target } => drives.push(Drive::PurePursuit { target }),
            Role::Scripted => drives.push(Drive::Scripted),
            Role::Learner => {
                let section = spec.learners.get(&body.name).ok_or_else(|| {
                    KeyError::new(
                        "learners",
                        format!(
                            "missing [learners.{}]: every learning body needs one",
                            body.name
                        ),
                    )
                })?;
                let learner = resolve_learner(&body.name, b, section, global, g)?;
                drives.push(learner_drive(&body.name, body, learner.action, section)?);
                learners.push(learner);
            }
        }
    }
    Ok((game, drives, learners, spec))
}

/// A learner's drive: its action, its turn rate clamped to the task's `max_turn_rate` and to the
/// body's own limit (a car's), the lower of the two. A body with a limit only turns.
fn learner_drive(
    name: &str,
    body: &BodySpec,
    action: ActionMode,
    section: &LearnerSection,
) -> Result<Drive, KeyError> {
    let limited = body.max_turn_rate.is_finite();
    match action {
        ActionMode::TurnRate => Ok(Drive::TurnRate {
            max_turn_rate: section
                .max_turn_rate
                .unwrap_or(f32::INFINITY)
                .min(body.max_turn_rate),
        }),
        ActionMode::Heading if limited => Err(KeyError::new(
            format!("learners.{name}.action"),
            format!(
                "`{name}` turns at most {} rad/s (the game's limit), so it cannot set its \
                 heading at once; allowed: \"turn_rate\"",
                body.max_turn_rate
            ),
        )),
        ActionMode::Heading => Ok(Drive::Heading),
    }
}

fn resolve_learner(
    name: &str,
    body: usize,
    section: &LearnerSection,
    global: Hyper,
    game: &dyn Game,
) -> Result<Learner, KeyError> {
    let prefix = format!("learners.{name}");
    let key = |k: &str| format!("{prefix}.{k}");
    let hyper = section.learning.over(global);
    hyper.check(&key("learning"))?;
    if let Some(limit) = section.max_turn_rate {
        check::positive(&key("max_turn_rate"), limit)?;
        if section.action != ActionMode::TurnRate {
            return Err(KeyError::new(
                key("max_turn_rate"),
                "only applies to action = \"turn_rate\"",
            ));
        }
    }
    let rule_base = rule_base_of(&key("inputs"), &section.inputs)?;
    let features = section
        .inputs
        .iter()
        .enumerate()
        .map(|(i, input)| {
            resolve_feature(input, body, game)
                .map_err(|m| KeyError::new(format!("{prefix}.inputs[{i}].of"), m))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Learner {
        name: name.to_string(),
        body,
        action: section.action,
        features,
        rule_base,
        hyper,
    })
}

/// The rule base of a list of inputs, checked: 1 to `MAX_INPUTS` inputs with distinct names, at
/// least 2 MFs each, finite `lo < hi`, a periodic input an angle whose range is one turn, at most
/// `MAX_RULES` rules. `key` names the list.
pub fn rule_base_of(key: &str, inputs: &[InputSection]) -> Result<RuleBase, KeyError> {
    if inputs.is_empty() || inputs.len() > MAX_INPUTS {
        return Err(KeyError::new(
            key,
            format!("needs 1 to {MAX_INPUTS} inputs, got {}", inputs.len()),
        ));
    }
    let mut grids = Vec::new();
    for (i, input) in inputs.iter().enumerate() {
        let key = |k: &str| format!("{key}[{i}].{k}");
        if inputs[..i].iter().any(|other| other.name == input.name) {
            return Err(KeyError::new(
                key("name"),
                format!("duplicate input name `{}`", input.name),
            ));
        }
        if input.mfs < 2 {
            return Err(KeyError::new(
                key("mfs"),
                format!("needs at least 2 membership functions, got {}", input.mfs),
            ));
        }
        let [lo, hi] = input.range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(KeyError::new(
                key("range"),
                format!("must be [lo, hi] with finite lo < hi, got [{lo}, {hi}]"),
            ));
        }
        if input.periodic {
            check_periodic(input).map_err(|m| KeyError::new(key("periodic"), m))?;
        }
        grids.push(input.grid());
    }
    let rules = grids
        .iter()
        .try_fold(1usize, |acc, g| acc.checked_mul(g.mfs as usize));
    if rules.is_none_or(|r| r > MAX_RULES) {
        return Err(KeyError::new(
            key,
            format!(
                "the rule base (product of the MF counts) exceeds the limit of {MAX_RULES} rules"
            ),
        ));
    }
    Ok(RuleBase::new(grids))
}

/// A periodic input is an angle feature whose range spans one turn (within
/// `PERIODIC_SPAN_TOLERANCE`): its values are angles wrapped to [−π, π], which `[lo, hi)` then
/// holds once, whatever `lo`.
fn check_periodic(input: &InputSection) -> Result<(), String> {
    if !input.feature.is_angle() {
        return Err(format!(
            "only an angle feature (bearing, heading, relative_bearing, aspect) is periodic; `{}` has \
             ends, leave `periodic` out",
            serde_plain_name(input.feature)
        ));
    }
    let [lo, hi] = input.range.map(f64::from);
    let span = hi - lo;
    if (span - std::f64::consts::TAU).abs() > PERIODIC_SPAN_TOLERANCE {
        return Err(format!(
            "a periodic input's range is one turn, hi − lo = 2π (6.283185…, e.g. [-3.141592653589793, \
             3.141592653589793]); got [{lo}, {hi}], a span of {span}"
        ));
    }
    Ok(())
}

/// A feature kind as a task file spells it.
fn serde_plain_name(feature: FeatureKind) -> String {
    serde_json::to_value(feature)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{feature:?}"))
}

fn resolve_feature(input: &InputSection, me: usize, game: &dyn Game) -> Result<Feature, String> {
    let target = match (&input.of, input.feature) {
        (None, FeatureKind::Heading) => return Ok(Feature::Heading),
        (Some(_), FeatureKind::Heading) => {
            return Err("`heading` is the learner's own; leave `of` out".into());
        }
        (None, _) => return Err("this feature needs `of`: a body or landmark name".into()),
        (Some(of), _) => {
            let body = game.bodies().iter().position(|b| &b.name == of);
            let landmark = game.landmarks().iter().position(|l| &l.name == of);
            match (body, landmark) {
                (Some(b), _) if b == me => return Err(format!("`{of}` is the learner itself")),
                (Some(b), _) => Reference::Body(b),
                (None, Some(l)) => Reference::Landmark(l),
                (None, None) => {
                    let names: Vec<&str> = game
                        .bodies()
                        .iter()
                        .map(|b| b.name.as_str())
                        .chain(game.landmarks().iter().map(|l| l.name.as_str()))
                        .collect();
                    return Err(format!(
                        "no body or landmark `{of}`; allowed: {}",
                        names.join(", ")
                    ));
                }
            }
        }
    };
    Ok(match input.feature {
        FeatureKind::Dx => Feature::Dx(target),
        FeatureKind::Dy => Feature::Dy(target),
        FeatureKind::Distance => Feature::Distance(target),
        FeatureKind::Bearing => Feature::Bearing(target),
        FeatureKind::RelativeBearing => Feature::RelativeBearing(target),
        FeatureKind::Aspect => match target {
            Reference::Body(b) => Feature::Aspect(b),
            Reference::Landmark(_) => {
                return Err(format!(
                    "`aspect` is measured in a body's frame; `{}` is a landmark, which has no \
                     heading",
                    input.of.as_deref().unwrap_or_default()
                ));
            }
        },
        FeatureKind::Heading => Feature::Heading,
    })
}
