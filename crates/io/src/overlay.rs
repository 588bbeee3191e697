//! The overlay: what a user looks at first. Both raw images side by side
//! under a banner (frame, time, fitness, detection, health, camera faults,
//! position; in a docking, the stage and the four thrusters' voltages), each
//! ball's
//! projected outline at the estimated pose in its paint's colour (the exact
//! silhouette of the sphere, whose inside and outside rings Eq. (1) samples),
//! and the marker's axes (x red, y green, z blue, 60 mm). Written as PNGs or
//! as a video through FFmpeg.

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::sync::Once;

use image::RgbImage;
use plotters::prelude::*;
use plotters::style::FontStyle;
use seadock_core::camera::{Side, StereoRig};
use seadock_core::estimator::Estimate;
use seadock_core::geometry::{Marker, MarkerPose, Point};
use seadock_core::health::{CameraFault, CameraFaults, Health};
use seadock_core::marker::MarkerModel;
use seadock_core::sequence::SequenceFrame;

use crate::error::VideoError;
use crate::ffmpeg::Encoder;

/// Height of the banner above the images, pixels: three lines of text.
pub const BANNER_PX: u32 = 64;

/// The pose an overlay shows and how it was found.
#[derive(Debug, Clone, Copy)]
pub struct Shown {
    /// The pose of Σ_M in Σ_H.
    pub pose: MarkerPose,
    /// Eq. (1) at the pose.
    pub fitness: f64,
    /// Whether the pose is used (a detection).
    pub detected: bool,
    /// Generations run on the frame.
    pub generations: u64,
    /// Time the estimate took, milliseconds.
    pub elapsed_ms: f64,
}

impl From<&Estimate> for Shown {
    fn from(e: &Estimate) -> Self {
        Shown {
            pose: e.pose,
            fitness: e.fitness,
            detected: e.detected,
            generations: e.generations,
            elapsed_ms: e.elapsed.as_secs_f64() * 1000.0,
        }
    }
}

/// What the banner says of a frame besides its pose: the pose's health and
/// the cameras' faults, and in a docking the stage and the commands.
#[derive(Debug, Clone, Copy, Default)]
pub struct Caption {
    /// The pose's health, where a monitor follows the frames.
    pub health: Option<Health>,
    /// The cameras' faults on the frame.
    pub camera_faults: CameraFaults,
    /// The docking strategy's stage and the voltages commanded.
    pub dock: Option<DockCaption>,
}

/// A docking's part of the banner.
#[derive(Debug, Clone, Copy)]
pub struct DockCaption {
    /// The strategy's stage.
    pub stage: &'static str,
    /// The voltages commanded after the frame, Eqs. (2)–(5): surge, sway,
    /// heave, yaw (2.5 V neutral); `None` when nothing is commanded.
    pub volts: Option<[f64; 4]>,
}

/// Length of the drawn marker axes, millimetres.
const AXIS_MM: f64 = 60.0;

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font: legible text whatever fonts the machine has.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// The red, green and blue (0–1) of a hue (degrees), full saturation and
/// value: a ball's paint as drawn and logged.
pub fn hue_rgb(hue_deg: f64) -> [f64; 3] {
    let h = hue_deg.rem_euclid(360.0) / 60.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    match h as u32 {
        0 => [1.0, x, 0.0],
        1 => [x, 1.0, 0.0],
        2 => [0.0, 1.0, x],
        3 => [0.0, x, 1.0],
        4 => [x, 0.0, 1.0],
        _ => [1.0, 0.0, x],
    }
}

fn hue_colour(hue_deg: f64) -> RGBColor {
    let [r, g, b] = hue_rgb(hue_deg).map(|v| (v * 255.0).round() as u8);
    RGBColor(r, g, b)
}

/// Draws overlays for one rig and marker.
pub struct Overlay {
    rig: StereoRig,
    marker: MarkerModel,
}

impl Overlay {
    /// An overlay of `marker` seen by `rig`.
    pub fn new(rig: StereoRig, marker: MarkerModel) -> Self {
        register_font();
        Overlay { rig, marker }
    }

    /// The overlay's size: both cameras side by side under the banner.
    pub fn size(&self) -> (u32, u32) {
        let (l, r) = (self.rig.camera(Side::Left), self.rig.camera(Side::Right));
        (
            l.width() + r.width(),
            l.height().max(r.height()) + BANNER_PX,
        )
    }

    /// The outline of a sphere (centre `c` in the camera's optical frame,
    /// radius `r`) on the raw image: the circle where the lines of sight
    /// touch the sphere, projected through the camera's distortion.
    fn outline(&self, side: Side, c: [f64; 3], r: f64) -> Vec<(i32, i32)> {
        let d2 = c.iter().map(|v| v * v).sum::<f64>();
        if d2 <= r * r {
            return Vec::new();
        }
        let d = d2.sqrt();
        let axis = c.map(|v| v / d);
        // Centre and radius of the circle of tangency.
        let k = 1.0 - r * r / d2;
        let centre = c.map(|v| v * k);
        let radius = r * (d2 - r * r).sqrt() / d;
        // Two unit vectors across the line of sight.
        let helper = if axis[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let e1 = cross(axis, helper);
        let n1 = e1.iter().map(|v| v * v).sum::<f64>().sqrt();
        let e1 = e1.map(|v| v / n1);
        let e2 = cross(axis, e1);
        let cam = self.rig.camera(side);
        (0..=64)
            .filter_map(|i| {
                let t = TAU * i as f64 / 64.0;
                let p = [0, 1, 2].map(|j| centre[j] + radius * (t.cos() * e1[j] + t.sin() * e2[j]));
                let px = cam.project(&Point::<seadock_core::geometry::Optical>::new(
                    p[0], p[1], p[2],
                ))?;
                Some((px.u.round() as i32, px.v.round() as i32))
            })
            .collect()
    }

    /// The overlay of `frame` showing `shown` with `caption`.
    pub fn draw(&self, frame: &SequenceFrame, shown: &Shown, caption: &Caption) -> RgbImage {
        let (w, h) = self.size();
        let mut canvas = RgbImage::new(w, h);
        let lw = self.rig.camera(Side::Left).width();
        image::imageops::replace(&mut canvas, &frame.left, 0, BANNER_PX.into());
        image::imageops::replace(&mut canvas, &frame.right, lw.into(), BANNER_PX.into());
        {
            let root = BitMapBackend::with_buffer(&mut canvas, (w, h)).into_drawing_area();
            // Drawing into memory cannot fail but for a bad size, which the
            // canvas rules out; a failed stroke leaves the pixels as they are.
            let _ = self.draw_on(&root, frame, shown, caption, lw);
            let _ = root.present();
        }
        canvas
    }

    fn draw_on<'a>(
        &self,
        root: &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
        frame: &SequenceFrame,
        estimate: &Shown,
        caption: &Caption,
        left_width: u32,
    ) -> Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>> {
        let (w, _) = self.size();
        root.draw(&Rectangle::new(
            [(0, 0), (w as i32, BANNER_PX as i32)],
            RGBColor(20, 20, 28).filled(),
        ))?;
        let p = estimate.pose.translation_mm();
        let state = if estimate.detected {
            ("detected", RGBColor(120, 230, 120))
        } else {
            ("not detected", RGBColor(255, 110, 90))
        };
        let font: TextStyle = ("sans-serif", 17).into_font().into();
        // Line 1: frame, time, fitness, then the detection, the health and
        // any camera fault, each in its colour.
        let mut x = 8;
        let mut say = |text: String, colour: RGBColor| {
            let width = root
                .estimate_text_size(&text, &font)
                .map_or(0, |(w, _)| w as i32);
            let drawn = root.draw(&Text::new(text, (x, 4), font.color(&colour)));
            x += width;
            drawn
        };
        say(
            format!(
                "frame {}   t {:.3} s   fitness {:+.3}   ",
                frame.index, frame.t_s, estimate.fitness
            ),
            WHITE,
        )?;
        say(state.0.to_string(), state.1)?;
        if let Some(health) = caption.health {
            let colour = match health {
                Health::Healthy => RGBColor(120, 230, 120),
                Health::Degraded | Health::WarmingUp => RGBColor(250, 210, 90),
                Health::Stale => RGBColor(255, 110, 90),
            };
            say(format!("   {health}"), colour)?;
        }
        let faults = caption.camera_faults;
        for (name, fault) in [("left", faults.left), ("right", faults.right)] {
            if let Some(fault) = fault {
                say(
                    format!("   {name} camera {}", CameraFault::name(fault)),
                    RGBColor(255, 110, 90),
                )?;
            }
        }
        let grey = font.color(&RGBColor(200, 200, 210));
        let line2 = format!(
            "marker in vehicle frame: x {:.1}  y {:.1}  z {:.1} mm   {} generations, {:.1} ms",
            p.x, p.y, p.z, estimate.generations, estimate.elapsed_ms
        );
        root.draw(&Text::new(line2, (8, 24), grey.clone()))?;
        if let Some(dock) = &caption.dock {
            let commands = match dock.volts {
                Some([surge, sway, heave, yaw]) => format!(
                    "surge {surge:.2} V  sway {sway:.2} V  heave {heave:.2} V  yaw {yaw:.2} V"
                ),
                None => "no command".to_string(),
            };
            let line3 = format!("stage {}   {commands}", dock.stage);
            root.draw(&Text::new(line3, (8, 44), grey))?;
        }
        for (side, dx) in [(Side::Left, 0), (Side::Right, left_width as i32)] {
            let cam_from_marker = self.rig.camera_from_vehicle(side) * estimate.pose;
            let shift = |(u, v): (i32, i32)| (u + dx, v + BANNER_PX as i32);
            for ball in self.marker.balls() {
                let c = (cam_from_marker * ball.center).to_array();
                let outline: Vec<_> = self
                    .outline(side, c, ball.radius_mm())
                    .into_iter()
                    .map(shift)
                    .collect();
                // The paint's colour, lightened to stand out against the
                // paint itself, over a dark edge.
                let RGBColor(r, g, b) = hue_colour(ball.hue.hue_deg);
                let light = |c: u8| c / 2 + 128;
                let colour = RGBColor(light(r), light(g), light(b));
                root.draw(&PathElement::new(outline.clone(), BLACK.stroke_width(4)))?;
                root.draw(&PathElement::new(outline, colour.stroke_width(2)))?;
            }
            let cam = self.rig.camera(side);
            let at = |p: [f64; 3]| {
                let q = cam_from_marker * Point::<Marker>::new(p[0], p[1], p[2]);
                cam.project(&q)
                    .map(|px| shift((px.u.round() as i32, px.v.round() as i32)))
            };
            let Some(origin) = at([0.0; 3]) else { continue };
            let axes = [
                ([AXIS_MM, 0.0, 0.0], RGBColor(255, 60, 60)),
                ([0.0, AXIS_MM, 0.0], RGBColor(60, 255, 60)),
                ([0.0, 0.0, AXIS_MM], RGBColor(80, 140, 255)),
            ];
            for (end, colour) in axes {
                if let Some(end) = at(end) {
                    root.draw(&PathElement::new(vec![origin, end], colour.stroke_width(2)))?;
                }
            }
        }
        Ok(())
    }
}

/// Where overlays go: a video, a directory of PNGs, or both.
pub struct OverlayWriter {
    video: Option<Encoder>,
    dir: Option<PathBuf>,
}

impl OverlayWriter {
    /// Overlays of `size` into the video `video` at `fps` and/or as
    /// `dir/NNNNNN.png`; the directory is made if missing.
    pub fn create(
        video: Option<&Path>,
        dir: Option<&Path>,
        size: (u32, u32),
        fps: f64,
    ) -> Result<Self, VideoError> {
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir).map_err(|source| VideoError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        Ok(OverlayWriter {
            video: video.map(|p| Encoder::create(p, size, fps)).transpose()?,
            dir: dir.map(Path::to_path_buf),
        })
    }

    /// Writes the overlay of frame `index`.
    pub fn write(&mut self, index: usize, image: &RgbImage) -> Result<(), VideoError> {
        if let Some(video) = &mut self.video {
            video.write(image)?;
        }
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("{index:06}.png"));
            image.save(&path).map_err(|e| VideoError::Io {
                path: path.clone(),
                source: std::io::Error::other(e),
            })?;
        }
        Ok(())
    }

    /// Finishes the video; returns its frame count (0 without a video).
    pub fn finish(self) -> Result<u64, VideoError> {
        self.video.map_or(Ok(0), Encoder::finish)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_of_a_ball_straight_ahead_is_a_circle_of_its_apparent_radius() {
        let overlay = Overlay::new(StereoRig::paper(), MarkerModel::default());
        // 20 mm ball 600 mm ahead, fx = 600 px: radius 600·20/√(600²−20²) px.
        let pts = overlay.outline(Side::Left, [0.0, 0.0, 600.0], 20.0);
        assert_eq!(pts.len(), 65);
        let want = 600.0 * 20.0 / (600.0f64 * 600.0 - 400.0).sqrt();
        for (u, v) in pts {
            let r = ((u as f64 - 319.5).powi(2) + (v as f64 - 239.5).powi(2)).sqrt();
            assert!((r - want).abs() < 1.0, "{r} vs {want}");
        }
        assert!(
            overlay
                .outline(Side::Left, [0.0, 0.0, 10.0], 20.0)
                .is_empty()
        );
        assert_eq!(hue_colour(0.0), RGBColor(255, 0, 0));
        assert_eq!(hue_colour(120.0), RGBColor(0, 255, 0));
        assert_eq!(hue_colour(240.0), RGBColor(0, 0, 255));
    }
}
