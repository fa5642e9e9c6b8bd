//! `vcan-sim sweep`: Monte-Carlo and grid sweeps of the closed loop, described in a TOML file
//! (`docs/sweep.md`).
//!
//! - [`spec`]: the TOML file, validated ([`values`]: how one quantity is set; [`param`]: the
//!   quantities);
//! - [`run`]: one run, a pure function of the spec and its index: the real controller on a
//!   drawn pump, measured on the fly;
//! - [`exec`]: a slice of the runs on all cores, with progress and a stop flag;
//! - [`rows`], [`summary`], [`heatmap`]: `runs.csv`, `summary.json`, the SVG heatmaps;
//! - [`output`]: the output folder, and the merge of shards' folders.

pub mod cli;
pub mod exec;
pub mod heatmap;
pub mod output;
pub mod param;
pub mod rows;
pub mod run;
pub mod spec;
pub mod summary;
pub mod values;

pub use exec::{Shard, execute};
pub use output::{merge, write_outputs};
pub use spec::Spec;
