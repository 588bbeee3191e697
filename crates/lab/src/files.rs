//! The experiments' file helpers: whole-file reads and atomic writes, and
//! CSV tables through the `csv` crate (rows as serde types, headers checked
//! on reading, a torn last line dropped), with errors that name the file.

use std::fs::File;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Error, Result};

/// Reads a whole text file.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` through a temporary file beside it, so that an
/// interruption leaves either the old file or the new one, never half of one.
pub(crate) fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The type of a row of one of the experiments' CSV files: its serde
/// fields, in order, are the file's columns, which `HEADER` names (so that a
/// file with no row still has its header).
pub(crate) trait CsvRow: Serialize {
    /// The column names.
    const HEADER: &'static [&'static str];
}

/// A CSV error on `path` as one line: where in the file, and what.
fn csv_error(path: &Path, e: csv::Error) -> Error {
    let line = e.position().map(csv::Position::line);
    let message = match e.kind() {
        // The kind and the message of the system's error, as csv keeps it.
        csv::ErrorKind::Io(io) => {
            return Error::io(path, std::io::Error::new(io.kind(), io.to_string()));
        }
        csv::ErrorKind::Deserialize { err, .. } => err.to_string(),
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields where the header has {expected_len}"),
        _ => e.to_string(),
    };
    Error::Csv {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// Writes `rows` under their header as the CSV file `path`, replacing it
/// atomically.
pub(crate) fn write_csv<T: CsvRow>(path: &Path, rows: &[T]) -> Result<()> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    writer
        .write_record(T::HEADER)
        .map_err(|e| csv_error(path, e))?;
    for row in rows {
        writer.serialize(row).map_err(|e| csv_error(path, e))?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| Error::io(path, e.into_error()))?;
    write_atomic(path, bytes)
}

/// Reads the rows of the CSV file `path`, whose header must be `T`'s.
/// Fields are trimmed and blank lines skipped. With `drop_torn`, a last line
/// without its newline, torn by an interruption while it was appended, is
/// dropped.
pub(crate) fn read_csv<T: CsvRow + DeserializeOwned>(
    path: &Path,
    drop_torn: bool,
) -> Result<Vec<T>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_csv(path, &bytes, drop_torn)
}

/// [`read_csv`] on the file's bytes already read; `path` names it in errors.
pub(crate) fn parse_csv<T: CsvRow + DeserializeOwned>(
    path: &Path,
    bytes: &[u8],
    drop_torn: bool,
) -> Result<Vec<T>> {
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(end) if drop_torn => &bytes[..=end],
        None if drop_torn => &[],
        _ => bytes,
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(complete);
    let header = reader.headers().map_err(|e| csv_error(path, e))?;
    if header.is_empty() {
        return Ok(Vec::new());
    }
    if header.iter().ne(T::HEADER.iter().copied()) {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: Some(1),
            message: format!("expected the header {}", T::HEADER.join(",")),
        });
    }
    reader
        .deserialize()
        .map(|row| row.map_err(|e| csv_error(path, e)))
        .collect()
}

/// Appends rows to an existing CSV file one at a time, flushing each, so that
/// an interruption loses at most the row being written.
pub(crate) struct CsvAppender {
    path: PathBuf,
    writer: csv::Writer<File>,
}

impl CsvAppender {
    /// Opens `path`, which must exist (with its header), for appending.
    pub(crate) fn open(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        Ok(CsvAppender {
            path: path.to_path_buf(),
            writer,
        })
    }

    /// Appends one row and flushes it to the file.
    pub(crate) fn append<T: CsvRow>(&mut self, row: &T) -> Result<()> {
        self.writer
            .serialize(row)
            .map_err(|e| csv_error(&self.path, e))?;
        self.writer.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// serde `serialize_with` helpers that format numbers as the experiments'
/// files always have: as Rust prints them, or to a fixed number of decimals.
pub(crate) mod fields {
    use serde::{Deserialize, Deserializer, Serializer};

    /// As Rust prints it (`0.2`, `1`, `inf`); the csv crate alone would
    /// write `1.0`.
    pub(crate) fn shortest<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }

    /// [`shortest`], or an empty field.
    pub(crate) fn opt_shortest<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => shortest(v, s),
            None => s.serialize_none(),
        }
    }

    fn fixed<S: Serializer>(v: &f64, decimals: usize, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{v:.decimals$}"))
    }

    fn opt_fixed<S: Serializer>(v: &Option<f64>, decimals: usize, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => fixed(v, decimals, s),
            None => s.serialize_none(),
        }
    }

    /// Three decimals.
    pub(crate) fn fixed3<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        fixed(v, 3, s)
    }

    /// Six decimals.
    pub(crate) fn fixed6<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        fixed(v, 6, s)
    }

    /// Three decimals, or an empty field.
    pub(crate) fn opt_fixed3<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        opt_fixed(v, 3, s)
    }

    /// Four decimals, or an empty field.
    pub(crate) fn opt_fixed4<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        opt_fixed(v, 4, s)
    }

    /// Six decimals, or an empty field.
    pub(crate) fn opt_fixed6<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        opt_fixed(v, 6, s)
    }

    /// A series of values in one field, `;`-separated, four decimals each.
    pub(crate) mod series4 {
        use super::*;

        /// Writes the series.
        pub(crate) fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
            let text: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
            s.serialize_str(&text.join(";"))
        }

        /// Reads it back (an empty field is an empty series).
        pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
            let text = String::deserialize(d)?;
            if text.is_empty() {
                return Ok(Vec::new());
            }
            text.split(';')
                .map(|x| x.parse().map_err(serde::de::Error::custom))
                .collect()
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Checks that `T::HEADER` names `T`'s serde fields, in order.
    pub(crate) fn assert_header<T: CsvRow>(sample: &T) {
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.serialize(sample).unwrap();
        let text = String::from_utf8(writer.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next(), Some(T::HEADER.join(",").as_str()));
    }

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Pair {
        #[serde(serialize_with = "fields::shortest")]
        a: f64,
        #[serde(with = "fields::series4")]
        b: Vec<f64>,
    }

    impl CsvRow for Pair {
        const HEADER: &'static [&'static str] = &["a", "b"];
    }

    #[test]
    fn tables_round_trip_and_a_torn_line_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let rows = [
            Pair {
                a: 1.0,
                b: vec![0.5, 0.25],
            },
            Pair { a: 0.2, b: vec![] },
        ];
        assert_header(&rows[0]);
        write_csv(&path, &rows).unwrap();
        assert_eq!(read_text(&path).unwrap(), "a,b\n1,0.5000;0.2500\n0.2,\n");
        let mut appender = CsvAppender::open(&path).unwrap();
        appender
            .append(&Pair {
                a: 3.0,
                b: vec![1.0],
            })
            .unwrap();
        std::fs::write(&path, read_text(&path).unwrap() + "4,0.12").unwrap();
        let back: Vec<Pair> = read_csv(&path, true).unwrap();
        assert_eq!(back.len(), 3, "the torn fourth row is dropped");
        assert_eq!(back[..2], rows);
        assert_eq!(back[2].b, [1.0]);
        // Read whole, the torn row is a row like any other.
        assert_eq!(read_csv::<Pair>(&path, false).unwrap().len(), 4);
    }

    #[test]
    fn malformed_tables_are_refused_by_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        std::fs::write(&path, "a,b\n1,0.5\nx,0.5\n").unwrap();
        let e = read_csv::<Pair>(&path, true).unwrap_err().to_string();
        assert!(e.contains("bad.csv: line 3: "), "{e}");
        std::fs::write(&path, "a,c\n1,0.5\n").unwrap();
        let e = read_csv::<Pair>(&path, true).unwrap_err().to_string();
        assert!(
            e.contains("bad.csv: line 1: expected the header a,b"),
            "{e}"
        );
        std::fs::write(&path, "a,b\n1,0.5,7\n").unwrap();
        let e = read_csv::<Pair>(&path, true).unwrap_err().to_string();
        assert!(e.contains("line 2: 3 fields where the header has 2"), "{e}");
    }
}
