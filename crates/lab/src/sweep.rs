//! The static-environment experiment of section 5.3: for every combination
//! of population, selection rate and mutation rate, seeded trials of RM-GA
//! from a random population on the frames of [`TankScene`], recording when
//! the best fitness first reaches 0.6 and the best-fitness-against-time curve.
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
//! index is `k − 1` modulo `n`; [`merge`] joins shards into the directory a
//! single run would have written.

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::generations::{measure, paper_generations};
use super::stats::{Quartiles, mann_whitney_p, quartiles};
use super::{FPS, TankScene};
use crate::error::{Error, Result};
use crate::generations::check_populations;
use seadock_core::error::{ConfigError, toml_error};
use seadock_core::estimator::{
    Budget, COARSE_SCALES_PX, CONTROL_PERIOD, EstimatorConfig, GOOD_FITNESS, PoseEstimator,
};
use seadock_core::ga::GaParams;
use seadock_core::vision::ScaledFrame;

/// The paper's Table 1: population, selection rate, mutation rate and the
/// fastest convergence time to fitness 0.6, seconds.
pub const PAPER_TABLE1: [(usize, f64, f64, f64); 5] = [
    (10, 0.8, 0.15, 0.218),
    (20, 0.4, 0.1, 0.156),
    (40, 0.6, 0.1, 0.125),
    (60, 0.6, 0.1, 0.203),
    (80, 0.6, 0.1, 0.172),
];

/// How many generations each frame gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BudgetMode {
    /// As many as the paper's PC managed (Fig. 8): ≈ 370 / population, ≥ 1.
    Paper,
    /// As many as this machine completes in a 33 ms period, measured once at
    /// the start of the sweep (or given), then fixed so the trials are
    /// deterministic.
    Native,
}

/// What a sweep runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// The per-frame budget.
    pub budget: BudgetMode,
    /// Populations.
    pub populations: Vec<usize>,
    /// Selection rates.
    pub selection_rates: Vec<f64>,
    /// Mutation rates.
    pub mutation_rates: Vec<f64>,
    /// Trials per combination.
    pub trials: u32,
    /// How long a trial runs before it counts as not converged, seconds of
    /// video (30 frames per second).
    pub horizon_s: f64,
    /// Seed from which every trial's seed and the frames' noise derive.
    pub seed: u64,
    /// Whether RM-GA acquires the marker coarse to fine (seadock's
    /// improvement, see [`seadock_core::estimator::COARSE_SCALES_PX`]) or on Eq. (1)
    /// alone, as the paper.
    #[serde(default)]
    pub coarse_to_fine: bool,
}

impl SweepConfig {
    /// The paper's 60 combinations (section 5.3), 30 trials each, 3 s.
    pub fn paper(budget: BudgetMode) -> Self {
        SweepConfig {
            budget,
            populations: vec![10, 20, 40, 60, 80],
            selection_rates: vec![0.2, 0.4, 0.6, 0.8],
            mutation_rates: vec![0.05, 0.1, 0.15],
            trials: 30,
            horizon_s: 3.0,
            seed: 0,
            coarse_to_fine: false,
        }
    }

    /// The same combinations with 2 trials of 1 s: for CI and a first look.
    pub fn quick(budget: BudgetMode) -> Self {
        SweepConfig {
            trials: 2,
            horizon_s: 1.0,
            ..SweepConfig::paper(budget)
        }
    }

    /// The dilation radii of the acquisition.
    pub fn coarse_scales(&self) -> Vec<u32> {
        if self.coarse_to_fine {
            COARSE_SCALES_PX.to_vec()
        } else {
            Vec::new()
        }
    }

    /// Frames per trial.
    pub fn frames(&self) -> usize {
        (self.horizon_s * FPS).round() as usize
    }

    /// Checks the ranges, naming the field that is out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_populations(&self.populations)?;
        if self.selection_rates.is_empty()
            || self.selection_rates.iter().any(|&s| !(s > 0.0 && s <= 1.0))
        {
            return Err(ConfigError::new("selection_rates", "give rates in (0, 1]"));
        }
        if self.mutation_rates.is_empty()
            || self
                .mutation_rates
                .iter()
                .any(|&m| !(0.0..=1.0).contains(&m))
        {
            return Err(ConfigError::new("mutation_rates", "give rates in [0, 1]"));
        }
        if self.trials == 0 {
            return Err(ConfigError::new("trials", "must be at least 1"));
        }
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0 && self.frames() >= 1) {
            return Err(ConfigError::new(
                "horizon_s",
                "must be at least one frame (1/30 s)",
            ));
        }
        Ok(())
    }
}

/// A deterministic share `index`/`count` (1-based) of a sweep's trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which share, 1..=count.
    pub index: u32,
    /// How many shares.
    pub count: u32,
}

/// A shard that is not `K/N` with `1 <= K <= N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("expected K/N with 1 <= K <= N, as 2/8")]
pub struct ParseShardError;

impl std::str::FromStr for Shard {
    type Err = ParseShardError;
    fn from_str(s: &str) -> std::result::Result<Self, ParseShardError> {
        let (k, n) = s.split_once('/').ok_or(ParseShardError)?;
        let (index, count) = (k.trim().parse::<u32>(), n.trim().parse::<u32>());
        match (index, count) {
            (Ok(index), Ok(count)) if count >= 1 && (1..=count).contains(&index) => {
                Ok(Shard { index, count })
            }
            _ => Err(ParseShardError),
        }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// One trial to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSpec {
    /// Canonical index in the whole sweep.
    pub index: usize,
    /// Population.
    pub population: usize,
    /// Selection rate.
    pub selection_rate: f64,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Trial number within the combination, from 0.
    pub trial: u32,
    /// The GA's seed.
    pub seed: u64,
}

type Key = (usize, u64, u64, u32);

impl TrialSpec {
    fn key(&self) -> Key {
        (
            self.population,
            self.selection_rate.to_bits(),
            self.mutation_rate.to_bits(),
            self.trial,
        )
    }
}

/// Every trial of a configuration, in canonical order.
pub fn trial_specs(config: &SweepConfig) -> Vec<TrialSpec> {
    let mut specs = Vec::new();
    for &population in &config.populations {
        for (si, &selection_rate) in config.selection_rates.iter().enumerate() {
            for (mi, &mutation_rate) in config.mutation_rates.iter().enumerate() {
                for trial in 0..config.trials {
                    let index = specs.len();
                    let tag = (population as u64) << 40
                        | (si as u64) << 32
                        | (mi as u64) << 24
                        | trial as u64;
                    specs.push(TrialSpec {
                        index,
                        population,
                        selection_rate,
                        mutation_rate,
                        trial,
                        seed: splitmix64(config.seed ^ splitmix64(tag)),
                    });
                }
            }
        }
    }
    specs
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The deterministic outcome of one trial (a row of `trials.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// Population.
    pub population: usize,
    /// Selection rate.
    pub selection_rate: f64,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Trial number.
    pub trial: u32,
    /// The GA's seed.
    pub seed: u64,
    /// Generations per frame.
    pub generations_per_frame: u64,
    /// The first frame (1-based) whose best fitness reached 0.6.
    pub frames_to_converge: Option<u32>,
    /// The best fitness at the end of each frame.
    pub curve: Vec<f64>,
}

impl TrialRecord {
    /// Seconds of video until convergence (a frame every 1/30 s); infinite
    /// when the trial never converged.
    pub fn seconds_to_converge(&self) -> f64 {
        self.frames_to_converge
            .map_or(f64::INFINITY, |f| f as f64 / FPS)
    }

    fn key(&self) -> Key {
        (
            self.population,
            self.selection_rate.to_bits(),
            self.mutation_rate.to_bits(),
            self.trial,
        )
    }
}

/// The wall-clock side of one trial (a row of `timings.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TimingRecord {
    /// Population.
    pub population: usize,
    /// Selection rate.
    pub selection_rate: f64,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Trial number.
    pub trial: u32,
    /// Compute time until convergence, milliseconds.
    pub wall_ms_to_converge: Option<f64>,
    /// Compute time of the whole trial, milliseconds.
    pub wall_ms_total: f64,
    /// Fitness evaluations in the whole trial.
    pub evaluations: u64,
}

impl TimingRecord {
    fn key(&self) -> Key {
        (
            self.population,
            self.selection_rate.to_bits(),
            self.mutation_rate.to_bits(),
            self.trial,
        )
    }
}

const TRIALS_HEADER: &str = "population,selection_rate,mutation_rate,trial,seed,generations_per_frame,converged,frames_to_converge,sim_s_to_converge,final_fitness,curve";
const TIMINGS_HEADER: &str =
    "population,selection_rate,mutation_rate,trial,wall_ms_to_converge,wall_ms_total,evaluations";

impl TrialRecord {
    fn to_csv(&self) -> String {
        let frames = self
            .frames_to_converge
            .map_or(String::new(), |f| f.to_string());
        let seconds = self
            .frames_to_converge
            .map_or(String::new(), |f| format!("{:.6}", f as f64 / FPS));
        let curve: Vec<String> = self.curve.iter().map(|f| format!("{f:.4}")).collect();
        format!(
            "{},{},{},{},{},{},{},{frames},{seconds},{:.6},{}",
            self.population,
            self.selection_rate,
            self.mutation_rate,
            self.trial,
            self.seed,
            self.generations_per_frame,
            self.frames_to_converge.is_some(),
            self.curve.last().copied().unwrap_or(f64::NAN),
            curve.join(";")
        )
    }

    fn from_csv(line: &str) -> Option<Self> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 11 {
            return None;
        }
        Some(TrialRecord {
            population: f[0].parse().ok()?,
            selection_rate: f[1].parse().ok()?,
            mutation_rate: f[2].parse().ok()?,
            trial: f[3].parse().ok()?,
            seed: f[4].parse().ok()?,
            generations_per_frame: f[5].parse().ok()?,
            frames_to_converge: if f[7].is_empty() {
                None
            } else {
                Some(f[7].parse().ok()?)
            },
            curve: f[10]
                .split(';')
                .map(|v| v.parse().ok())
                .collect::<Option<Vec<f64>>>()?,
        })
    }
}

impl TimingRecord {
    fn to_csv(&self) -> String {
        let to = self
            .wall_ms_to_converge
            .map_or(String::new(), |m| format!("{m:.3}"));
        format!(
            "{},{},{},{},{to},{:.3},{}",
            self.population,
            self.selection_rate,
            self.mutation_rate,
            self.trial,
            self.wall_ms_total,
            self.evaluations
        )
    }

    fn from_csv(line: &str) -> Option<Self> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 7 {
            return None;
        }
        Some(TimingRecord {
            population: f[0].parse().ok()?,
            selection_rate: f[1].parse().ok()?,
            mutation_rate: f[2].parse().ok()?,
            trial: f[3].parse().ok()?,
            wall_ms_to_converge: if f[4].is_empty() {
                None
            } else {
                Some(f[4].parse().ok()?)
            },
            wall_ms_total: f[5].parse().ok()?,
            evaluations: f[6].parse().ok()?,
        })
    }
}

/// Runs one trial: RM-GA from a random population over `frames`, with
/// `generations_per_frame` generations each.
pub fn run_trial(
    scene: &TankScene,
    frames: &[ScaledFrame],
    spec: &TrialSpec,
    generations_per_frame: u64,
    coarse_scales_px: &[u32],
) -> Result<(TrialRecord, TimingRecord)> {
    let config = EstimatorConfig {
        ga: GaParams {
            population: spec.population,
            selection_rate: spec.selection_rate,
            mutation_rate: spec.mutation_rate,
            ..GaParams::default()
        },
        seed: spec.seed,
        seeding: false,
        coarse_scales_px: coarse_scales_px.to_vec(),
        ..EstimatorConfig::default()
    };
    let mut estimator = PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config)?;
    let start = Instant::now();
    let (mut curve, mut converged, mut wall_to) = (Vec::with_capacity(frames.len()), None, None);
    let mut evaluations = 0;
    for (i, frame) in frames.iter().enumerate() {
        let e = estimator.track_prepared(frame, Budget::Generations(generations_per_frame));
        evaluations += e.evaluations;
        curve.push(e.fitness);
        if converged.is_none() && e.fitness >= GOOD_FITNESS {
            converged = Some(i as u32 + 1);
            wall_to = Some(start.elapsed().as_secs_f64() * 1000.0);
        }
    }
    let record = TrialRecord {
        population: spec.population,
        selection_rate: spec.selection_rate,
        mutation_rate: spec.mutation_rate,
        trial: spec.trial,
        seed: spec.seed,
        generations_per_frame,
        frames_to_converge: converged,
        curve,
    };
    let timing = TimingRecord {
        population: spec.population,
        selection_rate: spec.selection_rate,
        mutation_rate: spec.mutation_rate,
        trial: spec.trial,
        wall_ms_to_converge: wall_to,
        wall_ms_total: start.elapsed().as_secs_f64() * 1000.0,
        evaluations,
    };
    Ok((record, timing))
}

/// What `sweep.toml` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    #[serde(flatten)]
    config: SweepConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    shard: Option<Shard>,
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

fn read_manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join("sweep.toml");
    let text = read_text(&path)?;
    toml::from_str(&text).map_err(|e| Error::Manifest {
        message: toml_error(&text, &e),
        path,
    })
}

fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<()> {
    let path = dir.join("sweep.toml");
    let text = toml::to_string(manifest).map_err(|e| Error::Manifest {
        path: path.clone(),
        message: e.to_string(),
    })?;
    write_atomic(&path, &text)
}

/// Generations per frame for each population, as `budget.csv` holds them.
pub type BudgetTable = BTreeMap<usize, u64>;

fn write_budget(dir: &Path, budget: &BudgetTable) -> Result<()> {
    let mut text = String::from("population,generations_per_frame\n");
    for (p, g) in budget {
        let _ = writeln!(text, "{p},{g}");
    }
    write_atomic(&dir.join("budget.csv"), &text)
}

/// Reads a `budget.csv` (to share a native budget between shards).
pub fn read_budget(path: &Path) -> Result<BudgetTable> {
    let text = read_text(path)?;
    let mut table = BudgetTable::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let parsed = line
            .split_once(',')
            .and_then(|(p, g)| Some((p.trim().parse().ok()?, g.trim().parse().ok()?)));
        let (p, g) = parsed
            .filter(|&(_, g): &(usize, u64)| g >= 1)
            .ok_or_else(|| Error::Csv {
                path: path.to_path_buf(),
                line: Some(i as u64 + 1),
                message: "expected population,generations".into(),
            })?;
        table.insert(p, g);
    }
    Ok(table)
}

/// Reads the complete rows of a CSV written as the sweep ran: a last line
/// without its newline was torn by an interruption and is dropped.
fn read_rows<T>(path: &Path, parse: impl Fn(&str) -> Option<T>) -> Result<Vec<T>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = read_text(path)?;
    let complete = match text.rfind('\n') {
        Some(end) => &text[..end],
        None => "",
    };
    Ok(complete.lines().skip(1).filter_map(&parse).collect())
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
pub fn run(
    dir: &Path,
    config: &SweepConfig,
    options: &RunOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<()> {
    config.validate()?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let manifest = Manifest {
        config: config.clone(),
        shard: options.shard,
    };
    let manifest_path = dir.join("sweep.toml");
    if manifest_path.exists() {
        if !options.resume {
            return Err(Error::SweepExists {
                dir: dir.to_path_buf(),
            });
        }
        if read_manifest(dir)? != manifest {
            return Err(Error::SettingsDiffer {
                manifest: manifest_path,
            });
        }
    } else {
        write_manifest(dir, &manifest)?;
    }
    let scene = TankScene::default();
    let scales = config.coarse_scales();
    let frames = scene.frames(config.frames(), config.seed, &scales);
    let budget = budget_for(dir, config, options, &scene, &frames)?;
    write_budget(dir, &budget)?;

    let specs: Vec<TrialSpec> = trial_specs(config)
        .into_iter()
        .filter(|s| {
            options
                .shard
                .is_none_or(|sh| s.index % sh.count as usize == sh.index as usize - 1)
        })
        .collect();
    // Keep the complete rows already written, drop a torn last line, continue.
    let trials_path = dir.join("trials.csv");
    let timings_path = dir.join("timings.csv");
    let mut done_trials = read_rows(&trials_path, TrialRecord::from_csv)?;
    let mut done_timings = read_rows(&timings_path, TimingRecord::from_csv)?;
    let wanted: HashSet<Key> = specs.iter().map(TrialSpec::key).collect();
    done_trials.retain(|r| wanted.contains(&r.key()) && r.curve.len() == config.frames());
    let done: HashSet<Key> = done_trials.iter().map(TrialRecord::key).collect();
    done_timings.retain(|t| done.contains(&t.key()));
    write_csv(
        &trials_path,
        TRIALS_HEADER,
        done_trials.iter().map(TrialRecord::to_csv),
    )?;
    write_csv(
        &timings_path,
        TIMINGS_HEADER,
        done_timings.iter().map(TimingRecord::to_csv),
    )?;

    let todo: Vec<&TrialSpec> = specs.iter().filter(|s| !done.contains(&s.key())).collect();
    let open = |path: &Path| {
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))
    };
    let sinks = Mutex::new((open(&trials_path)?, open(&timings_path)?, done.len()));
    let total = specs.len();
    progress(done.len(), total);
    todo.par_iter().try_for_each(|spec| -> Result<()> {
        let (record, timing) = run_trial(&scene, &frames, spec, budget[&spec.population], &scales)?;
        let mut guard = sinks.lock().expect("no writer panics");
        let (trials, timings, finished) = &mut *guard;
        writeln!(trials, "{}", record.to_csv())
            .and_then(|_| trials.flush())
            .map_err(|e| Error::io(&trials_path, e))?;
        writeln!(timings, "{}", timing.to_csv())
            .and_then(|_| timings.flush())
            .map_err(|e| Error::io(&timings_path, e))?;
        *finished += 1;
        progress(*finished, total);
        Ok(())
    })?;
    drop(sinks);

    let mut trials = read_rows(&trials_path, TrialRecord::from_csv)?;
    let mut timings = read_rows(&timings_path, TimingRecord::from_csv)?;
    finish(
        dir,
        config,
        options.shard.is_none(),
        &mut trials,
        &mut timings,
    )
}

/// Generations per frame for each population: the paper's Fig. 8, or this
/// machine's (given, kept from an earlier run of this sweep, or measured now).
fn budget_for(
    dir: &Path,
    config: &SweepConfig,
    options: &RunOptions,
    scene: &TankScene,
    frames: &[ScaledFrame],
) -> Result<BudgetTable> {
    let table: BudgetTable = match config.budget {
        BudgetMode::Paper => config
            .populations
            .iter()
            .map(|&p| (p, paper_generations(p)))
            .collect(),
        BudgetMode::Native => {
            let kept = dir.join("budget.csv");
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
    if let Some(&population) = config.populations.iter().find(|p| !table.contains_key(p)) {
        return Err(Error::NoBudget { population });
    }
    Ok(table)
}

fn write_csv(path: &Path, header: &str, rows: impl Iterator<Item = String>) -> Result<()> {
    let mut text = String::from(header);
    text.push('\n');
    for row in rows {
        text.push_str(&row);
        text.push('\n');
    }
    write_atomic(path, &text)
}

/// Sorts and rewrites the trial files, then writes the analysis if asked.
fn finish(
    dir: &Path,
    config: &SweepConfig,
    analyse: bool,
    trials: &mut [TrialRecord],
    timings: &mut [TimingRecord],
) -> Result<()> {
    let order: BTreeMap<Key, usize> = trial_specs(config)
        .iter()
        .map(|s| (s.key(), s.index))
        .collect();
    trials.sort_by_key(|r| order.get(&r.key()).copied().unwrap_or(usize::MAX));
    timings.sort_by_key(|t| order.get(&t.key()).copied().unwrap_or(usize::MAX));
    write_csv(
        &dir.join("trials.csv"),
        TRIALS_HEADER,
        trials.iter().map(TrialRecord::to_csv),
    )?;
    write_csv(
        &dir.join("timings.csv"),
        TIMINGS_HEADER,
        timings.iter().map(TimingRecord::to_csv),
    )?;
    if analyse {
        super::analysis::write(dir, config, trials, timings)?;
    }
    Ok(())
}

/// Joins the shard directories of one sweep into `out`, as one run would have
/// written it: every trial must be present exactly once.
pub fn merge(shard_dirs: &[PathBuf], out: &Path) -> Result<()> {
    let first = shard_dirs.first().ok_or(Error::NoShards)?;
    let config = read_manifest(first)?.config;
    let budget_path = |d: &Path| d.join("budget.csv");
    let budget = read_budget(&budget_path(first))?;
    let (mut trials, mut timings) = (Vec::new(), Vec::new());
    let mut seen = HashSet::new();
    for dir in shard_dirs {
        let manifest = read_manifest(dir)?;
        if manifest.config != config {
            return Err(Error::OtherSweep { dir: dir.clone() });
        }
        if read_budget(&budget_path(dir))? != budget {
            return Err(Error::OtherBudget { dir: dir.clone() });
        }
        let rows = read_rows(&dir.join("trials.csv"), TrialRecord::from_csv)?;
        for r in &rows {
            if !seen.insert(r.key()) {
                return Err(Error::DuplicateTrial {
                    dir: dir.clone(),
                    population: r.population,
                    selection_rate: r.selection_rate,
                    mutation_rate: r.mutation_rate,
                    trial: r.trial,
                });
            }
        }
        trials.extend(rows);
        timings.extend(read_rows(&dir.join("timings.csv"), TimingRecord::from_csv)?);
    }
    let specs = trial_specs(&config);
    if let Some(missing) = specs.iter().find(|s| !seen.contains(&s.key())) {
        return Err(Error::MissingTrial {
            population: missing.population,
            selection_rate: missing.selection_rate,
            mutation_rate: missing.mutation_rate,
            trial: missing.trial,
        });
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let manifest = Manifest {
        config: config.clone(),
        shard: None,
    };
    write_manifest(out, &manifest)?;
    write_budget(out, &budget)?;
    finish(out, &config, true, &mut trials, &mut timings)
}

/// The statistics of one combination.
#[derive(Debug, Clone, PartialEq)]
pub struct Combination {
    /// Population.
    pub population: usize,
    /// Selection rate.
    pub selection_rate: f64,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Trials.
    pub trials: usize,
    /// Trials that never reached 0.6.
    pub not_converged: usize,
    /// Quartiles of the seconds to converge (infinite past the non-converged share).
    pub seconds: Quartiles,
    /// The trials' seconds to converge, for tests between combinations.
    pub samples: Vec<f64>,
    /// Median compute time of a trial, milliseconds (from `timings.csv`).
    pub wall_ms_median: Option<f64>,
    /// Median best fitness at each frame across the trials.
    pub median_curve: Vec<f64>,
}

impl Combination {
    /// The ordering that picks the fastest: median, then fewer non-converged
    /// trials, then the third quartile, then (when those tie, as when none
    /// converged) the higher fitness reached at the horizon, then the smaller
    /// rates.
    pub fn rank_key(&self) -> (f64, usize, f64, f64, f64, f64) {
        let reached = self
            .median_curve
            .last()
            .copied()
            .unwrap_or(f64::NEG_INFINITY);
        (
            self.seconds.median,
            self.not_converged,
            self.seconds.q3,
            -reached,
            self.selection_rate,
            self.mutation_rate,
        )
    }
}

/// The statistics of every combination present in `trials`, in canonical order.
pub fn combinations(
    config: &SweepConfig,
    trials: &[TrialRecord],
    timings: &[TimingRecord],
) -> Vec<Combination> {
    let mut out = Vec::new();
    for &p in &config.populations {
        for &s in &config.selection_rates {
            for &m in &config.mutation_rates {
                let rows: Vec<&TrialRecord> = trials
                    .iter()
                    .filter(|r| r.population == p && r.selection_rate == s && r.mutation_rate == m)
                    .collect();
                let Some(seconds) = quartiles(
                    &rows
                        .iter()
                        .map(|r| r.seconds_to_converge())
                        .collect::<Vec<_>>(),
                ) else {
                    continue;
                };
                let wall: Vec<f64> = timings
                    .iter()
                    .filter(|t| t.population == p && t.selection_rate == s && t.mutation_rate == m)
                    .map(|t| t.wall_ms_total)
                    .collect();
                let frames = rows.iter().map(|r| r.curve.len()).min().unwrap_or(0);
                let median_curve = (0..frames)
                    .map(|k| {
                        seadock_core::stats::quantile(
                            &rows.iter().map(|r| r.curve[k]).collect::<Vec<_>>(),
                            0.5,
                        )
                        .unwrap_or(f64::NAN)
                    })
                    .collect();
                out.push(Combination {
                    population: p,
                    selection_rate: s,
                    mutation_rate: m,
                    trials: rows.len(),
                    not_converged: rows
                        .iter()
                        .filter(|r| r.frames_to_converge.is_none())
                        .count(),
                    seconds,
                    samples: rows.iter().map(|r| r.seconds_to_converge()).collect(),
                    wall_ms_median: seadock_core::stats::quantile(&wall, 0.5),
                    median_curve,
                });
            }
        }
    }
    out
}

/// The fastest combination of a population (Table 1's rows), if any ran.
pub fn best_of(combos: &[Combination], population: usize) -> Option<&Combination> {
    combos
        .iter()
        .filter(|c| c.population == population)
        .min_by(|a, b| {
            a.rank_key()
                .partial_cmp(&b.rank_key())
                .expect("no NaN in rank keys")
        })
}

/// The paper's Table 1 combination of a population, in our data, with the
/// two-sided Mann–Whitney p-value against our fastest.
pub fn paper_comparison(
    combos: &[Combination],
    population: usize,
) -> Option<(&Combination, f64, Option<f64>)> {
    let (_, s, m, paper_s) = PAPER_TABLE1.iter().find(|row| row.0 == population)?;
    let theirs = combos
        .iter()
        .find(|c| c.population == population && c.selection_rate == *s && c.mutation_rate == *m)?;
    let ours = best_of(combos, population)?;
    Some((
        theirs,
        *paper_s,
        mann_whitney_p(&ours.samples, &theirs.samples),
    ))
}

/// How long a sweep took, for the report.
pub fn total_wall(timings: &[TimingRecord]) -> Duration {
    Duration::from_secs_f64(timings.iter().map(|t| t.wall_ms_total).sum::<f64>() / 1000.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_trials() {
        let config = SweepConfig::quick(BudgetMode::Paper);
        let all = trial_specs(&config);
        assert_eq!(all.len(), 60 * 2);
        let mut seen = HashSet::new();
        for k in 1..=3 {
            let shard = Shard { index: k, count: 3 };
            for s in all.iter().filter(|s| s.index % 3 == k as usize - 1) {
                assert!(seen.insert(s.key()), "{shard}");
            }
        }
        assert_eq!(seen.len(), all.len());
        assert!(
            "0/3".parse::<Shard>().is_err()
                && "4/3".parse::<Shard>().is_err()
                && "x".parse::<Shard>().is_err()
        );
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
    }

    #[test]
    fn seeds_depend_on_the_trial_not_on_its_neighbours() {
        let a = trial_specs(&SweepConfig::quick(BudgetMode::Paper));
        let mut bigger = SweepConfig::quick(BudgetMode::Paper);
        bigger.trials = 5;
        let b = trial_specs(&bigger);
        let seed = |v: &[TrialSpec], k: Key| v.iter().find(|s| s.key() == k).unwrap().seed;
        assert_eq!(seed(&a, a[3].key()), seed(&b, a[3].key()));
        assert_ne!(a[0].seed, a[1].seed);
    }

    #[test]
    fn rows_round_trip_through_csv() {
        let r = TrialRecord {
            population: 40,
            selection_rate: 0.6,
            mutation_rate: 0.05,
            trial: 7,
            seed: 123456789,
            generations_per_frame: 9,
            frames_to_converge: Some(4),
            curve: vec![0.1, 0.35, 0.5, 0.61],
        };
        assert_eq!(TrialRecord::from_csv(&r.to_csv()), Some(r.clone()));
        let never = TrialRecord {
            frames_to_converge: None,
            ..r
        };
        assert_eq!(TrialRecord::from_csv(&never.to_csv()), Some(never));
        assert_eq!(
            TrialRecord::from_csv("40,0.6,0.05,7,1"),
            None,
            "a torn line is dropped"
        );
    }
}
