//! The experiments' error type. Each variant names the directory, file or
//! configuration field it is about, as the library knows it; a front end
//! maps fields to its own names for them (the command line: flags).

use std::path::{Path, PathBuf};

use seadock_core::error::ConfigError;

/// A shorthand for results whose error is [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in an experiment.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The estimator refused its configuration or input.
    #[error(transparent)]
    Core(#[from] seadock_core::Error),
    /// A setting of the experiment is out of range, named by its field
    /// (`populations`, `selection_rates`, `mutation_rates`, `trials`,
    /// `horizon_s`, `periods`, `frames`).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A scene could not be rendered.
    #[error(transparent)]
    Render(#[from] seadock_sim::RenderError),
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A CSV file is malformed (a sweep's own, or a `budget.csv` given to it).
    #[error("{}: {}{message}", path.display(), line.map_or(String::new(), |l| format!("line {l}: ")))]
    Csv {
        /// The file.
        path: PathBuf,
        /// The line, 1-based, where known.
        line: Option<u64>,
        /// What is wrong.
        message: String,
    },
    /// A sweep's `sweep.toml` is malformed.
    #[error("{}: {message}", path.display())]
    Manifest {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A new sweep was asked for in a directory that already holds one.
    #[error("{} already holds a sweep", dir.display())]
    SweepExists {
        /// The directory.
        dir: PathBuf,
    },
    /// A sweep was resumed with settings other than those it started with.
    #[error("{} was started with other settings", manifest.display())]
    SettingsDiffer {
        /// The sweep's `sweep.toml`.
        manifest: PathBuf,
    },
    /// The generations-per-frame table given to a sweep lacks a population.
    #[error("no generation count for population {population}")]
    NoBudget {
        /// The population without one.
        population: usize,
    },
    /// A merge was given no shard directory.
    #[error("no shard directories to merge")]
    NoShards,
    /// A shard directory belongs to another sweep than the first one given.
    #[error("{}: belongs to another sweep (sweep.toml differs)", dir.display())]
    OtherSweep {
        /// The shard directory.
        dir: PathBuf,
    },
    /// A shard directory ran with another generations-per-frame table.
    #[error("{}: ran with another budget (budget.csv differs)", dir.display())]
    OtherBudget {
        /// The shard directory.
        dir: PathBuf,
    },
    /// A trial appears in two shards (or twice in one).
    #[error("{}: trial {trial} of population {population}, selection {selection_rate}, mutation {mutation_rate} appears twice", dir.display())]
    DuplicateTrial {
        /// The shard directory where it appeared the second time.
        dir: PathBuf,
        /// Its population.
        population: usize,
        /// Its selection rate.
        selection_rate: f64,
        /// Its mutation rate.
        mutation_rate: f64,
        /// Its number within the combination.
        trial: u32,
    },
    /// A trial of the sweep is in none of the shards.
    #[error(
        "trial {trial} of population {population}, selection {selection_rate}, mutation {mutation_rate} is missing (a shard not given or not finished)"
    )]
    MissingTrial {
        /// Its population.
        population: usize,
        /// Its selection rate.
        selection_rate: f64,
        /// Its mutation rate.
        mutation_rate: f64,
        /// Its number within the combination.
        trial: u32,
    },
    /// The directory a merge was to write into cannot take it.
    #[error("{}: {reason}", dir.display())]
    MergeTarget {
        /// The output directory.
        dir: PathBuf,
        /// Why not.
        reason: &'static str,
    },
    /// A figure could not be drawn or written.
    #[error("{}: cannot draw the figure: {message}", path.display())]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// What the plotting library said.
        message: String,
    },
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }
}
