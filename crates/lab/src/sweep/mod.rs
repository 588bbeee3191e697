//! The static-environment experiment of section 5.3: for every combination
//! of population, selection rate and mutation rate, seeded trials of RM-GA
//! from a random population on the frames of [`TankScene`](crate::TankScene),
//! recording when the best fitness first reaches 0.6 and the
//! best-fitness-against-time curve.
//!
//! A sweep lives in a directory:
//!
//! | file | content |
//! |---|---|
//! | `sweep.toml` | the configuration (and shard), checked on `--resume` and merge |
//! | `budget.csv` | generations per frame for each population |
//! | `trials.csv` | one row per trial: seed, parameters, frames and simulated seconds to converge, the curve; only deterministic content, so the same seeds give the same file |
//! | `timings.csv` | the wall-clock figures of each trial |
//! | `combinations.csv`, `table1.csv`, `table2.csv`, `report.md`, `fig*.png` | the analysis |
//!
//! Trials are appended to `trials.csv` and `timings.csv` as they finish and
//! flushed, so an interrupted sweep resumes where it stopped; when all are
//! done both files are rewritten in canonical order (population, selection
//! rate, mutation rate, trial). A shard `k/n` runs the trials whose canonical
//! index is `k − 1` modulo `n`; [`merge()`] joins shards into the directory a
//! single run would have written.
//!
//! The submodules, each using only those before it:
//! [`config`] (what a sweep runs, shards, `sweep.toml`), [`plan`] (the
//! trials, their seeds, a shard's trials), [`store`] (the record files, resume), [`analysis`] (the
//! statistics), `figures` and `report` (Figs. 9–14, the tables and
//! `report.md`), [`run`](mod@run) (the trial runner and the orchestration)
//! and [`merge`](mod@merge) (joining shards).

pub mod analysis;
pub mod config;
mod figures;
pub mod merge;
pub mod plan;
mod report;
pub mod run;
pub mod store;

pub use analysis::{
    Combination, PAPER_TABLE1, best_of, combinations, optimum, paper_comparison, total_wall,
};
pub use config::{BudgetMode, ParseShardError, Shard, SweepConfig};
pub use merge::merge;
pub use plan::{TrialId, TrialSpec, shard_specs, trial_specs};
pub use run::{RunOptions, run, run_trial};
pub use store::{
    BudgetTable, TimingRecord, TrialRecord, parse_budget, parse_timings, parse_trials, read_budget,
    read_sweep_records,
};
