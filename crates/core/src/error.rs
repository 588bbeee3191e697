//! The library's error types: one per area, each naming what it is about, and
//! [`Error`], which wraps them all together with I/O failures.
//!
//! - [`CameraError`]: an impossible camera model (no file: the constructors of
//!   [`crate::camera`] return it);
//! - [`CalibrationError`]: a calibration file, the key in it and what is wrong;
//! - [`MarkerError`]: a marker (its file, when it came from one), the ball and
//!   field, and what is wrong;
//! - [`ImageError`]: an image file, or the camera whose image it is, and what
//!   is wrong with it;
//! - [`ConfigError`]: a configuration value, by its field path.
//!
//! Every error displays as a single line, so that a front end can print it as
//! it is. None names a command-line flag: a front end maps
//! [`ConfigError::field`] to its own name for the value (the `seadock` binary:
//! a flag).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::camera::{CalibrationFormat, Side};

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
    /// A calibration file is malformed or describes an impossible rig.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// A marker is malformed or impossible.
    #[error(transparent)]
    Marker(#[from] MarkerError),
    /// An image cannot be used.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// A configuration value is out of range or inconsistent.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A trajectory file is malformed.
    #[error("trajectory {}: {message}", path.display())]
    Trajectory {
        /// The trajectory file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An image sequence is unusable (a side without images, or sides of
    /// different lengths).
    #[error(transparent)]
    Sequence(#[from] crate::sequence::SequenceError),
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

/// A camera model that no camera has: what [`crate::camera::Intrinsics`],
/// [`crate::camera::Camera`] and [`crate::camera::Distortion`] refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// The camera matrix has a NaN or infinite entry.
    #[error("camera matrix has a non-finite entry")]
    NonFiniteMatrix,
    /// The camera matrix is not upper triangular with a 1 in the corner.
    #[error("camera matrix must have the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")]
    NotACameraMatrix,
    /// A focal length is zero or negative.
    #[error("focal lengths must be positive, got fx = {fx}, fy = {fy}")]
    NonPositiveFocal {
        /// The focal length along `u`, pixels.
        fx: f64,
        /// The focal length along `v`, pixels.
        fy: f64,
    },
    /// The image size is zero or absurd.
    #[error("image size {width}x{height} is not a camera's (1..=16384 pixels each way)")]
    ImageSize {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// A distortion model got a number of coefficients it does not take.
    #[error("{model} distortion takes {accepted} coefficients, got {got}")]
    CoefficientCount {
        /// The model (`OpenCV`, `equidistant`).
        model: &'static str,
        /// The counts it takes, in words (`4, 5, 8, 12 or 14`).
        accepted: &'static str,
        /// The count given.
        got: usize,
    },
    /// A distortion coefficient is NaN or infinite.
    #[error("distortion coefficients must be finite numbers")]
    NonFiniteCoefficient,
}

/// A calibration that cannot be used: the files, the key in them and what is
/// wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("calibration{}: {}{problem}", Files(.files), Key(.key))]
pub struct CalibrationError {
    /// The file, or the files read together (a stereo pair of ROS files).
    pub files: Vec<PathBuf>,
    /// The key (`M1`, `camera_matrix`) or TOML table and key (`[left]`,
    /// `[extrinsics] rotation`) that is wrong, when one is.
    pub key: Option<String>,
    /// What is wrong.
    pub problem: CalibrationProblem,
}

impl CalibrationError {
    /// A problem with the whole of one file.
    pub fn file(path: &Path, problem: CalibrationProblem) -> Self {
        CalibrationError {
            files: vec![path.to_path_buf()],
            key: None,
            problem,
        }
    }

    /// A problem with one key of one file.
    pub fn key(path: &Path, key: impl Into<String>, problem: CalibrationProblem) -> Self {
        CalibrationError {
            files: vec![path.to_path_buf()],
            key: Some(key.into()),
            problem,
        }
    }
}

/// What is wrong with a calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationProblem {
    /// Neither one file nor two were given.
    #[error("give one calibration file or two (left, then right), not {0}")]
    FileCount(usize),
    /// The file is not well-formed YAML or TOML (the parser's message).
    #[error("{0}")]
    Syntax(String),
    /// The file is in none of the formats seadock reads.
    #[error("not OpenCV FileStorage YAML, ROS camera_info YAML or a seadock TOML rig file ({why})")]
    Unrecognised {
        /// What gave it away.
        why: String,
    },
    /// The files are in formats that do not make a rig together.
    #[error(
        "cannot combine these formats ({}): give one OpenCV or seadock file, or two ROS files",
        Formats(.0)
    )]
    Combination(Vec<CalibrationFormat>),
    /// A ROS camera_info file describes one camera; a rig needs two.
    #[error(
        "a ROS camera_info file describes one camera: give the left camera's file, then the right camera's"
    )]
    SingleCamera,
    /// A required key is absent; the key named first was looked for under
    /// these other names too.
    #[error("missing{}", Alternatives(.0))]
    Missing(Vec<&'static str>),
    /// The values describe an impossible camera.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// A value is malformed or impossible (what is wrong, in words).
    #[error("{0}")]
    Invalid(String),
}

/// A marker that cannot be used: its file (when it came from one), the ball
/// and field, and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("marker{}: {}{}{problem}", OptPath(.path), Ball(.ball), Field(.field))]
pub struct MarkerError {
    /// The marker file; `None` for a marker built in code.
    pub path: Option<PathBuf>,
    /// The ball, by name, when the problem is one ball's.
    pub ball: Option<String>,
    /// The field of the ball or marker (`center_mm`, `hue_deg`), when the
    /// problem is one field's.
    pub field: Option<&'static str>,
    /// What is wrong.
    pub problem: MarkerProblem,
}

impl MarkerError {
    /// A problem with the marker as a whole.
    pub fn new(problem: MarkerProblem) -> Self {
        MarkerError {
            path: None,
            ball: None,
            field: None,
            problem,
        }
    }

    /// A problem with one ball's `field` (or the whole ball, for `None`).
    pub fn ball(ball: &str, field: Option<&'static str>, problem: MarkerProblem) -> Self {
        MarkerError {
            path: None,
            ball: Some(ball.to_string()),
            field,
            problem,
        }
    }

    /// The same error, naming the file the marker came from.
    pub fn in_file(self, path: &Path) -> Self {
        MarkerError {
            path: Some(path.to_path_buf()),
            ..self
        }
    }
}

/// What is wrong with a marker.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarkerProblem {
    /// The file is not well-formed TOML of a marker (the parser's message).
    #[error("{0}")]
    Syntax(String),
    /// Too few or too many balls.
    #[error("a marker has 2 to {max} balls, this one has {found}", max = crate::marker::MAX_BALLS)]
    BallCount {
        /// How many the marker has.
        found: usize,
    },
    /// A ball without a name (balls are named in results).
    #[error("ball {index} has an empty name")]
    EmptyName {
        /// The ball's position in the marker, from 1.
        index: usize,
    },
    /// Two balls share a name.
    #[error("name used twice")]
    DuplicateName,
    /// A number is NaN or infinite.
    #[error("must be finite")]
    NotFinite,
    /// A number is outside its range.
    #[error("must be {0}")]
    OutOfRange(&'static str),
    /// Two balls intersect.
    #[error("overlaps ball {other:?}")]
    Overlap {
        /// The other ball.
        other: String,
    },
}

/// An image that cannot be used: the file or the camera it is from, and what
/// is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{image}: {problem}")]
pub struct ImageError {
    /// Where the image came from.
    pub image: ImageSource,
    /// What is wrong.
    pub problem: ImageProblem,
}

/// Where an image came from: a file, or a camera of the rig when the caller
/// passed decoded pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ImageSource {
    /// An image file.
    File(PathBuf),
    /// The image of one camera, given as pixels.
    Camera(Side),
}

impl fmt::Display for ImageSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImageSource::File(path) => write!(f, "image {}", path.display()),
            ImageSource::Camera(Side::Left) => f.write_str("left camera's image"),
            ImageSource::Camera(Side::Right) => f.write_str("right camera's image"),
        }
    }
}

/// What is wrong with an image.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageProblem {
    /// The decoder refused the file (its message).
    #[error("cannot decode: {0}")]
    Decode(String),
    /// The image carries no colour, so it has no hue to match.
    #[error("greyscale image carries no hue; the marker is found by colour, give an RGB image")]
    Greyscale,
    /// The image's size differs from its camera's calibrated size.
    #[error(
        "size {}x{} differs from the calibration's {}x{}",
        found.0, found.1, expected.0, expected.1
    )]
    Size {
        /// The calibrated `(width, height)`, pixels.
        expected: (u32, u32),
        /// The image's `(width, height)`, pixels.
        found: (u32, u32),
    },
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

/// Reads a whole text file, mapping failure to [`Error::Io`]; a file that
/// is not UTF-8 text (binary junk, an image given for a calibration) says so.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let binary = |why: String| {
        Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("not a text file ({why})"),
            ),
        )
    };
    // NUL and the other control characters but tab, line feed, form feed
    // and carriage return appear in no text format seadock reads (YAML and
    // TOML forbid them): a file with one is binary, whatever else it holds.
    if let Some(at) = bytes
        .iter()
        .position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\x0c' | b'\r'))
    {
        return Err(binary(format!(
            "binary data: byte 0x{:02x} at offset {at}",
            bytes[at]
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        binary(format!("binary data or not UTF-8 at byte {at}"))
    })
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

// Display helpers for the optional parts of the one-line messages.

/// `ROS camera_info + seadock TOML`: the formats as users know them.
struct Formats<'a>(&'a [CalibrationFormat]);
impl fmt::Display for Formats<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, format) in self.0.iter().enumerate() {
            let sep = if i == 0 { "" } else { " + " };
            write!(f, "{sep}{format}")?;
        }
        Ok(())
    }
}

/// ` a.yml + b.yml`, or nothing.
struct Files<'a>(&'a [PathBuf]);
impl fmt::Display for Files<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, path) in self.0.iter().enumerate() {
            let sep = if i == 0 { " " } else { " + " };
            write!(f, "{sep}{}", path.display())?;
        }
        Ok(())
    }
}

/// `key: `, or nothing.
struct Key<'a>(&'a Option<String>);
impl fmt::Display for Key<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(key) => write!(f, "{key}: "),
            None => Ok(()),
        }
    }
}

/// ` (also looked for K1, cameraMatrix1)`, or nothing.
struct Alternatives<'a>(&'a [&'static str]);
impl fmt::Display for Alternatives<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            [] => Ok(()),
            names => write!(f, " (also looked for {})", names.join(", ")),
        }
    }
}

/// ` path`, or nothing.
struct OptPath<'a>(&'a Option<PathBuf>);
impl fmt::Display for OptPath<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(path) => write!(f, " {}", path.display()),
            None => Ok(()),
        }
    }
}

/// `ball "red": `, or nothing.
struct Ball<'a>(&'a Option<String>);
impl fmt::Display for Ball<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(name) => write!(f, "ball {name:?}: "),
            None => Ok(()),
        }
    }
}

/// `field `, or nothing.
struct Field<'a>(&'a Option<&'static str>);
impl fmt::Display for Field<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(field) => write!(f, "{field} "),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_errors_name_files_and_key_on_one_line() {
        let e = CalibrationError {
            files: vec!["l.yaml".into(), "r.yaml".into()],
            key: Some("projection_matrix".into()),
            problem: CalibrationProblem::Invalid("expected 3x4, got 3x3".into()),
        };
        assert_eq!(
            e.to_string(),
            "calibration l.yaml + r.yaml: projection_matrix: expected 3x4, got 3x3"
        );
        let e = CalibrationError::key(
            Path::new("s.yml"),
            "M1",
            CalibrationProblem::Missing(vec!["K1", "cameraMatrix1"]),
        );
        assert_eq!(
            e.to_string(),
            "calibration s.yml: M1: missing (also looked for K1, cameraMatrix1)"
        );
        let e = CalibrationError {
            files: Vec::new(),
            key: None,
            problem: CalibrationProblem::FileCount(3),
        };
        assert_eq!(
            Error::from(e).to_string(),
            "calibration: give one calibration file or two (left, then right), not 3"
        );
    }

    #[test]
    fn marker_errors_name_file_ball_and_field() {
        let e = MarkerError::ball(
            "green",
            Some("hue_deg"),
            MarkerProblem::OutOfRange("in [0, 360)"),
        );
        assert_eq!(
            e.to_string(),
            "marker: ball \"green\": hue_deg must be in [0, 360)"
        );
        let e = e.in_file(Path::new("m.toml"));
        assert_eq!(
            e.to_string(),
            "marker m.toml: ball \"green\": hue_deg must be in [0, 360)"
        );
        let e =
            MarkerError::new(MarkerProblem::BallCount { found: 1 }).in_file(Path::new("m.toml"));
        assert_eq!(
            e.to_string(),
            "marker m.toml: a marker has 2 to 8 balls, this one has 1"
        );
    }

    #[test]
    fn image_errors_name_the_file_or_the_camera() {
        let size = ImageProblem::Size {
            expected: (640, 480),
            found: (320, 240),
        };
        let e = ImageError {
            image: ImageSource::Camera(Side::Right),
            problem: size.clone(),
        };
        assert_eq!(
            e.to_string(),
            "right camera's image: size 320x240 differs from the calibration's 640x480"
        );
        let e = ImageError {
            image: ImageSource::File("a.png".into()),
            problem: size,
        };
        assert!(e.to_string().starts_with("image a.png: size 320x240"));
    }
}
