//! Disc-shaped regions of one class: where a ball's image fits, found by the
//! distance transform, beside the connected components of [`super::Labeller`].
//!
//! A ball that touches something of its own colour (green growth on the
//! panel, a red float behind it) merges with it into one component whose
//! centroid lies off the ball, often by more than the ball's radius. The
//! ball's disc is still there inside the component: the point farthest from
//! every pixel outside the class is its centre, and that distance its radius,
//! whatever is attached to it. Growth and hoses are thin or ragged, so their
//! inscribed circles are small and rank below the balls'.

use std::ops::Range;

use super::HueClassMap;

/// Chamfer weights of the 3-4 distance transform: 3 per axial step, 4 per
/// diagonal one, so that distance / 3 is within 8 % of the Euclidean one
/// (Borgefors 1986, "Distance transformations in digital images").
const AXIAL: u16 = 3;
const DIAGONAL: u16 = 4;

/// A disc that fits inside the pixels of one class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    /// Centre, pixel column: the centroid of the class's pixels within the
    /// inscribed circle, so sub-pixel.
    pub u: f64,
    /// Centre, pixel row.
    pub v: f64,
    /// Radius of the inscribed circle, pixels.
    pub radius_px: f64,
}

/// Finds the largest discs of one class; keeps its scratch between calls.
#[derive(Debug, Clone, Default)]
pub struct DiscFinder {
    distance: Vec<u16>,
}

impl DiscFinder {
    /// The `most` largest discs of ball `bit` in `map` with a radius of at
    /// least `min_radius_px`, largest first: local maxima of the distance to
    /// the nearest pixel outside the class, no two closer than the larger
    /// one's radius.
    ///
    /// ```
    /// use seadock_core::vision::{DiscFinder, HueClassMap};
    /// // A disc of radius 10 at (30, 30) with a thin bar of its class
    /// // attached, which pulls a centroid but not the disc.
    /// let (w, h) = (120u32, 60u32);
    /// let mut data = vec![0u8; (w * h) as usize];
    /// for y in 0..h as i64 {
    ///     for x in 0..w as i64 {
    ///         let disc = (x - 30).pow(2) + (y - 30).pow(2) <= 100;
    ///         let bar = (28..=31).contains(&y) && x > 30 && x < 115;
    ///         if disc || bar {
    ///             data[(y * w as i64 + x) as usize] = 1;
    ///         }
    ///     }
    /// }
    /// let map = HueClassMap::from_data(w, h, data).unwrap();
    /// let discs = DiscFinder::default().largest(&map, 0, 3.0, 2);
    /// assert!((discs[0].u - 30.0).abs() < 1.0 && (discs[0].v - 30.0).abs() < 1.0);
    /// assert!((discs[0].radius_px - 10.0).abs() < 1.5);
    /// assert_eq!(discs.len(), 1, "the bar is thinner than 3 px");
    /// ```
    pub fn largest(
        &mut self,
        map: &HueClassMap,
        bit: u32,
        min_radius_px: f64,
        most: usize,
    ) -> Vec<Disc> {
        let w = map.width() as usize;
        let Some((xs, ys)) = self.transform(map, bit) else {
            return Vec::new();
        };
        let d = &self.distance;
        let min = (min_radius_px * AXIAL as f64).ceil() as u16;
        let mut peaks: Vec<(u16, usize)> = Vec::new();
        for y in ys {
            for x in xs.clone() {
                let i = y * w + x;
                let c = d[i];
                if c < min {
                    continue;
                }
                // A plateau's first pixel in scan order stands for it.
                let before = [i - w - 1, i - w, i - w + 1, i - 1];
                let after = [i + 1, i + w - 1, i + w, i + w + 1];
                if before.iter().all(|&j| d[j] < c) && after.iter().all(|&j| d[j] <= c) {
                    peaks.push((c, i));
                }
            }
        }
        // Largest first; equal radii in scan order, for reproducibility.
        peaks.sort_by_key(|&(c, i)| (std::cmp::Reverse(c), i));
        let mut discs: Vec<Disc> = Vec::new();
        for (c, i) in peaks {
            if discs.len() == most {
                break;
            }
            let radius = c as f64 / AXIAL as f64;
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            let apart = discs
                .iter()
                .all(|q| (q.u - x).hypot(q.v - y) > q.radius_px.max(radius));
            if apart {
                let (u, v) = centroid_within(map, bit, x, y, radius);
                discs.push(Disc {
                    u,
                    v,
                    radius_px: radius,
                });
            }
        }
        discs
    }

    /// The 3-4 chamfer distance of every pixel of the class to the nearest
    /// pixel outside it (the image's border counts as outside), and the
    /// columns and rows inside the border where the class has pixels (none
    /// without any): outside them every distance is 0, so the passes, and
    /// the search for peaks, need not look there.
    fn transform(&mut self, map: &HueClassMap, bit: u32) -> Option<(Range<usize>, Range<usize>)> {
        let (w, h) = (map.width() as usize, map.height() as usize);
        if w < 3 || h < 3 {
            return None;
        }
        let data = map.data();
        self.distance.clear();
        self.distance.extend(
            data.iter()
                .map(|&c| if c >> bit & 1 == 1 { u16::MAX } else { 0 }),
        );
        let d = &mut self.distance;
        // An OR over the row rather than `any`: the early exit kept the
        // scan of the many empty rows from being vectorised.
        let rows: Vec<usize> = (1..h - 1)
            .filter(|&y| d[y * w + 1..(y + 1) * w - 1].iter().fold(0, |a, &c| a | c) != 0)
            .collect();
        let (&first, &last) = (rows.first()?, rows.last()?);
        let (mut x0, mut x1) = (w - 1, 1);
        for &y in &rows {
            let row = &d[y * w + 1..(y + 1) * w - 1];
            let (a, b) = (
                row.iter().position(|&c| c != 0),
                row.iter().rposition(|&c| c != 0),
            );
            if let (Some(a), Some(b)) = (a, b) {
                (x0, x1) = (x0.min(a + 1), x1.max(b + 2));
            }
        }
        let (xs, ys) = (x0..x1, first..last + 1);
        // The border: one step from outside.
        for y in 0..h {
            for x in [0, w - 1] {
                if d[y * w + x] != 0 {
                    d[y * w + x] = AXIAL;
                }
            }
        }
        for x in 0..w {
            for y in [0, h - 1] {
                if d[y * w + x] != 0 {
                    d[y * w + x] = AXIAL;
                }
            }
        }
        let step = |a: u16, k: u16| a.saturating_add(k);
        for y in ys.clone() {
            for x in xs.clone() {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let m = step(d[i - 1], AXIAL)
                    .min(step(d[i - w], AXIAL))
                    .min(step(d[i - w - 1], DIAGONAL))
                    .min(step(d[i - w + 1], DIAGONAL));
                d[i] = d[i].min(m);
            }
        }
        for y in ys.clone().rev() {
            for x in xs.clone().rev() {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let m = step(d[i + 1], AXIAL)
                    .min(step(d[i + w], AXIAL))
                    .min(step(d[i + w + 1], DIAGONAL))
                    .min(step(d[i + w - 1], DIAGONAL));
                d[i] = d[i].min(m);
            }
        }
        Some((xs, ys))
    }
}

/// The centroid of the class's pixels within `radius` of `(x, y)`.
fn centroid_within(map: &HueClassMap, bit: u32, x: f64, y: f64, radius: f64) -> (f64, f64) {
    let r = radius.ceil() as i64;
    let (cx, cy) = (x as i64, y as i64);
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0usize);
    for v in cy - r..=cy + r {
        for u in cx - r..=cx + r {
            let (du, dv) = ((u - cx) as f64, (v - cy) as f64);
            if du * du + dv * dv <= radius * radius && map.get(u, v) >> bit & 1 == 1 {
                su += u as f64;
                sv += v as f64;
                n += 1;
            }
        }
    }
    if n == 0 {
        (x, y)
    } else {
        (su / n as f64, sv / n as f64)
    }
}
