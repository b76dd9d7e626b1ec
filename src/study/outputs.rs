//! What a command will write, output by output, each stating its own bytes: the one list that
//! the disk pre-flight sums before any work (`Outputs::check_space`).

use std::path::Path;

use crate::error::Result;
use crate::output;
use crate::text;

/// One output a command writes into its directory (a file, or a folder of files), with the bytes
/// it takes at most.
#[derive(Clone, Debug, PartialEq)]
pub struct Planned {
    /// Its path in the output directory, or what it is (`figures`).
    pub name: String,
    pub bytes: u64,
}

/// Every output one command will write.
#[derive(Clone, Debug, PartialEq)]
pub struct Outputs {
    planned: Vec<Planned>,
}

/// How many of the largest outputs a refusal names.
const NAMED_IN_REFUSAL: usize = 3;

impl Outputs {
    /// The files every command writes: its record, `run.json` and its reports.
    pub fn new() -> Self {
        Self {
            planned: vec![Planned {
                name: "status.json, run.json and the reports".into(),
                bytes: output::SMALL_FILES_BYTES,
            }],
        }
    }

    /// Plans the output `name` of `bytes` at most.
    pub fn add(&mut self, name: impl Into<String>, bytes: u64) {
        self.planned.push(Planned {
            name: name.into(),
            bytes,
        });
    }

    /// Plans `count` figures.
    pub fn figures(&mut self, count: u64) {
        self.add("figures", count * output::FIGURE_BYTES);
    }

    /// Bytes of every planned output.
    pub fn bytes(&self) -> u64 {
        self.planned.iter().map(|p| p.bytes).sum()
    }

    /// The planned outputs, largest first (in planned order among equals).
    pub fn largest(&self) -> Vec<&Planned> {
        let mut planned: Vec<&Planned> = self.planned.iter().collect();
        planned.sort_by_key(|p| std::cmp::Reverse(p.bytes));
        planned
    }

    /// The disk pre-flight: refuses, before any work, outputs that do not fit in the free space
    /// of the filesystem that will hold `dir` (`output::check_space`), naming the largest.
    pub fn check_space(&self, dir: &Path, force: bool) -> Result<()> {
        output::check_space(dir, force, self.bytes(), &self.describe_largest())
    }

    /// The largest outputs in words: "`weights.safetensors` 18.0 MiB, `episodes.csv` 1.2 MiB".
    fn describe_largest(&self) -> String {
        self.largest()
            .iter()
            .filter(|p| p.bytes > 0)
            .take(NAMED_IN_REFUSAL)
            .map(|p| format!("`{}` {}", p.name, text::bytes(p.bytes)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl Default for Outputs {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_preflight_sums_every_output_and_names_the_largest() {
        let mut outputs = Outputs::new();
        outputs.add("episodes.csv", 3 << 20);
        outputs.add("weights.safetensors", 18 << 20);
        outputs.add("checkpoint/run", 0);
        outputs.figures(2);
        assert_eq!(
            outputs.bytes(),
            output::SMALL_FILES_BYTES + (3 << 20) + (18 << 20) + 2 * output::FIGURE_BYTES
        );
        let names: Vec<&str> = outputs.largest().iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "weights.safetensors",
                "episodes.csv",
                "figures",
                "status.json, run.json and the reports",
                "checkpoint/run"
            ]
        );
        assert_eq!(
            outputs.describe_largest(),
            format!(
                "`weights.safetensors` {}, `episodes.csv` {}, `figures` {}",
                text::bytes(18 << 20),
                text::bytes(3 << 20),
                text::bytes(2 * output::FIGURE_BYTES)
            )
        );
    }
}
