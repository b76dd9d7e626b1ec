//! What a complete sweep directory yields: `sweep.csv` and `episodes.csv`, computed from the
//! chunk files alone, with the statistics and the best point they give.

use super::Sweep;
use super::best::{Choice, choose};
use super::chunks::collect;
use super::plan::ChunkPlan;
use super::stats::{PointStats, statistics, sweep_csv};
use crate::error::Result;
use crate::output::{OutDir, write_atomic};

/// Writes `sweep.csv` and `episodes.csv` from the chunk files; returns the statistics and choice.
pub fn write_results(
    sweep: &Sweep,
    plan: &ChunkPlan,
    dir: &OutDir,
) -> Result<(Vec<PointStats>, Choice)> {
    let collected = collect(sweep, plan, dir.path())?;
    let stats = statistics(sweep, &collected)?;
    let table = sweep_csv(sweep, &stats)?;
    write_atomic(&dir.file("sweep.csv")?, |out| out.write_all(&table))?;
    write_atomic(&dir.file("episodes.csv")?, |out| {
        out.write_all(collected.header.as_bytes())?;
        out.write_all(b"\n")?;
        out.write_all(&collected.body)
    })?;
    let choice = choose(sweep, &stats);
    Ok((stats, choice))
}
