//! The little YAML reading that OpenCV and ROS calibration files need.
//!
//! OpenCV's `FileStorage` starts its files with `%YAML:1.0`, which YAML 1.1 and
//! 1.2 parsers reject as a malformed directive; it is commented out here before
//! parsing (keeping line numbers). Its `!!opencv-matrix` tag on a mapping is
//! accepted and ignored by the parser, leaving the `rows`, `cols`, `data` keys.

use std::path::Path;

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::{CalibrationError, CalibrationProblem};

type Result<T> = std::result::Result<T, CalibrationError>;

/// `key` of the file at `path` is malformed: `what` says how.
pub(super) fn invalid(path: &Path, key: &str, what: impl Into<String>) -> CalibrationError {
    CalibrationError::key(path, key, CalibrationProblem::Invalid(what.into()))
}

/// Parses the first document of a YAML file into its top-level mapping.
pub(super) fn load(path: &Path, text: &str) -> Result<Yaml> {
    let mut cleaned = String::with_capacity(text.len() + 2);
    for (i, line) in text.trim_start_matches('\u{feff}').lines().enumerate() {
        if i == 0 && line.starts_with("%YAML:") {
            cleaned.push('#');
        }
        cleaned.push_str(line);
        cleaned.push('\n');
    }
    let mut docs = YamlLoader::load_from_str(&cleaned).map_err(|e| {
        CalibrationError::file(
            path,
            CalibrationProblem::Syntax(format!("malformed YAML: {e}")),
        )
    })?;
    if docs.is_empty() {
        return Err(CalibrationError::file(
            path,
            CalibrationProblem::Syntax("no content (empty, or comments only)".into()),
        ));
    }
    let doc = docs.swap_remove(0);
    if doc.as_hash().is_none() {
        return Err(CalibrationError::file(
            path,
            CalibrationProblem::Syntax("expected a mapping of keys at the top level".into()),
        ));
    }
    Ok(doc)
}

/// Whether any of `keys` is present at the top level.
pub(super) fn has_any(doc: &Yaml, keys: &[&str]) -> bool {
    keys.iter().any(|k| !doc[*k].is_badvalue())
}

/// The first of `keys` present at the top level, with the key's name.
pub(super) fn first<'a>(doc: &'a Yaml, keys: &[&'static str]) -> Option<(&'static str, &'a Yaml)> {
    keys.iter()
        .find(|k| !doc[**k].is_badvalue())
        .map(|k| (*k, &doc[*k]))
}

/// A finite number, from an integer or real scalar.
pub(super) fn number(path: &Path, key: &str, node: &Yaml) -> Result<f64> {
    let value = match node {
        Yaml::Integer(i) => Some(*i as f64),
        Yaml::Real(_) => node.as_f64(),
        Yaml::String(s) => s.trim().parse::<f64>().ok(),
        _ => None,
    };
    match value {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(invalid(path, key, "not a finite number")),
        None => Err(invalid(path, key, "expected a number")),
    }
}

/// A positive integer (an image dimension).
pub(super) fn dimension(path: &Path, key: &str, node: &Yaml) -> Result<u32> {
    match node.as_i64() {
        Some(v) if v > 0 && v <= u32::MAX as i64 => Ok(v as u32),
        _ => Err(invalid(path, key, "expected a positive integer")),
    }
}

/// A matrix as `(rows, cols, row-major data)`: a mapping with `rows`, `cols`
/// and `data` (OpenCV's `!!opencv-matrix`, ROS's matrices), or a flat or nested
/// sequence of numbers.
pub(super) fn matrix(path: &Path, key: &str, node: &Yaml) -> Result<(usize, usize, Vec<f64>)> {
    let numbers =
        |seq: &[Yaml]| -> Result<Vec<f64>> { seq.iter().map(|v| number(path, key, v)).collect() };
    if node.as_hash().is_some() {
        let rows = dimension(path, &format!("{key}.rows"), &node["rows"])? as usize;
        let cols = dimension(path, &format!("{key}.cols"), &node["cols"])? as usize;
        let data = node["data"].as_vec().ok_or_else(|| {
            invalid(
                path,
                &format!("{key}.data"),
                "expected a sequence of numbers",
            )
        })?;
        let data = numbers(data)?;
        if data.len() != rows * cols {
            return Err(invalid(
                path,
                key,
                format!("{rows}x{cols} matrix has {} numbers in data", data.len()),
            ));
        }
        return Ok((rows, cols, data));
    }
    let seq = node
        .as_vec()
        .ok_or_else(|| invalid(path, key, "expected a matrix"))?;
    if seq.iter().all(|row| row.as_vec().is_some()) && !seq.is_empty() {
        let rows: Vec<Vec<f64>> = seq
            .iter()
            .map(|r| numbers(r.as_vec().unwrap_or(&Vec::new())))
            .collect::<Result<_>>()?;
        let cols = rows[0].len();
        if rows.iter().any(|r| r.len() != cols) {
            return Err(invalid(path, key, "rows of different lengths"));
        }
        return Ok((rows.len(), cols, rows.concat()));
    }
    let data = numbers(seq)?;
    Ok((1, data.len(), data))
}

/// A 3×3 matrix, row by row.
pub(super) fn matrix3(path: &Path, key: &str, node: &Yaml) -> Result<[[f64; 3]; 3]> {
    let (rows, cols, d) = matrix(path, key, node)?;
    if rows * cols != 9 || (rows != 3 && rows != 1) {
        return Err(invalid(
            path,
            key,
            format!("expected a 3x3 matrix, got {rows}x{cols}"),
        ));
    }
    Ok([[d[0], d[1], d[2]], [d[3], d[4], d[5]], [d[6], d[7], d[8]]])
}

/// A vector of numbers (any of 1×n, n×1 or a flat sequence).
pub(super) fn vector(path: &Path, key: &str, node: &Yaml) -> Result<Vec<f64>> {
    let (rows, cols, d) = matrix(path, key, node)?;
    if rows != 1 && cols != 1 {
        return Err(invalid(
            path,
            key,
            format!("expected a vector, got a {rows}x{cols} matrix"),
        ));
    }
    Ok(d)
}
