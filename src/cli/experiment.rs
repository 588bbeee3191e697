//! `seadock generations` and `seadock sweep`: the paper's parameter
//! experiments of section 5.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Subcommand, ValueEnum};
use seadock_core::Error;

use super::errors::{CliError, Result};
use seadock_lab::generations::{fig8_png, measure};
use seadock_lab::robustness::RobustnessConfig;
use seadock_lab::sweep::{self, BudgetMode, RunOptions, Shard, SweepConfig, read_budget};
use seadock_lab::{Error as LabError, FPS, TankScene};

use super::args::{count, milliseconds, positive};
use super::output::check_file;
use super::progress::Progress;

/// A sweep's horizon, seconds: > 0 and at most [`MAX_HORIZON_S`].
fn horizon(s: &str) -> std::result::Result<f64, String> {
    positive(s).and_then(|h| {
        if h <= MAX_HORIZON_S {
            Ok(h)
        } else {
            Err(format!("must be at most {MAX_HORIZON_S} s"))
        }
    })
}

/// Generations completed per control period against population (Fig. 8),
/// on this machine, one core; median and spread over repeated periods.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct GenerationsArgs {
    /// Populations to measure, comma-separated
    #[arg(long, value_delimiter = ',', value_name = "P,...", default_value = FIG8_DEFAULT)]
    pub populations: Vec<usize>,

    /// Control periods measured per population, at most 100000
    #[arg(long, default_value_t = 30, value_name = "N", value_parser = |s: &str| count(s, MAX_PERIODS))]
    pub periods: usize,

    /// Length of a control period, milliseconds (at most 60000)
    #[arg(long, default_value_t = 33.0, value_parser = milliseconds, allow_hyphen_values = true, value_name = "MS")]
    pub period_ms: f64,

    /// Seed of the GA and the frames' noise
    #[arg(long, default_value_t = 0)]
    pub seed: u64,

    /// Print the table as a JSON array instead
    #[arg(long)]
    pub json: bool,

    /// Draw the figure into this PNG
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Fig. 8's populations as `--populations` writes them (the help shows the
/// default as it is typed).
const FIG8_DEFAULT: &str = "10,20,40,60,80,100,160,240,320,400,500";

/// The most control periods `generations` measures per population: an hour
/// of 33 ms periods.
const MAX_PERIODS: usize = 100_000;

/// The most trials per combination of a sweep (the paper runs 30): the
/// trials' plan and records are held in memory, so a bound keeps a typo
/// from exhausting it.
const MAX_TRIALS: u32 = 10_000;

/// The longest horizon of a sweep, seconds (the paper's is 3 s): each frame
/// of the horizon is rendered and kept prepared for every trial (≈ 0.6 MB a
/// frame), so 60 s holds about 1 GB.
const MAX_HORIZON_S: f64 = 60.0;

/// The most poses per water and scene of `robustness` (30 by default).
const MAX_POSES: usize = 10_000;

pub fn generations(args: &GenerationsArgs) -> Result<()> {
    if let Some(path) = &args.plot {
        check_file("--plot", path, &["png"])?;
    }
    let scene = TankScene::default();
    let frames = scene.frames(8, args.seed, &[]);
    let progress = Progress::new("measuring", "populations", args.populations.len() as u64);
    let period = Duration::from_secs_f64(args.period_ms / 1000.0);
    let rows = measure(
        &scene,
        &frames,
        &args.populations,
        args.periods,
        period,
        args.seed,
        || progress.inc(),
    )
    .map_err(lab_error("generations"))?;
    progress.finish();
    if let Some(path) = &args.plot {
        fig8_png(path, &rows).map_err(lab_error("--plot"))?;
    }
    let text = if args.json {
        serde_json::to_string_pretty(&rows).expect("rows always serialise") + "\n"
    } else {
        let mut text = format!(
            "{:>10} {:>12} {:>8} {:>8} {:>8}\n",
            "population", "median", "p10", "p90", "paper"
        );
        for r in &rows {
            text += &format!(
                "{:>10} {:>12.0} {:>8.0} {:>8.0} {:>8}\n",
                r.population, r.generations_median, r.generations_p10, r.generations_p90, r.paper
            );
        }
        text
    };
    super::errors::print(&text)
}

/// The per-frame budget of a sweep.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BudgetArg {
    /// The generations the paper's PC completed per 33 ms (≈ 370 / population)
    Paper,
    /// The generations this machine completes per 33 ms, measured at the start
    Native,
}

/// The static-environment experiment of section 5.3: seeded trials of RM-GA
/// for every combination of population, selection rate and mutation rate,
/// with the report of Tables 1–2 and Figs. 9–14.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, allow_negative_numbers = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,

    #[command(flatten)]
    pub run: SweepRunArgs,
}

/// Sub-commands of `sweep`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Join the outputs of shards into the report one run would write
    Merge(MergeArgs),
}

/// `sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard output directories
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub shards: Vec<PathBuf>,

    /// Where to write the merged sweep
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `sweep` itself.
#[derive(Debug, Args)]
pub struct SweepRunArgs {
    /// Output directory
    #[arg(long, value_name = "DIR", default_value = "sweep")]
    pub out: PathBuf,

    /// Generations per frame
    #[arg(long, value_enum, default_value_t = BudgetArg::Paper)]
    pub budget: BudgetArg,

    /// Trials per combination, at most 10000 [default: 30; 2 with --quick]
    #[arg(long, value_name = "N", value_parser = |s: &str| count(s, MAX_TRIALS as usize).map(|n| n as u32))]
    pub trials: Option<u32>,

    /// Seconds of video before a trial counts as not converged, at most 60
    /// [default: 3; 1 with --quick]
    #[arg(long, value_parser = horizon, allow_hyphen_values = true, value_name = "S")]
    pub horizon_s: Option<f64>,

    /// Few trials on a short horizon: for CI and a first look
    #[arg(long)]
    pub quick: bool,

    /// Continue the sweep already in --out
    #[arg(long)]
    pub resume: bool,

    /// Run only share K of N of the trials (for a Slurm job array or GNU
    /// parallel); join the shards with `seadock sweep merge`
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,

    /// Seed of every trial and of the frames' noise
    #[arg(long, default_value_t = 0)]
    pub seed: u64,

    /// With --budget native: generations per frame from this budget.csv
    /// (another shard's) instead of measuring them
    #[arg(long, value_name = "FILE")]
    pub native_budget: Option<PathBuf>,

    /// Populations, comma-separated
    #[arg(long, value_delimiter = ',', value_name = "P,...")]
    pub populations: Option<Vec<usize>>,

    /// Selection rates, comma-separated
    #[arg(long, value_delimiter = ',', value_name = "S,...")]
    pub selection_rates: Option<Vec<f64>>,

    /// Mutation rates, comma-separated
    #[arg(long, value_delimiter = ',', value_name = "M,...")]
    pub mutation_rates: Option<Vec<f64>>,

    /// Acquire the marker coarse to fine, as seadock does, instead of on
    /// Eq. (1) alone, as the paper
    #[arg(long)]
    pub coarse_to_fine: bool,
}

pub fn sweep(args: &SweepArgs) -> Result<()> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        sweep::merge(&m.shards, &m.out).map_err(lab_error("sweep merge"))?;
        eprintln!(
            "seadock: merged {} shards into {}",
            m.shards.len(),
            m.out.display()
        );
        return Ok(());
    }
    let a = &args.run;
    let mode = match a.budget {
        BudgetArg::Paper => BudgetMode::Paper,
        BudgetArg::Native => BudgetMode::Native,
    };
    let mut config = if a.quick {
        SweepConfig::quick(mode)
    } else {
        SweepConfig::paper(mode)
    };
    config.seed = a.seed;
    config.coarse_to_fine = a.coarse_to_fine;
    if let Some(t) = a.trials {
        config.trials = t;
    }
    if let Some(h) = a.horizon_s {
        config.horizon_s = h;
    }
    if let Some(p) = &a.populations {
        config.populations = p.clone();
    }
    if let Some(s) = &a.selection_rates {
        config.selection_rates = s.clone();
    }
    if let Some(m) = &a.mutation_rates {
        config.mutation_rates = m.clone();
    }
    config
        .validate()
        .map_err(|e| lab_error("sweep")(e.into()))?;
    let native_budget = match (&a.native_budget, mode) {
        (Some(_), BudgetMode::Paper) => {
            return Err(CliError::flag(
                "--native-budget",
                "goes with --budget native",
            ));
        }
        (Some(path), BudgetMode::Native) => {
            Some(read_budget(path).map_err(lab_error("--native-budget"))?)
        }
        (None, _) => None,
    };
    let options = RunOptions {
        shard: a.shard,
        resume: a.resume,
        native_budget,
    };
    let progress = Progress::new("sweep", "trials", 0);
    let started = std::time::Instant::now();
    sweep::run(&a.out, &config, &options, &|done, total| {
        progress.set(done as u64, total as u64);
    })
    .map_err(lab_error("sweep"))?;
    progress.finish();
    let what = match a.shard {
        Some(s) => format!("shard {s} of the sweep"),
        None => "the sweep and its report".to_string(),
    };
    eprintln!(
        "seadock: wrote {what} into {} in {:.1} s ({} frames of {:.0} ms per trial)",
        a.out.display(),
        started.elapsed().as_secs_f64(),
        config.frames(),
        1000.0 / FPS
    );
    Ok(())
}

/// Turns an experiment's error into the one line a user sees, naming the
/// flag or the file: settings and the errors a flag can fix name the flag;
/// the others, which name their file or directory themselves, are led by
/// `context` (the command, or the flag that gave the file).
pub(super) fn lab_error(context: &'static str) -> impl Fn(LabError) -> CliError {
    move |e| match e {
        LabError::Core(e) => e.into(),
        LabError::Io { path, source } => Error::io(path, source).into(),
        LabError::Config(c) => {
            CliError::flag(super::errors::flag(c.field).unwrap_or(context), c.message)
        }
        LabError::SweepExists { dir } => CliError::flag(
            "--out",
            format!(
                "{} already holds a sweep: add --resume, or choose another directory",
                dir.display()
            ),
        ),
        LabError::SettingsDiffer { manifest } => CliError::flag(
            "--resume",
            format!(
                "{} was started with other settings; give the same ones",
                manifest.display()
            ),
        ),
        LabError::NoBudget { population } => CliError::flag(
            "--native-budget",
            format!("no generation count for population {population}"),
        ),
        LabError::MergeTarget { dir, reason } => {
            CliError::flag("--out", format!("{}: {reason}", dir.display()))
        }
        LabError::NoShards => CliError::flag("sweep merge", "give the shard directories to merge"),
        other => CliError::flag(context, other.to_string()),
    }
}

/// Where each estimator breaks down: seeded poses through each water,
/// plain and cluttered scenes, RM-GA and the blob baseline side by side.
#[derive(Debug, Args)]
pub struct RobustnessArgs {
    /// Output directory: robustness.csv (as it goes), robustness.md, robustness.png
    #[arg(long, value_name = "DIR", default_value = "robustness")]
    pub out: PathBuf,

    /// Three waters, plain scenes and a few poses: for CI and a first look
    #[arg(long)]
    pub quick: bool,

    /// Waters, comma-separated, as `seadock render --water` names them
    /// [default: clear, the nine Jerlov types, 2, 5, 10, 15, 20 FTU]
    #[arg(long, value_delimiter = ',', value_name = "W,...")]
    pub waters: Option<Vec<String>>,

    /// Marker poses per water and scene, at most 10000 [default: 30; 4 with --quick]
    #[arg(long, value_name = "N", value_parser = |s: &str| count(s, MAX_POSES))]
    pub poses: Option<usize>,

    /// Seed of the poses, scenes and noise
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `seadock robustness`.
pub fn robustness(a: &RobustnessArgs) -> Result<()> {
    let mut config = if a.quick {
        RobustnessConfig::quick()
    } else {
        RobustnessConfig::full()
    };
    if let Some(waters) = &a.waters {
        config.waters = waters.clone();
    }
    if let Some(poses) = a.poses {
        config.poses = poses;
    }
    config.seed = a.seed;
    config.validate()?;
    let started = std::time::Instant::now();
    let progress = Progress::new("robustness", "pairs", config.pairs() as u64);
    let rows = seadock_lab::robustness::run(&config, &a.out, || progress.inc())
        .map_err(lab_error("robustness"))?;
    progress.finish();
    eprintln!(
        "seadock: {} rows into {} in {:.1} s",
        rows.len(),
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        args: GenerationsArgs,
    }

    #[test]
    fn the_default_populations_are_fig8s() {
        let w = Wrap::try_parse_from(["x"]).unwrap();
        assert_eq!(
            w.args.populations,
            seadock_lab::generations::FIG8_POPULATIONS
        );
    }
}
