//! Scripted motion of the marker relative to the vehicle, and seeded random
//! poses for accuracy tests.

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand_pcg::Pcg64Mcg;
use serde::Deserialize;

use seadock_core::camera::{Side, StereoRig};
use seadock_core::error::{Error, Result, read_text};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;

/// A pose of Σ_M in Σ_H at a time: position in millimetres and roll, pitch,
/// yaw in degrees (ZYX, see [`rotation_from_rpy_deg`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keyframe {
    /// Time, seconds.
    pub t_s: f64,
    /// Position of Σ_M in Σ_H, mm.
    pub position_mm: [f64; 3],
    /// Roll, pitch, yaw of Σ_M in Σ_H, degrees.
    pub rpy_deg: [f64; 3],
}

impl Keyframe {
    /// The keyframe's pose.
    pub fn pose(&self) -> MarkerPose {
        let [r, p, y] = self.rpy_deg;
        MarkerPose::from_parts(
            Vector3::from(self.position_mm),
            rotation_from_rpy_deg(r, p, y),
        )
    }
}

/// How the marker moves relative to the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// The marker holds one pose.
    Still(Keyframe),
    /// The built-in approach: 800 → 400 mm in 3 s with sway, heave, yaw and a
    /// little roll and pitch, all of it within both cameras' view.
    Approach,
    /// Keyframes, interpolated linearly in position and by slerp in rotation;
    /// held constant before the first and after the last.
    Keyframes(Vec<Keyframe>),
}

/// The header a trajectory CSV file starts with.
pub const TRAJECTORY_CSV_HEADER: &str = "t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg";

impl Trajectory {
    /// Duration of the built-in approach, seconds.
    pub const APPROACH_S: f64 = 3.0;

    /// The pose at time `t_s`.
    pub fn pose_at(&self, t_s: f64) -> MarkerPose {
        match self {
            Trajectory::Still(k) => k.pose(),
            Trajectory::Approach => approach(t_s).pose(),
            Trajectory::Keyframes(keys) => {
                let i = keys.partition_point(|k| k.t_s <= t_s);
                if i == 0 {
                    return keys[0].pose();
                }
                if i == keys.len() {
                    return keys[keys.len() - 1].pose();
                }
                let (a, b) = (&keys[i - 1], &keys[i]);
                let s = (t_s - a.t_s) / (b.t_s - a.t_s);
                let (pa, pb) = (a.pose(), b.pose());
                let position = pa.translation_mm() * (1.0 - s) + pb.translation_mm() * s;
                let rotation: UnitQuaternion<f64> = pa.rotation().slerp(&pb.rotation(), s);
                MarkerPose::from_parts(position, rotation)
            }
        }
    }

    /// The natural length of the trajectory, seconds (0 for a still pose).
    pub fn duration_s(&self) -> f64 {
        match self {
            Trajectory::Still(_) => 0.0,
            Trajectory::Approach => Self::APPROACH_S,
            Trajectory::Keyframes(keys) => keys[keys.len() - 1].t_s - keys[0].t_s,
        }
    }

    /// Reads keyframes from CSV with the header [`TRAJECTORY_CSV_HEADER`]
    /// (fields may be padded with spaces; blank lines and lines starting
    /// with `#` are skipped), times increasing. Errors name the file and line.
    pub fn load_csv(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let err = |line: u64, m: &str| Error::Trajectory {
            path: path.to_path_buf(),
            message: format!("line {line}: {m}"),
        };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let line_of = |r: &csv::StringRecord| r.position().map_or(1, csv::Position::line);
        let mut records = reader.records().filter(|r| {
            // A line of spaces is a record of one empty field: blank too.
            !matches!(r, Ok(r) if r.iter().all(str::is_empty))
        });
        let mut next = || {
            records.next().map(|r| {
                r.map_err(|e| {
                    let line = e.position().map_or(1, csv::Position::line);
                    err(line, &e.to_string())
                })
            })
        };
        match next().transpose()? {
            Some(h) if h.iter().eq(TRAJECTORY_CSV_HEADER.split(',')) => {}
            Some(h) => {
                return Err(err(
                    line_of(&h),
                    &format!("expected the header {TRAJECTORY_CSV_HEADER}"),
                ));
            }
            None => return Err(err(1, "empty file")),
        }
        let mut keys: Vec<Keyframe> = Vec::new();
        while let Some(record) = next().transpose()? {
            let line = line_of(&record);
            let row: KeyframeRow = Some(&record)
                .filter(|r| r.len() == 7)
                .and_then(|r| r.deserialize(None).ok())
                .filter(KeyframeRow::is_finite)
                .ok_or_else(|| err(line, "expected 7 finite numbers"))?;
            if keys.last().is_some_and(|k| row.t_s <= k.t_s) {
                return Err(err(line, "times must increase"));
            }
            keys.push(row.into());
        }
        if keys.is_empty() {
            return Err(err(2, "no keyframes"));
        }
        Ok(Trajectory::Keyframes(keys))
    }
}

/// A row of a trajectory CSV file, its columns in the order of
/// [`TRAJECTORY_CSV_HEADER`].
#[derive(Debug, Deserialize)]
struct KeyframeRow {
    t_s: f64,
    x_mm: f64,
    y_mm: f64,
    z_mm: f64,
    roll_deg: f64,
    pitch_deg: f64,
    yaw_deg: f64,
}

impl KeyframeRow {
    fn is_finite(&self) -> bool {
        [
            self.t_s,
            self.x_mm,
            self.y_mm,
            self.z_mm,
            self.roll_deg,
            self.pitch_deg,
            self.yaw_deg,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

impl From<KeyframeRow> for Keyframe {
    fn from(r: KeyframeRow) -> Self {
        Keyframe {
            t_s: r.t_s,
            position_mm: [r.x_mm, r.y_mm, r.z_mm],
            rpy_deg: [r.roll_deg, r.pitch_deg, r.yaw_deg],
        }
    }
}

/// The built-in approach at time `t` (clamped to its 3 s).
fn approach(t_s: f64) -> Keyframe {
    use std::f64::consts::TAU;
    let s = (t_s / Trajectory::APPROACH_S).clamp(0.0, 1.0);
    // Sway narrows as the marker comes close, to stay in both cameras' view.
    let sway = 35.0 * (1.0 - 0.7 * s);
    Keyframe {
        t_s,
        position_mm: [
            800.0 - 400.0 * s,
            sway * (TAU * s).sin(),
            18.0 * (TAU * 1.5 * s).sin(),
        ],
        rpy_deg: [
            3.0 * (TAU * s).cos(),
            2.0 * (TAU * 2.0 * s).sin(),
            12.0 * (TAU * s + 1.0).sin(),
        ],
    }
}

/// Draws seeded random poses with the marker wholly in both cameras' view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSampler {
    /// Range of x_H (depth), mm.
    pub x_mm: [f64; 2],
    /// Largest |yaw|, degrees.
    pub yaw_deg: f64,
    /// Largest |roll| and |pitch|, degrees.
    pub roll_pitch_deg: f64,
    /// Clearance of every ball from the image border, in ball radii.
    pub margin_radii: f64,
}

impl Default for PoseSampler {
    /// The accuracy test's envelope: 350–800 mm, yaw ±25°, roll and pitch ±10°.
    fn default() -> Self {
        PoseSampler {
            x_mm: [350.0, 800.0],
            yaw_deg: 25.0,
            roll_pitch_deg: 10.0,
            margin_radii: 0.5,
        }
    }
}

impl PoseSampler {
    /// One pose; rejection-samples the lateral position until every ball lies
    /// inside both images with the margin.
    pub fn sample(&self, rng: &mut Pcg64Mcg, rig: &StereoRig, marker: &MarkerModel) -> MarkerPose {
        let u = |rng: &mut Pcg64Mcg, a: f64, b: f64| a + (b - a) * rng.random::<f64>();
        loop {
            let x = u(rng, self.x_mm[0], self.x_mm[1]);
            let (rp, yaw) = (self.roll_pitch_deg, self.yaw_deg);
            let q = rotation_from_rpy_deg(u(rng, -rp, rp), u(rng, -rp, rp), u(rng, -yaw, yaw));
            let half = 0.5 * x;
            let pose = MarkerPose::from_parts(
                Vector3::new(x, u(rng, -half, half), u(rng, -half, half)),
                q,
            );
            if fully_visible(rig, marker, &pose, self.margin_radii) {
                return pose;
            }
        }
    }
}

/// Whether every ball's image, grown by `margin_radii` of its radius, lies
/// inside both images.
pub fn fully_visible(
    rig: &StereoRig,
    marker: &MarkerModel,
    pose: &MarkerPose,
    margin_radii: f64,
) -> bool {
    Side::BOTH.iter().all(|&side| {
        let cam = rig.camera(side);
        let to_cam = rig.camera_from_vehicle(side) * *pose;
        marker.balls().iter().all(|b| {
            let c = to_cam.apply(&b.center);
            let z = c.mm().z;
            let Some(px) = cam.project(&c).filter(|_| z > b.radius_mm() * 2.0) else {
                return false;
            };
            // The silhouette's extent, with room for off-axis elongation.
            let reach = cam.intrinsics().fx.max(cam.intrinsics().fy) * b.radius_mm() / z
                * (1.25 + margin_radii);
            px.u - reach >= 0.0
                && px.v - reach >= 0.0
                && px.u + reach <= cam.width() as f64 - 1.0
                && px.v + reach <= cam.height() as f64 - 1.0
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_approach_stays_in_view_from_800_to_400_mm() {
        let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
        let t = Trajectory::Approach;
        for i in 0..90 {
            let pose = t.pose_at(i as f64 / 30.0);
            assert!(
                fully_visible(&rig, &marker, &pose, 0.0),
                "frame {i}: {pose:?}"
            );
        }
        assert_eq!(t.pose_at(0.0).translation_mm().x, 800.0);
        assert!((t.pose_at(3.0).translation_mm().x - 400.0).abs() < 1e-9);
    }

    #[test]
    fn keyframes_interpolate_and_hold() {
        let k = |t_s, x, yaw| Keyframe {
            t_s,
            position_mm: [x, 0.0, 0.0],
            rpy_deg: [0.0, 0.0, yaw],
        };
        let t = Trajectory::Keyframes(vec![k(0.0, 600.0, 0.0), k(1.0, 400.0, 20.0)]);
        let mid = t.pose_at(0.5);
        assert!((mid.translation_mm().x - 500.0).abs() < 1e-9);
        assert!((mid.rotation().angle().to_degrees() - 10.0).abs() < 1e-9);
        assert_eq!(t.pose_at(5.0).translation_mm().x, 400.0);
    }

    #[test]
    fn csv_trajectories_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("t.csv");
        std::fs::write(
            &good,
            format!("{TRAJECTORY_CSV_HEADER}\n0,600,0,0,0,0,0\n1.5,450,10,-5,0,0,8\n"),
        )
        .unwrap();
        assert!((Trajectory::load_csv(&good).unwrap().duration_s() - 1.5).abs() < 1e-12);
        let bad = dir.path().join("b.csv");
        std::fs::write(
            &bad,
            format!("{TRAJECTORY_CSV_HEADER}\n0,600,0,0,0,0,0\n0,450,nan,-5,0,0,8\n"),
        )
        .unwrap();
        let msg = Trajectory::load_csv(&bad).unwrap_err().to_string();
        assert!(msg.contains("b.csv") && msg.contains("line 3"), "{msg}");
        // Comments, blank lines and padding are allowed; lines keep their numbers.
        let padded = dir.path().join("p.csv");
        let header = TRAJECTORY_CSV_HEADER.replace(',', ", ");
        std::fs::write(
            &padded,
            format!("# approach\n\n{header}\n 0, 600,0,0,0,0,0\n   \n# hold\n1,500,0,0,0,0,0\n0.5,1,2,3,4,5,6\n"),
        )
        .unwrap();
        let msg = Trajectory::load_csv(&padded).unwrap_err().to_string();
        assert!(msg.ends_with("p.csv: line 8: times must increase"), "{msg}");
        for (name, text, expected) in [
            ("e.csv", "# nothing\n".to_string(), "line 1: empty file"),
            ("h.csv", "t,x\n".to_string(), "line 1: expected the header"),
            (
                "n.csv",
                format!("{TRAJECTORY_CSV_HEADER}\n"),
                "line 2: no keyframes",
            ),
            (
                "s.csv",
                format!("{TRAJECTORY_CSV_HEADER}\n0,1,2\n"),
                "line 2: expected 7 finite numbers",
            ),
            (
                "i.csv",
                format!("{TRAJECTORY_CSV_HEADER}\n0,1,2,3,4,5,inf\n"),
                "line 2: expected 7 finite numbers",
            ),
        ] {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            let msg = Trajectory::load_csv(&path).unwrap_err().to_string();
            assert!(msg.contains(name) && msg.contains(expected), "{msg}");
        }
        let keys = Trajectory::Keyframes(vec![
            Keyframe {
                t_s: 0.0,
                position_mm: [600.0, 0.0, 0.0],
                rpy_deg: [0.0; 3],
            },
            Keyframe {
                t_s: 1.0,
                position_mm: [500.0, 0.0, 0.0],
                rpy_deg: [0.0; 3],
            },
        ]);
        std::fs::write(
            &padded,
            format!("{header}\n\n0, 600,0,0,0,0,0\n# hold\n1,500,0,0,0,0,0\n"),
        )
        .unwrap();
        assert_eq!(Trajectory::load_csv(&padded).unwrap(), keys);
    }

    #[test]
    fn sampled_poses_are_visible_and_reproducible() {
        let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
        let s = PoseSampler::default();
        let draw = |seed| {
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            (0..20)
                .map(|_| s.sample(&mut rng, &rig, &marker))
                .collect::<Vec<_>>()
        };
        let a = draw(9);
        assert!(a.iter().all(|p| fully_visible(&rig, &marker, p, 0.5)));
        assert!(
            a.iter()
                .zip(draw(9))
                .all(|(p, q)| p.translation_mm() == q.translation_mm())
        );
    }
}
