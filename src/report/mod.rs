//! What an experiment writes for its readers: PNG figures (`plots`) and the metrics section of
//! `report.md` (`markdown`).

pub mod markdown;
pub mod plots;
