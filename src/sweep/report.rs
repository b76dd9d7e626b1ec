//! What a complete sweep directory yields: `sweep.csv` and `episodes.csv`, computed from the
//! chunk files alone, then the figures and `report.md` (`report::sweep`).

use super::Sweep;
use super::best::{Choice, choose};
use super::chunks::collect;
use super::confirm::confirm;
use super::plan::Plan;
use super::stats::{PointStats, statistics, sweep_csv};
use crate::engine::gpu::GpuOptions;
use crate::error::Result;
use crate::output::{OutDir, write_atomic};
use crate::report;
use crate::train::Backend;

/// Writes `sweep.csv` and `episodes.csv` from the chunk files; returns the statistics and choice.
pub fn write_results(
    sweep: &Sweep,
    plan: &Plan,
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

/// Writes every result of a complete sweep directory: tables, figures and the report, with the
/// best point confirmed on fresh trials trained on `backend`.
pub fn finish(
    sweep: &Sweep,
    plan: &Plan,
    dir: &OutDir,
    backend: Backend,
    gpu_options: &GpuOptions,
) -> Result<(Vec<PointStats>, Choice)> {
    let (stats, mut choice) = write_results(sweep, plan, dir)?;
    choice.confirmation = confirm(sweep, &stats, &choice, backend, gpu_options)?;
    report::sweep::write(dir, sweep, &stats, &choice)?;
    Ok((stats, choice))
}
