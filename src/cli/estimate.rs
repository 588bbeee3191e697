//! `seadock estimate`: the marker pose in one stereo pair.

use std::path::PathBuf;

use super::errors::Result;
use clap::Args;
use seadock_core::camera::Side;
use seadock_core::optim::Termination;
use seadock_core::report::EstimateRecord;
use seadock_core::vision::load_image;

use super::args::{BudgetArgs, RigArgs, SearchArgs};

/// Estimates the marker pose in one stereo pair and prints one JSON object.
///
/// The pair is treated as a short static video: RM-GA evolves on it for the
/// budget (default 1 s of wall time) or until its best fitness has not
/// improved for `--patience` generations.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct EstimateArgs {
    /// The left camera's image (PNG or JPEG)
    pub left: PathBuf,

    /// The right camera's image
    pub right: PathBuf,

    #[command(flatten)]
    pub rig: RigArgs,

    #[command(flatten)]
    pub search: SearchArgs,

    #[command(flatten)]
    pub budget: BudgetArgs,

    /// Stop once the best fitness has not improved for this many generations
    /// (0: use the whole budget)
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub patience: u64,
}

/// Default wall-clock budget of `estimate`, milliseconds.
const DEFAULT_BUDGET_MS: f64 = 1000.0;

pub fn run(args: &EstimateArgs) -> Result<()> {
    let (rig, marker) = args.rig.load()?;
    let budget = args.budget.budget(DEFAULT_BUDGET_MS)?;
    let size = |s: Side| Some((rig.camera(s).width(), rig.camera(s).height()));
    let left = load_image(&args.left, size(Side::Left))?;
    let right = load_image(&args.right, size(Side::Right))?;
    let mut estimator = args.search.pose_method(rig, marker)?;
    let termination = Termination {
        patience: (args.patience > 0).then_some(args.patience),
        ..Termination::default()
    };
    let estimate = estimator.estimate(&left, &right, budget, termination)?;
    let record = EstimateRecord {
        method: args.search.method.recorded(estimator.as_ref()),
        ..EstimateRecord::from(&estimate)
    };
    let json = serde_json::to_string(&record).expect("records always serialise");
    super::errors::print(&(json + "\n"))?;
    Ok(())
}
