//! multi-step genetic algorithm (RM-GA).
pub mod camera;
pub mod error;
pub mod geometry;

pub use error::{Error, Result};
