//! The health of a tracked pose: whether a consumer (a controller, a log)
//! may act on the latest estimate, from its fitness and its age.
//!
//! The paper uses a pose only when its fitness, Eq. (1), reaches 0.2
//! (section 6.1.4). A vehicle also needs to know how trustworthy the pose is
//! and how old the last usable one is: [`HealthMonitor`] turns the per-frame
//! fitness into a [`Health`] state. [`CameraWatch`] sees what Eq. (1)
//! cannot: a camera frozen, black or saturated, which makes a frame no
//! detection whatever its fitness ([`HealthMonitor::update_with_cameras`]).

mod cameras;

pub use cameras::{CameraFault, CameraFaults, CameraWatch};

use serde::{Deserialize, Serialize};

/// The state of the tracked pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Health {
    /// No run of detections long enough yet (at start, or after the pose
    /// went stale): the pose is not trusted.
    WarmingUp,
    /// Detected on this frame with a good fitness.
    Healthy,
    /// Detected with a fitness between the detection threshold and the good
    /// one, or not detected on this frame but detected recently.
    Degraded,
    /// Not detected for longer than the staleness age.
    Stale,
}

impl Health {
    /// The state's name as logs write it.
    pub fn name(self) -> &'static str {
        match self {
            Health::WarmingUp => "warming_up",
            Health::Healthy => "healthy",
            Health::Degraded => "degraded",
            Health::Stale => "stale",
        }
    }
}

impl std::fmt::Display for Health {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// When a pose is detected, good, warmed up and stale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthConfig {
    /// Fitness from which a frame's pose is a detection (the paper's 0.2).
    pub detection: f64,
    /// Fitness from which a detection is healthy rather than degraded (the
    /// paper's "good" fitness, 0.6, section 5.3).
    pub healthy: f64,
    /// Consecutive detections before the pose leaves warming up.
    pub warm_up_frames: u32,
    /// Seconds without a detection after which the pose is stale.
    pub stale_after_s: f64,
}

impl Default for HealthConfig {
    fn default() -> Self {
        HealthConfig {
            detection: crate::estimator::DETECTION_THRESHOLD,
            healthy: crate::estimator::GOOD_FITNESS,
            warm_up_frames: 3,
            // Six control periods of 33 ms: long enough to ride out a frame
            // or two lost to a wave, short enough that a vehicle stops acting
            // on a pose it no longer sees.
            stale_after_s: 0.2,
        }
    }
}

/// Follows the fitness of successive frames and says the pose's [`Health`].
///
/// ```
/// use seadock_core::health::{Health, HealthConfig, HealthMonitor};
/// let mut health = HealthMonitor::new(HealthConfig::default());
/// assert_eq!(health.update(0.0, 0.1), Health::WarmingUp);
/// for k in 1..=3 {
///     health.update(k as f64 * 0.033, 0.8);
/// }
/// assert_eq!(health.update(0.132, 0.8), Health::Healthy);
/// assert_eq!(health.update(0.165, 0.3), Health::Degraded);
/// assert_eq!(health.update(0.198, 0.0), Health::Degraded);
/// assert_eq!(health.update(0.5, 0.0), Health::Stale);
/// assert_eq!(health.update(0.533, 0.9), Health::WarmingUp);
/// ```
#[derive(Debug, Clone)]
pub struct HealthMonitor {
    config: HealthConfig,
    consecutive: u32,
    warmed: bool,
    /// The pose went stale and has not warmed up since.
    stale: bool,
    last_detection_s: Option<f64>,
}

impl HealthMonitor {
    /// A monitor that has seen no frame.
    pub fn new(config: HealthConfig) -> Self {
        HealthMonitor {
            config,
            consecutive: 0,
            warmed: false,
            stale: false,
            last_detection_s: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &HealthConfig {
        &self.config
    }

    /// Seconds since the last detection at time `t_s`, if there was one.
    pub fn age_s(&self, t_s: f64) -> Option<f64> {
        self.last_detection_s.map(|t| t_s - t)
    }

    /// The health after a frame at time `t_s` (seconds) whose pose has
    /// `fitness`; a non-finite fitness is no detection. Without a detection,
    /// a `t_s` before the last detection's (the clock jumped back) or not
    /// finite makes the pose stale.
    pub fn update(&mut self, t_s: f64, fitness: f64) -> Health {
        self.update_with_cameras(t_s, fitness, &CameraFaults::default())
    }

    /// [`HealthMonitor::update`] for a frame whose cameras had `faults`: a
    /// frame with a camera frozen, black or saturated is no detection, so a
    /// fault that lasts makes the pose degraded, then stale.
    pub fn update_with_cameras(&mut self, t_s: f64, fitness: f64, faults: &CameraFaults) -> Health {
        let detected = faults.is_none() && fitness.is_finite() && fitness >= self.config.detection;
        if detected {
            self.consecutive = self.consecutive.saturating_add(1);
            self.last_detection_s = Some(t_s);
            if self.consecutive >= self.config.warm_up_frames.max(1) {
                self.warmed = true;
                self.stale = false;
            }
            if !self.warmed {
                Health::WarmingUp
            } else if fitness >= self.config.healthy {
                Health::Healthy
            } else {
                Health::Degraded
            }
        } else {
            self.consecutive = 0;
            match self.age_s(t_s) {
                // A clock that went back (negative age) or a non-finite time
                // leaves the age unknown: a pose of unknown age is stale.
                Some(age) if self.warmed && (0.0..=self.config.stale_after_s).contains(&age) => {
                    Health::Degraded
                }
                Some(_) if self.warmed => {
                    // Stale: a new run of detections must warm up again.
                    self.warmed = false;
                    self.stale = true;
                    Health::Stale
                }
                _ if self.stale => Health::Stale,
                _ => Health::WarmingUp,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lost_pose_goes_degraded_then_stale_and_must_warm_up_again() {
        let mut h = HealthMonitor::new(HealthConfig::default());
        let states: Vec<Health> = [0.7, 0.7, 0.7, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.7]
            .iter()
            .enumerate()
            .map(|(k, &f)| h.update(k as f64 * 0.033, f))
            .collect();
        use Health::*;
        assert_eq!(
            states,
            [
                WarmingUp, WarmingUp, Healthy, Healthy, Degraded, Degraded, Degraded, Degraded,
                Degraded, Degraded, Stale, WarmingUp
            ]
        );
    }

    #[test]
    fn a_clock_that_jumps_back_or_is_not_finite_makes_a_lost_pose_stale() {
        for t_lost in [0.1 - 5.0, f64::NAN, f64::INFINITY] {
            let mut h = HealthMonitor::new(HealthConfig::default());
            for k in 0..4 {
                h.update(k as f64 * 0.033, 0.9);
            }
            assert_eq!(h.update(t_lost, 0.0), Health::Stale, "{t_lost}");
        }
        // Detected, a jump back is only a new time of the last detection.
        let mut h = HealthMonitor::new(HealthConfig::default());
        for k in 0..4 {
            h.update(k as f64 * 0.033, 0.9);
        }
        assert_eq!(h.update(-5.0, 0.9), Health::Healthy);
        assert_eq!(h.update(-4.967, 0.0), Health::Degraded);
    }

    #[test]
    fn never_detected_is_warming_up_and_nan_is_no_detection() {
        let mut h = HealthMonitor::new(HealthConfig::default());
        for k in 0..20 {
            assert_eq!(h.update(k as f64, f64::NAN), Health::WarmingUp);
        }
        assert_eq!(h.age_s(20.0), None);
    }
}
