//! The docking simulation's error type: each variant names the file,
//! directory or configuration field it is about; a front end maps fields to
//! its own names (the command line: flags).

use std::path::{Path, PathBuf};

use seadock_core::error::ConfigError;

/// A shorthand for results whose error is [`DockError`].
pub type Result<T, E = DockError> = std::result::Result<T, E>;

/// Everything that can go wrong simulating a docking.
#[derive(Debug, thiserror::Error)]
pub enum DockError {
    /// The estimator refused its configuration or input.
    #[error(transparent)]
    Core(#[from] seadock_core::Error),
    /// A setting is out of range, named by its field (`generations`,
    /// `image_scale`, `runs`, `timeout_s`, ...).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A frame could not be rendered.
    #[error(transparent)]
    Render(#[from] seadock_sim::RenderError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Lab(#[from] seadock_lab::Error),
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A CSV file could not be written or is malformed.
    #[error("{}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The MAVLink link to the vehicle failed.
    #[error(transparent)]
    Link(#[from] seadock_io::mavlink_link::LinkError),
    /// The video (decoding the cameras, or streaming the simulated ones)
    /// failed.
    #[error(transparent)]
    Video(#[from] seadock_io::VideoError),
    /// The overlay (PNGs or its video) could not be written.
    #[error("overlay: {0}")]
    Overlay(seadock_io::VideoError),
    /// A campaign was resumed with settings other than those it began with.
    #[error("{} was started with other settings (seed, runs or scenario); use another --out", path.display())]
    SettingsDiffer {
        /// The campaign's settings file.
        path: PathBuf,
    },
}

impl DockError {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        DockError::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }
}
