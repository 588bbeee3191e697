//! # seadock-core
//!
//! Dual-eye pose estimation of a three-ball docking marker with the real-time
//! multi-step genetic algorithm (RM-GA) of *"Sea Docking by Dual-eye Pose
//! Estimation with Optimized Genetic Algorithm Parameters"*: the estimator a
//! vehicle's software embeds, with no command-line, plotting or progress
//! dependency. The renderer is `seadock-sim`, the paper's experiments and
//! figures `seadock-lab`, the command line `seadock`.
//!
//! A frame flows through the modules in this order:
//!
//! 1. [`vision`] turns each raw image into a hue-class map (a byte per pixel,
//!    one bit per ball colour) in its camera's ideal pinhole geometry;
//! 2. [`fitness`] scores a candidate pose φ by Eq. (1) on both maps;
//! 3. [`ga`]'s RM-GA, an [`optim::Solver`], keeps its population from frame to
//!    frame, re-evaluates it on the new maps and evolves it for the frame's
//!    budget ([`optim::Executor`]), seeded and scheduled coarse to fine by
//!    [`acquisition`];
//! 4. an optional [`refine`]ment stage improves the best gene on sub-pixel
//!    evidence;
//! 5. [`estimator`] runs that loop and reports the pose as an [`estimator::Estimate`].
//!
//! [`camera`] and [`marker`] describe the rig and the marker, [`geometry`] the
//! frames and poses they live in, [`stats`] the one quantile, and [`report`]
//! writes the records of `INTERFACE.md` (JSON lines, CSV).

pub mod acquisition;
pub mod baseline;
pub mod camera;
pub mod cpu;
pub mod error;
pub mod estimator;
pub mod fitness;
pub mod ga;
pub mod geometry;
pub mod health;
pub mod marker;
pub mod method;
pub mod optim;
pub mod refine;
pub mod report;
pub mod sequence;
mod serde_exact;
pub mod stats;
pub mod vision;

pub use error::{Error, Result};

/// The README's Rust examples, compiled with the doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
struct ReadmeDoctests;
