//! Draws docs/sample-pattern.png: the shipped sample pattern (Fig. 4c) on a
//! ball image, beside the fitness of Eq. (1) against depth, lateral and yaw
//! offsets from the true pose of a rendered pair, so that one sees the peak
//! is sharp (no plateau) and the basin about a ball radius wide.
//!
//! `cargo run --release --example sample_pattern [OUT.png]`

use seadock_core::camera::StereoRig;
use seadock_core::fitness::{FitnessModel, SamplePattern};
use seadock_core::geometry::{MarkerPose, PoseParams, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_core::vision::{StereoFrame, Vision};
use seadock_lab::plot::{Panel, Rgb, Series, sample_pattern_png};
use seadock_sim::{RenderOptions, Renderer, SceneConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/sample-pattern.png".into());
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let truth = MarkerPose::from_parts(
        nalgebra::Vector3::new(600.0, 20.0, -30.0),
        rotation_from_rpy_deg(3.0, -5.0, 15.0),
    );
    let pair = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default()).render(
        &truth,
        &RenderOptions::default(),
        1,
    );
    let mut frame = StereoFrame::for_rig(&rig);
    Vision::new(&rig, &marker).prepare(&pair.left, &pair.right, &mut frame)?;
    let pattern = SamplePattern::default();
    let model = FitnessModel::new(&rig, &marker, pattern.clone());
    let phi = PoseParams::from_pose(&truth);
    let profile = |offset: &dyn Fn(f64) -> PoseParams, span: f64| -> Vec<(f64, f64)> {
        (-200..=200)
            .map(|k| k as f64 / 200.0 * span)
            .map(|d| (d, model.evaluate(&frame, &offset(d))))
            .collect()
    };
    let blue = Rgb(31, 119, 180);
    let shifted = |axis: usize| {
        move |d: f64| {
            let mut p = phi;
            p.position_mm[axis] += d;
            p
        }
    };
    let depth = Panel {
        title: "F against depth error (x_H)",
        x_label: "Δx [mm]   (1 px of disparity ≈ 3.4 mm here)",
        x_names: &[],
        y_label: "F",
        series: vec![Series {
            label: "F",
            points: profile(&shifted(0), 40.0),
            color: blue,
        }],
    };
    let lateral = Panel {
        title: "F against lateral error (y_H)",
        x_label: "Δy [mm]   (1 px ≈ 1 mm here)",
        x_names: &[],
        y_label: "F",
        series: vec![Series {
            label: "F",
            points: profile(&shifted(1), 40.0),
            color: blue,
        }],
    };
    let yaw = Panel {
        title: "F against yaw error",
        x_label: "Δyaw [deg]",
        x_names: &[],
        y_label: "F",
        series: vec![Series {
            label: "F",
            points: profile(
                &|d| {
                    PoseParams::from_pose(&MarkerPose::from_parts(
                        truth.translation_mm(),
                        rotation_from_rpy_deg(0.0, 0.0, d) * truth.rotation(),
                    ))
                },
                20.0,
            ),
            color: blue,
        }],
    };
    sample_pattern_png(
        std::path::Path::new(&out),
        &pattern,
        20.0,
        &[depth, lateral, yaw],
    )?;
    eprintln!("wrote {out}");
    Ok(())
}
