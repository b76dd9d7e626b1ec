//! `facl merge DIR...`: combine the shard directories of one sweep into one directory.

use std::path::PathBuf;

use clap::Args;

use super::print;
use crate::error::Result;
use crate::sweep;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Shard directories of one sweep (written by `facl sweep --shard I/N`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Directory of the merged sweep (default: runs/<sweep config name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the files of an existing non-empty output directory.
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: MergeArgs) -> Result<()> {
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            let manifest = sweep::Manifest::load(&args.dirs[0])?;
            let stem = manifest
                .config_file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("sweep")
                .to_string();
            PathBuf::from("runs").join(stem)
        }
    };
    let (sweep, plan) = sweep::merge(&args.dirs, &out, args.force)?;
    let (stats, choice) = sweep::finish(&sweep, &plan, &out)?;
    print(&format!(
        "merged {} directories ({} chunks) → {}\n",
        args.dirs.len(),
        plan.chunks.len(),
        out.display()
    ));
    print(&super::sweep::best_line(&sweep, &stats, &choice));
    Ok(())
}
