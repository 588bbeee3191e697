//! What a tracking run amounts to, and the ground truth it is measured
//! against: the truth record of a frame at a known pose, and the summary of
//! a run's records (detections, fitness, generations and, against the
//! truth, the worst-ball error once RM-GA has settled).
//!
//! Medians and maxima are nearest-rank quantiles
//! ([`crate::stats::quantile`]), taken from fixed-memory histograms so that
//! a run of any length is summarised as it goes ([`TrackTally`]).

use std::fmt;

use crate::camera::StereoRig;
use crate::geometry::MarkerPose;
use crate::health::Health;
use crate::marker::MarkerModel;
use crate::report::{FrameRecord, TruthRecord};
use crate::stats::Histogram;

/// The frames a tracking run is given to settle before its errors count:
/// RM-GA starts from a random population and needs a few frames to lock on.
pub const SETTLING_FRAMES: usize = 3;

impl TruthRecord {
    /// The ground truth of frame `frame` at `t_s`, the marker at `pose`
    /// (Σ_M in Σ_H): the pose and each ball's centre in the left camera's
    /// optical frame, by the marker's ball names.
    ///
    /// ```
    /// use seadock_core::{camera::StereoRig, geometry::MarkerPose, marker::MarkerModel};
    /// use seadock_core::report::TruthRecord;
    /// let pose = MarkerPose::from_parts(nalgebra::Vector3::new(600.0, 0.0, 0.0), Default::default());
    /// let truth = TruthRecord::at_pose(4, 0.1333333333, true, &StereoRig::paper(), &MarkerModel::default(), &pose);
    /// assert_eq!((truth.frame, truth.t_s), (4, 0.133333));
    /// assert_eq!(truth.balls[0].name, "red");
    /// // The left camera sits 89 mm to port: the red ball is 89 mm to its right.
    /// assert_eq!(truth.balls[0].center_mm, [89.0, -55.0, 600.0]);
    /// ```
    pub fn at_pose(
        frame: usize,
        t_s: f64,
        marker_visible: bool,
        rig: &StereoRig,
        marker: &MarkerModel,
        pose: &MarkerPose,
    ) -> Self {
        let balls = marker.named_centres_in(&(rig.left_from_vehicle() * *pose));
        TruthRecord::new(frame, t_s, marker_visible, pose, &balls)
    }
}

/// The worst-ball error of a run against its truth, millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    /// The frames counted (from [`SETTLING_FRAMES`] on).
    pub frames: usize,
    /// Median over those frames.
    pub median_mm: f64,
    /// Maximum over those frames.
    pub max_mm: f64,
}

/// A tracking run in a few numbers; displays as one line.
///
/// ```
/// use seadock_core::report::{EstimateRecord, FrameRecord, PoseRecord};
/// use seadock_core::report::summary::TrackSummary;
/// let record = |frame, fitness: f64| FrameRecord {
///     frame,
///     t_s: frame as f64 / 30.0,
///     estimate: EstimateRecord {
///         detected: fitness >= 0.2,
///         fitness,
///         pose: PoseRecord { position_mm: [600.0, 0.0, 0.0], quaternion_wxyz: [1.0, 0.0, 0.0, 0.0] },
///         balls: vec![],
///         generations: 100,
///         evaluations: 4000,
///         elapsed_ms: 1.0,
///         method: None,
///         uncertainty: None,
///     },
///     health: None,
///     camera_faults: Default::default(),
/// };
/// let records = [record(0, 0.1), record(1, 0.9), record(2, 0.8), record(3, 0.95)];
/// let summary = TrackSummary::new(&records, None);
/// assert_eq!((summary.frames, summary.detected), (4, 3));
/// assert!((summary.median_fitness.unwrap() - 0.8).abs() <= 1e-4);
/// assert_eq!(
///     summary.to_string(),
///     "4 frames, detected in 3 (75 %), median fitness 0.800, 100 generations per frame"
/// );
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackSummary {
    /// Frames tracked.
    pub frames: usize,
    /// Frames where the marker was detected.
    pub detected: usize,
    /// Median fitness over the frames (`None` for no frame).
    pub median_fitness: Option<f64>,
    /// Mean generations per frame (0 for no frame).
    pub generations_per_frame: f64,
    /// The worst-ball error from [`SETTLING_FRAMES`] on, where the truth is
    /// known and the run is longer than that.
    pub worst_ball_error: Option<ErrorSummary>,
    /// Frames in each health state, in the order of [`HEALTH_STATES`] (all
    /// 0 where no record carried a health).
    pub health: [usize; 4],
    /// Frames on which a camera was frozen, black or saturated.
    pub camera_fault_frames: usize,
}

/// The health states in the order [`TrackSummary::health`] counts them.
pub const HEALTH_STATES: [Health; 4] = [
    Health::Healthy,
    Health::Degraded,
    Health::Stale,
    Health::WarmingUp,
];

impl TrackSummary {
    /// The summary of `records`, compared frame by frame with `truth` where
    /// it is given.
    pub fn new(records: &[FrameRecord], truth: Option<&[TruthRecord]>) -> Self {
        let mut tally = TrackTally::new();
        for (i, record) in records.iter().enumerate() {
            tally.add(record, truth.and_then(|t| t.get(i)));
        }
        tally.summary()
    }
}

/// A [`TrackSummary`] built frame by frame in fixed memory, so that a run of
/// any length is summarised without keeping its records: medians come from
/// [`Histogram`]s, to 10⁻⁴ in fitness and 0.1 % in error; counts, means and
/// maxima are exact.
#[derive(Debug, Clone)]
pub struct TrackTally {
    frames: usize,
    detected: usize,
    generations: u64,
    fitness: Histogram,
    errors_mm: Histogram,
    health: [usize; 4],
    camera_fault_frames: usize,
}

impl Default for TrackTally {
    fn default() -> Self {
        Self::new()
    }
}

impl TrackTally {
    /// A tally of no frame.
    pub fn new() -> Self {
        TrackTally {
            frames: 0,
            detected: 0,
            generations: 0,
            // Eq. (1) lies in [-1, 1].
            fitness: Histogram::linear(-1.0, 1.0, 1e-4),
            // From a micrometre to 100 m: anything a pose can be off by.
            errors_mm: Histogram::logarithmic(1e-3, 1e5, 1e-3),
            health: [0; 4],
            camera_fault_frames: 0,
        }
    }

    /// Counts the next frame's record, against its truth if known (from the
    /// [`SETTLING_FRAMES`]th frame on).
    pub fn add(&mut self, record: &FrameRecord, truth: Option<&TruthRecord>) {
        if let Some(truth) = truth
            && self.frames >= SETTLING_FRAMES
        {
            self.errors_mm
                .add(record.estimate.worst_ball_error_mm(truth));
        }
        self.frames += 1;
        self.detected += usize::from(record.estimate.detected);
        self.generations += record.estimate.generations;
        self.fitness.add(record.estimate.fitness);
        if let Some(h) = record.health {
            self.health[HEALTH_STATES
                .iter()
                .position(|&s| s == h)
                .expect("every state")] += 1;
        }
        self.camera_fault_frames += usize::from(!record.camera_faults.is_none());
    }

    /// The summary of the frames counted so far.
    pub fn summary(&self) -> TrackSummary {
        let errors = &self.errors_mm;
        TrackSummary {
            frames: self.frames,
            detected: self.detected,
            median_fitness: self.fitness.quantile(0.5),
            generations_per_frame: self.generations as f64 / self.frames.max(1) as f64,
            worst_ball_error: errors.quantile(0.5).map(|median_mm| ErrorSummary {
                frames: errors.len() as usize,
                median_mm,
                max_mm: errors.quantile(1.0).unwrap_or(median_mm),
            }),
            health: self.health,
            camera_fault_frames: self.camera_fault_frames,
        }
    }
}

impl fmt::Display for TrackSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let share = 100.0 * self.detected as f64 / self.frames.max(1) as f64;
        write!(
            f,
            "{} frames, detected in {} ({share:.0} %), median fitness ",
            self.frames, self.detected
        )?;
        match self.median_fitness {
            Some(m) => write!(f, "{m:.3}")?,
            None => f.write_str("n/a")?,
        }
        write!(
            f,
            ", {:.0} generations per frame",
            self.generations_per_frame
        )?;
        if let Some(e) = &self.worst_ball_error {
            write!(
                f,
                "; worst-ball error from frame {SETTLING_FRAMES} on: median {:.2} mm, max {:.2} mm",
                e.median_mm, e.max_mm
            )?;
        }
        if self.health.iter().any(|&n| n > 0) {
            f.write_str("; health:")?;
            let counted = HEALTH_STATES
                .iter()
                .zip(self.health)
                .filter(|(_, n)| *n > 0);
            for (i, (state, n)) in counted.enumerate() {
                write!(f, "{} {n} {state}", if i == 0 { "" } else { "," })?;
            }
        }
        if self.camera_fault_frames > 0 {
            write!(f, "; camera faults on {} frames", self.camera_fault_frames)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{BallRecord, EstimateRecord, PoseRecord};

    fn record(frame: usize, x_mm: f64, fitness: f64) -> FrameRecord {
        FrameRecord {
            frame,
            t_s: frame as f64 / 30.0,
            estimate: EstimateRecord {
                detected: fitness >= 0.2,
                fitness,
                pose: PoseRecord {
                    position_mm: [600.0, 0.0, 0.0],
                    quaternion_wxyz: [1.0, 0.0, 0.0, 0.0],
                },
                balls: vec![BallRecord {
                    name: "red".into(),
                    center_mm: [x_mm, 0.0, 600.0],
                    visible: None,
                }],
                generations: 10 * frame as u64,
                evaluations: 400,
                elapsed_ms: 1.0,
                method: None,
                uncertainty: None,
            },
            health: None,
            camera_faults: Default::default(),
        }
    }

    fn truth(frame: usize) -> TruthRecord {
        TruthRecord {
            frame,
            t_s: frame as f64 / 30.0,
            marker_visible: true,
            pose: PoseRecord {
                position_mm: [600.0, 0.0, 0.0],
                quaternion_wxyz: [1.0, 0.0, 0.0, 0.0],
            },
            balls: vec![BallRecord {
                name: "red".into(),
                center_mm: [0.0, 0.0, 600.0],
                visible: None,
            }],
        }
    }

    #[test]
    fn errors_count_from_the_settling_frames_on_with_nearest_rank_medians() {
        // Errors 50, 40, 30 mm in the settling frames, then 4, 1, 3, 2 mm.
        let xs = [50.0, 40.0, 30.0, 4.0, 1.0, 3.0, 2.0];
        let fitness = [0.3, 0.9, 0.5, 0.7, 0.6, 0.8, 0.4];
        let records: Vec<_> = (0..xs.len())
            .map(|i| record(i, xs[i], fitness[i]))
            .collect();
        let truth: Vec<_> = (0..xs.len()).map(truth).collect();
        let s = TrackSummary::new(&records, Some(&truth));
        let e = s.worst_ball_error.unwrap();
        assert_eq!((e.frames, e.max_mm), (4, 4.0));
        assert!((e.median_mm / 2.0 - 1.0).abs() <= 1e-3, "{}", e.median_mm);
        assert!((s.median_fitness.unwrap() - 0.6).abs() <= 1e-4);
        assert_eq!(s.generations_per_frame, 30.0);
        assert_eq!(
            s.to_string(),
            "7 frames, detected in 7 (100 %), median fitness 0.600, 30 generations per frame; \
             worst-ball error from frame 3 on: median 2.00 mm, max 4.00 mm"
        );
    }

    #[test]
    fn short_runs_and_empty_runs_say_what_they_can() {
        let records: Vec<_> = (0..3).map(|i| record(i, 1.0, 0.1)).collect();
        let truth: Vec<_> = (0..3).map(truth).collect();
        let s = TrackSummary::new(&records, Some(&truth));
        assert_eq!(s.worst_ball_error, None);
        assert_eq!(s.detected, 0);
        let empty = TrackSummary::new(&[], None);
        assert_eq!(
            empty.to_string(),
            "0 frames, detected in 0 (0 %), median fitness n/a, 0 generations per frame"
        );
    }

    #[test]
    fn the_truth_of_a_pose_names_every_ball_in_the_left_camera_frame() {
        let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
        let pose = MarkerPose::from_parts(
            nalgebra::Vector3::new(500.0, 10.0, -20.0),
            crate::geometry::rotation_from_rpy_deg(0.0, 0.0, 30.0),
        );
        let t = TruthRecord::at_pose(2, 1.0 / 15.0, false, &rig, &marker, &pose);
        assert!(!t.marker_visible);
        assert_eq!(t.t_s, 0.066667);
        let names: Vec<_> = t.balls.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(names, ["red", "green", "blue"]);
        for (b, p) in t
            .balls
            .iter()
            .zip(marker.centres_in(&(rig.left_from_vehicle() * pose)))
        {
            for i in 0..3 {
                assert!((b.center_mm[i] - p.to_array()[i]).abs() <= 5e-4);
            }
        }
    }
}
