//! The statistics of a sweep: per combination, the quartiles of the seconds
//! to converge (a trial that never converged counting as slower than any
//! that did) and the median best-fitness curve; the fastest combination of
//! each population and overall; the paper's Table 1 beside ours.

use std::cmp::Ordering;
use std::time::Duration;

use super::config::SweepConfig;
use super::store::{TimingRecord, TrialRecord};
use crate::stats::{Quartiles, mann_whitney_p, quartiles};
use seadock_core::stats::quantile;

/// The paper's Table 1: population, selection rate, mutation rate and the
/// fastest convergence time to fitness 0.6, seconds.
pub const PAPER_TABLE1: [(usize, f64, f64, f64); 5] = [
    (10, 0.8, 0.15, 0.218),
    (20, 0.4, 0.1, 0.156),
    (40, 0.6, 0.1, 0.125),
    (60, 0.6, 0.1, 0.203),
    (80, 0.6, 0.1, 0.172),
];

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

    /// Whether this is the combination of these parameters.
    pub fn is(&self, population: usize, selection_rate: f64, mutation_rate: f64) -> bool {
        self.population == population
            && self.selection_rate == selection_rate
            && self.mutation_rate == mutation_rate
    }
}

/// [`Combination::rank_key`] as a total order (faster first).
fn by_rank(a: &&Combination, b: &&Combination) -> Ordering {
    let (a, b) = (a.rank_key(), b.rank_key());
    a.0.total_cmp(&b.0)
        .then(a.1.cmp(&b.1))
        .then(a.2.total_cmp(&b.2))
        .then(a.3.total_cmp(&b.3))
        .then(a.4.total_cmp(&b.4))
        .then(a.5.total_cmp(&b.5))
}

/// The statistics of every combination present in `trials`, in canonical order.
///
/// ```
/// use seadock_lab::sweep::{BudgetMode, SweepConfig, TrialId, TrialRecord, best_of, combinations};
/// let config = SweepConfig {
///     populations: vec![10],
///     selection_rates: vec![0.4, 0.8],
///     mutation_rates: vec![0.1],
///     ..SweepConfig::quick(BudgetMode::Paper)
/// };
/// // Selection 0.4 converges at frames 3 and 5; 0.8 once at frame 3, once never.
/// let record = |selection_rate, trial, frames: Option<u32>| TrialRecord {
///     id: TrialId { population: 10, selection_rate, mutation_rate: 0.1, trial },
///     seed: 0,
///     generations_per_frame: 37,
///     frames_to_converge: frames,
///     curve: vec![0.5, 0.7],
/// };
/// let trials = [
///     record(0.4, 0, Some(3)),
///     record(0.4, 1, Some(5)),
///     record(0.8, 0, Some(3)),
///     record(0.8, 1, None),
/// ];
/// let combos = combinations(&config, &trials, &[]);
/// assert_eq!(combos.len(), 2);
/// assert_eq!((combos[0].seconds.median, combos[0].not_converged), (0.1, 0));
/// assert_eq!((combos[1].seconds.q3, combos[1].not_converged), (f64::INFINITY, 1));
/// // Same median (0.1 s): fewer non-converged trials win.
/// assert_eq!(best_of(&combos, 10).unwrap().selection_rate, 0.4);
/// ```
pub fn combinations(
    config: &SweepConfig,
    trials: &[TrialRecord],
    timings: &[TimingRecord],
) -> Vec<Combination> {
    let mut out = Vec::new();
    for &p in &config.populations {
        for &s in &config.selection_rates {
            for &m in &config.mutation_rates {
                let rows: Vec<&TrialRecord> =
                    trials.iter().filter(|r| r.id.is_of(p, s, m)).collect();
                let samples: Vec<f64> = rows.iter().map(|r| r.seconds_to_converge()).collect();
                let Some(seconds) = quartiles(&samples) else {
                    continue;
                };
                let wall: Vec<f64> = timings
                    .iter()
                    .filter(|t| t.id.is_of(p, s, m))
                    .map(|t| t.wall_ms_total)
                    .collect();
                let frames = rows.iter().map(|r| r.curve.len()).min().unwrap_or(0);
                let median_curve = (0..frames)
                    .map(|k| {
                        quantile(&rows.iter().map(|r| r.curve[k]).collect::<Vec<_>>(), 0.5)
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
                    samples,
                    wall_ms_median: quantile(&wall, 0.5),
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
        .min_by(by_rank)
}

/// The fastest combination of all (Table 2), if any ran.
pub fn optimum(combos: &[Combination]) -> Option<&Combination> {
    combos.iter().min_by(by_rank)
}

/// The paper's Table 1 combination of a population, in our data, with the
/// paper's time for it and the two-sided Mann–Whitney p-value against our
/// fastest.
pub fn paper_comparison(
    combos: &[Combination],
    population: usize,
) -> Option<(&Combination, f64, Option<f64>)> {
    let (_, s, m, paper_s) = PAPER_TABLE1.iter().find(|row| row.0 == population)?;
    let theirs = combos.iter().find(|c| c.is(population, *s, *m))?;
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
