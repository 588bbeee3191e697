//! Joining the directories of a sweep's shards into the directory one run
//! would have written: the same `sweep.toml` and `budget.csv`, every trial
//! exactly once, the records in canonical order, the analysis.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::config::Manifest;
use super::plan::trial_specs;
use super::run::finish;
use super::store::{
    TimingRecord, TrialRecord, budget_path, read_budget, read_records, write_budget,
};
use crate::error::{Error, Result};

/// Joins the shard directories of one sweep into `out`, as one run would have
/// written it: the shards must share their configuration and budget, and
/// every trial must be present exactly once.
pub fn merge(shard_dirs: &[PathBuf], out: &Path) -> Result<()> {
    let first = shard_dirs.first().ok_or(Error::NoShards)?;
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
        let rows: Vec<TrialRecord> = read_records(dir)?;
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
        timings.extend(read_records::<TimingRecord>(dir)?);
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
