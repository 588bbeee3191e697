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
//! width; the wide ones on the image decimated by 2, 4 or 8 and read back
//! bilinearly) and each pixel blends the two levels around its own σ. Open water
//! (no surface) is blurred at the widest level: it is all scattered light.
//!
//! The gather (each pixel reads its neighbourhood at its own width) keeps a
//! uniform image uniform and conserves its light; near a depth edge it is the
//! usual approximation of a scatter.

use super::{RadianceImage, fastexp};

/// The blur levels: each is three box passes of radius `r` on the image
/// decimated by `D` (the mean of D×D blocks), read back bilinearly. A level
/// is decimated only where its blur is 2.5 decimated pixels or more,
/// where the decimation and the interpolation add a small, known variance
/// (see [`level_sigma`]) and no visible structure; the wide levels thus cost
/// a 16th or a 64th of a full-resolution one.
const LEVELS: [(usize, usize); 10] = [
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (4, 2),
    (4, 3),
    (4, 5),
    (8, 4),
    (8, 7),
];

/// The range up to which a pixel's blur comes from a table, mm.
const MIX_TABLE_MM: usize = 65_536;

/// The Gaussian width of a level, full-resolution pixels: three box passes
/// of radius `r` blur by `√(r (r + 1))` decimated pixels (each pass's
/// variance is r (r + 1)/3); the block mean adds `(D² − 1)/12` and the
/// bilinear read `D²/6` (the variance of its weights, averaged over the
/// phase), per axis.
fn level_sigma((d, r): (usize, usize)) -> f32 {
    let d2 = (d * d) as f32;
    let mut variance = d2 * (r * (r + 1)) as f32;
    if d > 1 {
        variance += (d2 - 1.0) / 12.0 + d2 / 6.0;
    }
    variance.sqrt()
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
        .chain(LEVELS.iter().map(|&l| level_sigma(l)))
        .collect();
    let top = sigmas.len() - 1;
    let mut out = vec![[0.0f32; 3]; w * h];
    let mut mix = vec![(0.0f32, 0u8, 0.0f32); w * h];
    for ch in 0..3 {
        if b_f[ch] <= 0.0 {
            for (o, r) in out.iter_mut().zip(&image.radiance) {
                o[ch] = r[ch];
            }
            continue;
        }
        let source: Vec<f32> = image.radiance.iter().map(|r| r[ch]).collect();
        // Per pixel: the blurred share, and the two levels around its σ
        // with the upper one's weight; by a table of the range in steps of
        // a millimetre (a step moves σ by less than a hundredth of a pixel)
        // up to the farthest surface, so that no pixel pays for its own
        // exponential, root and search.
        let mix_at = |d: f32| {
            let n = b_f[ch] * d.max(0.0) / 1000.0;
            let sigma = theta_px * ((1.0 + n) / 3.0).sqrt();
            let k = sigmas.partition_point(|&s| s <= sigma).clamp(1, top);
            let frac = ((sigma - sigmas[k - 1]) / (sigmas[k] - sigmas[k - 1])).min(1.0);
            (1.0 - fastexp::exp(-n), (k - 1) as u8, frac)
        };
        let farthest = image
            .distance_mm
            .iter()
            .filter(|d| d.is_finite())
            .fold(0.0f32, |m, &d| m.max(d));
        let entries = (farthest.min(MIX_TABLE_MM as f32) as usize) + 2;
        let table: Vec<_> = (0..entries).map(|mm| mix_at(mm as f32)).collect();
        let mut used = [false; LEVELS.len() + 1];
        for (m, &d) in mix.iter_mut().zip(&image.distance_mm) {
            *m = if !d.is_finite() {
                (1.0, (top - 1) as u8, 1.0)
            } else if d < MIX_TABLE_MM as f32 {
                table[(d.max(0.0) + 0.5) as usize]
            } else {
                mix_at(d)
            };
            if m.0 > 0.0 {
                used[m.1 as usize] = true;
                used[m.1 as usize + 1] = true;
            }
        }
        // The levels some blurred pixel reads: only those are made (a scene
        // at one range reads two or three of the eleven), on the decimations
        // down to the coarsest of them.
        let octave = |level: usize| LEVELS[level - 1].0.trailing_zeros() as usize;
        let deepest = (1..sigmas.len())
            .filter(|&l| used[l])
            .map(octave)
            .max()
            .unwrap_or(0);
        let mut decimated: [Option<Vec<f32>>; 4] = Default::default();
        let (mut pw, mut ph) = (w, h);
        for o in 1..=deepest {
            let finer = decimated[o - 1].as_deref().unwrap_or(&source);
            decimated[o] = Some(halve(finer, pw, ph));
            (pw, ph) = (pw.div_ceil(2), ph.div_ceil(2));
        }
        let mut layers: Vec<Option<Vec<f32>>> = vec![None; sigmas.len()];
        for level in (1..sigmas.len()).filter(|&l| used[l]) {
            let (d, r) = LEVELS[level - 1];
            let plane = decimated[octave(level)].as_deref().unwrap_or(&source);
            layers[level] = Some(box3(plane, w.div_ceil(d), h.div_ceil(d), r));
        }
        // The bilinear reads, row by row: each decimated level's two rows
        // around the full-resolution row are blended once per row, so that
        // a pixel's read is two loads and a blend along the row.
        let reads: [Option<(Vec<Read>, Vec<Read>)>; 4] = std::array::from_fn(|o| {
            (o > 0 && o <= deepest).then(|| (axis_reads(w, 1 << o), axis_reads(h, 1 << o)))
        });
        let mut lines: Vec<Vec<f32>> = vec![Vec::new(); sigmas.len()];
        for y in 0..h {
            for level in (1..sigmas.len()).filter(|&l| used[l]) {
                let Some((_, rows)) = &reads[octave(level)] else {
                    continue;
                };
                let plane = layers[level].as_deref().expect("made above");
                let lw = w.div_ceil(LEVELS[level - 1].0);
                let (y0, y1, fy) = rows[y];
                let (r0, r1) = (
                    &plane[y0 as usize * lw..][..lw],
                    &plane[y1 as usize * lw..][..lw],
                );
                let line = &mut lines[level];
                line.clear();
                line.extend(r0.iter().zip(r1).map(|(a, b)| a + fy * (b - a)));
            }
            let row = y * w..(y + 1) * w;
            for (x, ((o, m), &s)) in out[row.clone()]
                .iter_mut()
                .zip(&mix[row.clone()])
                .zip(&source[row])
                .enumerate()
            {
                if m.0 <= 0.0 {
                    o[ch] = s;
                    continue;
                }
                let read = |level: usize| -> f32 {
                    if level == 0 {
                        return s;
                    }
                    match &reads[octave(level)] {
                        None => layers[level].as_deref().expect("made above")[y * w + x],
                        Some((columns, _)) => {
                            let (x0, x1, fx) = columns[x];
                            let line = &lines[level];
                            let (a, b) = (line[x0 as usize], line[x1 as usize]);
                            a + fx * (b - a)
                        }
                    }
                };
                let (lower, frac) = (m.1 as usize, m.2);
                let blurred = if frac >= 1.0 {
                    read(lower + 1)
                } else if frac <= 0.0 {
                    read(lower)
                } else {
                    (1.0 - frac) * read(lower) + frac * read(lower + 1)
                };
                o[ch] = (1.0 - m.0) * s + m.0 * blurred;
            }
        }
    }
    image.radiance = out;
}

/// A bilinear read along one axis: the two decimated samples and the
/// second's weight.
type Read = (u32, u32, f32);

/// For each of `n` full-resolution positions, the two samples of the axis
/// decimated by `d` around it and the second's weight: block `j` covers
/// positions `d j .. d j + d`, so its centre is at `d j + (d − 1)/2`.
fn axis_reads(n: usize, d: usize) -> Vec<Read> {
    let last = n.div_ceil(d) - 1;
    (0..n)
        .map(|x| {
            let at = ((x as f32 - (d as f32 - 1.0) / 2.0) / d as f32).clamp(0.0, last as f32);
            let j = (at as usize).min(last);
            ((j as u32), (j + 1).min(last) as u32, at - j as f32)
        })
        .collect()
}

/// The plane (`w`×`h`) decimated by two: the mean of each 2×2 block (of
/// the pixels there are, at an odd edge).
fn halve(plane: &[f32], w: usize, h: usize) -> Vec<f32> {
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = vec![0.0f32; hw * hh];
    for y in 0..hh {
        let (a, b) = (2 * y, (2 * y + 1).min(h - 1));
        for x in 0..hw {
            let (l, r) = (2 * x, (2 * x + 1).min(w - 1));
            out[y * hw + x] =
                0.25 * (plane[a * w + l] + plane[a * w + r] + plane[b * w + l] + plane[b * w + r]);
        }
    }
    out
}

/// Three passes of a box of radius `r` along rows and along columns, edges
/// repeated. Rows are filtered four at a time (their running sums are
/// independent, so the processor overlaps them); columns are summed a whole
/// row at a time (running sums per column), which reads memory in order.
/// The running sums are `f32`: over a few hundred pixels their drift is a
/// relative 10⁻⁵, far below a digital number.
fn box3(plane: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut a = plane.to_vec();
    let mut b = vec![0.0f32; w * h];
    let mut sums = vec![0.0f32; w];
    let norm = 1.0 / (2 * r + 1) as f32;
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
                *s += *v;
            }
        }
        for y in 0..h as isize {
            let (add, sub) = (&b[row(y + ri + 1)..][..w], &b[row(y - ri)..][..w]);
            let out = &mut a[y as usize * w..(y as usize + 1) * w];
            for (((o, s), p), m) in out.iter_mut().zip(sums.iter_mut()).zip(add).zip(sub) {
                *o = *s * norm;
                *s += *p - *m;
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
    let mut sums: [f32; K] = std::array::from_fn(|k| (-r..=r).map(|i| at(k, i)).sum());
    let norm = 1.0 / (2 * r + 1) as f32;
    for x in 0..n {
        let xi = x as isize;
        for k in 0..K {
            outs[k][x] = sums[k] * norm;
            sums[k] += at(k, xi + r + 1) - at(k, xi - r);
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
    fn every_width_blurs_by_its_sigma_decimated_or_not() {
        let (n, c) = (301u32, 150u32);
        let theta = 3.0;
        for target in [2.0f32, 5.0, 9.0, 14.0, 22.0, 36.0] {
            // The range at which one medium of b_f = 1 /m blurs by `target`.
            let range = (3.0 * (target / theta).powi(2) - 1.0) * 1000.0;
            let mut point = image(n, n, |x, y| {
                let v = if (x, y) == (c, c) { 1.0 } else { 0.0 };
                ([v; 3], range)
            });
            forward_scatter(&mut point, [1.0; 3], theta);
            let share = 1.0 - (-range / 1000.0).exp();
            let (mut total, mut variance) = (0.0f64, 0.0f64);
            for (i, r) in point.radiance.iter().enumerate() {
                let dx = (i as u32 % n) as f64 - c as f64;
                total += r[0] as f64;
                variance += r[0] as f64 * dx * dx;
            }
            let sigma = (variance / share as f64).sqrt() as f32;
            assert!((total - 1.0).abs() < 0.01, "σ {target}: light {total}");
            assert!(
                (sigma - target).abs() < 0.06 * target,
                "σ {target}: blurred by {sigma}"
            );
        }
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
        assert!((variance.sqrt() - level_sigma((1, 8))).abs() < 1e-3);
    }
}
