//! The sweep's record files: `trials.csv` (the deterministic outcome of each
//! trial), `timings.csv` (its wall-clock side) and `budget.csv` (generations
//! per frame), read back on resume and merge. Rows are appended as trials
//! finish, so a torn last line (an interruption) is dropped on reading; when
//! all are done the files are rewritten in canonical order.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::config::SweepConfig;
use super::plan::{TrialId, trial_specs};
use crate::FPS;
use crate::error::{Error, Result};
use crate::files::{CsvAppender, CsvRow, fields, parse_csv, read_csv, write_csv};

/// The deterministic outcome of one trial (a row of `trials.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "TrialRow", from = "TrialRow")]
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
    ///
    /// ```
    /// use seadock_lab::sweep::{TrialId, TrialRecord};
    /// let id = TrialId { population: 40, selection_rate: 0.6, mutation_rate: 0.1, trial: 0 };
    /// let r = TrialRecord { id, seed: 1, generations_per_frame: 9, frames_to_converge: Some(6), curve: vec![0.7; 6] };
    /// assert_eq!(r.seconds_to_converge(), 0.2);
    /// let never = TrialRecord { frames_to_converge: None, ..r };
    /// assert_eq!(never.seconds_to_converge(), f64::INFINITY);
    /// ```
    pub fn seconds_to_converge(&self) -> f64 {
        self.frames_to_converge
            .map_or(f64::INFINITY, |f| f as f64 / FPS)
    }
}

/// A row of `trials.csv` as written: the record, its trial's fields spelled
/// out, and three columns derived for the reader (whether it converged, in
/// how many simulated seconds, the final fitness), ignored on reading.
#[derive(Serialize, Deserialize)]
struct TrialRow {
    population: usize,
    #[serde(serialize_with = "fields::shortest")]
    selection_rate: f64,
    #[serde(serialize_with = "fields::shortest")]
    mutation_rate: f64,
    trial: u32,
    seed: u64,
    generations_per_frame: u64,
    converged: bool,
    frames_to_converge: Option<u32>,
    #[serde(serialize_with = "fields::opt_fixed6")]
    sim_s_to_converge: Option<f64>,
    #[serde(serialize_with = "fields::fixed6")]
    final_fitness: f64,
    #[serde(with = "fields::series4")]
    curve: Vec<f64>,
}

impl From<TrialRecord> for TrialRow {
    fn from(r: TrialRecord) -> Self {
        let id = r.id;
        TrialRow {
            population: id.population,
            selection_rate: id.selection_rate,
            mutation_rate: id.mutation_rate,
            trial: id.trial,
            seed: r.seed,
            generations_per_frame: r.generations_per_frame,
            converged: r.frames_to_converge.is_some(),
            frames_to_converge: r.frames_to_converge,
            sim_s_to_converge: r.frames_to_converge.map(|f| f as f64 / FPS),
            final_fitness: r.curve.last().copied().unwrap_or(f64::NAN),
            curve: r.curve,
        }
    }
}

impl From<TrialRow> for TrialRecord {
    fn from(r: TrialRow) -> Self {
        TrialRecord {
            id: TrialId {
                population: r.population,
                selection_rate: r.selection_rate,
                mutation_rate: r.mutation_rate,
                trial: r.trial,
            },
            seed: r.seed,
            generations_per_frame: r.generations_per_frame,
            frames_to_converge: r.frames_to_converge,
            curve: r.curve,
        }
    }
}

/// The wall-clock side of one trial (a row of `timings.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "TimingRow", from = "TimingRow")]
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

/// A row of `timings.csv` as written, times to the microsecond.
#[derive(Serialize, Deserialize)]
struct TimingRow {
    population: usize,
    #[serde(serialize_with = "fields::shortest")]
    selection_rate: f64,
    #[serde(serialize_with = "fields::shortest")]
    mutation_rate: f64,
    trial: u32,
    #[serde(serialize_with = "fields::opt_fixed3")]
    wall_ms_to_converge: Option<f64>,
    #[serde(serialize_with = "fields::fixed3")]
    wall_ms_total: f64,
    evaluations: u64,
}

impl From<TimingRecord> for TimingRow {
    fn from(t: TimingRecord) -> Self {
        TimingRow {
            population: t.id.population,
            selection_rate: t.id.selection_rate,
            mutation_rate: t.id.mutation_rate,
            trial: t.id.trial,
            wall_ms_to_converge: t.wall_ms_to_converge,
            wall_ms_total: t.wall_ms_total,
            evaluations: t.evaluations,
        }
    }
}

impl From<TimingRow> for TimingRecord {
    fn from(t: TimingRow) -> Self {
        TimingRecord {
            id: TrialId {
                population: t.population,
                selection_rate: t.selection_rate,
                mutation_rate: t.mutation_rate,
                trial: t.trial,
            },
            wall_ms_to_converge: t.wall_ms_to_converge,
            wall_ms_total: t.wall_ms_total,
            evaluations: t.evaluations,
        }
    }
}

impl CsvRow for TrialRecord {
    const HEADER: &'static [&'static str] = &[
        "population",
        "selection_rate",
        "mutation_rate",
        "trial",
        "seed",
        "generations_per_frame",
        "converged",
        "frames_to_converge",
        "sim_s_to_converge",
        "final_fitness",
        "curve",
    ];
}

impl CsvRow for TimingRecord {
    const HEADER: &'static [&'static str] = &[
        "population",
        "selection_rate",
        "mutation_rate",
        "trial",
        "wall_ms_to_converge",
        "wall_ms_total",
        "evaluations",
    ];
}

/// A per-trial record kept in a file of the sweep directory.
pub(crate) trait Record: CsvRow + DeserializeOwned + Clone {
    /// The file's name in the sweep directory.
    const FILE: &'static str;
    /// The trial the record is about.
    fn id(&self) -> TrialId;
}

impl Record for TrialRecord {
    const FILE: &'static str = "trials.csv";
    fn id(&self) -> TrialId {
        self.id
    }
}

impl Record for TimingRecord {
    const FILE: &'static str = "timings.csv";
    fn id(&self) -> TrialId {
        self.id
    }
}

/// Writes `records` as the file of their kind in `dir`, replacing it.
pub(crate) fn write_records<T: Record>(dir: &Path, records: &[T]) -> Result<()> {
    write_csv(&dir.join(T::FILE), records)
}

/// Reads the complete records of the file of their kind in `dir` (none when
/// it does not exist), dropping a torn last line.
pub(crate) fn read_records<T: Record>(dir: &Path) -> Result<Vec<T>> {
    let path = dir.join(T::FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_csv(&path, true)
}

/// Reads the records of a finished sweep or shard: every line whole (a torn
/// last line means the run was interrupted, and is an error here).
pub(crate) fn read_finished_records<T: Record>(dir: &Path) -> Result<Vec<T>> {
    let path = dir.join(T::FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    parse_records(&path, &bytes, true)
}

/// The records of one file's bytes: as `--resume` reads them (`finished =
/// false`: a torn last line, left by an interruption, is dropped) or as
/// `merge` does (`finished = true`: a torn last line is an error).
fn parse_records<T: Record>(path: &Path, bytes: &[u8], finished: bool) -> Result<Vec<T>> {
    if finished && !bytes.is_empty() && !bytes.ends_with(b"\n") {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: Some(bytes.iter().filter(|&&b| b == b'\n').count() as u64 + 1),
            message: "the last line is cut short: the run was interrupted; resume it first".into(),
        });
    }
    parse_csv(path, bytes, !finished)
}

/// The rows of a `trials.csv` already read (`path` names it in errors), as
/// `sweep --resume` (`finished = false`) or `sweep merge` (`true`) reads
/// them: see [`read_sweep_records`].
pub fn parse_trials(path: &Path, bytes: &[u8], finished: bool) -> Result<Vec<TrialRecord>> {
    parse_records(path, bytes, finished)
}

/// The rows of a `timings.csv` already read, as [`parse_trials`] reads
/// `trials.csv`.
pub fn parse_timings(path: &Path, bytes: &[u8], finished: bool) -> Result<Vec<TimingRecord>> {
    parse_records(path, bytes, finished)
}

/// The trial and timing records of the sweep directory `dir`, read as
/// `sweep --resume` reads them (`finished = false`: a torn last line, left
/// by an interruption, is dropped) or as `sweep merge` does (`finished =
/// true`: every line must be whole). A file not there holds no record.
pub fn read_sweep_records(
    dir: &Path,
    finished: bool,
) -> Result<(Vec<TrialRecord>, Vec<TimingRecord>)> {
    if finished {
        Ok((read_finished_records(dir)?, read_finished_records(dir)?))
    } else {
        Ok((read_records(dir)?, read_records(dir)?))
    }
}

/// Keeps the first record of each trial: a row appended twice (a file
/// edited or concatenated by hand) must not count a trial twice.
pub(crate) fn dedup<T: Record>(records: &mut Vec<T>) {
    let mut seen = HashSet::new();
    records.retain(|r| seen.insert(r.id()));
}

/// Sorts `records` into the canonical order of `config`'s trials.
pub(crate) fn sort_canonical<T: Record>(config: &SweepConfig, records: &mut [T]) {
    let order: HashMap<TrialId, usize> = trial_specs(config)
        .iter()
        .map(|s| (s.id, s.index))
        .collect();
    records.sort_by_key(|r| order.get(&r.id()).copied().unwrap_or(usize::MAX));
}

/// Appends the records of one kind to their file in a sweep directory as
/// trials finish.
pub(crate) struct Appender(CsvAppender);

impl Appender {
    /// Opens the file of kind `T` in `dir`, which must exist, for appending.
    pub(crate) fn open<T: Record>(dir: &Path) -> Result<Self> {
        CsvAppender::open(&dir.join(T::FILE)).map(Appender)
    }

    /// Appends one record and flushes it.
    pub(crate) fn append<T: Record>(&mut self, record: &T) -> Result<()> {
        self.0.append(record)
    }
}

/// Generations per frame for each population, as `budget.csv` holds them.
pub type BudgetTable = BTreeMap<usize, u64>;

/// A row of `budget.csv`: a frame always gets a generation.
#[derive(Serialize, Deserialize)]
struct BudgetRow {
    population: usize,
    generations_per_frame: NonZeroU64,
}

impl CsvRow for BudgetRow {
    const HEADER: &'static [&'static str] = &["population", "generations_per_frame"];
}

/// The `budget.csv` of a sweep directory.
pub(crate) fn budget_path(dir: &Path) -> PathBuf {
    dir.join("budget.csv")
}

/// Writes `budget` as the `budget.csv` of `dir`.
pub(crate) fn write_budget(dir: &Path, budget: &BudgetTable) -> Result<()> {
    let rows: Vec<BudgetRow> = budget
        .iter()
        .filter_map(|(&population, &g)| {
            Some(BudgetRow {
                population,
                generations_per_frame: NonZeroU64::new(g)?,
            })
        })
        .collect();
    write_csv(&budget_path(dir), &rows)
}

/// Reads a `budget.csv` (to share a native budget between shards): the
/// header `population,generations_per_frame`, then a row per population with
/// at least one generation.
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("budget.csv");
/// std::fs::write(&path, "population,generations_per_frame\n10,37\n40,9\n")?;
/// let budget = seadock_lab::sweep::read_budget(&path)?;
/// assert_eq!(budget[&40], 9);
/// std::fs::write(&path, "population,generations_per_frame\n10,0\n")?;
/// let e = seadock_lab::sweep::read_budget(&path).unwrap_err().to_string();
/// assert!(e.contains("budget.csv: line 2: "), "{e}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_budget(path: &Path) -> Result<BudgetTable> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_budget(path, &bytes)
}

/// [`read_budget`] on the file's bytes already read; `path` names it in
/// errors.
pub fn parse_budget(path: &Path, bytes: &[u8]) -> Result<BudgetTable> {
    let rows: Vec<BudgetRow> = parse_csv(path, bytes, false)?;
    Ok(rows
        .into_iter()
        .map(|r| (r.population, r.generations_per_frame.get()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::tests::assert_header;

    fn record() -> TrialRecord {
        TrialRecord {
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
        }
    }

    #[test]
    fn records_round_trip_through_their_files() {
        let dir = tempfile::tempdir().unwrap();
        let r = record();
        let never = TrialRecord {
            frames_to_converge: None,
            id: TrialId { trial: 8, ..r.id },
            ..r.clone()
        };
        assert_header(&r);
        write_records(dir.path(), &[r.clone(), never.clone()]).unwrap();
        let text = std::fs::read_to_string(dir.path().join("trials.csv")).unwrap();
        assert_eq!(
            text.lines().nth(1),
            Some("40,0.6,0.05,7,123456789,9,true,4,0.133333,0.610000,0.1000;0.3500;0.5000;0.6100")
        );
        assert_eq!(
            text.lines().nth(2),
            Some("40,0.6,0.05,8,123456789,9,false,,,0.610000,0.1000;0.3500;0.5000;0.6100")
        );
        assert_eq!(
            read_records::<TrialRecord>(dir.path()).unwrap(),
            [r.clone(), never]
        );

        let t = TimingRecord {
            id: r.id,
            wall_ms_to_converge: None,
            wall_ms_total: 12.5,
            evaluations: 400,
        };
        assert_header(&t);
        write_records(dir.path(), std::slice::from_ref(&t)).unwrap();
        assert_eq!(read_records::<TimingRecord>(dir.path()).unwrap(), [t]);
    }

    #[test]
    fn budgets_round_trip_and_name_a_bad_line() {
        let dir = tempfile::tempdir().unwrap();
        let budget: BudgetTable = [(10, 37), (40, 9)].into();
        assert_header(&BudgetRow {
            population: 10,
            generations_per_frame: NonZeroU64::MIN,
        });
        write_budget(dir.path(), &budget).unwrap();
        let path = budget_path(dir.path());
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "population,generations_per_frame\n10,37\n40,9\n"
        );
        assert_eq!(read_budget(&path).unwrap(), budget);
        std::fs::write(&path, "population,generations_per_frame\n10,37\n40,nine\n").unwrap();
        let e = read_budget(&path).unwrap_err().to_string();
        assert!(e.contains("budget.csv: line 3: "), "{e}");
    }
}
