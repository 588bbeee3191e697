//! The screen cut into blocks whose background (the panel or open water
//! behind the balls and objects) may be shaded at their corners only and
//! interpolated inside: the grid of corner pixels and, per block, how far
//! its rays stray from the ones the corners span.
//!
//! The panel lit by a distant sun and open water are smooth functions of
//! the pixel, so the renderer shades the background exactly at every
//! [`BLOCK_PX`]-th pixel and interpolates bilinearly inside a block where
//! its conservative tests (in the renderer) prove that every ray of the
//! block meets the same surface. Those tests work on the corners' rays: for
//! a pinhole camera the ray through a pixel, on the plane `z = 1` of the
//! optical frame, is an affine function of the pixel, so every ray of a
//! block is a positive combination of its corners' rays and meets a plane
//! inside the hull of where they meet it. Lens distortion bends that; each
//! block's [`Blocks::slack`] bounds by how much, and the tests widen their
//! footprints by it.

/// A block's side, pixels: 256 pixels shaded from 4 corners and a centre
/// (a block that fails is tried again in quarters, 8 px on a side).
pub(super) const BLOCK_PX: usize = 16;

/// One camera's blocks: the corner pixels' columns and rows, and per block
/// (row by row) the slack of its rays.
#[derive(Debug, Clone)]
pub(super) struct Blocks {
    /// Corner columns: every [`BLOCK_PX`]-th and the last one.
    pub us: Vec<usize>,
    /// Corner rows, likewise.
    pub vs: Vec<usize>,
    /// Per block: the largest distance on the plane `z = 1` between a
    /// pixel's ray and the bilinear interpolation of its block's corner
    /// rays; infinite for a block with a ray that does not exist or does
    /// not look forward (`z ≤ 0.01`), whose background is never
    /// interpolated.
    slack: Vec<f32>,
}

/// Corner coordinates `0, B, 2B, …` and `len − 1`; none for fewer than two
/// pixels (no block).
fn corners(len: usize) -> Vec<usize> {
    if len < 2 {
        return Vec::new();
    }
    let mut out: Vec<usize> = (0..len - 1).step_by(BLOCK_PX).collect();
    out.push(len - 1);
    out
}

impl Blocks {
    /// The blocks of a `width`-pixel-wide image of unit `rays` (row by row,
    /// NaN where the lens model has no ray).
    pub fn new(rays: &[[f32; 3]], width: usize) -> Self {
        let height = rays.len().checked_div(width).unwrap_or(0);
        let (us, vs) = (corners(width), corners(height));
        // The ray on the plane z = 1, if it looks forward.
        let plane = |u: usize, v: usize| {
            let [x, y, z] = rays[v * width + u];
            (z > 0.01).then(|| [(x / z) as f64, (y / z) as f64])
        };
        let mut slack = Vec::with_capacity(us.len().saturating_sub(1) * vs.len().saturating_sub(1));
        for rows in vs.windows(2) {
            for cols in us.windows(2) {
                let (u0, u1, v0, v1) = (cols[0], cols[1], rows[0], rows[1]);
                let corner = [plane(u0, v0), plane(u1, v0), plane(u0, v1), plane(u1, v1)];
                let [Some(a), Some(b), Some(c), Some(d)] = corner else {
                    slack.push(f32::INFINITY);
                    continue;
                };
                let mut worst = 0.0f64;
                for v in v0..=v1 {
                    let fv = (v - v0) as f64 / (v1 - v0) as f64;
                    for u in u0..=u1 {
                        let fu = (u - u0) as f64 / (u1 - u0) as f64;
                        let Some(p) = plane(u, v) else {
                            worst = f64::INFINITY;
                            continue;
                        };
                        let at = |k: usize| {
                            let top = a[k] + (b[k] - a[k]) * fu;
                            let bottom = c[k] + (d[k] - c[k]) * fu;
                            top + (bottom - top) * fv
                        };
                        worst = worst.max((p[0] - at(0)).hypot(p[1] - at(1)));
                    }
                }
                // Widened by the f32 rounding of the rays themselves.
                slack.push((worst + 1e-6) as f32);
            }
        }
        Blocks { us, vs, slack }
    }

    /// Blocks across.
    #[inline]
    pub fn across(&self) -> usize {
        self.us.len().saturating_sub(1)
    }

    /// Blocks down.
    #[inline]
    pub fn down(&self) -> usize {
        self.vs.len().saturating_sub(1)
    }

    /// The slack of block (`i`, `j`) ([`Blocks::slack`'s field](Blocks)).
    #[inline]
    pub fn slack(&self, i: usize, j: usize) -> f32 {
        self.slack[j * self.across() + i]
    }

    /// The block row of pixel row `v` (the last block owns the last row).
    #[inline]
    pub fn row_of(&self, v: usize) -> usize {
        (v / BLOCK_PX).min(self.down().saturating_sub(1))
    }
}

/// `a + (b − a) t` per channel: exactly `a` at `t = 0`.
#[inline]
pub(super) fn lerp(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|c| a[c] + (b[c] - a[c]) * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_cover_the_image_and_blocks_own_every_pixel() {
        const B: usize = BLOCK_PX;
        assert_eq!(corners(2 * B + 1), vec![0, B, 2 * B]);
        assert_eq!(corners(2 * B + 4), vec![0, B, 2 * B, 2 * B + 3]);
        assert_eq!(corners(1), Vec::<usize>::new());
        assert_eq!(corners(2), vec![0, 1]);
    }

    #[test]
    fn a_pinhole_has_no_slack_and_a_missing_ray_forbids_its_block() {
        let (w, h) = (2 * BLOCK_PX + 4, BLOCK_PX + 4);
        let pinhole: Vec<[f32; 3]> = (0..h)
            .flat_map(|v| {
                (0..w).map(move |u| {
                    let (cu, cv) = ((w - 1) as f32 / 2.0, (h - 1) as f32 / 2.0);
                    let r = [(u as f32 - cu) / 300.0, (v as f32 - cv) / 300.0, 1.0];
                    let n = (r[0] * r[0] + r[1] * r[1] + 1.0).sqrt();
                    r.map(|c| c / n)
                })
            })
            .collect();
        let blocks = Blocks::new(&pinhole, w);
        assert_eq!((blocks.across(), blocks.down()), (3, 2));
        for j in 0..2 {
            for i in 0..3 {
                assert!(blocks.slack(i, j) < 1e-5, "{}", blocks.slack(i, j));
            }
        }
        // A barrel-distorted one strays, and more toward the border.
        let barrel: Vec<[f32; 3]> = pinhole
            .iter()
            .map(|r| {
                let (x, y) = (r[0] / r[2], r[1] / r[2]);
                let k = 1.0 + 30.0 * (x * x + y * y);
                [x * k, y * k, 1.0]
            })
            .collect();
        let bent = Blocks::new(&barrel, w);
        assert!(bent.slack(0, 0) > 1e-5, "{}", bent.slack(0, 0));
        let mut missing = pinhole.clone();
        missing[3 * w + 3] = [f32::NAN; 3];
        let blocks = Blocks::new(&missing, w);
        assert_eq!(blocks.slack(0, 0), f32::INFINITY);
        assert!(blocks.slack(1, 0).is_finite());
        assert_eq!(blocks.row_of(h - 1), 1);
        assert_eq!(blocks.row_of(BLOCK_PX), 1);
        assert_eq!(blocks.row_of(BLOCK_PX - 1), 0);
    }
}
