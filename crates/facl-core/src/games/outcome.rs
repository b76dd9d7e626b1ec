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
    Running = 0,
    Escape = 1,
    Capture = 2,
    Reach = 3,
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

    pub fn code(self) -> u32 {
        self as u32
    }

    /// The outcome written `name` in `episodes.csv`.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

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
