//! Library errors as the one line the user sees. The library names a bad
//! configuration value by its field path (`ga.population`); here it is named
//! by the flag that sets it (`--population`). Every other error already names
//! its file and is printed as it is.

use seadock_core::Error;
use seadock_core::error::{CalibrationError, CalibrationProblem, ConfigError};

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
];

/// The flag that sets configuration field `field`, if a flag does.
fn flag(field: &str) -> Option<&'static str> {
    FLAGS
        .iter()
        .find(|(f, _)| *f == field)
        .map(|(_, flag)| *flag)
}

/// `error` as one line for stderr, naming the flag where a flag gave the
/// bad value and the file otherwise.
pub fn message(error: &Error) -> String {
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
    fn every_flag_of_the_table_is_a_flag_of_estimate() {
        let cli = super::super::Cli::command();
        let estimate = cli
            .find_subcommand("estimate")
            .expect("an estimate command");
        for (field, flag) in FLAGS {
            let long = flag.trim_start_matches("--");
            assert!(
                estimate.get_arguments().any(|a| a.get_long() == Some(long)),
                "{field} maps to {flag}, which estimate does not take"
            );
        }
    }
}
