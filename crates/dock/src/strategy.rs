//! The docking strategy of section 6.1.4 as a state machine: (1) approach —
//! a scripted pilot brings the vehicle from its start until the marker is
//! detected; (2) visual servoing to x_d = 600 mm, y_d = z_d = 0, ε3d = 0;
//! (3) docking, once y and z are within ±30 mm and the yaw within 7° for
//! 165 ms (five periods): x_d ramps from 600 to 350 mm; (4) completion: the
//! insertion from 350 mm until the rod is home. A marker lost for longer
//! than a configurable time sends the vehicle back (back off, approach,
//! re-acquire), as a pilot would; too many of those is a failure.

use serde::{Deserialize, Serialize};

use seadock_core::geometry::MarkerPose;
use seadock_core::health::Health;

use crate::controller::{SetPoint, yaw_deg};

/// The stage of the docking, in every log row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// (1) The pilot brings the vehicle until the marker is detected.
    Approach,
    /// (2) Visual servoing to 600 mm.
    Servo,
    /// (3) x_d ramps from 600 to 350 mm.
    Docking,
    /// (4) The insertion from 350 mm.
    Complete,
}

impl Stage {
    /// The stage's name as files write it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Approach => "approach",
            Stage::Servo => "servo",
            Stage::Docking => "docking",
            Stage::Complete => "complete",
        }
    }

    /// 1–4, the paper's numbering (for plotting).
    pub fn number(self) -> u8 {
        match self {
            Stage::Approach => 1,
            Stage::Servo => 2,
            Stage::Docking => 3,
            Stage::Complete => 4,
        }
    }
}

/// Why a docking failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// Not docked within the time allowed.
    Timeout,
    /// The rod struck the station's face outside the hole.
    Collision,
    /// The marker was lost too many times.
    Lost,
}

impl Failure {
    /// The cause's name as files write it.
    pub fn name(self) -> &'static str {
        match self {
            Failure::Timeout => "timeout",
            Failure::Collision => "collision",
            Failure::Lost => "lost",
        }
    }
}

/// The strategy's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategyConfig {
    /// x_d of visual servoing, mm (600).
    pub servo_distance_mm: f64,
    /// Where the docking ramp ends and completion begins, mm (350).
    pub docking_distance_mm: f64,
    /// Where the completion stage's set point ends, mm: beyond the rod's
    /// contact with the face, so that it pushes the rod home.
    pub insertion_distance_mm: f64,
    /// The ±band on y and z for docking to start, mm (30).
    pub band_mm: f64,
    /// The band on the yaw, degrees (7).
    pub band_yaw_deg: f64,
    /// Consecutive periods in the band before docking (5 = 165 ms).
    pub settle_periods: u32,
    /// Speed of the x_d ramp, mm/s.
    pub ramp_mm_per_s: f64,
    /// Seconds without a usable pose after which the marker is lost.
    pub lost_after_s: f64,
    /// Seconds of backing off after a loss.
    pub back_off_s: f64,
    /// Losses allowed before the run fails as lost.
    pub max_reacquisitions: u32,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        StrategyConfig {
            servo_distance_mm: 600.0,
            docking_distance_mm: 350.0,
            insertion_distance_mm: 290.0,
            band_mm: 30.0,
            band_yaw_deg: 7.0,
            settle_periods: 5,
            // 250 mm in 10 s: the paper's docking stage, 45 s to 55 s (Fig. 19).
            ramp_mm_per_s: 25.0,
            lost_after_s: 1.0,
            back_off_s: 2.0,
            max_reacquisitions: 3,
        }
    }
}

/// What the vehicle does in the next period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Action {
    /// The scripted pilot steers.
    Pilot,
    /// Full astern away from the station.
    BackOff,
    /// The controller servos the estimate to the set point.
    Servo(SetPoint),
    /// No usable pose: all thrusters neutral.
    Neutral,
    /// The run is over.
    Stop,
}

/// The state machine.
#[derive(Debug, Clone)]
pub struct Strategy {
    config: StrategyConfig,
    stage: Stage,
    in_band: u32,
    ramp_mm: f64,
    last_seen_s: Option<f64>,
    back_off_until_s: f64,
    reacquisitions: u32,
    failure: Option<Failure>,
    transitions: Vec<(f64, Stage)>,
}

impl Strategy {
    /// At the start of the approach.
    pub fn new(config: StrategyConfig) -> Self {
        Strategy {
            config,
            stage: Stage::Approach,
            in_band: 0,
            ramp_mm: config.servo_distance_mm,
            last_seen_s: None,
            back_off_until_s: f64::NEG_INFINITY,
            reacquisitions: 0,
            failure: None,
            transitions: vec![(0.0, Stage::Approach)],
        }
    }

    /// The stage now.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// The failure, once there is one.
    pub fn failure(&self) -> Option<Failure> {
        self.failure
    }

    /// How often the marker was lost and re-acquired.
    pub fn reacquisitions(&self) -> u32 {
        self.reacquisitions
    }

    /// Every stage change: time, s, and the stage entered.
    pub fn transitions(&self) -> &[(f64, Stage)] {
        &self.transitions
    }

    /// When the current approach began (after the back-off, if any), s.
    pub fn approach_started_s(&self) -> f64 {
        let entered = self
            .transitions
            .iter()
            .rev()
            .find(|t| t.1 == Stage::Approach)
            .map_or(0.0, |t| t.0);
        if self.back_off_until_s.is_finite() {
            entered.max(self.back_off_until_s)
        } else {
            entered
        }
    }

    /// Whether the vehicle is backing off after a loss.
    pub fn backing_off(&self, t_s: f64) -> bool {
        t_s < self.back_off_until_s
    }

    /// Ends the run with `failure` (timeout, collision: the loop's to see).
    pub fn fail(&mut self, failure: Failure) {
        self.failure.get_or_insert(failure);
    }

    fn enter(&mut self, t_s: f64, stage: Stage) {
        if stage != self.stage {
            self.stage = stage;
            self.transitions.push((t_s, stage));
        }
    }

    fn in_band(&self, pose: &MarkerPose) -> bool {
        let t = pose.translation_mm();
        t.y.abs() <= self.config.band_mm
            && t.z.abs() <= self.config.band_mm
            && yaw_deg(pose).abs() <= self.config.band_yaw_deg
    }

    /// One control period at time `t_s` (period `dt_s`): the estimate's
    /// health and its pose when usable (fitness at least the detection
    /// threshold on this frame). Returns what the vehicle does next.
    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        health: Health,
        pose: Option<&MarkerPose>,
    ) -> Action {
        if self.failure.is_some() {
            return Action::Stop;
        }
        let c = self.config;
        if pose.is_some() {
            self.last_seen_s = Some(t_s);
        }
        if self.stage == Stage::Approach {
            if self.backing_off(t_s) {
                return Action::BackOff;
            }
            let warmed = matches!(health, Health::Healthy | Health::Degraded);
            return match pose {
                Some(p) if warmed => {
                    self.enter(t_s, Stage::Servo);
                    self.in_band = 0;
                    self.ramp_mm = c.servo_distance_mm;
                    self.servo_step(t_s, dt_s, p)
                }
                _ => Action::Pilot,
            };
        }
        match pose {
            Some(p) => self.servo_step(t_s, dt_s, p),
            None => {
                let unseen = self.last_seen_s.map_or(f64::INFINITY, |s| t_s - s);
                if unseen <= c.lost_after_s {
                    return Action::Neutral;
                }
                self.reacquisitions += 1;
                if self.reacquisitions > c.max_reacquisitions {
                    self.failure = Some(Failure::Lost);
                    return Action::Stop;
                }
                self.enter(t_s, Stage::Approach);
                self.back_off_until_s = t_s + c.back_off_s;
                Action::BackOff
            }
        }
    }

    fn servo_step(&mut self, t_s: f64, dt_s: f64, pose: &MarkerPose) -> Action {
        let c = self.config;
        let in_band = self.in_band(pose);
        self.in_band = if in_band { self.in_band + 1 } else { 0 };
        match self.stage {
            Stage::Servo if self.in_band >= c.settle_periods => {
                self.enter(t_s, Stage::Docking);
                // The ramp closes from 600 mm, or from where the vehicle is
                // if the band was reached nearer (in murky water the marker
                // may be detected only inside 600 mm): never backwards.
                self.ramp_mm = c.servo_distance_mm.min(pose.translation_mm().x);
            }
            Stage::Docking | Stage::Complete if in_band => {
                // The ramp advances only while the vehicle is in the band:
                // out of it, the vehicle holds its distance and re-centres.
                self.ramp_mm = (self.ramp_mm - c.ramp_mm_per_s * dt_s).max(c.insertion_distance_mm);
                if self.stage == Stage::Docking && self.ramp_mm <= c.docking_distance_mm {
                    self.enter(t_s, Stage::Complete);
                }
            }
            _ => {}
        }
        let x = match self.stage {
            Stage::Approach | Stage::Servo => c.servo_distance_mm,
            Stage::Docking | Stage::Complete => self.ramp_mm,
        };
        Action::Servo(SetPoint::at_distance(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn at(x: f64, y: f64) -> MarkerPose {
        MarkerPose::from_parts(Vector3::new(x, y, 0.0), UnitQuaternion::identity())
    }

    #[test]
    fn the_stages_follow_the_papers_order_and_timing() {
        let mut s = Strategy::new(StrategyConfig::default());
        let dt = 0.033;
        assert_eq!(s.step(0.0, dt, Health::WarmingUp, None), Action::Pilot);
        // A detection still warming up does not start servoing.
        assert_eq!(
            s.step(dt, dt, Health::WarmingUp, Some(&at(900.0, 50.0))),
            Action::Pilot
        );
        let a = s.step(2.0 * dt, dt, Health::Healthy, Some(&at(900.0, 50.0)));
        assert_eq!(a, Action::Servo(SetPoint::servo()));
        assert_eq!(s.stage(), Stage::Servo);
        // Four periods in the band are not enough; the fifth is.
        for k in 0..4 {
            s.step(
                1.0 + k as f64 * dt,
                dt,
                Health::Healthy,
                Some(&at(610.0, 10.0)),
            );
            assert_eq!(s.stage(), Stage::Servo);
        }
        s.step(1.2, dt, Health::Healthy, Some(&at(610.0, 10.0)));
        assert_eq!(s.stage(), Stage::Docking);
        // 250 mm at 25 mm/s: ten seconds of ramp to completion.
        let mut t = 1.2;
        while s.stage() == Stage::Docking {
            t += dt;
            s.step(t, dt, Health::Healthy, Some(&at(500.0, 0.0)));
        }
        assert!((t - 1.2 - 10.0).abs() < 0.1, "{t}");
        assert_eq!(s.stage(), Stage::Complete);
        let stages: Vec<Stage> = s.transitions().iter().map(|t| t.1).collect();
        assert_eq!(
            stages,
            [
                Stage::Approach,
                Stage::Servo,
                Stage::Docking,
                Stage::Complete
            ]
        );
    }

    #[test]
    fn out_of_the_band_the_ramp_holds() {
        let mut s = Strategy::new(StrategyConfig::default());
        s.step(0.0, 0.033, Health::Healthy, Some(&at(600.0, 0.0)));
        for k in 1..=5 {
            s.step(
                k as f64 * 0.033,
                0.033,
                Health::Healthy,
                Some(&at(600.0, 0.0)),
            );
        }
        assert_eq!(s.stage(), Stage::Docking);
        let a = s.step(1.0, 0.033, Health::Healthy, Some(&at(600.0, 45.0)));
        let b = s.step(1.033, 0.033, Health::Healthy, Some(&at(600.0, 45.0)));
        assert_eq!(a, b);
    }

    #[test]
    fn a_lost_marker_is_neutral_then_backs_off_and_finally_fails() {
        let mut s = Strategy::new(StrategyConfig::default());
        s.step(0.0, 0.033, Health::Healthy, Some(&at(600.0, 0.0)));
        assert_eq!(s.step(0.5, 0.033, Health::Degraded, None), Action::Neutral);
        assert_eq!(s.step(1.1, 0.033, Health::Stale, None), Action::BackOff);
        assert_eq!(s.stage(), Stage::Approach);
        assert_eq!(s.step(2.0, 0.033, Health::Stale, None), Action::BackOff);
        assert_eq!(s.step(3.2, 0.033, Health::Stale, None), Action::Pilot);
        for k in 0..3 {
            let t = 10.0 * (k + 1) as f64;
            s.step(t, 0.033, Health::Healthy, Some(&at(600.0, 0.0)));
            s.step(t + 2.0, 0.033, Health::Stale, None);
        }
        assert_eq!(s.failure(), Some(Failure::Lost));
        assert_eq!(
            s.step(100.0, 0.033, Health::Healthy, Some(&at(600.0, 0.0))),
            Action::Stop
        );
    }
}
