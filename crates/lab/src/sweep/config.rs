//! What a sweep runs ([`SweepConfig`]), which share of it a run executes
//! ([`Shard`]), and the `sweep.toml` that records both in the sweep's
//! directory, checked on resume and merge.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::FPS;
use crate::error::{Error, Result};
use crate::files::{read_text, write_atomic};
use crate::generations::check_populations;
use seadock_core::acquisition::COARSE_SCALES_PX;
use seadock_core::error::{ConfigError, toml_error};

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
    /// improvement, see [`seadock_core::acquisition::COARSE_SCALES_PX`]) or on Eq. (1)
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
    ///
    /// ```
    /// use seadock_lab::sweep::{BudgetMode, SweepConfig};
    /// let mut config = SweepConfig::quick(BudgetMode::Paper);
    /// assert!(config.validate().is_ok());
    /// assert_eq!(config.frames(), 30);
    /// config.trials = 0;
    /// assert_eq!(config.validate().unwrap_err().field, "trials");
    /// config.trials = 1;
    /// config.horizon_s = 0.01;
    /// assert_eq!(config.validate().unwrap_err().field, "horizon_s");
    /// ```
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

/// A deterministic share `index`/`count` (1-based) of a sweep's trials: the
/// trials whose canonical index is `index − 1` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which share, 1..=count.
    pub index: u32,
    /// How many shares.
    pub count: u32,
}

impl Shard {
    /// Whether the trial at canonical index `index` belongs to this share.
    ///
    /// ```
    /// use seadock_lab::sweep::Shard;
    /// let shard: Shard = "2/3".parse()?;
    /// assert_eq!(shard, Shard { index: 2, count: 3 });
    /// assert!(shard.contains(1) && shard.contains(4) && !shard.contains(2));
    /// assert!("4/3".parse::<Shard>().is_err());
    /// # Ok::<(), seadock_lab::sweep::ParseShardError>(())
    /// ```
    pub fn contains(&self, index: usize) -> bool {
        index % self.count as usize == self.index as usize - 1
    }
}

/// A shard that is not `K/N` with `1 <= K <= N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("expected K/N with 1 <= K <= N, as 2/8")]
pub struct ParseShardError;

impl std::str::FromStr for Shard {
    type Err = ParseShardError;
    fn from_str(s: &str) -> Result<Self, ParseShardError> {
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

/// What `sweep.toml` holds: the configuration and, for a shard, which one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Manifest {
    #[serde(flatten)]
    pub(crate) config: SweepConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) shard: Option<Shard>,
}

impl Manifest {
    /// The `sweep.toml` of a sweep directory.
    pub(crate) fn path(dir: &Path) -> std::path::PathBuf {
        dir.join("sweep.toml")
    }

    /// Reads the `sweep.toml` of `dir`.
    pub(crate) fn read(dir: &Path) -> Result<Self> {
        let path = Manifest::path(dir);
        let text = read_text(&path)?;
        toml::from_str(&text).map_err(|e| Error::Manifest {
            message: toml_error(&text, &e),
            path,
        })
    }

    /// Writes it as the `sweep.toml` of `dir`.
    pub(crate) fn write(&self, dir: &Path) -> Result<()> {
        let path = Manifest::path(dir);
        let text = toml::to_string(self).map_err(|e| Error::Manifest {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write_atomic(&path, text)
    }
}
