//! # seadock-dock
//!
//! Closed-loop sea docking (section 6 of the paper): the RM-GA pose of
//! rendered stereo pairs feeds a proportional controller of four thrusters
//! (Eqs. 2–5) every 33 ms, and the staged strategy of section 6.1.4 inserts
//! the vehicle's rod into the station's hole. One module per concept:
//!
//! - [`vehicle`]: 4-DOF dynamics of a BlueROV2-class ROV, roll and pitch
//!   held by the righting moment;
//! - [`thruster`]: Eqs. (2)–(5)'s voltages to forces, saturation, deadband, lag;
//! - [`environment`]: Airy waves in 2.1 m of water and a current;
//! - [`station`]: the hole and the rod (Fig. 17), entry and collision;
//! - [`controller`]: the proportional law;
//! - [`strategy`]: the stage machine and the failure causes;
//! - [`sim`]: the loop (render → estimate → control → thrusters → dynamics);
//! - [`live`]: the same loop on a vehicle (live video → estimate → control
//!   → MAVLink), with the frames' capture time as its clock;
//! - [`predictor`]: the live loop's pose now from poses a latency old (a
//!   Kalman filter on the vehicle's model and the commands sent);
//! - [`sim_vehicle`]: a simulated vehicle in real time (dynamics, thrusters,
//!   rendered cameras) that a live loop can dock across processes;
//! - [`telemetry`]: per-period rows and genes, written as the run goes;
//! - [`report`]: the paper's Figs. 18, 19, 21–25 and `report.md`;
//! - [`campaign`]: seeded Monte Carlo runs, parallel, resumable, shardable.
//!
//! The pose's health (warming up / healthy / degraded / stale) is
//! [`seadock_core::health`]'s, shared with `track`.

pub mod campaign;
pub mod controller;
pub mod environment;
pub mod error;
pub mod live;
pub mod predictor;
pub mod report;
pub mod sim;
pub mod sim_vehicle;
pub mod station;
pub mod strategy;
pub mod telemetry;
pub mod thruster;
pub mod vehicle;

pub use error::{DockError, Result};
