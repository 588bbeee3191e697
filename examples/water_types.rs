//! Draws docs/water-types.png: the marker 0.5 m ahead seen by the left camera
//! through clear tank water, Jerlov III, 3C, 7C, 9C and 10 FTU, tiled in a
//! contact sheet, so that one sees what each water does to the balls'
//! colours, contrast and edges.
//!
//! `cargo run --release --example water_types [OUT.png]`

use image::{Rgb, RgbImage};
use seadock_core::camera::{Side, StereoRig};
use seadock_core::geometry::{MarkerPose, rotation_from_rpy_deg};
use seadock_core::marker::MarkerModel;
use seadock_sim::{RenderOptions, Renderer, SceneConfig, WaterConfig};

/// The waters of the sheet, by their command-line names.
const WATERS: [&str; 6] = ["clear", "III", "3C", "7C", "9C", "10ftu"];
/// Each tile: the central part of a 640×480 render.
const CROP: (u32, u32, u32, u32) = (200, 90, 360, 300);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "docs/water-types.png".into());
    let pose = MarkerPose::from_parts(
        nalgebra::Vector3::new(500.0, 0.0, 0.0),
        rotation_from_rpy_deg(0.0, 0.0, 10.0),
    );
    let (x0, y0, w, h) = CROP;
    let gap = 6;
    let mut sheet = RgbImage::from_pixel(3 * w + 2 * gap, 2 * h + gap, Rgb([255, 255, 255]));
    for (i, name) in WATERS.iter().enumerate() {
        let scene = SceneConfig {
            water: name.parse::<WaterConfig>()?,
            ..SceneConfig::default()
        };
        let renderer = Renderer::new(StereoRig::paper(), MarkerModel::default(), &scene);
        let image = renderer.render_side(Side::Left, &pose, &RenderOptions::default(), 1);
        let (tx, ty) = ((i as u32 % 3) * (w + gap), (i as u32 / 3) * (h + gap));
        for y in 0..h {
            for x in 0..w {
                sheet.put_pixel(tx + x, ty + y, *image.get_pixel(x0 + x, y0 + y));
            }
        }
        eprintln!("{name}: tile {i} (row {}, column {})", i / 3, i % 3);
    }
    sheet.save(&out)?;
    eprintln!("wrote {out}");
    Ok(())
}
