//! Old renderer against new on fixed scenes: run `write DIR` on the old
//! code, then `compare DIR` on the new; prints, per scene and channel, the
//! mean absolute difference and the 99th percentile of it in 8-bit levels.
//! The first scenes are rendered without sensor noise (its draws are not
//! the renderer's physics) so that the table shows what the optics changed;
//! compare it with the noise σ of 2 levels. The `noisy_` scenes keep the
//! sensor's read noise, and the random ones among them its shot noise,
//! motion blur and JPEG too, on the paper's rig and on the docking loop's
//! 320×240 one: a change meant to leave the images byte-identical must
//! give 0 everywhere, noise included. The `blur_` scenes, with read noise
//! too, take the forward-scatter blur down its other paths.
//!
//! `cargo run --release -p seadock-sim --example compare_renders -- write /tmp/old`
//! `cargo run --release -p seadock-sim --example compare_renders -- compare /tmp/old`

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use image::RgbImage;
use seadock_core::camera::StereoRig;
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{FrameScene, RenderOptions, Renderer, SceneConfig, SceneRandomizer};

/// One scene to render: name, water and station, frame, pose, rig, and
/// the sensor's read noise σ in digital numbers.
type Case = (String, SceneConfig, FrameScene, MarkerPose, StereoRig, f32);

/// The default station in a water named as `seadock render --water` names it.
fn scene_in(water: &str) -> SceneConfig {
    SceneConfig {
        water: water.parse().expect("a known water"),
        ..SceneConfig::default()
    }
}

/// The scenes.
fn scenes() -> Vec<Case> {
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let pose = |x: f64| {
        MarkerPose::from_parts(
            nalgebra::Vector3::new(x, 20.0, -30.0),
            rotation_from_rpy_deg(3.0, -5.0, 15.0),
        )
    };
    // The plain station in each water at each range.
    let plain = |out: &mut Vec<Case>,
                 prefix: &str,
                 rig: &StereoRig,
                 noise: f32,
                 waters: &[&str],
                 xs: &[f64]| {
        for &water in waters {
            let scene = scene_in(water);
            for &x in xs {
                let frame = FrameScene::plain(&scene);
                let name = format!("{prefix}{water}_{x}mm");
                out.push((name, scene.clone(), frame, pose(x), rig.clone(), noise));
            }
        }
    };
    let mut out = Vec::new();
    plain(
        &mut out,
        "",
        &rig,
        0.0,
        &["clear", "3C", "9C", "10ftu"],
        &[350.0, 600.0, 1000.0],
    );
    for (seed, water) in [(11, "clear"), (12, "3C"), (13, "10ftu"), (14, "5C")] {
        let scene = scene_in(water);
        let mut randomizer = SceneRandomizer::new(scene.clone());
        // Shot noise and JPEG draw on the sensor's stream too: left out.
        randomizer.sensor = false;
        let frame = randomizer.scene(seed, &pose(600.0), &rig, &marker).frame;
        out.push((
            format!("random{seed}_{water}"),
            scene,
            frame,
            pose(600.0),
            rig.clone(),
            0.0,
        ));
    }
    // With the sensor's noise: the docking loop's rig (320×240) and the
    // paper's, in each kind of water.
    let noise = RenderOptions::default().noise_sigma_dn;
    for (rig_name, noisy_rig) in [("dock", StereoRig::paper_scaled(2)), ("paper", rig.clone())] {
        let prefix = format!("noisy_{rig_name}_");
        let waters = &["clear", "3C", "10ftu", "30ftu"];
        plain(
            &mut out,
            &prefix,
            &noisy_rig,
            noise,
            waters,
            &[350.0, 1000.0, 2500.0],
        );
        // Random scenes with the sensor's shot noise, motion blur and JPEG.
        for (seed, water) in [
            (21, "clear"),
            (22, "3C"),
            (23, "10ftu"),
            (24, "5C"),
            (25, "9C"),
        ] {
            let scene = scene_in(water);
            let randomizer = SceneRandomizer::new(scene.clone());
            let frame = randomizer
                .scene(seed, &pose(800.0), &noisy_rig, &marker)
                .frame;
            out.push((
                format!("noisy_{rig_name}_random{seed}_{water}"),
                scene,
                frame,
                pose(800.0),
                noisy_rig.clone(),
                noise,
            ));
        }
    }
    // The blur's other paths, on the docking rig: very turbid water, odd
    // and small image sizes (odd decimations), a marker beyond the blur's
    // range table (65 m) and one behind the cameras (open water only), a
    // close panel (one narrow range), and waters whose forward scattering
    // is 0 in some channels, equal in all, or whose event is wider or
    // narrower than the presets' (other levels, the sharp one among them).
    let dock = StereoRig::paper_scaled(2);
    plain(
        &mut out,
        "blur_dock_",
        &dock,
        noise,
        &["15ftu", "20ftu", "9C"],
        &[200.0, 700.0, 1800.0],
    );
    for divisor in [3, 7] {
        plain(
            &mut out,
            &format!("blur_size{divisor}_"),
            &StereoRig::paper_scaled(divisor),
            noise,
            &["10ftu", "30ftu"],
            &[500.0, 1500.0],
        );
    }
    plain(
        &mut out,
        "blur_dock_far_",
        &dock,
        noise,
        &["10ftu", "3C"],
        &[70_000.0, -2000.0],
    );
    let base = seadock_sim::PhysicalWater::turbid(8.0, seadock_sim::JerlovType::C1);
    let custom = [
        ("green_sharp", [4.0, 0.5, 6.0], [0.1, 0.5, 0.1], 1.0),
        ("red_only", [4.0, 0.5, 0.3], [0.1, 0.5, 0.3], 1.0),
        ("flat", [6.0; 3], [0.12; 3], 1.0),
        ("wide", [6.0; 3], [0.12; 3], 3.0),
        ("narrow", [3.0, 4.0, 5.0], [0.1; 3], 0.3),
    ];
    for (name, scattering, backscattering, angle) in custom {
        let scene = SceneConfig {
            water: seadock_sim::WaterConfig::Physical(seadock_sim::PhysicalWater {
                scattering_per_m: scattering,
                backscattering_per_m: backscattering,
                forward_angle_deg: angle,
                ..base
            }),
            ..SceneConfig::default()
        };
        for x in [300.0, 1200.0] {
            out.push((
                format!("blur_dock_{name}_{x}mm"),
                scene.clone(),
                FrameScene::plain(&scene),
                pose(x),
                dock.clone(),
                noise,
            ));
        }
    }
    out
}

fn render(
    scene: &SceneConfig,
    frame: &FrameScene,
    pose: &MarkerPose,
    rig: StereoRig,
    noise_sigma_dn: f32,
) -> [RgbImage; 2] {
    let renderer = Renderer::new(rig, MarkerModel::default(), scene);
    let options = RenderOptions {
        noise_sigma_dn,
        ..RenderOptions::default()
    };
    let pair = renderer
        .render_scene(pose, &options, frame, 1)
        .expect("a valid scene");
    [pair.left, pair.right]
}

fn path(dir: &Path, name: &str, side: usize) -> PathBuf {
    dir.join(format!("{name}_{}.png", ["left", "right"][side]))
}

/// Per channel: mean |a − b| and its 99th percentile, levels.
fn stats(a: &RgbImage, b: &RgbImage) -> [(f64, u8); 3] {
    std::array::from_fn(|ch| {
        let mut d: Vec<u8> = a
            .pixels()
            .zip(b.pixels())
            .map(|(p, q)| p[ch].abs_diff(q[ch]))
            .collect();
        let mean = d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64;
        d.sort_unstable();
        (mean, d[(d.len() * 99 / 100).min(d.len() - 1)])
    })
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mode, dir) = match args.as_slice() {
        [m, d] if m == "write" || m == "compare" => (m.as_str(), PathBuf::from(d)),
        _ => {
            eprintln!("usage: compare_renders write|compare DIR");
            return ExitCode::from(2);
        }
    };
    if mode == "write"
        && let Err(e) = std::fs::create_dir_all(&dir)
    {
        eprintln!("{}: {e}", dir.display());
        return ExitCode::from(2);
    }
    if mode == "compare" {
        println!("| scene | side | MAD R | MAD G | MAD B | p99 R | p99 G | p99 B |");
        println!("|---|---|---|---|---|---|---|---|");
    }
    for (name, scene, frame, pose, rig, noise) in scenes() {
        let images = render(&scene, &frame, &pose, rig, noise);
        for (side, image) in images.iter().enumerate() {
            let file = path(&dir, &name, side);
            if mode == "write" {
                if let Err(e) = image.save(&file) {
                    eprintln!("{}: {e}", file.display());
                    return ExitCode::FAILURE;
                }
                continue;
            }
            let old = match image::open(&file) {
                Ok(old) => old.to_rgb8(),
                Err(e) => {
                    eprintln!("{}: {e}", file.display());
                    return ExitCode::FAILURE;
                }
            };
            let s = stats(&old, image);
            println!(
                "| {name} | {} | {:.2} | {:.2} | {:.2} | {} | {} | {} |",
                ["L", "R"][side],
                s[0].0,
                s[1].0,
                s[2].0,
                s[0].1,
                s[1].1,
                s[2].1
            );
        }
    }
    ExitCode::SUCCESS
}
