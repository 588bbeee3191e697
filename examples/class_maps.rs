//! Draws what the classifier sees in one image: the image with its contrast
//! stretched (each channel from its 1st to its 99th percentile), the usual
//! class maps relative to the background, and the faint maps a veiled frame
//! is searched on again (`BackgroundClassifier::faint`), each ball's class
//! in its own colour, side by side.
//!
//! `cargo run --release --example class_maps IMAGE [OUT.png]`
//!
//! docs/faint-maps.png is pair 4 of the second renderer's turbid set
//! (`python3 tools/second_renderer/render.py turbid 12 4 DIR`, then
//! `DIR/4_left.jpg`): the usual maps hold the balls' lit halves, the faint
//! ones their whole discs.

use image::{Rgb, RgbImage, imageops};
use seadock_core::marker::MarkerModel;
use seadock_core::vision::{BackgroundClassifier, HueClassMap, load_image};

/// The colour a ball's class is drawn in, by its bit.
const CLASS_COLOURS: [[u8; 3]; 3] = [[230, 40, 40], [40, 200, 60], [50, 90, 240]];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let input = args.next().ok_or("usage: class_maps IMAGE [OUT.png]")?;
    let out = args.next().unwrap_or_else(|| "class-maps.png".into());
    let image = load_image(std::path::Path::new(&input), None)?;
    let marker = MarkerModel::default();
    let (w, h) = image.dimensions();
    let gap = 6;
    let mut sheet = RgbImage::from_pixel(3 * w + 2 * gap, h, Rgb([255, 255, 255]));
    imageops::replace(&mut sheet, &stretched(&image), 0, 0);
    for (i, classifier) in [
        BackgroundClassifier::new(&marker),
        BackgroundClassifier::faint(&marker),
    ]
    .iter()
    .enumerate()
    {
        let mut map = HueClassMap::new(w, h);
        classifier.classify(&image, &mut map);
        let drawn = RgbImage::from_fn(w, h, |x, y| {
            let classes = map.get(i64::from(x), i64::from(y));
            let bit = (0..CLASS_COLOURS.len()).find(|b| classes & (1 << b) != 0);
            Rgb(bit.map_or([0, 0, 0], |b| CLASS_COLOURS[b]))
        });
        imageops::replace(&mut sheet, &drawn, i64::from((i as u32 + 1) * (w + gap)), 0);
    }
    sheet.save(&out)?;
    println!("wrote {out}");
    Ok(())
}

/// `image` with each channel stretched from its 1st to its 99th percentile.
fn stretched(image: &RgbImage) -> RgbImage {
    let range: [(f32, f32); 3] = std::array::from_fn(|k| {
        let mut levels: Vec<u8> = image.pixels().map(|p| p[k]).collect();
        levels.sort_unstable();
        let at = |q: f64| f32::from(levels[((levels.len() - 1) as f64 * q) as usize]);
        (at(0.01), at(0.99).max(at(0.01) + 1.0))
    });
    RgbImage::from_fn(image.width(), image.height(), |x, y| {
        let p = image.get_pixel(x, y);
        Rgb(std::array::from_fn(|k| {
            let (lo, hi) = range[k];
            ((f32::from(p[k]) - lo) / (hi - lo) * 255.0).clamp(0.0, 255.0) as u8
        }))
    })
}
