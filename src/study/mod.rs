//! What run, experiment and sweep share as studies: their jobs as a grid of (point, condition,
//! trial), looked up by key instead of by offsets into a flat list; the outputs each plans, by
//! which the disk is checked; the opening of its directory, fresh or resumed; and `run`, the
//! steps every command takes in the same order, of which a command (`runs::task`,
//! `runs::experiment`, `runs::sweep`) states only what differs as a `Work`.

mod grid;
mod outputs;

use std::path::{Path, PathBuf};

pub use grid::{Cells, JobGrid, JobKey};
pub use outputs::{Outputs, Planned};

use crate::checkpoint::Preemption;
use crate::error::Result;
use crate::output::run_info::{self, DivergedTrial, Ran, RunInfo};
use crate::output::{self, Command, OutDir, Request, Start};

/// What one command's study says of itself; `run` takes the steps.
pub trait Work {
    /// What is read and planned before the directory is opened (a run's `--init` weights,
    /// which `--force` may remove; a sweep's chunks), handed to `train`.
    type Prepared;
    /// What `train` returns for `finish`.
    type Trained;
    /// What the command ran, for its caller to print.
    type Ran;
    /// Its configuration as resolved, for `run.json`.
    type Config: serde::Serialize;
    /// Refuses, from the counts alone and before any job is built, work that cannot fit in
    /// memory.
    fn check_memory(&self) -> Result<()>;
    /// Its jobs and the study they make: identity, episodes and planned outputs.
    fn prepare(&self) -> Result<(Study, Self::Prepared)>;
    /// Trains its stages (checkpointed, resumed from `opened`'s checkpoints) and writes its
    /// files into `opened`; returns what trained and the `run.json` record of it.
    fn train(
        &self,
        opened: &Opened,
        prepared: Self::Prepared,
    ) -> Result<(Self::Trained, Record<Self::Config>)>;
    /// What is written once `run.json` is (a complete sweep's results).
    fn finish(&self, dir: &OutDir, trained: Self::Trained) -> Result<Self::Ran>;
}

/// Takes `work`'s steps on `dir`: the memory check, its jobs and planned outputs, the disk
/// pre-flight and the opening (`force`: emptying what facl wrote there) or resume of the
/// directory, which refuses a record of other work; then training, its files and `run.json`,
/// and the directory's record of how it ended. `None` where a resume finds the same work
/// complete, which it leaves as it is. `stop` stops it early as SIGTERM would (`None`: SIGTERM
/// and SIGINT are caught).
pub fn run<W: Work>(
    work: &W,
    dir: &Path,
    force: bool,
    resume: bool,
    stop: Option<Preemption>,
) -> Result<Option<W::Ran>> {
    work.check_memory()?;
    let (study, prepared) = work.prepare()?;
    let Some(opened) = study.open(dir, force, resume, stop)? else {
        return Ok(None);
    };
    let ran = work.train(&opened, prepared).and_then(|(trained, record)| {
        RunInfo::of_this_command(
            &record.config_file,
            &record.config,
            record.seed,
            record.ran,
            record.diverged,
        )
        .save(&opened.dir.file(run_info::RUN_INFO)?)?;
        work.finish(&opened.dir, trained)
    });
    opened.close(ran).map(Some)
}

/// What a study's `run.json` says of it, beside the command line, version and time.
pub struct Record<C> {
    /// The task, experiment or sweep file.
    pub config_file: PathBuf,
    pub config: C,
    pub seed: u64,
    pub ran: Ran,
    pub diverged: Vec<DivergedTrial>,
}

/// A command's work on its output directory, as it is known before anything trains.
pub struct Study {
    pub command: Command,
    /// What the directory's record holds to refuse resuming other work, naming what differs.
    pub identity: serde_json::Value,
    /// Episodes the whole command trains (for what a `--force` would discard).
    pub total_episodes: u64,
    /// Every output the command writes, with its bytes.
    pub outputs: Outputs,
    /// Entries its lower layers write without asking for a name (a sweep's `chunks`), beside
    /// the checkpoints every study may write.
    pub entries: &'static [&'static str],
    /// A resume goes on even where the record says complete (a sweep chunk set aside).
    pub work_missing: bool,
}

/// A study's directory, held for it and recorded, with SIGTERM and SIGINT caught.
pub struct Opened {
    pub dir: OutDir,
    pub preemption: Preemption,
}

impl Study {
    /// Checks that the outputs fit on the disk, catches the signals and opens `dir`, fresh
    /// (`force`: emptying what facl wrote there) or resumed; `None` where a resume finds the
    /// same work complete, which it leaves as it is. The signals are caught unless `stop`
    /// is given.
    fn open(
        self,
        dir: &Path,
        force: bool,
        resume: bool,
        stop: Option<Preemption>,
    ) -> Result<Option<Opened>> {
        self.outputs.check_space(dir, force)?;
        // Caught before the directory exists, so that a signal that finds a study's directory
        // always finds a study that records where it stopped, saves its checkpoint and exits 75.
        let preemption = match stop {
            Some(stop) => stop,
            None => Preemption::install()?,
        };
        let mut entries = vec![output::CHECKPOINT_DIR];
        entries.extend(self.entries);
        let request = Request {
            command: self.command,
            identity: self.identity,
            total_episodes: self.total_episodes,
            start: match resume {
                true => Start::Resume,
                false => Start::Fresh { force },
            },
            entries: &entries,
            work_missing: self.work_missing,
        };
        Ok(match OutDir::open(dir, request)? {
            output::Opened::Ready { dir, .. } => Some(Opened {
                dir: *dir,
                preemption,
            }),
            output::Opened::Complete => None,
        })
    }
}

impl Opened {
    /// Records how the study's work ended (complete, interrupted by the signal caught, or
    /// failed) and returns that result.
    pub fn close<T>(self, result: Result<T>) -> Result<T> {
        self.dir.close(result, self.preemption.signal_name())
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use super::*;
    use crate::error::Error;

    /// A study that trains nothing: it notes each step `run` takes, refuses the memory check
    /// unless its work `fits`, and states `identity` as its directory's.
    struct Steps {
        fits: bool,
        identity: u32,
        taken: RefCell<Vec<&'static str>>,
    }

    impl Steps {
        fn new(fits: bool, identity: u32) -> Self {
            let taken = RefCell::new(Vec::new());
            Self {
                fits,
                identity,
                taken,
            }
        }

        fn take(&self, step: &'static str) {
            self.taken.borrow_mut().push(step);
        }
    }

    impl Work for Steps {
        type Prepared = u32;
        type Trained = u32;
        type Ran = u32;
        type Config = &'static str;

        fn check_memory(&self) -> Result<()> {
            self.take("memory");
            match self.fits {
                true => Ok(()),
                false => Err(Error::bad_input(
                    Path::new("t.toml"),
                    "run.trials",
                    "too many",
                )),
            }
        }

        fn prepare(&self) -> Result<(Study, u32)> {
            self.take("prepare");
            let study = Study {
                command: Command::Run,
                identity: serde_json::json!({ "task": self.identity }),
                total_episodes: 4,
                outputs: Outputs::new(),
                entries: &[],
                work_missing: false,
            };
            Ok((study, 7))
        }

        fn train(&self, opened: &Opened, prepared: u32) -> Result<(u32, Record<&'static str>)> {
            self.take("train");
            assert!(!opened.dir.path().join(run_info::RUN_INFO).exists());
            let ran = Ran {
                backend: "cpu".into(),
                adapter: None,
                backend_note: None,
                wall_seconds: 0.5,
                agent_steps: 40,
            };
            let record = Record {
                config_file: "t.toml".into(),
                config: "the task",
                seed: 3,
                ran,
                diverged: Vec::new(),
            };
            Ok((prepared + 1, record))
        }

        fn finish(&self, dir: &OutDir, trained: u32) -> Result<u32> {
            self.take("finish");
            assert!(dir.path().join(run_info::RUN_INFO).is_file());
            Ok(trained * 2)
        }
    }

    #[test]
    fn run_takes_every_step_in_order_and_a_resume_of_the_same_complete_work_leaves_it() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("study");

        let refused = Steps::new(false, 1);
        assert!(matches!(
            run(&refused, &dir, false, false, None),
            Err(Error::BadInput { .. })
        ));
        assert_eq!(*refused.taken.borrow(), ["memory"]);
        assert!(!dir.exists(), "a refused study writes nothing");

        let fresh = Steps::new(true, 1);
        assert_eq!(run(&fresh, &dir, false, false, None).unwrap(), Some(16));
        assert_eq!(
            *fresh.taken.borrow(),
            ["memory", "prepare", "train", "finish"]
        );
        let record: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(run_info::RUN_INFO)).unwrap()).unwrap();
        assert_eq!(record["seed"], 3);
        assert_eq!(record["config"], "the task");
        assert_eq!(record["agent_steps"], 40);

        let resumed = Steps::new(true, 1);
        assert_eq!(run(&resumed, &dir, false, true, None).unwrap(), None);
        assert_eq!(*resumed.taken.borrow(), ["memory", "prepare"]);

        let other = Steps::new(true, 2);
        let refusal = run(&other, &dir, false, true, None)
            .err()
            .unwrap()
            .to_string();
        assert!(refusal.contains("task"), "{refusal}");
        assert_eq!(*other.taken.borrow(), ["memory", "prepare"]);
    }
}
