//! Draws docs/random-scenes.png: the left images of six seeded random scenes
//! (`seadock render --scene random`'s corpus), half size, three by two, so
//! that one sees what the randomiser varies: the panel's size, place, paint
//! and finish with open water around it, the light, floats and hoses in ball
//! colours, poles, cables and fish across the balls, particles, blur and JPEG.
//!
//! `cargo run --release --example random_scenes [OUT.png [SEED]]`

use std::num::NonZeroUsize;

use image::{RgbImage, imageops};
use seadock_core::camera::{Side, StereoRig};
use seadock_core::marker::MarkerModel;
use seadock_sim::{Motion, PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .unwrap_or_else(|| "docs/random-scenes.png".into());
    let seed: u64 = args.next().map_or(Ok(100), |s| s.parse())?;
    let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
    let frames = Motion::Random {
        count: NonZeroUsize::new(6).ok_or("six frames")?,
        sampler: PoseSampler::default(),
    }
    .frames(30.0, seed, &rig, &marker)?;
    let renderer = Renderer::new(rig.clone(), marker.clone(), &SceneConfig::default());
    let randomizer = SceneRandomizer::new(SceneConfig::default());
    let (w, h) = (
        rig.camera(Side::Left).width() / 2,
        rig.camera(Side::Left).height() / 2,
    );
    let mut sheet = RgbImage::new(3 * w, 2 * h);
    for (i, frame) in frames.iter().enumerate() {
        let frame_seed = seed + i as u64;
        let scene = randomizer.scene(frame_seed, &frame.pose, &rig, &marker);
        let pair = renderer.render_scene(
            &frame.pose,
            &RenderOptions::default(),
            &scene.frame,
            frame_seed,
        )?;
        let small = imageops::resize(&pair.left, w, h, imageops::FilterType::Triangle);
        imageops::replace(
            &mut sheet,
            &small,
            (i as u32 % 3 * w).into(),
            (i as u32 / 3 * h).into(),
        );
    }
    sheet.save(&out)?;
    println!("wrote {out}");
    Ok(())
}
