//! Latency of each frame through the stages of a live run — capture →
//! decoded → pose → command — and its p50/p99 summary at the end.
//!
//! Capture is the time the frame reached this machine (FFmpeg's reception
//! timestamp of a live stream or device); a recording has no capture time on
//! this clock, so its first stage is absent. Decoded is when both images of
//! the pair were handed to the tracker, pose when its estimate was done,
//! command when what followed from it was sent (the MAVLink message).

use std::fmt;
use std::time::{Duration, Instant};

use seadock_core::sequence::FrameTiming;
use seadock_core::stats::Histogram;

/// One frame's latencies, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLatency {
    /// Capture → decoded, where the capture time is known.
    pub capture_to_decoded_ms: Option<f64>,
    /// Decoded → pose.
    pub decoded_to_pose_ms: f64,
    /// Pose → command, where a command followed.
    pub pose_to_command_ms: Option<f64>,
    /// Capture (or, without one, decoded) → the last stage reached.
    pub total_ms: f64,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

impl FrameLatency {
    /// The latencies of a frame with `timing`, whose pose was done at `pose`
    /// and whose command (if any) was sent at `command`.
    ///
    /// ```
    /// use std::time::{Duration, Instant};
    /// use seadock_core::sequence::FrameTiming;
    /// use seadock_io::latency::FrameLatency;
    /// let decoded = Instant::now();
    /// let timing = FrameTiming { decoded, capture_to_decoded: Some(Duration::from_millis(20)) };
    /// let l = FrameLatency::new(&timing, decoded + Duration::from_millis(30), None);
    /// assert_eq!((l.decoded_to_pose_ms, l.total_ms), (30.0, 50.0));
    /// ```
    pub fn new(timing: &FrameTiming, pose: Instant, command: Option<Instant>) -> Self {
        let capture = timing.capture_to_decoded.map(ms);
        let decoded_to_pose = ms(pose.saturating_duration_since(timing.decoded));
        let to_command = command.map(|c| ms(c.saturating_duration_since(pose)));
        FrameLatency {
            capture_to_decoded_ms: capture,
            decoded_to_pose_ms: decoded_to_pose,
            pose_to_command_ms: to_command,
            total_ms: capture.unwrap_or(0.0) + decoded_to_pose + to_command.unwrap_or(0.0),
        }
    }
}

/// p50 and p99 of one stage, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// The median.
    pub p50_ms: f64,
    /// The 99th percentile (nearest rank).
    pub p99_ms: f64,
}

impl Percentiles {
    fn of(values: &Histogram) -> Option<Self> {
        Some(Percentiles {
            p50_ms: values.quantile(0.5)?,
            p99_ms: values.quantile(0.99)?,
        })
    }
}

/// The latencies of a run, summarised.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LatencySummary {
    /// Frames measured.
    pub frames: usize,
    /// Capture → decoded, where measured.
    pub capture_to_decoded: Option<Percentiles>,
    /// Decoded → pose.
    pub decoded_to_pose: Option<Percentiles>,
    /// Pose → command, where commands were sent.
    pub pose_to_command: Option<Percentiles>,
    /// End to end.
    pub total: Option<Percentiles>,
}

impl LatencySummary {
    /// The summary of `frames`.
    ///
    /// ```
    /// use seadock_io::latency::{FrameLatency, LatencySummary};
    /// let f = |t| FrameLatency { capture_to_decoded_ms: None, decoded_to_pose_ms: t,
    ///                            pose_to_command_ms: None, total_ms: t };
    /// let s = LatencySummary::new(&(1..=100).map(|t| f(t as f64)).collect::<Vec<_>>());
    /// let total = s.total.unwrap();
    /// assert!((total.p50_ms - 50.0).abs() < 0.05 && (total.p99_ms - 99.0).abs() < 0.1);
    /// assert!(s.capture_to_decoded.is_none());
    /// ```
    pub fn new(frames: &[FrameLatency]) -> Self {
        let mut tally = LatencyTally::new();
        frames.iter().for_each(|f| tally.add(f));
        tally.summary()
    }
}

/// A [`LatencySummary`] built frame by frame in fixed memory (percentiles to
/// 0.1 %), so that a run of any length is summarised without keeping its
/// frames.
#[derive(Debug, Clone)]
pub struct LatencyTally {
    frames: usize,
    /// Capture → decoded, decoded → pose, pose → command, total.
    stages: [Histogram; 4],
}

impl Default for LatencyTally {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyTally {
    /// A tally of no frame.
    pub fn new() -> Self {
        LatencyTally {
            frames: 0,
            // A microsecond to a quarter of an hour.
            stages: std::array::from_fn(|_| Histogram::logarithmic(1e-3, 1e6, 1e-3)),
        }
    }

    /// Counts one frame's latencies.
    pub fn add(&mut self, frame: &FrameLatency) {
        self.frames += 1;
        let values = [
            frame.capture_to_decoded_ms,
            Some(frame.decoded_to_pose_ms),
            frame.pose_to_command_ms,
            Some(frame.total_ms),
        ];
        for (stage, value) in self.stages.iter_mut().zip(values) {
            if let Some(v) = value {
                stage.add(v);
            }
        }
    }

    /// Frames counted.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The summary of the frames counted so far.
    pub fn summary(&self) -> LatencySummary {
        let [capture, pose, command, total] = &self.stages;
        LatencySummary {
            frames: self.frames,
            capture_to_decoded: Percentiles::of(capture),
            decoded_to_pose: Percentiles::of(pose),
            pose_to_command: Percentiles::of(command),
            total: Percentiles::of(total),
        }
    }
}

impl fmt::Display for LatencySummary {
    /// `latency over N frames (p50/p99 ms): capture→decoded 12.1/30.2, …`
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "latency over {} frames (p50/p99 ms):", self.frames)?;
        let stages = [
            ("capture→decoded", self.capture_to_decoded),
            ("decoded→pose", self.decoded_to_pose),
            ("pose→command", self.pose_to_command),
            ("total", self.total),
        ];
        let mut first = true;
        for (name, p) in stages {
            if let Some(p) = p {
                let sep = if first { " " } else { ", " };
                write!(f, "{sep}{name} {:.1}/{:.1}", p.p50_ms, p.p99_ms)?;
                first = false;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_add_up_and_the_summary_names_only_measured_stages() {
        let decoded = Instant::now();
        let timing = FrameTiming {
            decoded,
            capture_to_decoded: None,
        };
        let pose = decoded + Duration::from_millis(10);
        let l = FrameLatency::new(&timing, pose, Some(pose + Duration::from_millis(2)));
        assert_eq!(l.capture_to_decoded_ms, None);
        assert!((l.total_ms - 12.0).abs() < 1e-9);
        let s = LatencySummary::new(&[l, l]);
        let text = s.to_string();
        assert!(text.starts_with("latency over 2 frames"), "{text}");
        assert!(text.contains("pose→command 2.0/2.0") && !text.contains("capture"));
        assert_eq!(LatencySummary::new(&[]).total, None);
    }
}
