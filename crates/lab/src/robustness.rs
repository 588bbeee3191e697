//! Where each estimator breaks down: seeded poses seen through each water
//! (clear, the Jerlov types, turbidity in FTU), in plain scenes and in
//! cluttered ones (distractors, occluders, sensor effects), RM-GA and the
//! blob baseline side by side, with frames without the marker for false
//! detections.
//!
//! Each cell (water × scene × method) is a row of `robustness.csv`, appended
//! and flushed as soon as the cell is done; `robustness.md` and
//! `robustness.png` follow at the end.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::plot::{Panel, Rgb, Series, panels_png};
use seadock_core::acquisition::AcquisitionConfig;
use seadock_core::baseline::{BlobConfig, BlobEstimator};
use seadock_core::camera::StereoRig;
use seadock_core::error::ConfigError;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, SearchSpace, Termination};
use seadock_core::stats::quantile;
use seadock_sim::{
    JerlovType, PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer, StereoPair,
    WaterConfig,
};

/// The estimators compared.
pub const METHODS: [&str; 2] = ["rmga", "blob"];

/// The range of marker depths a water is measured over, mm: 350–800 mm,
/// but 350–600 mm in the murkiest (Jerlov 9C, 10 FTU and more), where
/// nothing is seen much farther and the paper docked (section 6: 10 FTU,
/// the vehicle held at 600 mm and closing from there).
fn depth_range_mm(water: &WaterConfig) -> [f64; 2] {
    let murky = match water {
        WaterConfig::Jerlov { water_type } => *water_type == JerlovType::C9,
        WaterConfig::Turbid { ftu, .. } => *ftu >= 10.0,
        _ => false,
    };
    if murky {
        [350.0, 600.0]
    } else {
        PoseSampler::default().x_mm
    }
}

/// What a robustness run measures.
#[derive(Debug, Clone)]
pub struct RobustnessConfig {
    /// The waters, by the names `seadock render --water` takes.
    pub waters: Vec<String>,
    /// Whether cluttered scenes are measured beside the plain ones.
    pub clutter: bool,
    /// Seeded marker poses per water and scene.
    pub poses: usize,
    /// Frames without the marker per water and scene.
    pub absent: usize,
    /// RM-GA's generations per pair.
    pub generations: u64,
    /// Seed of the poses, scenes and noise.
    pub seed: u64,
}

impl RobustnessConfig {
    /// The full run: clear water, the nine Jerlov types and 2–20 FTU, plain
    /// and cluttered, 30 poses and 10 absent frames each.
    pub fn full() -> Self {
        let mut waters: Vec<String> = [
            "clear", "I", "IB", "II", "III", "1C", "3C", "5C", "7C", "9C",
        ]
        .map(String::from)
        .to_vec();
        waters.extend([2, 5, 10, 15, 20].map(|ftu| format!("{ftu}ftu")));
        RobustnessConfig {
            waters,
            clutter: true,
            poses: 30,
            absent: 10,
            generations: 1500,
            seed: 0,
        }
    }

    /// A first look and CI: three waters, plain scenes, 4 poses, 2 absent.
    pub fn quick() -> Self {
        RobustnessConfig {
            waters: ["clear", "3C", "10ftu"].map(String::from).to_vec(),
            clutter: false,
            poses: 4,
            absent: 2,
            generations: 600,
            seed: 0,
        }
    }

    fn scenes(&self) -> &'static [&'static str] {
        if self.clutter {
            &["plain", "cluttered"]
        } else {
            &["plain"]
        }
    }

    /// The pairs a run renders and estimates.
    pub fn pairs(&self) -> usize {
        self.waters.len() * self.scenes().len() * (self.poses + self.absent)
    }

    /// Checks the waters' names and the counts.
    pub fn validate(&self) -> std::result::Result<Vec<WaterConfig>, ConfigError> {
        if self.poses == 0 || self.poses > 100_000 {
            return Err(ConfigError::new("poses", "must be 1..=100000"));
        }
        if self.absent > 100_000 {
            return Err(ConfigError::new("absent", "must be 0..=100000"));
        }
        if self.waters.is_empty() {
            return Err(ConfigError::new("waters", "give at least one water"));
        }
        self.waters
            .iter()
            .map(|w| {
                w.parse::<WaterConfig>()
                    .map_err(|e| ConfigError::new("waters", e.to_string()))
            })
            .collect()
    }
}

/// One cell of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustnessRow {
    /// The water's name.
    pub water: String,
    /// `plain` or `cluttered`.
    pub scene: &'static str,
    /// `rmga` or `blob`.
    pub method: &'static str,
    /// Pairs with the marker.
    pub frames: usize,
    /// Share of them with a detection.
    pub detection_rate: f64,
    /// Worst-ball centre error of the detections, median, mm (NaN: none).
    pub median_ball_error_mm: f64,
    /// … and 90th percentile, mm.
    pub p90_ball_error_mm: f64,
    /// Orientation error of the detections, median, degrees.
    pub median_orientation_error_deg: f64,
    /// Detections on the pairs without the marker.
    pub false_detections: usize,
    /// Pairs without the marker.
    pub absent_frames: usize,
}

/// The columns of `robustness.csv`.
pub const HEADER: [&str; 10] = [
    "water",
    "scene",
    "method",
    "frames",
    "detection_rate",
    "median_ball_error_mm",
    "p90_ball_error_mm",
    "median_orientation_error_deg",
    "false_detections",
    "absent_frames",
];

impl RobustnessRow {
    /// The row's fields in the order of [`HEADER`].
    fn fields(&self) -> [String; 10] {
        [
            self.water.clone(),
            self.scene.to_owned(),
            self.method.to_owned(),
            self.frames.to_string(),
            format!("{:.4}", self.detection_rate),
            format!("{:.3}", self.median_ball_error_mm),
            format!("{:.3}", self.p90_ball_error_mm),
            format!("{:.3}", self.median_orientation_error_deg),
            self.false_detections.to_string(),
            self.absent_frames.to_string(),
        ]
    }
}

/// What one method made of one pair.
struct Outcome {
    detected: bool,
    ball_error_mm: f64,
    angle_deg: f64,
}

/// Runs the experiment into `out` (`robustness.csv` as it goes, then
/// `robustness.md`, `robustness.png`), calling `progress` after each pair.
pub fn run(
    config: &RobustnessConfig,
    out: &Path,
    progress: impl Fn() + Sync,
) -> Result<Vec<RobustnessRow>> {
    let waters = config.validate()?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let csv_path = out.join("robustness.csv");
    let file = std::fs::File::create(&csv_path).map_err(|e| Error::io(&csv_path, e))?;
    let mut csv = csv::Writer::from_writer(file);
    let csv_error = |e: csv::Error| Error::Csv {
        path: csv_path.clone(),
        line: None,
        message: e.to_string(),
    };
    csv.write_record(HEADER).map_err(csv_error)?;
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let mut rows = Vec::new();
    for (name, water) in config.waters.iter().zip(waters) {
        let scene = SceneConfig {
            water,
            ..SceneConfig::default()
        };
        let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
        let sampler = PoseSampler {
            x_mm: depth_range_mm(&scene.water),
            ..PoseSampler::default()
        };
        for &kind in config.scenes() {
            let randomizer = (kind == "cluttered").then(|| SceneRandomizer::new(scene.clone()));
            let cell = |k: usize, show_marker: bool| -> Result<[Outcome; 2]> {
                let seed = config.seed.wrapping_add(k as u64);
                let mut rng = Pcg64Mcg::seed_from_u64(seed);
                let truth = sampler.sample(&mut rng, &rig, &marker);
                let options = RenderOptions {
                    show_marker,
                    ..RenderOptions::default()
                };
                let pair = render(
                    &renderer,
                    randomizer.as_ref(),
                    &truth,
                    &options,
                    seed,
                    &rig,
                    &marker,
                )?;
                let outcomes = measure(config, &rig, &marker, &pair, &truth, seed);
                progress();
                outcomes
            };
            let present: Vec<[Outcome; 2]> = (0..config.poses)
                .into_par_iter()
                .map(|k| cell(k, true))
                .collect::<Result<_>>()?;
            let absent: Vec<[Outcome; 2]> = (0..config.absent)
                .into_par_iter()
                .map(|k| cell(1_000_000 + k, false))
                .collect::<Result<_>>()?;
            for (m, method) in METHODS.into_iter().enumerate() {
                let found: Vec<&Outcome> = present
                    .iter()
                    .map(|o| &o[m])
                    .filter(|o| o.detected)
                    .collect();
                let errors: Vec<f64> = found.iter().map(|o| o.ball_error_mm).collect();
                let angles: Vec<f64> = found.iter().map(|o| o.angle_deg).collect();
                let row = RobustnessRow {
                    water: name.clone(),
                    scene: kind,
                    method,
                    frames: present.len(),
                    detection_rate: found.len() as f64 / present.len() as f64,
                    median_ball_error_mm: quantile(&errors, 0.5).unwrap_or(f64::NAN),
                    p90_ball_error_mm: quantile(&errors, 0.9).unwrap_or(f64::NAN),
                    median_orientation_error_deg: quantile(&angles, 0.5).unwrap_or(f64::NAN),
                    false_detections: absent.iter().filter(|o| o[m].detected).count(),
                    absent_frames: absent.len(),
                };
                csv.write_record(row.fields()).map_err(csv_error)?;
                csv.flush().map_err(|e| Error::io(&csv_path, e))?;
                rows.push(row);
            }
        }
    }
    write_markdown(&out.join("robustness.md"), config, &rows)?;
    plot(&out.join("robustness.png"), config, &rows)?;
    Ok(rows)
}

fn render(
    renderer: &Renderer,
    randomizer: Option<&SceneRandomizer>,
    truth: &MarkerPose,
    options: &RenderOptions,
    seed: u64,
    rig: &StereoRig,
    marker: &MarkerModel,
) -> Result<StereoPair> {
    match randomizer {
        None => Ok(renderer.render(truth, options, seed)),
        Some(r) => {
            let scene = r.scene(seed, truth, rig, marker);
            Ok(renderer.render_scene(truth, options, &scene.frame, seed)?)
        }
    }
}

/// Both methods on one pair, against the truth.
fn measure(
    config: &RobustnessConfig,
    rig: &StereoRig,
    marker: &MarkerModel,
    pair: &StereoPair,
    truth: &MarkerPose,
    seed: u64,
) -> Result<[Outcome; 2]> {
    let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed)?;
    let rmga_config = EstimatorConfig {
        acquisition: AcquisitionConfig::default(),
        ..EstimatorConfig::default()
    };
    let mut rmga = PoseEstimator::new(rig.clone(), marker.clone(), rmga_config, solver)?;
    let mut blob = BlobEstimator::new(rig.clone(), marker.clone(), BlobConfig::default())?;
    let truth_balls = marker.centres_in(&(rig.left_from_vehicle() * *truth));
    let outcome = |method: &mut dyn PoseMethod| -> Result<Outcome> {
        let e = method.estimate(
            &pair.left,
            &pair.right,
            Budget::Iterations(config.generations),
            Termination::default(),
        )?;
        let ball_error_mm = e
            .balls
            .iter()
            .zip(&truth_balls)
            .map(|((_, p), t)| p.distance(t))
            .fold(0.0, f64::max);
        Ok(Outcome {
            detected: e.detected,
            ball_error_mm,
            angle_deg: e.pose.angle_to_deg(truth),
        })
    };
    Ok([outcome(&mut rmga)?, outcome(&mut blob)?])
}

fn write_markdown(path: &PathBuf, config: &RobustnessConfig, rows: &[RobustnessRow]) -> Result<()> {
    let mut text = format!(
        "# Robustness\n\n{} seeded poses at 350–800 mm (350–600 mm in 9C and from 10 FTU) per water \
         and scene ({} without the marker), \
         the paper's rig, RM-GA with {} generations per pair and the blob baseline; the error is the \
         worst ball's centre error of the detections.\n\n\
         | water | scene | method | detected | median mm | p90 mm | median ° | false detections |\n\
         |---|---|---|---|---|---|---|---|\n",
        config.poses, config.absent, config.generations
    );
    let mm = |v: f64| {
        if v.is_nan() {
            "–".to_owned()
        } else {
            format!("{v:.2}")
        }
    };
    for r in rows {
        text += &format!(
            "| {} | {} | {} | {:.0} % | {} | {} | {} | {}/{} |\n",
            r.water,
            r.scene,
            r.method,
            100.0 * r.detection_rate,
            mm(r.median_ball_error_mm),
            mm(r.p90_ball_error_mm),
            mm(r.median_orientation_error_deg),
            r.false_detections,
            r.absent_frames
        );
    }
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

fn plot(path: &Path, config: &RobustnessConfig, rows: &[RobustnessRow]) -> Result<()> {
    let colours = [
        Rgb(31, 119, 180),
        Rgb(214, 39, 40),
        Rgb(44, 160, 44),
        Rgb(255, 127, 14),
    ];
    let labels: Vec<String> = config
        .scenes()
        .iter()
        .flat_map(|s| METHODS.map(|m| format!("{m}, {s}")))
        .collect();
    let series = |value: fn(&RobustnessRow) -> f64| -> Vec<Series<'_>> {
        let mut out = Vec::new();
        let mut k = 0;
        for scene in config.scenes() {
            for method in METHODS {
                let points = rows
                    .iter()
                    .filter(|r| r.scene == *scene && r.method == method)
                    .enumerate()
                    .filter(|(_, r)| !value(r).is_nan())
                    .map(|(i, r)| (i as f64, value(r)))
                    .collect();
                out.push(Series {
                    label: &labels[k],
                    points,
                    color: colours[k % colours.len()],
                });
                k += 1;
            }
        }
        out
    };
    let x_label = "water";
    panels_png(
        path,
        (1400, 500),
        1,
        2,
        &[
            Panel {
                title: "detected, share of the poses",
                x_label,
                x_names: &config.waters,
                y_label: "detection rate",
                series: series(|r| r.detection_rate),
            },
            Panel {
                title: "worst-ball error of the detections, median",
                x_label,
                x_names: &config.waters,
                y_label: "mm",
                series: series(|r| r.median_ball_error_mm),
            },
        ],
    )
}
