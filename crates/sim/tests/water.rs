//! The water presets through the renderer: murkier Jerlov types show the
//! ball with less contrast, and in turbid water the forward-scatter blur of a
//! ball's edge grows with range.

use seadock_core::camera::{Side, StereoRig};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{JerlovType, RenderOptions, Renderer, SceneConfig, WaterConfig};

fn render(water: WaterConfig, x_mm: f64) -> (image::RgbImage, f64, f64, f64) {
    let rig = StereoRig::paper();
    let marker = MarkerModel::default();
    let pose = MarkerPose::from_parts(
        nalgebra::Vector3::new(x_mm, 0.0, 0.0),
        rotation_from_rpy_deg(0.0, 0.0, 0.0),
    );
    let scene = SceneConfig {
        water,
        ..SceneConfig::default()
    };
    let options = RenderOptions {
        noise_sigma_dn: 0.0,
        ..RenderOptions::default()
    };
    let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
    let image = renderer.render_side(Side::Left, &pose, &options, 1);
    let red = &marker.balls()[0];
    let at = rig
        .camera(Side::Left)
        .project(&(rig.camera_from_vehicle(Side::Left) * pose).apply(&red.center))
        .unwrap();
    let radius_px = 600.0 * red.radius_mm() / x_mm;
    (image, at.u, at.v, radius_px)
}

/// Linear radiance of one channel of a pixel (undoing the sensor's gamma).
fn linear(image: &image::RgbImage, u: f64, v: f64, ch: usize) -> f64 {
    let p = image.get_pixel(u.round() as u32, v.round() as u32);
    (p[ch] as f64 / 255.0).powf(2.2)
}

/// The red ball's contrast against the panel beside it: the colour distance
/// between them (linear RGB) over the background's brightness.
fn contrast(water: WaterConfig) -> f64 {
    let (image, u, v, r) = render(water, 500.0);
    let ball: Vec<f64> = (0..3).map(|c| linear(&image, u, v, c)).collect();
    let back: Vec<f64> = (0..3).map(|c| linear(&image, u - 2.5 * r, v, c)).collect();
    let distance: f64 = ball
        .iter()
        .zip(&back)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    distance / back.iter().sum::<f64>().max(1e-6)
}

#[test]
fn murkier_jerlov_types_show_the_ball_with_less_contrast() {
    let contrasts: Vec<f64> = JerlovType::ALL
        .iter()
        .map(|&water_type| contrast(WaterConfig::Jerlov { water_type }))
        .collect();
    for (pair, types) in contrasts.windows(2).zip(JerlovType::ALL.windows(2)) {
        assert!(
            pair[0] > pair[1],
            "{} ({:.3}) should show the ball better than {} ({:.3})",
            types[0],
            pair[0],
            types[1],
            pair[1]
        );
    }
    assert!(contrasts[0] > 2.0 * contrasts[8], "{contrasts:?}");
    eprintln!("contrast I..9C: {contrasts:.3?}");
}

/// Pixels from 90 % to 10 % of the red channel's fall across the red ball's
/// edge, along the row through its centre toward the right.
fn edge_width_px(water: WaterConfig, x_mm: f64) -> f64 {
    let (image, u, v, r) = render(water, x_mm);
    let profile: Vec<f64> = (0..(r + 60.0) as usize)
        .map(|i| linear(&image, u + i as f64, v, 0))
        .collect();
    let (inside, outside) = (profile[0], *profile.last().unwrap());
    let level = |f: f64| {
        profile
            .iter()
            .position(|&p| p < outside + f * (inside - outside))
            .unwrap() as f64
    };
    level(0.1) - level(0.9)
}

#[test]
fn in_turbid_water_a_balls_edge_blurs_more_with_range() {
    let silty = WaterConfig::Turbid {
        ftu: 5.0,
        base: JerlovType::C1,
    };
    let (near, far) = (
        edge_width_px(silty.clone(), 400.0),
        edge_width_px(silty, 800.0),
    );
    let sharp = edge_width_px(WaterConfig::default(), 400.0);
    assert!(sharp <= 3.0, "clear water keeps the edge: {sharp} px");
    assert!(
        near > sharp + 4.0 && far > near + 2.0,
        "near {near} px, far {far} px"
    );
    eprintln!("edge 10-90 %: clear {sharp} px, 5 FTU at 0.4 m {near} px, at 0.8 m {far} px");
}
