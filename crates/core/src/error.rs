//! The library's error type.
//!
//! Every error names what it is about (a file, a flag or a parameter) and
//! displays as a single line, so that the command-line front end can print it as
//! it is and exit with status 2.

use std::path::{Path, PathBuf};

/// A shorthand for results whose error is [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in seadock, from bad input to a failed write.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("image {}: cannot decode: {message}", path.display())]
    ImageDecode {
        /// The image file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// An image carries no colour, so it has no hue to match.
    #[error("image {}: greyscale image carries no hue; the marker is found by colour, give an RGB image", path.display())]
    Greyscale {
        /// The image file.
        path: PathBuf,
    },
    /// An image's size differs from its camera's calibrated size.
    #[error("image {}: size {found_w}x{found_h} differs from the calibration's {expected_w}x{expected_h}", path.display())]
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// Calibrated width in pixels.
        expected_w: u32,
        /// Calibrated height in pixels.
        expected_h: u32,
        /// The image's width in pixels.
        found_w: u32,
        /// The image's height in pixels.
        found_h: u32,
    },
    /// A calibration file is malformed or describes an impossible camera.
    #[error("calibration {}: {message}", path.display())]
    Calibration {
        /// The calibration file (or files, joined).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A marker file is malformed or describes an impossible marker.
    #[error("marker {}: {message}", path.display())]
    Marker {
        /// The marker file, or `<built-in>`.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A trajectory file is malformed.
    #[error("trajectory {}: {message}", path.display())]
    Trajectory {
        /// The trajectory file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter is out of range, not a number, or inconsistent with another.
    #[error("{name}: {message}")]
    Parameter {
        /// The parameter, spelled as the command line spells it (`--population`).
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A configuration value is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An image sequence is unusable (empty, or left and right disagree).
    #[error("{name}: {message}")]
    Sequence {
        /// The flag or path that gave the sequence.
        name: String,
        /// What is wrong.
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

    /// A malformed calibration file.
    pub fn calibration(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Calibration {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// A malformed marker file.
    pub fn marker(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Marker {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// A bad parameter, named as the command line names it.
    pub fn parameter(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Parameter {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// A library configuration value out of range, not a number, or inconsistent
/// with another. It names the value as the library spells it, by its field
/// path (`ga.population`, `space.e1`, `budget.wall_clock`, `threshold`); a
/// front end maps the path to its own name for it (the command line: a flag).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ConfigError {
    /// The field path, as the configuration struct spells it.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl ConfigError {
    /// A bad value of `field`.
    pub fn new(field: &'static str, message: impl Into<String>) -> Self {
        ConfigError {
            field,
            message: message.into(),
        }
    }
}

/// Reads a whole text file, mapping failure to [`Error::Io`].
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// One line describing a TOML parse error: its line number and message
/// (the `toml` crate's own display spans several lines).
pub fn toml_error(text: &str, err: &toml::de::Error) -> String {
    let message = err.message().trim().replace('\n', "; ");
    match err.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: {message}")
        }
        None => message,
    }
}
