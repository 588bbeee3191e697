//! Forward-scatter blur across pixels: the light that left a surface and was
//! scattered by a small angle on its way still arrives, but from a little
//! beside the surface's direction.
//!
//! Of the light that reaches a pixel of range `z` from its surface, the share
//! `1 − e^{−b_f z}` was scattered forward at least once (`b_f` the forward
//! scattering per metre). One event of angular width θ, at a point spread
//! uniformly along the path, displaces the image by θ (1 − s/z), whose RMS is
//! θ/√3; `n ≈ b_f z` events add in quadrature. The blurred share is spread by
//! a Gaussian of width `σ = f θ √((1 + b_f z)/3)` pixels (`f` the focal length)
//! — a range-dependent blur that is cheap: the image is blurred at a few
//! fixed widths (three box passes each, whose cost does not depend on the
//! width) and each pixel blends the two levels around its own σ. Open water
//! (no surface) is blurred at the widest level: it is all scattered light.
//!
//! The gather (each pixel reads its neighbourhood at its own width) keeps a
//! uniform image uniform and conserves its light; near a depth edge it is the
//! usual approximation of a scatter.

use rayon::prelude::*;

use super::RadianceImage;

/// Box radii of the blur levels; three passes of radius r blur by
/// σ = √(r (r + 1)) pixels (each pass's variance is r (r + 1)/3).
const RADII: [usize; 9] = [1, 2, 3, 5, 8, 13, 21, 34, 55];

/// The Gaussian width of three box passes of radius `r`, pixels.
fn level_sigma(r: usize) -> f32 {
    ((r * (r + 1)) as f32).sqrt()
}

/// Blurs `image` in place by forward scattering `b_f` (per channel, m⁻¹)
/// with one event's width `theta_px` (the forward angle times the focal
/// length, pixels).
pub(crate) fn forward_scatter(image: &mut RadianceImage, b_f: [f32; 3], theta_px: f32) {
    let (w, h) = (image.width as usize, image.height as usize);
    if w == 0 || h == 0 || b_f.iter().all(|&b| b <= 0.0) || theta_px <= 0.0 {
        return;
    }
    let sigmas: Vec<f32> = std::iter::once(0.0)
        .chain(RADII.iter().map(|&r| level_sigma(r)))
        .collect();
    let top = sigmas.len() - 1;
    let planes: Vec<Vec<f32>> = (0..3)
        .into_par_iter()
        .map(|ch| {
            let source: Vec<f32> = image.radiance.iter().map(|r| r[ch]).collect();
            // Per pixel: the blurred share, and the two levels around its σ
            // with the upper one's weight.
            let mix: Vec<(f32, usize, f32)> = image
                .distance_mm
                .iter()
                .map(|&d| {
                    if !d.is_finite() {
                        return (1.0, top - 1, 1.0);
                    }
                    let n = b_f[ch] * d.max(0.0) / 1000.0;
                    let sigma = theta_px * ((1.0 + n) / 3.0).sqrt();
                    let k = sigmas.partition_point(|&s| s <= sigma).clamp(1, top);
                    let frac = ((sigma - sigmas[k - 1]) / (sigmas[k] - sigmas[k - 1])).min(1.0);
                    (1.0 - (-n).exp(), k - 1, frac)
                })
                .collect();
            // The levels some blurred pixel reads: only those are made (a
            // scene at one range reads two or three of the ten).
            let mut used = vec![false; sigmas.len()];
            for m in mix.iter().filter(|m| m.0 > 0.0) {
                used[m.1] = true;
                used[m.1 + 1] = true;
            }
            let mut blurred = vec![0.0f32; w * h];
            for (level, _) in used.iter().enumerate().filter(|(_, u)| **u) {
                let layer = if level == 0 {
                    source.clone()
                } else {
                    box3(&source, w, h, RADII[level - 1])
                };
                for ((out, m), v) in blurred.iter_mut().zip(&mix).zip(&layer) {
                    if m.1 == level {
                        *out += (1.0 - m.2) * v;
                    } else if m.1 + 1 == level {
                        *out += m.2 * v;
                    }
                }
            }
            source
                .iter()
                .zip(&blurred)
                .zip(&mix)
                .map(|((s, b), m)| (1.0 - m.0) * s + m.0 * b)
                .collect()
        })
        .collect();
    for (i, r) in image.radiance.iter_mut().enumerate() {
        *r = [planes[0][i], planes[1][i], planes[2][i]];
    }
}

/// Three passes of a box of radius `r` along rows and along columns, edges
/// repeated. Rows are filtered four at a time (their running sums are
/// independent, so the processor overlaps them); columns are summed a whole
/// row at a time (running sums per column), which reads memory in order.
fn box3(plane: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut a = plane.to_vec();
    let mut b = vec![0.0f32; w * h];
    let mut sums = vec![0.0f64; w];
    let norm = 1.0 / (2 * r + 1) as f64;
    let row = |y: isize| y.clamp(0, h as isize - 1) as usize * w;
    let ri = r as isize;
    for _ in 0..3 {
        let mut quads_in = a.chunks_exact(4 * w);
        let mut quads_out = b.chunks_exact_mut(4 * w);
        for (input, out) in (&mut quads_in).zip(&mut quads_out) {
            let [i0, i1, i2, i3] = std::array::from_fn(|k| &input[k * w..(k + 1) * w]);
            let (o0, rest) = out.split_at_mut(w);
            let (o1, rest) = rest.split_at_mut(w);
            let (o2, o3) = rest.split_at_mut(w);
            box_lines([i0, i1, i2, i3], [o0, o1, o2, o3], r);
        }
        for (input, out) in quads_in
            .remainder()
            .chunks_exact(w)
            .zip(quads_out.into_remainder().chunks_exact_mut(w))
        {
            box_lines([input], [out], r);
        }
        sums.iter_mut().for_each(|s| *s = 0.0);
        for y in -ri..=ri {
            let start = row(y);
            for (s, v) in sums.iter_mut().zip(&b[start..start + w]) {
                *s += *v as f64;
            }
        }
        for y in 0..h as isize {
            let (add, sub) = (&b[row(y + ri + 1)..][..w], &b[row(y - ri)..][..w]);
            let out = &mut a[y as usize * w..(y as usize + 1) * w];
            for (((o, s), p), m) in out.iter_mut().zip(sums.iter_mut()).zip(add).zip(sub) {
                *o = (*s * norm) as f32;
                *s += *p as f64 - *m as f64;
            }
        }
    }
    a
}

/// The mean of each of `K` lines of `inputs` over a window of radius `r` at
/// each index, by running sums (the window's ends clamped to the line),
/// into `outs`; the lines are interleaved so that their sums overlap.
#[allow(clippy::needless_range_loop)] // `x` indexes K inputs and K outputs at once
fn box_lines<const K: usize>(inputs: [&[f32]; K], outs: [&mut [f32]; K], r: usize) {
    let n = inputs[0].len();
    let at = |k: usize, i: isize| inputs[k][i.clamp(0, n as isize - 1) as usize];
    let r = r as isize;
    let mut sums: [f64; K] = std::array::from_fn(|k| (-r..=r).map(|i| at(k, i) as f64).sum());
    let norm = 1.0 / (2 * r + 1) as f64;
    for x in 0..n {
        let xi = x as isize;
        for k in 0..K {
            outs[k][x] = (sums[k] * norm) as f32;
            sums[k] += at(k, xi + r + 1) as f64 - at(k, xi - r) as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> ([f32; 3], f32)) -> RadianceImage {
        let (mut radiance, mut distance_mm) = (Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                let (r, d) = f(x, y);
                radiance.push(r);
                distance_mm.push(d);
            }
        }
        RadianceImage {
            width: w,
            height: h,
            radiance,
            distance_mm,
        }
    }

    #[test]
    fn a_uniform_image_stays_uniform_and_a_point_keeps_its_light() {
        let mut flat = image(40, 30, |_, _| ([0.3, 0.2, 0.1], 700.0));
        forward_scatter(&mut flat, [5.0; 3], 20.0);
        for r in &flat.radiance {
            for (v, e) in r.iter().zip([0.3, 0.2, 0.1]) {
                assert!((v - e).abs() < 1e-5, "{r:?}");
            }
        }
        let mut point = image(101, 101, |x, y| {
            let v = if (x, y) == (50, 50) { 1.0 } else { 0.0 };
            ([v; 3], 500.0)
        });
        forward_scatter(&mut point, [2.0, 0.5, 0.0], 4.0);
        let total: f32 = point.radiance.iter().map(|r| r[0]).sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
        // The sharp share is e^{−b_f z}; a channel that does not scatter stays a point.
        let centre = point.radiance[50 * 101 + 50];
        assert!(centre[0] > (-1.0f32).exp() && centre[0] < (-1.0f32).exp() + 0.1);
        assert_eq!(centre[2], 1.0);
        assert_eq!(point.radiance[50 * 101 + 52][2], 0.0);
    }

    #[test]
    fn the_blur_widens_with_range() {
        // An edge between bright (left) and dark (right) at one range.
        let spread = |range_mm: f32| {
            let mut edge = image(200, 3, |x, _| {
                ([if x < 100 { 1.0 } else { 0.0 }; 3], range_mm)
            });
            forward_scatter(&mut edge, [4.0; 3], 15.0);
            // How far right of the edge 1 % of the light still reaches.
            (100..200)
                .take_while(|&x| edge.radiance[200 + x][0] > 0.01)
                .count()
        };
        let (near, far) = (spread(300.0), spread(900.0));
        assert!(near > 3 && far > near + 5, "near {near}, far {far}");
    }

    #[test]
    fn three_boxes_blur_like_their_gaussian() {
        let n = 301;
        let mut spike = vec![0.0f32; n];
        spike[150] = 1.0;
        let mut out = vec![0.0; n];
        let mut line = spike.clone();
        for _ in 0..3 {
            box_lines([&line], [&mut out], 8);
            line.copy_from_slice(&out);
        }
        let variance: f32 = line
            .iter()
            .enumerate()
            .map(|(i, v)| v * (i as f32 - 150.0).powi(2))
            .sum();
        assert!((variance.sqrt() - level_sigma(8)).abs() < 1e-3);
    }
}
