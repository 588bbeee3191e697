//! seadock: dual-eye pose estimation of a docking marker with the real-time
//! multi-step genetic algorithm (RM-GA).
pub mod camera;
pub mod error;
pub mod geometry;
pub mod marker;
pub mod vision;

pub use error::{Error, Result};
