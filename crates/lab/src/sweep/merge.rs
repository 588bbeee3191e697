//! Joining the directories of a sweep's shards into the directory one run
//! would have written: the same `sweep.toml` and `budget.csv`, every trial
//! exactly once, the records in canonical order, the analysis.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::config::Manifest;
use super::plan::trial_specs;
use super::run::finish;
use super::store::{
    TimingRecord, TrialRecord, budget_path, read_budget, read_finished_records, write_budget,
};
use crate::error::{Error, Result};

/// Joins the shard directories of one sweep into `out`, as one run would have
/// written it: the shards must share their configuration and budget, and
/// every trial must be present exactly once.
///
/// ```
/// use seadock_lab::sweep::{BudgetMode, RunOptions, Shard, SweepConfig, merge, run};
/// use seadock_lab::Error;
/// let config = SweepConfig {
///     populations: vec![10],
///     selection_rates: vec![0.6],
///     mutation_rates: vec![0.1],
///     trials: 3,
///     horizon_s: 0.1,
///     ..SweepConfig::quick(BudgetMode::Paper)
/// };
/// let dir = tempfile::tempdir()?;
/// let shards: Vec<_> = (1..=2).map(|k| dir.path().join(format!("shard{k}"))).collect();
/// for (k, shard_dir) in (1..=2).zip(&shards) {
///     let options = RunOptions { shard: Some(Shard { index: k, count: 2 }), ..RunOptions::default() };
///     run(shard_dir, &config, &options, &|_, _| {})?;
/// }
/// let whole = dir.path().join("whole");
/// run(&whole, &config, &RunOptions::default(), &|_, _| {})?;
/// let merged = dir.path().join("merged");
/// merge(&shards, &merged)?;
/// let trials = |d: &std::path::Path| std::fs::read_to_string(d.join("trials.csv"));
/// assert_eq!(trials(&merged)?, trials(&whole)?);
///
/// let half = merge(&shards[..1], &dir.path().join("half"));
/// assert!(matches!(half, Err(Error::MissingTrial { trial: 1, .. })));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn merge(shard_dirs: &[PathBuf], out: &Path) -> Result<()> {
    let first = shard_dirs.first().ok_or(Error::NoShards)?;
    check_target(shard_dirs, out)?;
    // A path that is no sweep's output is named as the directory it is, not
    // by the sweep.toml it lacks.
    if let Some(dir) = shard_dirs.iter().find(|d| !Manifest::path(d).is_file()) {
        let message = if dir.is_dir() {
            "holds no sweep (no sweep.toml): give the shards' --out directories"
        } else {
            "is not a directory: give the shards' --out directories"
        };
        return Err(Error::Manifest {
            path: dir.clone(),
            message: message.into(),
        });
    }
    let config = Manifest::read(first)?.config;
    let budget = read_budget(&budget_path(first))?;
    let (mut trials, mut timings) = (Vec::new(), Vec::new());
    let mut seen = HashSet::new();
    for dir in shard_dirs {
        if Manifest::read(dir)?.config != config {
            return Err(Error::OtherSweep { dir: dir.clone() });
        }
        if read_budget(&budget_path(dir))? != budget {
            return Err(Error::OtherBudget { dir: dir.clone() });
        }
        let rows: Vec<TrialRecord> = read_finished_records(dir)?;
        if let Some(r) = rows.iter().find(|r| !seen.insert(r.id)) {
            return Err(Error::DuplicateTrial {
                dir: dir.clone(),
                population: r.id.population,
                selection_rate: r.id.selection_rate,
                mutation_rate: r.id.mutation_rate,
                trial: r.id.trial,
            });
        }
        trials.extend(rows);
        timings.extend(read_finished_records::<TimingRecord>(dir)?);
    }
    if let Some(missing) = trial_specs(&config).iter().find(|s| !seen.contains(&s.id)) {
        return Err(Error::MissingTrial {
            population: missing.id.population,
            selection_rate: missing.id.selection_rate,
            mutation_rate: missing.id.mutation_rate,
            trial: missing.id.trial,
        });
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let manifest = Manifest {
        config: config.clone(),
        shard: None,
    };
    manifest.write(out)?;
    write_budget(out, &budget)?;
    finish(out, &config, true, trials, timings)
}

/// Refuses an output directory that is one of the shards (writing it would
/// overwrite the shard's records as they are read) or that already holds
/// another sweep.
fn check_target(shard_dirs: &[PathBuf], out: &Path) -> Result<()> {
    let Ok(target) = out.canonicalize() else {
        // Not there yet: it can be neither.
        return Ok(());
    };
    if shard_dirs
        .iter()
        .any(|d| d.canonicalize().is_ok_and(|d| d == target))
    {
        return Err(Error::MergeTarget {
            dir: out.to_path_buf(),
            reason: "is one of the shards being merged: give another output directory",
        });
    }
    if Manifest::path(out).exists() {
        return Err(Error::MergeTarget {
            dir: out.to_path_buf(),
            reason: "already holds a sweep: give a new output directory",
        });
    }
    Ok(())
}
