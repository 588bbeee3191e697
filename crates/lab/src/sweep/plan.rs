//! Which trials a sweep runs: every combination of population, selection
//! rate and mutation rate times the trials of each, in one canonical order,
//! each with a seed of its own; and the trials of a [`Shard`].

use std::hash::{Hash, Hasher};

use super::config::{Shard, SweepConfig};

/// Which trial: its combination and its number within it. Two ids are the
/// same trial when all four are bit for bit equal.
#[derive(Debug, Clone, Copy)]
pub struct TrialId {
    /// Population.
    pub population: usize,
    /// Selection rate.
    pub selection_rate: f64,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Trial number within the combination, from 0.
    pub trial: u32,
}

impl TrialId {
    /// The identity compared and hashed: the rates by their bits, so that
    /// an id can key a map.
    fn key(&self) -> (usize, u64, u64, u32) {
        (
            self.population,
            self.selection_rate.to_bits(),
            self.mutation_rate.to_bits(),
            self.trial,
        )
    }

    /// Whether the trial belongs to this combination.
    pub fn is_of(&self, population: usize, selection_rate: f64, mutation_rate: f64) -> bool {
        self.population == population
            && self.selection_rate == selection_rate
            && self.mutation_rate == mutation_rate
    }
}

impl PartialEq for TrialId {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl Eq for TrialId {}

impl Hash for TrialId {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.key().hash(state);
    }
}

/// One trial to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSpec {
    /// Canonical index in the whole sweep.
    pub index: usize,
    /// The trial.
    pub id: TrialId,
    /// The GA's seed.
    pub seed: u64,
}

/// Every trial of a configuration, in canonical order (population, selection
/// rate, mutation rate, trial). A trial's seed depends on the sweep's seed
/// and on the trial's place in the grid, not on how many trials there are.
///
/// ```
/// use seadock_lab::sweep::{BudgetMode, SweepConfig, trial_specs};
/// let config = SweepConfig::quick(BudgetMode::Paper);
/// let specs = trial_specs(&config);
/// assert_eq!(specs.len(), 5 * 4 * 3 * 2);
/// assert_eq!((specs[1].id.population, specs[1].id.trial), (10, 1));
/// assert!(specs.iter().enumerate().all(|(i, s)| s.index == i));
/// assert_ne!(specs[0].seed, specs[1].seed);
/// ```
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
                        id: TrialId {
                            population,
                            selection_rate,
                            mutation_rate,
                            trial,
                        },
                        seed: splitmix64(config.seed ^ splitmix64(tag)),
                    });
                }
            }
        }
    }
    specs
}

/// The trials a run executes: all of them, or those of one shard.
///
/// ```
/// use seadock_lab::sweep::{BudgetMode, Shard, SweepConfig, shard_specs};
/// let config = SweepConfig::quick(BudgetMode::Paper);
/// let second = shard_specs(&config, Some(Shard { index: 2, count: 8 }));
/// assert_eq!(second.len(), 120 / 8);
/// assert!(second.iter().all(|s| s.index % 8 == 1));
/// ```
pub fn shard_specs(config: &SweepConfig, shard: Option<Shard>) -> Vec<TrialSpec> {
    trial_specs(config)
        .into_iter()
        .filter(|s| shard.is_none_or(|sh| sh.contains(s.index)))
        .collect()
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;
    use crate::sweep::{BudgetMode, ParseShardError};

    #[test]
    fn shards_partition_the_trials() {
        let config = SweepConfig::quick(BudgetMode::Paper);
        let all = trial_specs(&config);
        assert_eq!(all.len(), 60 * 2);
        assert_eq!(shard_specs(&config, None), all);
        let mut seen = HashSet::new();
        for k in 1..=7 {
            let share = shard_specs(&config, Some(Shard { index: k, count: 7 }));
            // 120 trials in 7 shares: 17 or 18 each.
            assert!((17..=18).contains(&share.len()), "{k}/7: {}", share.len());
            for s in share {
                assert!(seen.insert(s.id), "{k}/7 repeats {:?}", s.id);
            }
        }
        assert_eq!(seen.len(), all.len());
        let one = shard_specs(&config, Some(Shard { index: 1, count: 1 }));
        assert_eq!(one, all);
    }

    #[test]
    fn shards_parse_and_print_as_k_of_n() {
        for bad in ["0/3", "4/3", "x", "1/0", "2/", "/2"] {
            assert_eq!(bad.parse::<Shard>(), Err(ParseShardError), "{bad}");
        }
        let shard: Shard = " 2 / 3".parse().unwrap();
        assert_eq!(shard, Shard { index: 2, count: 3 });
        assert_eq!(shard.to_string(), "2/3");
    }

    #[test]
    fn seeds_depend_on_the_trial_not_on_its_neighbours() {
        let a = trial_specs(&SweepConfig::quick(BudgetMode::Paper));
        let mut bigger = SweepConfig::quick(BudgetMode::Paper);
        bigger.trials = 5;
        let b = trial_specs(&bigger);
        let seed = |v: &[TrialSpec], id: TrialId| v.iter().find(|s| s.id == id).unwrap().seed;
        assert_eq!(seed(&a, a[3].id), seed(&b, a[3].id));
        assert_ne!(a[0].seed, a[1].seed);
        let mut other = SweepConfig::quick(BudgetMode::Paper);
        other.seed = 1;
        assert_ne!(trial_specs(&other)[0].seed, a[0].seed);
    }
}
