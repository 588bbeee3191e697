//! Output files of the command line, checked before a run and created only
//! once there is something to put in them: a bad first image, a typo in a
//! flag or an interruption before the first record never truncates a file
//! the user already had.

use std::path::Path;

use seadock_core::report::{FrameRecord, RecordSink, file_sink};

use super::errors::{CliError, Result};

/// Checks, before a run, that `path` (given by `flag`) can take a file with
/// one of the `extensions` (lower case, without the dot): the extension, and
/// a parent that is an existing directory. Nothing is created.
pub fn check_file(flag: &str, path: &Path, extensions: &[&str]) -> Result<()> {
    let refuse = |why: String| CliError::flag(flag, format!("{}: {why}", path.display()));
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        let names: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
        return Err(refuse(format!("give a {} file", names.join(" or "))));
    }
    if path.is_dir() {
        return Err(refuse("is a directory".into()));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(refuse(format!("no such directory {}", parent.display())));
    }
    Ok(())
}

/// The extensions `--out` of `track` takes.
pub const RECORD_EXTENSIONS: &[&str] = &["jsonl", "json", "csv"];

/// A record file opened when its first record is written.
pub struct LazyFileSink<'a> {
    path: &'a Path,
    sink: Option<Box<dyn RecordSink>>,
}

impl<'a> LazyFileSink<'a> {
    /// A sink for `path`, whose name [`check_file`] has checked.
    pub fn new(path: &'a Path) -> Self {
        LazyFileSink { path, sink: None }
    }
}

impl RecordSink for LazyFileSink<'_> {
    fn write(&mut self, record: &FrameRecord) -> seadock_core::Result<()> {
        let sink = match &mut self.sink {
            Some(sink) => sink,
            None => self.sink.insert(file_sink(self.path)?),
        };
        sink.write(record)
    }
}
