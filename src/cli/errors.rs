//! The command line's errors and the one line the user sees of each. The
//! library names a bad configuration value by its field path
//! (`ga.population`); here it is named by the flag that sets it
//! (`--population`). Every other library error already names its file and is
//! printed as it is; what only the command line checks (a flag's value the
//! library never sees) is a [`CliError::Flag`].

use std::fmt;

use seadock_core::Error;
use seadock_core::error::{CalibrationError, CalibrationProblem, ConfigError};

/// What stops a command.
#[derive(Debug)]
pub enum CliError {
    /// An error of the library.
    Library(Error),
    /// A flag's value that the command line itself refuses.
    Flag {
        /// The flag, `--frames`.
        flag: String,
        /// What is wrong.
        message: String,
    },
}

impl CliError {
    /// Whether the error is standard output's reader having gone (`| head`):
    /// the command ends quietly and successfully, as Unix tools do.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, CliError::Library(Error::Io { source, .. })
            if source.kind() == std::io::ErrorKind::BrokenPipe)
    }

    /// A bad value of `flag`.
    pub fn flag(flag: impl Into<String>, message: impl Into<String>) -> Self {
        CliError::Flag {
            flag: flag.into(),
            message: message.into(),
        }
    }
}

impl From<Error> for CliError {
    fn from(e: Error) -> Self {
        CliError::Library(e)
    }
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        CliError::Library(e.into())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Library(e) => f.write_str(&message(e)),
            CliError::Flag { flag, message } => {
                write!(f, "{flag}: {}", message.replace(['\r', '\n'], " "))
            }
        }
    }
}

/// Writes `text` to standard output and flushes it; a full disk is an
/// error naming `<stdout>`, not a panic.
pub fn print(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Error::io("<stdout>", e).into())
}

/// A result whose error is a [`CliError`].
pub type Result<T, E = CliError> = std::result::Result<T, E>;

/// The flag that sets each configuration field, by the field's path in the
/// library's configuration (see [`ConfigError::field`]).
const FLAGS: &[(&str, &str)] = &[
    ("ga.population", "--population"),
    ("ga.selection_rate", "--selection-rate"),
    ("ga.mutation_rate", "--mutation-rate"),
    ("ga.mutation_bits", "--mutation-bits"),
    ("space.x_mm", "--x-range"),
    ("space.y_mm", "--y-range"),
    ("space.z_mm", "--z-range"),
    ("space.e1", "--e1-range"),
    ("space.e2", "--e2-range"),
    ("space.e3", "--e3-range"),
    ("threshold", "--threshold"),
    ("budget.iterations", "--generations"),
    ("budget.wall_clock", "--budget-ms"),
    ("budget.patience", "--patience"),
    // render and track
    ("fps", "--fps"),
    ("trajectory", "--trajectory"),
    // generations and sweep
    ("populations", "--populations"),
    ("selection_rates", "--selection-rates"),
    ("mutation_rates", "--mutation-rates"),
    ("trials", "--trials"),
    ("horizon_s", "--horizon-s"),
    ("periods", "--periods"),
    ("poses", "--poses"),
    ("waters", "--waters"),
];

/// The flag that sets configuration field `field`, if a flag does.
pub fn flag(field: &str) -> Option<&'static str> {
    FLAGS
        .iter()
        .find(|(f, _)| *f == field)
        .map(|(_, flag)| *flag)
}

/// `error` as one line for stderr, naming the flag where a flag gave the
/// bad value and the file otherwise.
fn message(error: &Error) -> String {
    let line = match error {
        Error::Config(ConfigError { field, message }) => {
            format!("{}: {message}", flag(field).unwrap_or(field))
        }
        // How many files there are is the flag's business, not a file's.
        Error::Calibration(CalibrationError {
            problem: problem @ CalibrationProblem::FileCount(_),
            ..
        }) => format!("--calib: {problem}"),
        other => other.to_string(),
    };
    // The library's errors are one line each; an operating system's or a
    // decoder's message inside one might still not be.
    line.replace(['\r', '\n'], " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn configuration_fields_are_named_by_their_flags() {
        let e = Error::from(ConfigError::new("ga.selection_rate", "must be in (0, 1]"));
        assert_eq!(message(&e), "--selection-rate: must be in (0, 1]");
        let e = Error::from(ConfigError::new("budget.wall_clock", "must be positive"));
        assert_eq!(message(&e), "--budget-ms: must be positive");
        // A field no flag sets keeps the library's name.
        let e = Error::from(ConfigError::new("pattern", "unbalanced"));
        assert_eq!(message(&e), "pattern: unbalanced");
    }

    #[test]
    fn the_calibration_count_names_the_flag() {
        let e = Error::from(CalibrationError {
            files: vec!["a.yml".into(), "b.yml".into(), "c.yml".into()],
            key: None,
            problem: CalibrationProblem::FileCount(3),
        });
        assert!(message(&e).starts_with("--calib: give one calibration file or two"));
    }

    #[test]
    fn every_flag_of_the_table_is_a_flag_of_a_command() {
        let cli = super::super::Cli::command();
        for (field, flag) in FLAGS {
            let long = flag.trim_start_matches("--");
            assert!(
                cli.get_subcommands()
                    .any(|c| c.get_arguments().any(|a| a.get_long() == Some(long))),
                "{field} maps to {flag}, which no command takes"
            );
        }
    }
}
