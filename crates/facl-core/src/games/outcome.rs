//! How an episode ended, the vocabulary the games share, and the curve a game's reports judge
//! learning by. The kernel gets the outcome codes from its generated header.

use serde::{Deserialize, Serialize};

/// How an episode ended: a vocabulary shared by the games (each declares in `Game::outcomes`
/// which of these it can end in). `Running` only while it goes on; `Cap` is the engine's (the
/// step limit), every other outcome is a game's terminal one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u32)]
pub enum Outcome {
    /// The episode goes on: no terminal condition holds and the step cap is not reached.
    Running = 0,
    /// Pursuit: every pursuer is farther than `escape_radius` from the evader, a win for the
    /// evader.
    Escape = 1,
    /// A pursuer or guard came within `capture_radius` of the runner; in the territory game it wins
    /// over a reach in the same step.
    Capture = 2,
    /// Territory: the invader came within `territory_radius` of the territory's centre, a win for
    /// the invader.
    Reach = 3,
    /// The episode ran `run.max_steps` steps without a terminal outcome: a truncation, where the
    /// critic bootstraps, not a win for either side.
    Cap = 4,
}

impl Outcome {
    /// Every outcome, in code order; the kernel's `OUTCOME_*` constants are generated from it.
    pub const ALL: [Self; 5] = [
        Self::Running,
        Self::Escape,
        Self::Capture,
        Self::Reach,
        Self::Cap,
    ];

    /// The outcome of a kernel record's code (`Running` for an unknown one).
    pub fn from_code(code: u32) -> Self {
        Self::ALL
            .into_iter()
            .find(|&o| o.code() == code)
            .unwrap_or(Self::Running)
    }

    /// The outcome's code in the kernel's episode records and its generated `OUTCOME_*` constants:
    /// 0 (`Running`) to 4 (`Cap`).
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The outcome written `name` in `episodes.csv`.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    /// The outcome's word in `episodes.csv` and reports: `running`, `escape`, `capture`, `reach`,
    /// `cap`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Running => "running",
            Self::Escape => "escape",
            Self::Capture => "capture",
            Self::Reach => "reach",
            Self::Cap => "cap",
        }
    }

    /// Terminal transitions do not bootstrap; the step cap is a truncation and does.
    pub fn is_terminal(self) -> bool {
        !matches!(self, Self::Running | Self::Cap)
    }
}

/// The curve that judges learning in a game's reports unless the user picks one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DefaultCurve {
    /// The return of the first learner.
    FirstLearnerReturn,
    /// Steps per episode.
    Steps,
}
