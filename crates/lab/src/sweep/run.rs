//! Running a sweep: the trial runner ([`run_trial`]) and the orchestration
//! ([`run`]) that measures or fixes the budget, skips the trials a resumed
//! directory already holds, runs the others in parallel while appending
//! their rows, and finally rewrites the records in canonical order and
//! writes the analysis.

use std::collections::HashSet;
use std::path::Path;
use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use rayon::prelude::*;

use super::config::{BudgetMode, Manifest, Shard, SweepConfig};
use super::plan::{TrialId, TrialSpec, shard_specs};
use super::report;
use super::store::{
    Appender, BudgetTable, TimingRecord, TrialRecord, budget_path, dedup, read_budget,
    read_records, sort_canonical, write_budget, write_records,
};
use crate::TankScene;
use crate::error::{Error, Result};
use crate::generations::{measure, paper_generations};
use seadock_core::acquisition::{AcquisitionConfig, PreparedFrame};
use seadock_core::estimator::{CONTROL_PERIOD, EstimatorConfig, GOOD_FITNESS, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::optim::{Budget, SearchSpace};

/// Runs one trial: RM-GA from a random population over `frames`, with
/// `generations_per_frame` generations each.
pub fn run_trial(
    scene: &TankScene,
    frames: &[PreparedFrame],
    spec: &TrialSpec,
    generations_per_frame: u64,
    coarse_scales_px: &[u32],
) -> Result<(TrialRecord, TimingRecord)> {
    let ga = GaParams {
        population: spec.id.population,
        selection_rate: spec.id.selection_rate,
        mutation_rate: spec.id.mutation_rate,
        ..GaParams::default()
    };
    let solver = RmGa::new(ga, SearchSpace::default(), spec.seed)?;
    let config = EstimatorConfig {
        acquisition: AcquisitionConfig {
            seeding: false,
            coarse_scales_px: coarse_scales_px.to_vec(),
            ..AcquisitionConfig::default()
        },
        // The curves are the best gene's Eq. (1), as the paper's.
        every_ball_shown: false,
        ..EstimatorConfig::default()
    };
    let mut estimator =
        PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config, solver)?;
    let start = Instant::now();
    let (mut curve, mut converged, mut wall_to) = (Vec::with_capacity(frames.len()), None, None);
    let mut evaluations = 0;
    for (i, frame) in frames.iter().enumerate() {
        let e = estimator.track_prepared(frame, Budget::Iterations(generations_per_frame));
        evaluations += e.evaluations;
        curve.push(e.fitness);
        if converged.is_none() && e.fitness >= GOOD_FITNESS {
            converged = Some(i as u32 + 1);
            wall_to = Some(start.elapsed().as_secs_f64() * 1000.0);
        }
    }
    let record = TrialRecord {
        id: spec.id,
        seed: spec.seed,
        generations_per_frame,
        frames_to_converge: converged,
        curve,
    };
    let timing = TimingRecord {
        id: spec.id,
        wall_ms_to_converge: wall_to,
        wall_ms_total: start.elapsed().as_secs_f64() * 1000.0,
        evaluations,
    };
    Ok((record, timing))
}

/// Settings of one `sweep` run besides its configuration.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run only this share of the trials.
    pub shard: Option<Shard>,
    /// Continue the sweep already in the directory.
    pub resume: bool,
    /// A native budget to use instead of measuring one.
    pub native_budget: Option<BudgetTable>,
}

/// Runs (or resumes) a sweep into `dir`, calling `progress(done, total)` as
/// trials finish; writes the analysis unless it is a shard.
///
/// A directory that already holds a sweep is refused unless
/// `options.resume`, and then only with the settings it started with.
///
/// ```
/// use seadock_lab::sweep::{BudgetMode, RunOptions, SweepConfig, run};
/// use seadock_lab::Error;
/// // One combination, two trials of three frames.
/// let config = SweepConfig {
///     populations: vec![10],
///     selection_rates: vec![0.6],
///     mutation_rates: vec![0.1],
///     trials: 2,
///     horizon_s: 0.1,
///     ..SweepConfig::quick(BudgetMode::Paper)
/// };
/// let dir = tempfile::tempdir()?;
/// run(dir.path(), &config, &RunOptions::default(), &|_, _| {})?;
/// let trials = std::fs::read_to_string(dir.path().join("trials.csv"))?;
/// assert_eq!(trials.lines().count(), 1 + 2, "a header and a row per trial");
/// assert!(dir.path().join("report.md").exists());
///
/// let again = run(dir.path(), &config, &RunOptions::default(), &|_, _| {});
/// assert!(matches!(again, Err(Error::SweepExists { .. })));
/// let resumed = RunOptions { resume: true, ..RunOptions::default() };
/// run(dir.path(), &config, &resumed, &|_, _| {})?;
/// assert_eq!(std::fs::read_to_string(dir.path().join("trials.csv"))?, trials);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    dir: &Path,
    config: &SweepConfig,
    options: &RunOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<()> {
    config.validate()?;
    // A given budget is checked before anything is written.
    if let Some(given) = &options.native_budget {
        covers(config, given)?;
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let manifest = Manifest {
        config: config.clone(),
        shard: options.shard,
    };
    let manifest_path = Manifest::path(dir);
    // A manifest without a single trial recorded is a run that failed or
    // was stopped before its first trial: a rerun, fixed, starts afresh.
    let started = manifest_path.exists() && !read_records::<TrialRecord>(dir)?.is_empty();
    if started {
        if !options.resume {
            return Err(Error::SweepExists {
                dir: dir.to_path_buf(),
            });
        }
        if Manifest::read(dir)? != manifest {
            return Err(Error::SettingsDiffer {
                manifest: manifest_path,
            });
        }
    } else {
        manifest.write(dir)?;
    }
    let scene = TankScene::default();
    let scales = config.coarse_scales();
    let frames = scene.frames(config.frames(), config.seed, &scales);
    let budget = budget_for(dir, config, options, &scene, &frames)?;
    write_budget(dir, &budget)?;

    let specs = shard_specs(config, options.shard);
    // Keep the trials already done (a complete row in both files), drop a
    // torn last line, continue.
    let mut done_trials: Vec<TrialRecord> = read_records(dir)?;
    let mut done_timings: Vec<TimingRecord> = read_records(dir)?;
    dedup(&mut done_trials);
    dedup(&mut done_timings);
    let wanted: HashSet<TrialId> = specs.iter().map(|s| s.id).collect();
    let timed: HashSet<TrialId> = done_timings.iter().map(|t| t.id).collect();
    done_trials.retain(|r| {
        wanted.contains(&r.id) && timed.contains(&r.id) && r.curve.len() == config.frames()
    });
    let done: HashSet<TrialId> = done_trials.iter().map(|r| r.id).collect();
    done_timings.retain(|t| done.contains(&t.id));
    write_records(dir, &done_trials)?;
    write_records(dir, &done_timings)?;

    let todo: Vec<&TrialSpec> = specs.iter().filter(|s| !done.contains(&s.id)).collect();
    let sinks = Mutex::new((
        Appender::open::<TrialRecord>(dir)?,
        Appender::open::<TimingRecord>(dir)?,
        done.len(),
    ));
    let total = specs.len();
    progress(done.len(), total);
    todo.par_iter().try_for_each(|spec| -> Result<()> {
        let population = spec.id.population;
        let generations = *budget
            .get(&population)
            .ok_or(Error::NoBudget { population })?;
        let (record, timing) = run_trial(&scene, &frames, spec, generations, &scales)?;
        // Only a panicking progress callback poisons the lock, and rayon
        // re-raises that panic: the rows themselves are whole either way.
        let mut guard = sinks.lock().unwrap_or_else(PoisonError::into_inner);
        let (trials, timings, finished) = &mut *guard;
        trials.append(&record)?;
        timings.append(&timing)?;
        *finished += 1;
        progress(*finished, total);
        Ok(())
    })?;
    drop(sinks);

    let trials = read_records(dir)?;
    let timings = read_records(dir)?;
    finish(dir, config, options.shard.is_none(), trials, timings)
}

/// Rewrites the record files of `dir` in canonical order, then writes the
/// analysis if asked.
pub(crate) fn finish(
    dir: &Path,
    config: &SweepConfig,
    analyse: bool,
    mut trials: Vec<TrialRecord>,
    mut timings: Vec<TimingRecord>,
) -> Result<()> {
    sort_canonical(config, &mut trials);
    sort_canonical(config, &mut timings);
    write_records(dir, &trials)?;
    write_records(dir, &timings)?;
    if analyse {
        report::write(dir, config, &trials, &timings)?;
    }
    Ok(())
}

/// Generations per frame for each population: the paper's Fig. 8, or this
/// machine's (given, kept from an earlier run of this sweep, or measured now).
fn budget_for(
    dir: &Path,
    config: &SweepConfig,
    options: &RunOptions,
    scene: &TankScene,
    frames: &[PreparedFrame],
) -> Result<BudgetTable> {
    let table: BudgetTable = match config.budget {
        BudgetMode::Paper => config
            .populations
            .iter()
            .map(|&p| (p, paper_generations(p)))
            .collect(),
        BudgetMode::Native => {
            let kept = budget_path(dir);
            if let Some(given) = &options.native_budget {
                given.clone()
            } else if options.resume && kept.exists() {
                read_budget(&kept)?
            } else {
                measure(
                    scene,
                    frames,
                    &config.populations,
                    10,
                    CONTROL_PERIOD,
                    config.seed,
                    || {},
                )?
                .into_iter()
                .map(|row| {
                    (
                        row.population,
                        (row.generations_median.round() as u64).max(1),
                    )
                })
                .collect()
            }
        }
    };
    covers(config, &table)?;
    Ok(table)
}

/// Checks that `table` has a generation count for every population.
fn covers(config: &SweepConfig, table: &BudgetTable) -> Result<()> {
    match config.populations.iter().find(|p| !table.contains_key(p)) {
        Some(&population) => Err(Error::NoBudget { population }),
        None => Ok(()),
    }
}
