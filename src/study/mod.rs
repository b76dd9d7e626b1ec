//! What run, experiment and sweep share as studies: their jobs as a grid of (point, condition,
//! trial), looked up by key instead of by offsets into a flat list; the outputs each plans, by
//! which the disk is checked; and the opening of its directory, fresh or resumed.

mod grid;
mod outputs;

use std::path::Path;

pub use grid::{Cells, JobGrid, JobKey};
pub use outputs::{Outputs, Planned};

use crate::checkpoint::Preemption;
use crate::error::Result;
use crate::output::{self, Command, OutDir, Request, Start};

/// A command's work on its output directory, as it is known before anything trains.
pub struct Study<'a> {
    pub command: Command,
    /// What the directory's record holds to refuse resuming other work, naming what differs.
    pub identity: serde_json::Value,
    /// Episodes the whole command trains (for what a `--force` would discard).
    pub total_episodes: u64,
    /// Every output the command writes, with its bytes.
    pub outputs: Outputs,
    /// Entries its lower layers write without asking for a name (a sweep's `chunks`), beside
    /// the checkpoints every study may write.
    pub entries: &'a [&'a str],
    /// A resume goes on even where the record says complete (a sweep chunk set aside).
    pub work_missing: bool,
}

/// A study's directory, held for it and recorded, with SIGTERM and SIGINT caught.
pub struct Opened {
    pub dir: OutDir,
    pub preemption: Preemption,
}

impl Study<'_> {
    /// Checks that the outputs fit on the disk, catches the signals and opens `dir`, fresh
    /// (`force`: emptying what facl wrote there) or resumed; `None` where a resume finds the
    /// same work complete, which it leaves as it is.
    pub fn open(self, dir: &Path, force: bool, resume: bool) -> Result<Option<Opened>> {
        self.outputs.check_space(dir, force)?;
        // Caught before the directory exists, so that a signal that finds a study's directory
        // always finds a study that records where it stopped, saves its checkpoint and exits 75.
        let preemption = Preemption::install()?;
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
