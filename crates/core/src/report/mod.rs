//! What seadock writes: the JSON records of `INTERFACE.md`, JSON-lines and CSV
//! sinks that flush record by record, and plots.

pub mod summary;

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::estimator::Estimate;
use crate::geometry::{LeftOptical, MarkerPose, Point};
use crate::health::{CameraFault, CameraFaults, Health, HealthMonitor};
use crate::refine::{BallVisibility, PoseUncertainty};

/// A pose as the contract writes it: Σ_M in Σ_H.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Position, millimetres.
    pub position_mm: [f64; 3],
    /// Orientation, `[w, x, y, z]`, unit, `w >= 0`.
    pub quaternion_wxyz: [f64; 4],
}

impl From<&MarkerPose> for PoseRecord {
    fn from(pose: &MarkerPose) -> Self {
        let t = pose.translation_mm();
        PoseRecord {
            position_mm: [t.x, t.y, t.z].map(|v| round(v, 3)),
            quaternion_wxyz: pose.quaternion_wxyz().map(|v| round(v, 6)),
        }
    }
}

/// One ball centre in the left camera's optical frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BallRecord {
    /// The ball's name in the marker file.
    pub name: String,
    /// Its centre, millimetres, left camera optical frame.
    pub center_mm: [f64; 3],
    /// Whether the refinement found enough of the ball's outline in at
    /// least one camera ([`BallVisibility::visible`]); absent when no
    /// refined pose was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visible: Option<bool>,
}

impl BallRecord {
    fn new(name: &str, p: &Point<LeftOptical>) -> Self {
        BallRecord {
            name: name.to_string(),
            center_mm: p.to_array().map(|v| round(v, 3)),
            visible: None,
        }
    }
}

/// A pose's uncertainty as the records write it: standard deviations of
/// the position of Σ_M's origin along Σ_H's axes and of the orientation
/// about them (the diagonal of [`PoseUncertainty::covariance`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UncertaintyRecord {
    /// Along Σ_H's x, y, z, millimetres.
    pub position_sd_mm: [f64; 3],
    /// About Σ_H's x, y, z, degrees.
    pub orientation_sd_deg: [f64; 3],
}

impl From<&PoseUncertainty> for UncertaintyRecord {
    fn from(u: &PoseUncertainty) -> Self {
        UncertaintyRecord {
            position_sd_mm: u.position_sd_mm().map(|v| round(v, 4)),
            orientation_sd_deg: u.orientation_sd_deg().map(|v| round(v, 5)),
        }
    }
}

/// The output of `seadock estimate` (one JSON object).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateRecord {
    /// `fitness >= ` the detection threshold.
    pub detected: bool,
    /// Eq. (1) of the best gene on this pair, in [−1, 1].
    pub fitness: f64,
    /// The best gene's pose of Σ_M in Σ_H.
    pub pose: PoseRecord,
    /// Each ball's centre at that pose, left camera optical frame.
    pub balls: Vec<BallRecord>,
    /// Generations evolved on this pair.
    pub generations: u64,
    /// Fitness evaluations on this pair.
    pub evaluations: u64,
    /// Estimation time after the images were decoded, milliseconds.
    pub elapsed_ms: f64,
    /// The method that estimated the pose (`"blob"`); absent for the
    /// default, RM-GA, whose records stay as they always were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// The pose's uncertainty, when the refinement measured it; absent
    /// otherwise (`--refine none`, a frame without a detection, a refined
    /// pose rejected by Eq. (1)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintyRecord>,
}

impl From<&Estimate> for EstimateRecord {
    fn from(e: &Estimate) -> Self {
        EstimateRecord {
            detected: e.detected,
            fitness: round(e.fitness, 6),
            pose: PoseRecord::from(&e.pose),
            balls: e
                .balls
                .iter()
                .enumerate()
                .map(|(i, (n, p))| BallRecord {
                    visible: e.visibility.get(i).map(BallVisibility::visible),
                    ..BallRecord::new(n, p)
                })
                .collect(),
            generations: e.generations,
            evaluations: e.evaluations,
            elapsed_ms: round(e.elapsed.as_secs_f64() * 1000.0, 3),
            method: None,
            uncertainty: e.uncertainty.as_ref().map(UncertaintyRecord::from),
        }
    }
}

impl EstimateRecord {
    /// The largest distance between a ball of this estimate and the same
    /// ball of the truth, millimetres.
    pub fn worst_ball_error_mm(&self, truth: &TruthRecord) -> f64 {
        self.balls
            .iter()
            .zip(&truth.balls)
            .map(|(a, b)| {
                (0..3)
                    .map(|i| (a.center_mm[i] - b.center_mm[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    }
}

/// One line of `seadock track`: the frame, its time and its estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// 0-based frame index.
    pub frame: usize,
    /// The frame's time, seconds.
    pub t_s: f64,
    /// The estimate's fields.
    #[serde(flatten)]
    pub estimate: EstimateRecord,
    /// The tracked pose's health after this frame
    /// ([`HealthMonitor`] from the fitness
    /// and `t_s`); absent where no monitor followed the frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub health: Option<Health>,
    /// The cameras' faults on this frame
    /// ([`CameraWatch`](crate::health::CameraWatch)); absent when there
    /// were none.
    #[serde(default, skip_serializing_if = "CameraFaults::is_none")]
    pub camera_faults: CameraFaults,
}

impl FrameRecord {
    /// The record of frame `frame` at `t_s` seconds (rounded to the
    /// microsecond, as written) with its `estimate` and its cameras'
    /// `faults`, and the health that `monitor` gives after it: the one way
    /// `track` makes its records, so that a test of the library sees what
    /// the command line writes.
    pub fn tracked(
        frame: usize,
        t_s: f64,
        estimate: EstimateRecord,
        faults: CameraFaults,
        monitor: &mut HealthMonitor,
    ) -> Self {
        let health = monitor.update_with_cameras(t_s, estimate.fitness, &faults);
        FrameRecord {
            frame,
            t_s: round(t_s, 6),
            estimate,
            health: Some(health),
            camera_faults: faults,
        }
    }
}

/// The ground truth of one rendered frame (`truth.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthRecord {
    /// 0-based frame index.
    pub frame: usize,
    /// The frame's time, seconds.
    pub t_s: f64,
    /// Whether the marker was rendered (false for marker-free negatives).
    pub marker_visible: bool,
    /// The pose of Σ_M in Σ_H.
    pub pose: PoseRecord,
    /// Each ball's centre, left camera optical frame.
    pub balls: Vec<BallRecord>,
}

impl TruthRecord {
    /// The record of a frame rendered at `pose` with these ball centres.
    pub fn new(
        frame: usize,
        t_s: f64,
        marker_visible: bool,
        pose: &MarkerPose,
        balls: &[(String, Point<LeftOptical>)],
    ) -> Self {
        TruthRecord {
            frame,
            t_s: round(t_s, 6),
            marker_visible,
            pose: PoseRecord::from(pose),
            balls: balls.iter().map(|(n, p)| BallRecord::new(n, p)).collect(),
        }
    }
}

fn round(v: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    (v * k).round() / k
}

/// Where frame records go, one at a time; each is flushed as it is written so
/// that an interrupted run keeps every frame already done.
pub trait RecordSink {
    /// Writes one record.
    fn write(&mut self, record: &FrameRecord) -> Result<()>;
}

/// JSON lines: one object per line.
pub struct JsonLines<W: Write> {
    out: W,
    name: String,
}

impl<W: Write> JsonLines<W> {
    /// A sink on `out`; `name` names it in errors.
    pub fn new(out: W, name: impl Into<String>) -> Self {
        JsonLines {
            out,
            name: name.into(),
        }
    }
}

impl<W: Write> RecordSink for JsonLines<W> {
    fn write(&mut self, record: &FrameRecord) -> Result<()> {
        let line = serde_json::to_string(record).expect("records always serialise");
        writeln!(self.out, "{line}")
            .and_then(|_| self.out.flush())
            .map_err(|e| Error::io(&self.name, e))
    }
}

/// The CSV columns of [`UncertaintyRecord`].
const UNCERTAINTY_COLUMNS: [&str; 6] = [
    "x_sd_mm",
    "y_sd_mm",
    "z_sd_mm",
    "rx_sd_deg",
    "ry_sd_deg",
    "rz_sd_deg",
];

/// CSV with a header naming every column, ball columns by the balls' names
/// (`red_x_mm`, …), written by the csv crate: a name with a comma or a quote
/// is quoted as CSV requires. Numbers are written as Rust prints them.
pub struct Csv<W: Write> {
    out: csv::Writer<W>,
    name: String,
    header_written: bool,
}

impl<W: Write> Csv<W> {
    /// A sink on `out`; `name` names it in errors.
    pub fn new(out: W, name: impl Into<String>) -> Self {
        Csv {
            out: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(out),
            name: name.into(),
            header_written: false,
        }
    }

    /// The header of a track whose balls are those of `e`; its last columns,
    /// `health` and the cameras' faults, are empty where a record has none.
    fn header(e: &EstimateRecord) -> Vec<String> {
        const POSE: [&str; 11] = [
            "frame", "t_s", "detected", "fitness", "x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz",
        ];
        let mut columns: Vec<String> = POSE.map(String::from).to_vec();
        for b in &e.balls {
            columns.extend(["x", "y", "z"].map(|axis| format!("{}_{axis}_mm", b.name)));
        }
        columns.extend(["generations", "evaluations", "elapsed_ms"].map(String::from));
        // The optional fields last, empty where a record has none.
        columns.extend(UNCERTAINTY_COLUMNS.map(String::from));
        columns.extend(e.balls.iter().map(|b| format!("{}_visible", b.name)));
        columns.extend(["health", "left_camera_fault", "right_camera_fault"].map(String::from));
        columns
    }
}

impl<W: Write> RecordSink for Csv<W> {
    fn write(&mut self, r: &FrameRecord) -> Result<()> {
        let e = &r.estimate;
        let io = |e: csv::Error| Error::io(&self.name, e.into());
        if !self.header_written {
            self.out.write_record(Self::header(e)).map_err(io)?;
            self.header_written = true;
        }
        let mut row = vec![
            r.frame.to_string(),
            r.t_s.to_string(),
            e.detected.to_string(),
            e.fitness.to_string(),
        ];
        row.extend(e.pose.position_mm.iter().map(f64::to_string));
        row.extend(e.pose.quaternion_wxyz.iter().map(f64::to_string));
        for b in &e.balls {
            row.extend(b.center_mm.iter().map(f64::to_string));
        }
        row.extend([
            e.generations.to_string(),
            e.evaluations.to_string(),
            e.elapsed_ms.to_string(),
        ]);
        match &e.uncertainty {
            Some(u) => row.extend(
                u.position_sd_mm
                    .iter()
                    .chain(&u.orientation_sd_deg)
                    .map(f64::to_string),
            ),
            None => row.extend(UNCERTAINTY_COLUMNS.map(|_| String::new())),
        }
        row.extend(
            e.balls
                .iter()
                .map(|b| b.visible.map(|v| v.to_string()).unwrap_or_default()),
        );
        row.push(r.health.map(Health::name).unwrap_or_default().to_string());
        let fault =
            |f: Option<CameraFault>| f.map(CameraFault::name).unwrap_or_default().to_string();
        row.extend([fault(r.camera_faults.left), fault(r.camera_faults.right)]);
        self.out.write_record(&row).map_err(io)?;
        self.out.flush().map_err(|e| Error::io(&self.name, e))
    }
}

/// Opens a sink for `path`: CSV for `.csv`, JSON lines for `.jsonl`/`.json`.
pub fn file_sink(path: &Path) -> Result<Box<dyn RecordSink>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let open = || std::fs::File::create(path).map_err(|e| Error::io(path, e));
    let name = path.display().to_string();
    match ext.as_deref() {
        Some("csv") => Ok(Box::new(Csv::new(std::io::BufWriter::new(open()?), name))),
        Some("jsonl") | Some("json") => Ok(Box::new(JsonLines::new(
            std::io::BufWriter::new(open()?),
            name,
        ))),
        _ => Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "records are written as .jsonl or .csv, by the file's extension",
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn estimate() -> Estimate {
        let pose = MarkerPose::identity();
        Estimate {
            detected: true,
            fitness: 0.8765432,
            pose,
            balls: vec![("red".into(), Point::new(1.0, 2.0, 3.00049))],
            generations: 10,
            evaluations: 400,
            elapsed: Duration::from_micros(1234),
            stop: crate::optim::Stop::Budget,
            refinement: crate::refine::Refinement::NotRun,
            uncertainty: None,
            visibility: Vec::new(),
            faint: false,
        }
    }

    fn record() -> FrameRecord {
        FrameRecord {
            frame: 3,
            t_s: 0.1,
            estimate: EstimateRecord::from(&estimate()),
            health: Some(Health::Degraded),
            camera_faults: CameraFaults {
                left: None,
                right: Some(CameraFault::Frozen),
            },
        }
    }

    #[test]
    fn json_has_the_contract_fields() {
        let v: serde_json::Value = serde_json::to_value(record()).unwrap();
        for key in [
            "frame",
            "t_s",
            "detected",
            "fitness",
            "pose",
            "balls",
            "generations",
            "evaluations",
            "elapsed_ms",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        assert_eq!(v["pose"]["quaternion_wxyz"][0], 1.0);
        assert_eq!(v["balls"][0]["center_mm"][2], 3.0);
        assert_eq!(v["elapsed_ms"], 1.234);
        assert_eq!(v["health"], "degraded");
        assert_eq!(v["camera_faults"], serde_json::json!({"right": "frozen"}));
        let back: FrameRecord = serde_json::from_value(v).unwrap();
        assert_eq!(back, record(), "a record reads back as written");
        // Without a monitor the record has no health field, and without a
        // fault no faults.
        let bare = FrameRecord {
            health: None,
            camera_faults: CameraFaults::default(),
            ..record()
        };
        let v = serde_json::to_value(bare).unwrap();
        assert!(v.get("health").is_none() && v.get("camera_faults").is_none());
    }

    #[test]
    fn csv_names_ball_columns() {
        let mut buf = Vec::new();
        {
            let mut sink = Csv::new(&mut buf, "mem");
            sink.write(&record()).unwrap();
            sink.write(&record()).unwrap();
        }
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[0],
            "frame,t_s,detected,fitness,x_mm,y_mm,z_mm,qw,qx,qy,qz,red_x_mm,red_y_mm,red_z_mm,generations,evaluations,elapsed_ms,\
             x_sd_mm,y_sd_mm,z_sd_mm,rx_sd_deg,ry_sd_deg,rz_sd_deg,red_visible,health,left_camera_fault,right_camera_fault"
        );
        assert_eq!(
            lines[1],
            "3,0.1,true,0.876543,0,0,0,1,0,0,0,1,2,3,10,400,1.234,,,,,,,,degraded,,frozen"
        );
        assert_eq!(lines[1], lines[2]);
    }

    #[test]
    fn a_measured_uncertainty_and_visibility_are_written() {
        use crate::refine::{BallVisibility, PoseUncertainty};
        let mut covariance = nalgebra::Matrix6::zeros();
        for (i, v) in [0.04, 0.01, 0.0025].into_iter().enumerate() {
            covariance[(i, i)] = v;
            covariance[(i + 3, i + 3)] = (0.1f64 * (i + 1) as f64).to_radians().powi(2);
        }
        let e = Estimate {
            uncertainty: Some(PoseUncertainty { covariance }),
            visibility: vec![BallVisibility {
                edge_share: [0.1, 0.2],
            }],
            ..estimate()
        };
        let r = EstimateRecord::from(&e);
        let v: serde_json::Value = serde_json::to_value(&r).unwrap();
        assert_eq!(
            v["uncertainty"]["position_sd_mm"],
            serde_json::json!([0.2, 0.1, 0.05])
        );
        assert_eq!(
            v["uncertainty"]["orientation_sd_deg"],
            serde_json::json!([0.1, 0.2, 0.3])
        );
        assert_eq!(v["balls"][0]["visible"], false, "a fifth of its outline");
        let mut buf = Vec::new();
        let frame = FrameRecord {
            frame: 0,
            t_s: 0.0,
            estimate: r,
            health: None,
            camera_faults: CameraFaults::default(),
        };
        Csv::new(&mut buf, "mem").write(&frame).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(
            text.lines()
                .nth(1)
                .unwrap()
                .ends_with(",0.2,0.1,0.05,0.1,0.2,0.3,false,,,"),
            "{text}"
        );
        // Without them the JSON has neither field.
        let plain = serde_json::to_value(EstimateRecord::from(&estimate())).unwrap();
        assert!(plain.get("uncertainty").is_none());
        assert!(plain["balls"][0].get("visible").is_none());
    }

    #[test]
    fn csv_quotes_a_ball_name_that_needs_it() {
        let mut r = record();
        r.estimate.balls[0].name = "big, \"red\"".into();
        let mut buf = Vec::new();
        Csv::new(&mut buf, "mem").write(&r).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(
            text.contains(r#","big, ""red""_x_mm","#),
            "the name is quoted, its quotes doubled: {text}"
        );
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let header = reader.headers().unwrap().clone();
        let row = reader.records().next().unwrap().unwrap();
        assert_eq!(header.len(), row.len());
        assert_eq!(&header[11], "big, \"red\"_x_mm");
        assert_eq!(&row[11], "1");
    }
}
