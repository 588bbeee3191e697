//! The sweep's record files: `trials.csv` (the deterministic outcome of each
//! trial), `timings.csv` (its wall-clock side) and `budget.csv` (generations
//! per frame), read back on resume and merge. Rows are appended as trials
//! finish, so a torn last line (an interruption) is dropped on reading; when
//! all are done the files are rewritten in canonical order.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use super::config::SweepConfig;
use super::plan::{TrialId, trial_specs};
use crate::FPS;
use crate::error::{Error, Result};
use crate::files::{read_text, write_atomic};

/// The deterministic outcome of one trial (a row of `trials.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    /// The trial.
    pub id: TrialId,
    /// The GA's seed.
    pub seed: u64,
    /// Generations per frame.
    pub generations_per_frame: u64,
    /// The first frame (1-based) whose best fitness reached 0.6.
    pub frames_to_converge: Option<u32>,
    /// The best fitness at the end of each frame.
    pub curve: Vec<f64>,
}

impl TrialRecord {
    /// Seconds of video until convergence (a frame every 1/30 s); infinite
    /// when the trial never converged.
    pub fn seconds_to_converge(&self) -> f64 {
        self.frames_to_converge
            .map_or(f64::INFINITY, |f| f as f64 / FPS)
    }
}

/// The wall-clock side of one trial (a row of `timings.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct TimingRecord {
    /// The trial.
    pub id: TrialId,
    /// Compute time until convergence, milliseconds.
    pub wall_ms_to_converge: Option<f64>,
    /// Compute time of the whole trial, milliseconds.
    pub wall_ms_total: f64,
    /// Fitness evaluations in the whole trial.
    pub evaluations: u64,
}

/// A row of one of the record files.
pub(crate) trait Row: Sized {
    /// The file's header line.
    const HEADER: &'static str;
    /// The file's name in the sweep directory.
    const FILE: &'static str;
    /// The trial the row is about.
    fn id(&self) -> TrialId;
    /// The row as a CSV line, without its newline.
    fn to_csv(&self) -> String;
    /// The row of a CSV line, or `None` when it is malformed.
    fn from_csv(line: &str) -> Option<Self>;
}

fn parse_id(f: &[&str]) -> Option<TrialId> {
    Some(TrialId {
        population: f[0].parse().ok()?,
        selection_rate: f[1].parse().ok()?,
        mutation_rate: f[2].parse().ok()?,
        trial: f[3].parse().ok()?,
    })
}

fn id_fields(id: &TrialId) -> String {
    format!(
        "{},{},{},{}",
        id.population, id.selection_rate, id.mutation_rate, id.trial
    )
}

impl Row for TrialRecord {
    const HEADER: &'static str = "population,selection_rate,mutation_rate,trial,seed,generations_per_frame,converged,frames_to_converge,sim_s_to_converge,final_fitness,curve";
    const FILE: &'static str = "trials.csv";

    fn id(&self) -> TrialId {
        self.id
    }

    fn to_csv(&self) -> String {
        let frames = self
            .frames_to_converge
            .map_or(String::new(), |f| f.to_string());
        let seconds = self
            .frames_to_converge
            .map_or(String::new(), |f| format!("{:.6}", f as f64 / FPS));
        let curve: Vec<String> = self.curve.iter().map(|f| format!("{f:.4}")).collect();
        format!(
            "{},{},{},{},{frames},{seconds},{:.6},{}",
            id_fields(&self.id),
            self.seed,
            self.generations_per_frame,
            self.frames_to_converge.is_some(),
            self.curve.last().copied().unwrap_or(f64::NAN),
            curve.join(";")
        )
    }

    fn from_csv(line: &str) -> Option<Self> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 11 {
            return None;
        }
        Some(TrialRecord {
            id: parse_id(&f)?,
            seed: f[4].parse().ok()?,
            generations_per_frame: f[5].parse().ok()?,
            frames_to_converge: if f[7].is_empty() {
                None
            } else {
                Some(f[7].parse().ok()?)
            },
            curve: f[10]
                .split(';')
                .map(|v| v.parse().ok())
                .collect::<Option<Vec<f64>>>()?,
        })
    }
}

impl Row for TimingRecord {
    const HEADER: &'static str = "population,selection_rate,mutation_rate,trial,wall_ms_to_converge,wall_ms_total,evaluations";
    const FILE: &'static str = "timings.csv";

    fn id(&self) -> TrialId {
        self.id
    }

    fn to_csv(&self) -> String {
        let to = self
            .wall_ms_to_converge
            .map_or(String::new(), |m| format!("{m:.3}"));
        format!(
            "{},{to},{:.3},{}",
            id_fields(&self.id),
            self.wall_ms_total,
            self.evaluations
        )
    }

    fn from_csv(line: &str) -> Option<Self> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 7 {
            return None;
        }
        Some(TimingRecord {
            id: parse_id(&f)?,
            wall_ms_to_converge: if f[4].is_empty() {
                None
            } else {
                Some(f[4].parse().ok()?)
            },
            wall_ms_total: f[5].parse().ok()?,
            evaluations: f[6].parse().ok()?,
        })
    }
}

/// Writes `rows` as the file of their kind in `dir`, replacing it.
pub(crate) fn write_rows<T: Row>(dir: &Path, rows: &[T]) -> Result<()> {
    let mut text = String::from(T::HEADER);
    text.push('\n');
    for row in rows {
        text.push_str(&row.to_csv());
        text.push('\n');
    }
    write_atomic(&dir.join(T::FILE), text)
}

/// Reads the complete rows of the file of their kind in `dir` (none when it
/// does not exist): a last line without its newline was torn by an
/// interruption and is dropped.
pub(crate) fn read_rows<T: Row>(dir: &Path) -> Result<Vec<T>> {
    let path = dir.join(T::FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = read_text(&path)?;
    let complete = match text.rfind('\n') {
        Some(end) => &text[..end],
        None => "",
    };
    Ok(complete.lines().skip(1).filter_map(T::from_csv).collect())
}

/// Sorts `rows` into the canonical order of `config`'s trials.
pub(crate) fn sort_canonical<T: Row>(config: &SweepConfig, rows: &mut [T]) {
    let order: HashMap<TrialId, usize> = trial_specs(config)
        .iter()
        .map(|s| (s.id, s.index))
        .collect();
    rows.sort_by_key(|r| order.get(&r.id()).copied().unwrap_or(usize::MAX));
}

/// Appends rows to a record file as trials finish, flushing each, so that an
/// interruption loses at most the row being written.
pub(crate) struct Appender {
    path: PathBuf,
    file: File,
}

impl Appender {
    /// Opens the file of kind `T` in `dir`, which must exist, for appending.
    pub(crate) fn open<T: Row>(dir: &Path) -> Result<Self> {
        let path = dir.join(T::FILE);
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        Ok(Appender { path, file })
    }

    /// Appends one row and flushes it.
    pub(crate) fn append<T: Row>(&mut self, row: &T) -> Result<()> {
        writeln!(self.file, "{}", row.to_csv())
            .and_then(|_| self.file.flush())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// Generations per frame for each population, as `budget.csv` holds them.
pub type BudgetTable = BTreeMap<usize, u64>;

/// The `budget.csv` of a sweep directory.
pub(crate) fn budget_path(dir: &Path) -> PathBuf {
    dir.join("budget.csv")
}

/// Writes `budget` as the `budget.csv` of `dir`.
pub(crate) fn write_budget(dir: &Path, budget: &BudgetTable) -> Result<()> {
    let mut text = String::from("population,generations_per_frame\n");
    for (p, g) in budget {
        let _ = writeln!(text, "{p},{g}");
    }
    write_atomic(&budget_path(dir), text)
}

/// Reads a `budget.csv` (to share a native budget between shards).
pub fn read_budget(path: &Path) -> Result<BudgetTable> {
    let text = read_text(path)?;
    let mut table = BudgetTable::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let parsed = line
            .split_once(',')
            .and_then(|(p, g)| Some((p.trim().parse().ok()?, g.trim().parse().ok()?)));
        let (p, g) = parsed
            .filter(|&(_, g): &(usize, u64)| g >= 1)
            .ok_or_else(|| Error::Csv {
                path: path.to_path_buf(),
                line: Some(i as u64 + 1),
                message: "expected population,generations".into(),
            })?;
        table.insert(p, g);
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_through_csv() {
        let r = TrialRecord {
            id: TrialId {
                population: 40,
                selection_rate: 0.6,
                mutation_rate: 0.05,
                trial: 7,
            },
            seed: 123456789,
            generations_per_frame: 9,
            frames_to_converge: Some(4),
            curve: vec![0.1, 0.35, 0.5, 0.61],
        };
        assert_eq!(TrialRecord::from_csv(&r.to_csv()), Some(r.clone()));
        let never = TrialRecord {
            frames_to_converge: None,
            ..r
        };
        assert_eq!(TrialRecord::from_csv(&never.to_csv()), Some(never));
        assert_eq!(
            TrialRecord::from_csv("40,0.6,0.05,7,1"),
            None,
            "a torn line is dropped"
        );
    }
}
