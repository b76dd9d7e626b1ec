//! What run, experiment and sweep share as studies: their jobs as a grid of (point, condition,
//! trial), looked up by key instead of by offsets into a flat list.

mod grid;

pub use grid::{Cells, JobGrid, JobKey};
