//! Monte Carlo docking campaigns: each run draws its start pose, waves,
//! current, turbidity and the pilot's bias from the campaign's seed and its
//! own index (so that any subset of runs, in any order, on any machine, is
//! the same runs), runs in parallel with rayon, and is appended to
//! `runs.csv` as it finishes. A campaign resumes where it stopped and is
//! shardable like the sweep (`--shard K/N` runs the indices `i` with
//! `i mod N = K − 1`, [`Shard`]); `summary.json` tallies what `runs.csv`
//! holds.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use seadock_core::error::ConfigError;
use seadock_core::stats::quantile;
use seadock_lab::sweep::Shard;
use seadock_sim::WaterConfig;
use seadock_sim::water::jerlov::JerlovType;

use crate::error::{DockError, Result};
use crate::sim::{DockConfig, StartPose, run_config};
use crate::telemetry::Discard;

/// The ranges a campaign draws each run's conditions from (uniformly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ranges {
    /// Start distance from the marker, mm.
    pub distance_mm: [f64; 2],
    /// Start offset across the docking line, mm.
    pub lateral_mm: [f64; 2],
    /// Start depth offset from the marker's, mm.
    pub depth_mm: [f64; 2],
    /// How far the start heading points away from the marker, degrees
    /// (either side): beyond the cameras' ±28° half field of view, the
    /// marker is out of sight.
    pub heading_away_deg: [f64; 2],
    /// Wave height, mm.
    pub wave_height_mm: [f64; 2],
    /// Wave period, s.
    pub wave_period_s: [f64; 2],
    /// Current speed, mm/s (its direction is drawn over the full circle).
    pub current_mm_s: [f64; 2],
    /// Turbidity, FTU (on Jerlov coastal 1C water).
    pub ftu: [f64; 2],
    /// The pilot's aim off the docking line: |y|, |z| up to these, mm.
    pub pilot_bias_mm: [f64; 2],
    /// The pilot's aim off in yaw, up to this, degrees.
    pub pilot_bias_deg: f64,
}

impl Default for Ranges {
    /// Around the paper's sea (section 6.1.2): 10 FTU ± 5, waves up to 10 cm,
    /// a current up to 8 cm/s, starts 1.2–2 m out with the marker unseen.
    fn default() -> Self {
        Ranges {
            distance_mm: [1200.0, 2000.0],
            lateral_mm: [-500.0, 500.0],
            depth_mm: [-150.0, 150.0],
            heading_away_deg: [35.0, 60.0],
            wave_height_mm: [20.0, 100.0],
            wave_period_s: [2.0, 3.5],
            current_mm_s: [0.0, 80.0],
            ftu: [5.0, 15.0],
            pilot_bias_mm: [80.0, 60.0],
            pilot_bias_deg: 8.0,
        }
    }
}

/// A campaign's settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignConfig {
    /// Seeds every run's conditions and its own seed.
    pub seed: u64,
    /// Runs in the campaign (all shards together).
    pub runs: usize,
    /// What each run draws from.
    pub ranges: Ranges,
    /// Everything else of a run (sensor, estimator, gains, strategy).
    pub base: DockConfig,
}

impl CampaignConfig {
    /// Checks the settings, naming the field at fault.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        if self.runs == 0 {
            return Err(ConfigError::new("runs", "must be at least 1"));
        }
        self.base.validate()
    }

    /// The configuration of run `index`: drawn from the campaign's seed and
    /// the index alone.
    pub fn run(&self, index: usize) -> DockConfig {
        let mut rng = Pcg64Mcg::seed_from_u64(
            self.seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index as u64),
        );
        let r = &self.ranges;
        let mut u = |[a, b]: [f64; 2]| a + (b - a) * rng.random::<f64>();
        let distance = u(r.distance_mm);
        let lateral = u(r.lateral_mm);
        let depth = u(r.depth_mm);
        let away = u(r.heading_away_deg);
        let side = if u([0.0, 1.0]) < 0.5 { -1.0 } else { 1.0 };
        let bearing = (-lateral).atan2(distance).to_degrees();
        let mut c = self.base.clone();
        c.seed = self
            .seed
            .wrapping_mul(0x2545_F491_4F6C_DD1D)
            .wrapping_add(index as u64 + 1);
        c.scenario.start = StartPose {
            distance_mm: distance,
            lateral_mm: lateral,
            depth_mm: depth,
            heading_deg: bearing + side * away,
        };
        let w = &mut c.scenario.sea.waves;
        w.height_mm = u(r.wave_height_mm);
        w.period_s = u(r.wave_period_s);
        w.direction_deg = u([0.0, 360.0]);
        w.phase_rad = u([0.0, std::f64::consts::TAU]);
        let cur = &mut c.scenario.sea.current;
        cur.speed_mm_s = u(r.current_mm_s);
        cur.direction_deg = u([0.0, 360.0]);
        c.scenario.water = WaterConfig::Turbid {
            ftu: u(r.ftu) as f32,
            base: JerlovType::C1,
        };
        let [by, bz] = r.pilot_bias_mm;
        c.scenario.pilot_bias = [
            u([-by, by]),
            u([-bz, bz]),
            u([-r.pilot_bias_deg, r.pilot_bias_deg]),
        ];
        c
    }
}

/// One run's row of `runs.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// The run's index in the campaign.
    pub run: usize,
    /// Its own seed (GA, sensor noise).
    pub seed: u64,
    /// Whether the rod entered the hole.
    pub docked: bool,
    /// `timeout`, `collision`, `lost`, or empty.
    pub failure: String,
    /// The last stage reached.
    pub stage: String,
    /// Time to dock (or to the end), s.
    pub time_s: f64,
    /// Rod-to-hole axis distance at the face, mm (empty: never reached it).
    pub insertion_error_mm: Option<f64>,
    /// Losses of the marker survived.
    pub reacquisitions: u32,
    /// Start distance, mm.
    pub start_distance_mm: f64,
    /// Start lateral offset, mm.
    pub start_lateral_mm: f64,
    /// Start heading, degrees from north.
    pub start_heading_deg: f64,
    /// Wave height, mm.
    pub wave_height_mm: f64,
    /// Wave period, s.
    pub wave_period_s: f64,
    /// Wave direction, degrees.
    pub wave_direction_deg: f64,
    /// Current, mm/s.
    pub current_mm_s: f64,
    /// Current direction, degrees.
    pub current_direction_deg: f64,
    /// Turbidity, FTU.
    pub ftu: f64,
}

/// What a campaign directory holds, tallied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSummary {
    /// Runs in `runs.csv`.
    pub runs: usize,
    /// Of which docked.
    pub docked: usize,
    /// docked / runs.
    pub success_rate: f64,
    /// Runs the campaign plans (all shards).
    pub planned_runs: usize,
    /// Median time to dock of the docked runs, s.
    pub median_time_to_dock_s: Option<f64>,
    /// 90th percentile of the time to dock, s.
    pub p90_time_to_dock_s: Option<f64>,
    /// Median insertion error of the docked runs, mm.
    pub median_insertion_error_mm: Option<f64>,
    /// Worst insertion error of the docked runs, mm.
    pub max_insertion_error_mm: Option<f64>,
    /// Failures by cause.
    pub failures: BTreeMap<String, usize>,
    /// The failed runs' indices.
    pub failed_runs: Vec<usize>,
}

impl CampaignSummary {
    /// The tally of `rows`.
    pub fn of(rows: &[RunRow], planned_runs: usize) -> Self {
        let docked: Vec<&RunRow> = rows.iter().filter(|r| r.docked).collect();
        let times: Vec<f64> = docked.iter().map(|r| r.time_s).collect();
        let errors: Vec<f64> = docked.iter().filter_map(|r| r.insertion_error_mm).collect();
        let mut failures = BTreeMap::new();
        for r in rows.iter().filter(|r| !r.docked) {
            *failures.entry(r.failure.clone()).or_insert(0) += 1;
        }
        CampaignSummary {
            runs: rows.len(),
            docked: docked.len(),
            success_rate: if rows.is_empty() {
                0.0
            } else {
                docked.len() as f64 / rows.len() as f64
            },
            planned_runs,
            median_time_to_dock_s: quantile(&times, 0.5),
            p90_time_to_dock_s: quantile(&times, 0.9),
            median_insertion_error_mm: quantile(&errors, 0.5),
            max_insertion_error_mm: errors.iter().copied().reduce(f64::max),
            failures,
            failed_runs: rows.iter().filter(|r| !r.docked).map(|r| r.run).collect(),
        }
    }
}

/// The settings file that a resumed campaign must match.
const SETTINGS: &str = "campaign.json";
/// The runs, one row each, appended as they finish.
const RUNS: &str = "runs.csv";

fn csv_error(path: &Path, e: impl std::fmt::Display) -> DockError {
    DockError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Reads `runs.csv`; a last line torn by an interruption (no newline) is
/// dropped, and the file is cut back to the rows that parse.
pub fn read_runs(path: &Path) -> Result<Vec<RunRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| DockError::io(path, e))?;
    let complete = match text.rfind('\n') {
        Some(end) => &text[..=end],
        None => "",
    };
    let mut reader = csv::Reader::from_reader(complete.as_bytes());
    let rows = reader
        .deserialize()
        .collect::<std::result::Result<Vec<RunRow>, _>>()
        .map_err(|e| csv_error(path, e))?;
    if complete.len() != text.len() {
        std::fs::write(path, complete).map_err(|e| DockError::io(path, e))?;
    }
    Ok(rows)
}

/// A campaign in a directory.
pub struct Campaign {
    config: CampaignConfig,
    dir: PathBuf,
    done: Vec<RunRow>,
}

impl Campaign {
    /// Opens the campaign in `dir`: a new one (creating the directory and
    /// `runs.csv`), or the one there, whose settings must be these.
    pub fn open(config: CampaignConfig, dir: &Path) -> Result<Self> {
        config.validate()?;
        std::fs::create_dir_all(dir).map_err(|e| DockError::io(dir, e))?;
        let settings_path = dir.join(SETTINGS);
        let settings = serde_json::to_string_pretty(&config)
            .map_err(|e| DockError::io(&settings_path, e.into()))?;
        let runs_path = dir.join(RUNS);
        let done = if settings_path.exists() {
            let old = std::fs::read_to_string(&settings_path)
                .map_err(|e| DockError::io(&settings_path, e))?;
            let same = serde_json::from_str::<serde_json::Value>(&old).ok()
                == serde_json::from_str::<serde_json::Value>(&settings).ok();
            if !same {
                return Err(DockError::SettingsDiffer {
                    path: settings_path,
                });
            }
            if runs_path.exists() {
                read_runs(&runs_path)?
            } else {
                Vec::new()
            }
        } else {
            std::fs::write(&settings_path, settings)
                .map_err(|e| DockError::io(&settings_path, e))?;
            Vec::new()
        };
        if !runs_path.exists() {
            let mut w = csv::Writer::from_path(&runs_path).map_err(|e| csv_error(&runs_path, e))?;
            w.write_record(RUN_HEADER)
                .map_err(|e| csv_error(&runs_path, e))?;
            w.flush().map_err(|e| DockError::io(&runs_path, e))?;
        }
        Ok(Campaign {
            config,
            dir: dir.to_path_buf(),
            done,
        })
    }

    /// The runs of `shard` (all without one) not yet in `runs.csv`.
    pub fn pending(&self, shard: Option<Shard>) -> Vec<usize> {
        (0..self.config.runs)
            .filter(|&i| shard.is_none_or(|s| s.contains(i)))
            .filter(|i| !self.done.iter().any(|r| r.run == *i))
            .collect()
    }

    /// Runs the pending runs of `shard` in parallel, appending each row as
    /// it finishes and calling `progress` after each; then writes and
    /// returns the summary of everything in `runs.csv`.
    pub fn run(
        &mut self,
        shard: Option<Shard>,
        progress: &(dyn Fn(&RunRow) + Sync),
    ) -> Result<CampaignSummary> {
        let runs_path = self.dir.join(RUNS);
        let file = OpenOptions::new()
            .append(true)
            .open(&runs_path)
            .map_err(|e| DockError::io(&runs_path, e))?;
        let writer = Mutex::new(
            csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(file),
        );
        let pending = self.pending(shard);
        let config = &self.config;
        let rows = pending
            .par_iter()
            .map(|&i| {
                let run = config.run(i);
                let outcome = run_config(&run, &mut Discard, &mut |_| {})?;
                let row = row_of(i, &run, &outcome);
                {
                    let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
                    w.serialize(&row).map_err(|e| csv_error(&runs_path, e))?;
                    w.flush().map_err(|e| DockError::io(&runs_path, e))?;
                }
                progress(&row);
                Ok(row)
            })
            .collect::<Result<Vec<RunRow>>>()?;
        self.done.extend(rows);
        self.done.sort_by_key(|r| r.run);
        let summary = CampaignSummary::of(&self.done, self.config.runs);
        let path = self.dir.join("summary.json");
        let text =
            serde_json::to_string_pretty(&summary).map_err(|e| DockError::io(&path, e.into()))?;
        let mut f = File::create(&path).map_err(|e| DockError::io(&path, e))?;
        writeln!(f, "{text}").map_err(|e| DockError::io(&path, e))?;
        Ok(summary)
    }

    /// The rows in `runs.csv`, by run.
    pub fn rows(&self) -> &[RunRow] {
        &self.done
    }
}

/// `runs.csv`'s columns: [`RunRow`]'s fields in order.
const RUN_HEADER: [&str; 17] = [
    "run",
    "seed",
    "docked",
    "failure",
    "stage",
    "time_s",
    "insertion_error_mm",
    "reacquisitions",
    "start_distance_mm",
    "start_lateral_mm",
    "start_heading_deg",
    "wave_height_mm",
    "wave_period_s",
    "wave_direction_deg",
    "current_mm_s",
    "current_direction_deg",
    "ftu",
];

fn row_of(index: usize, run: &DockConfig, o: &crate::sim::Outcome) -> RunRow {
    let s = &run.scenario;
    let ftu = match s.water {
        WaterConfig::Turbid { ftu, .. } => ftu as f64,
        _ => 0.0,
    };
    RunRow {
        run: index,
        seed: run.seed,
        docked: o.docked,
        failure: o.failure.map_or(String::new(), |f| f.name().to_string()),
        stage: o.stage.name().to_string(),
        time_s: o.time_s,
        insertion_error_mm: o.insertion_error_mm,
        reacquisitions: o.reacquisitions,
        start_distance_mm: s.start.distance_mm,
        start_lateral_mm: s.start.lateral_mm,
        start_heading_deg: s.start.heading_deg,
        wave_height_mm: s.sea.waves.height_mm,
        wave_period_s: s.sea.waves.period_s,
        wave_direction_deg: s.sea.waves.direction_deg,
        current_mm_s: s.sea.current.speed_mm_s,
        current_direction_deg: s.sea.current.direction_deg,
        ftu,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SensorKind;

    fn oracle_campaign(runs: usize) -> CampaignConfig {
        let base = DockConfig {
            sensor: SensorKind::Oracle {
                sigma_mm: 2.0,
                sigma_deg: 0.3,
            },
            ..DockConfig::default()
        };
        CampaignConfig {
            seed: 5,
            runs,
            ranges: Ranges::default(),
            base,
        }
    }

    #[test]
    fn a_run_depends_on_the_seed_and_its_index_only() {
        let c = oracle_campaign(10);
        assert_eq!(c.run(3), c.run(3));
        assert_ne!(c.run(3).scenario, c.run(4).scenario);
        let start = c.run(7).scenario.start;
        // The marker starts out of view.
        let bearing = (-start.lateral_mm).atan2(start.distance_mm).to_degrees();
        assert!((start.heading_deg - bearing).abs() >= 35.0);
    }

    #[test]
    fn shards_resume_and_tally_every_run_once() {
        let dir = tempfile::tempdir().unwrap();
        let config = oracle_campaign(6);
        let first = Shard { index: 1, count: 2 };
        let mut c = Campaign::open(config.clone(), dir.path()).unwrap();
        assert_eq!(c.pending(Some(first)), [0, 2, 4]);
        let s = c.run(Some(first), &|_| {}).unwrap();
        assert_eq!(s.runs, 3);
        // Resuming: the first shard is done, the rest is pending.
        let mut c = Campaign::open(config.clone(), dir.path()).unwrap();
        assert!(c.pending(Some(first)).is_empty());
        assert_eq!(c.pending(None), [1, 3, 5]);
        let s = c.run(None, &|_| {}).unwrap();
        assert_eq!(s.runs, 6);
        let runs: Vec<usize> = read_runs(&dir.path().join(RUNS))
            .unwrap()
            .iter()
            .map(|r| r.run)
            .collect();
        let mut sorted = runs.clone();
        sorted.sort();
        assert_eq!(sorted, [0, 1, 2, 3, 4, 5]);
        // Other settings are refused.
        let other = CampaignConfig { seed: 6, ..config };
        assert!(matches!(
            Campaign::open(other, dir.path()),
            Err(DockError::SettingsDiffer { .. })
        ));
    }

    #[test]
    fn a_torn_last_row_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = Campaign::open(oracle_campaign(2), dir.path()).unwrap();
        c.run(None, &|_| {}).unwrap();
        let path = dir.path().join(RUNS);
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("2,99,true");
        std::fs::write(&path, &text).unwrap();
        assert_eq!(read_runs(&path).unwrap().len(), 2);
        assert!(std::fs::read_to_string(&path).unwrap().ends_with('\n'));
    }
}
