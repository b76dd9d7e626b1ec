//! `facl merge DIR...`: combine the shard directories of one sweep into one directory.

use std::path::PathBuf;

use clap::Args;

use super::print;
use crate::error::Result;
use crate::runs;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Shard directories of one sweep (written by `facl sweep --shard I/N`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Directory of the merged sweep (default: runs/<sweep config name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start over in an existing output directory facl wrote: first remove the files its
    /// record (status.json) lists, and nothing else. Refused for a directory without facl's
    /// record, and for one another command is writing.
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: MergeArgs) -> Result<()> {
    let merged = runs::merge_shards(&args.dirs, args.out.as_deref(), args.force)?;
    print(&format!(
        "merged {} directories ({} chunks) → {}\n",
        args.dirs.len(),
        merged.chunks,
        merged.dir.display()
    ));
    print(&super::sweep::best_line(
        &merged.sweep,
        &merged.stats,
        &merged.choice,
    ));
    Ok(())
}
