//! The 3D marker (section 4.2, Fig. 4): coloured balls at known positions in
//! Σ_M, each with the hue window that recognises its paint.

use std::path::Path;

use serde::{Deserialize, Serialize};

#[cfg(doc)]
use crate::error::Error;
use crate::error::{MarkerError, MarkerProblem, Result, read_text, toml_error};
use crate::geometry::{Marker, Point, Transform};

/// The most balls a marker may have: the hue-class map keeps one bit per ball
/// in a byte.
pub const MAX_BALLS: usize = 8;

/// Default half-width of a ball's hue window, degrees.
pub const DEFAULT_HUE_TOLERANCE_DEG: f64 = 30.0;
/// Default minimum HSV saturation (0..1) of a ball pixel.
pub const DEFAULT_MIN_SATURATION: f64 = 0.35;
/// Default minimum HSV value (0..1) of a ball pixel.
pub const DEFAULT_MIN_VALUE: f64 = 0.12;

/// Which pixels show a ball's paint: hue within `tolerance_deg` of `hue_deg`
/// (wrapping at 0°/360°), with enough saturation and value for the hue to mean
/// something.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HueWindow {
    /// Nominal hue, degrees in [0, 360).
    pub hue_deg: f64,
    /// Half-width of the window, degrees in (0, 180].
    pub tolerance_deg: f64,
    /// Minimum saturation, 0..1.
    pub min_saturation: f64,
    /// Minimum value (brightness), 0..1.
    pub min_value: f64,
}

impl HueWindow {
    /// A window with the default tolerance, saturation and value limits.
    pub fn new(hue_deg: f64) -> Self {
        HueWindow {
            hue_deg,
            tolerance_deg: DEFAULT_HUE_TOLERANCE_DEG,
            min_saturation: DEFAULT_MIN_SATURATION,
            min_value: DEFAULT_MIN_VALUE,
        }
    }

    /// Whether a colour with hue `h` (degrees), saturation `s` and value `v`
    /// (both 0..1) falls in the window.
    ///
    /// ```
    /// use seadock_core::marker::HueWindow;
    ///
    /// let red = HueWindow::new(0.0); // ±30°, as the default tolerance
    /// assert!(red.matches(350.0, 0.9, 0.8)); // the window wraps at 360°
    /// assert!(!red.matches(45.0, 0.9, 0.8)); // orange
    /// assert!(!red.matches(0.0, 0.1, 0.8)); // too grey to have a hue
    /// ```
    pub fn matches(&self, h: f64, s: f64, v: f64) -> bool {
        if s < self.min_saturation || v < self.min_value {
            return false;
        }
        let d = (h - self.hue_deg).rem_euclid(360.0);
        d.min(360.0 - d) <= self.tolerance_deg
    }
}

/// One ball of the marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Ball {
    /// Unique name (`"red"`).
    pub name: String,
    /// Centre in Σ_M.
    pub center: Point<Marker>,
    /// Diameter, millimetres.
    pub diameter_mm: f64,
    /// The hue window of its paint.
    pub hue: HueWindow,
}

impl Ball {
    /// Radius, millimetres.
    pub fn radius_mm(&self) -> f64 {
        self.diameter_mm / 2.0
    }
}

/// The model of the marker that RM-GA places at each candidate pose.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerModel {
    name: String,
    balls: Vec<Ball>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerFile {
    name: String,
    ball: Vec<BallFile>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BallFile {
    name: String,
    #[serde(deserialize_with = "crate::serde_exact::array")]
    center_mm: [f64; 3],
    diameter_mm: f64,
    hue_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    hue_tolerance_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    min_saturation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    min_value: Option<f64>,
}

impl Default for MarkerModel {
    /// The built-in marker: three 40 mm balls, red at `[0, 0, -55]`, green at
    /// `[0, -60, 30]`, blue at `[-25, 60, 40]`; no two ball distances are equal
    /// and the blue ball stands 25 mm proud toward the vehicle, so no view of it
    /// repeats another (section 4.1).
    fn default() -> Self {
        let ball = |name: &str, c: [f64; 3], hue: f64| Ball {
            name: name.into(),
            center: Point::new(c[0], c[1], c[2]),
            diameter_mm: 40.0,
            hue: HueWindow::new(hue),
        };
        MarkerModel {
            name: "rgb-3ball".into(),
            balls: vec![
                ball("red", [0.0, 0.0, -55.0], 0.0),
                ball("green", [0.0, -60.0, 30.0], 120.0),
                ball("blue", [-25.0, 60.0, 40.0], 240.0),
            ],
        }
    }
}

impl MarkerModel {
    /// A marker from its balls, validated: 2 to [`MAX_BALLS`] balls with
    /// unique, non-empty names, finite centres, positive diameters, hue
    /// windows in range, and no two balls intersecting.
    ///
    /// ```
    /// use seadock_core::error::MarkerProblem;
    /// use seadock_core::geometry::Point;
    /// use seadock_core::marker::{Ball, HueWindow, MarkerModel};
    ///
    /// let ball = |name: &str, y: f64| Ball {
    ///     name: name.into(),
    ///     center: Point::new(0.0, y, 0.0),
    ///     diameter_mm: 40.0,
    ///     hue: HueWindow::new(0.0),
    /// };
    /// let marker = MarkerModel::new("pair", vec![ball("a", 0.0), ball("b", 100.0)])?;
    /// assert_eq!(marker.balls().len(), 2);
    ///
    /// // Balls 30 mm apart with 40 mm diameters intersect: the error names both.
    /// let err = MarkerModel::new("pair", vec![ball("a", 0.0), ball("b", 30.0)]).unwrap_err();
    /// assert_eq!(err.ball.as_deref(), Some("a"));
    /// assert_eq!(err.problem, MarkerProblem::Overlap { other: "b".into() });
    /// # Ok::<(), seadock_core::error::MarkerError>(())
    /// ```
    pub fn new(name: impl Into<String>, balls: Vec<Ball>) -> Result<Self, MarkerError> {
        if balls.len() < 2 || balls.len() > MAX_BALLS {
            return Err(MarkerError::new(MarkerProblem::BallCount {
                found: balls.len(),
            }));
        }
        for (i, b) in balls.iter().enumerate() {
            let at = |field, problem| Err(MarkerError::ball(&b.name, field, problem));
            if b.name.is_empty() {
                return Err(MarkerError::new(MarkerProblem::EmptyName { index: i + 1 }));
            }
            if balls[..i].iter().any(|o| o.name == b.name) {
                return at(None, MarkerProblem::DuplicateName);
            }
            if !b.center.to_array().iter().all(|v| v.is_finite()) {
                return at(Some("center_mm"), MarkerProblem::NotFinite);
            }
            if !(b.diameter_mm.is_finite() && b.diameter_mm > 0.0) {
                return at(
                    Some("diameter_mm"),
                    MarkerProblem::OutOfRange("a positive number"),
                );
            }
            let h = &b.hue;
            if !(h.hue_deg.is_finite() && (0.0..360.0).contains(&h.hue_deg)) {
                return at(Some("hue_deg"), MarkerProblem::OutOfRange("in [0, 360)"));
            }
            if !(h.tolerance_deg.is_finite() && h.tolerance_deg > 0.0 && h.tolerance_deg <= 180.0) {
                return at(
                    Some("hue_tolerance_deg"),
                    MarkerProblem::OutOfRange("in (0, 180]"),
                );
            }
            for (v, field) in [
                (h.min_saturation, "min_saturation"),
                (h.min_value, "min_value"),
            ] {
                if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                    return at(Some(field), MarkerProblem::OutOfRange("in [0, 1]"));
                }
            }
        }
        for (i, a) in balls.iter().enumerate() {
            for b in &balls[i + 1..] {
                if a.center.distance(&b.center) < (a.radius_mm() + b.radius_mm()) * 0.999 {
                    return Err(MarkerError::ball(
                        &a.name,
                        None,
                        MarkerProblem::Overlap {
                            other: b.name.clone(),
                        },
                    ));
                }
            }
        }
        Ok(MarkerModel {
            name: name.into(),
            balls,
        })
    }

    /// Reads a marker TOML file (see `INTERFACE.md`): [`Error::Io`] if it
    /// cannot be read, [`Error::Marker`] naming the file if it is no marker.
    pub fn load(path: &Path) -> Result<Self> {
        Ok(Self::from_toml(path, &read_text(path)?)?)
    }

    /// Parses marker TOML; `path` only names the file in errors.
    ///
    /// ```
    /// use std::path::Path;
    /// use seadock_core::marker::MarkerModel;
    ///
    /// let text = r#"
    /// name = "two-ball"
    /// [[ball]]
    /// name = "red"
    /// center_mm = [0.0, 0.0, -55.0]
    /// diameter_mm = 40.0
    /// hue_deg = 0.0
    /// [[ball]]
    /// name = "green"
    /// center_mm = [0.0, -60.0, 30.0]
    /// diameter_mm = 40.0
    /// hue_deg = 420.0
    /// "#;
    /// let err = MarkerModel::from_toml(Path::new("m.toml"), text).unwrap_err();
    /// assert_eq!(err.to_string(), r#"marker m.toml: ball "green": hue_deg must be in [0, 360)"#);
    /// let fixed = text.replace("420.0", "120.0");
    /// let marker = MarkerModel::from_toml(Path::new("m.toml"), &fixed)?;
    /// assert_eq!(marker.balls()[1].name, "green");
    /// # Ok::<(), seadock_core::error::MarkerError>(())
    /// ```
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, MarkerError> {
        let file: MarkerFile = toml::from_str(text).map_err(|e| {
            MarkerError::new(MarkerProblem::Syntax(toml_error(text, &e))).in_file(path)
        })?;
        let balls = file
            .ball
            .into_iter()
            .map(|b| Ball {
                name: b.name,
                center: Point::new(b.center_mm[0], b.center_mm[1], b.center_mm[2]),
                diameter_mm: b.diameter_mm,
                hue: HueWindow {
                    hue_deg: b.hue_deg,
                    tolerance_deg: b.hue_tolerance_deg.unwrap_or(DEFAULT_HUE_TOLERANCE_DEG),
                    min_saturation: b.min_saturation.unwrap_or(DEFAULT_MIN_SATURATION),
                    min_value: b.min_value.unwrap_or(DEFAULT_MIN_VALUE),
                },
            })
            .collect();
        MarkerModel::new(file.name, balls).map_err(|e| e.in_file(path))
    }

    /// The marker as TOML, every per-ball setting written out.
    pub fn to_toml(&self) -> String {
        let file = MarkerFile {
            name: self.name.clone(),
            ball: self
                .balls
                .iter()
                .map(|b| BallFile {
                    name: b.name.clone(),
                    center_mm: b.center.to_array(),
                    diameter_mm: b.diameter_mm,
                    hue_deg: b.hue.hue_deg,
                    hue_tolerance_deg: Some(b.hue.tolerance_deg),
                    min_saturation: Some(b.hue.min_saturation),
                    min_value: Some(b.hue.min_value),
                })
                .collect(),
        };
        toml::to_string(&file).expect("a marker always serialises")
    }

    /// The marker's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The balls, in file order; a ball's index is its bit in the hue-class map.
    pub fn balls(&self) -> &[Ball] {
        &self.balls
    }

    /// The balls' centres, in ball order, in the frame `F` that `marker_in_f`
    /// (the pose of Σ_M in `F`) maps the marker into. The contract's
    /// `balls[].center_mm`, in the left camera's optical frame, are
    /// `centres_in(&(rig.left_from_vehicle() * pose))` for the pose of Σ_M
    /// in Σ_H.
    ///
    /// ```
    /// use seadock_core::camera::StereoRig;
    /// use seadock_core::geometry::{LeftOptical, MarkerPose, Point};
    /// use seadock_core::marker::MarkerModel;
    ///
    /// let rig = StereoRig::paper();
    /// let marker = MarkerModel::default();
    /// // The marker 600 mm straight ahead of the rig, unrotated.
    /// let pose = MarkerPose::from_parts([600.0, 0.0, 0.0].into(), Default::default());
    /// let centres: Vec<Point<LeftOptical>> = marker.centres_in(&(rig.left_from_vehicle() * pose));
    /// // The red ball at z_M = -55 mm (up in Σ_H) is 89 mm to the left camera's right.
    /// assert!(centres[0].distance(&Point::new(89.0, -55.0, 600.0)) < 1e-9);
    /// ```
    pub fn centres_in<F>(&self, marker_in_f: &Transform<F, Marker>) -> Vec<Point<F>> {
        self.balls
            .iter()
            .map(|b| marker_in_f.apply(&b.center))
            .collect()
    }

    /// The largest distance, mm, between a ball placed by pose `a` and the
    /// same ball placed by pose `b` (both of Σ_M in frame `F`): the
    /// worst-ball error of an estimate `a` against the truth `b`.
    ///
    /// ```
    /// use seadock_core::geometry::MarkerPose;
    /// use seadock_core::marker::MarkerModel;
    /// let at = |y: f64| MarkerPose::from_parts([600.0, y, 0.0].into(), Default::default());
    /// let error = MarkerModel::default().worst_ball_distance_mm(&at(1.5), &at(0.0));
    /// assert!((error - 1.5).abs() < 1e-9);
    /// ```
    pub fn worst_ball_distance_mm<F>(
        &self,
        a: &Transform<F, Marker>,
        b: &Transform<F, Marker>,
    ) -> f64 {
        self.balls
            .iter()
            .map(|ball| a.apply(&ball.center).distance(&b.apply(&ball.center)))
            .fold(0.0, f64::max)
    }

    /// Each ball's name and centre in frame `F`, the marker's pose in `F`
    /// being `marker_in_f`: what an estimate reports.
    pub fn named_centres_in<F>(
        &self,
        marker_in_f: &Transform<F, Marker>,
    ) -> Vec<(String, Point<F>)> {
        self.balls
            .iter()
            .map(|b| (b.name.clone(), marker_in_f.apply(&b.center)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_marker_has_no_repeated_ball_distance() {
        let m = MarkerModel::default();
        let b = m.balls();
        let d = [
            b[0].center.distance(&b[1].center),
            b[0].center.distance(&b[2].center),
            b[1].center.distance(&b[2].center),
        ];
        assert!(
            (d[0] - d[1]).abs() > 5.0 && (d[0] - d[2]).abs() > 5.0 && (d[1] - d[2]).abs() > 5.0,
            "{d:?}"
        );
    }

    #[test]
    fn red_window_wraps_at_360() {
        let w = HueWindow::new(0.0);
        assert!(w.matches(350.0, 0.9, 0.9));
        assert!(w.matches(10.0, 0.9, 0.9));
        assert!(!w.matches(60.0, 0.9, 0.9));
        assert!(!w.matches(0.0, 0.1, 0.9), "too grey");
        assert!(!w.matches(0.0, 0.9, 0.05), "too dark");
    }

    #[test]
    fn toml_round_trips_and_validates() {
        let m = MarkerModel::default();
        let text = m.to_toml();
        let back = MarkerModel::from_toml(Path::new("m.toml"), &text).unwrap();
        assert_eq!(back, m);
        let contract_example = r#"
name = "rgb-3ball"
[[ball]]
name = "red"
center_mm = [0.0, 0.0, -55.0]
diameter_mm = 40.0
hue_deg = 0.0
[[ball]]
name = "green"
center_mm = [0.0, -60.0, 30.0]
diameter_mm = 40.0
hue_deg = 120.0
hue_tolerance_deg = 20.0
min_saturation = 0.5
min_value = 0.2
"#;
        let two = MarkerModel::from_toml(Path::new("two.toml"), contract_example).unwrap();
        assert_eq!(two.balls()[1].hue.tolerance_deg, 20.0);
        for (bad, needle) in [
            (contract_example.replace("\"green\"", "\"red\""), "twice"),
            (
                contract_example.replace(
                    "diameter_mm = 40.0\nhue_deg = 120.0",
                    "diameter_mm = -4.0\nhue_deg = 120.0",
                ),
                "diameter",
            ),
            (
                contract_example.replace("hue_deg = 120.0", "hue_deg = 400.0"),
                "hue_deg",
            ),
            (
                contract_example.replace("min_value = 0.2", "min_value = nan"),
                "min_value",
            ),
            (
                contract_example.replace(
                    "center_mm = [0.0, -60.0, 30.0]",
                    "center_mm = [0.0, -10.0, -50.0]",
                ),
                "overlap",
            ),
            (
                contract_example.replace("hue_deg = 0.0", "hue = 0.0"),
                "line",
            ),
        ] {
            let msg = MarkerModel::from_toml(Path::new("bad.toml"), &bad)
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(needle) && !msg.contains('\n'),
                "{msg}"
            );
        }
    }
}
