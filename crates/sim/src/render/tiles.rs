//! Screen tiles as cones of rays: which of a frame's few primitives (the
//! balls, the objects in the water) the pixels of a tile can meet, so that
//! each pixel tests only those instead of every one.
//!
//! A camera's rays never change, so each tile's cone (the mean direction of
//! its rays and the widest angle of one from it) is found once per renderer.
//! Per frame each primitive is a sphere that holds everything a ray must
//! pass near to meet it (anti-aliasing fringe included); a tile may meet it
//! only if its cone and the sphere's cone of directions overlap. The test is
//! conservative, so skipping a primitive where it fails changes no pixel.

use nalgebra::Vector3;

/// A tile's side, pixels.
pub(super) const TILE_PX: usize = 8;

/// Extra angle granted to every overlap test, radians (≈0.6 px at the
/// paper's focal length): far more than the `f32` error of a pixel's ray
/// and hit test, so that a skipped primitive is never one a pixel meets.
const MARGIN_RAD: f64 = 1e-3;

/// The cone of one tile's rays: unit axis, half-angle in radians.
#[derive(Debug, Clone, Copy)]
struct Cone {
    axis: Vector3<f64>,
    half_angle: f64,
}

/// One camera's tiles, row by row.
#[derive(Debug, Clone)]
pub(super) struct Tiles {
    across: usize,
    /// `None` for a tile none of whose rays exists (outside the lens model).
    cones: Vec<Option<Cone>>,
}

impl Tiles {
    /// The tiles of a `width`-pixel-wide image of unit `rays` (row by row,
    /// NaN where the lens model has no ray).
    pub fn new(rays: &[[f32; 3]], width: usize) -> Self {
        let height = rays.len().checked_div(width).unwrap_or(0);
        let (across, down) = (width.div_ceil(TILE_PX), height.div_ceil(TILE_PX));
        let tile_rays = |tx: usize, ty: usize| {
            (ty * TILE_PX..((ty + 1) * TILE_PX).min(height)).flat_map(move |v| {
                (tx * TILE_PX..((tx + 1) * TILE_PX).min(width)).filter_map(move |u| {
                    let r = rays[v * width + u];
                    r[0].is_finite()
                        .then(|| Vector3::new(r[0] as f64, r[1] as f64, r[2] as f64))
                })
            })
        };
        let cones = (0..down)
            .flat_map(|ty| (0..across).map(move |tx| (tx, ty)))
            .map(|(tx, ty)| {
                let axis = tile_rays(tx, ty)
                    .fold(Vector3::zeros(), |sum, r| sum + r)
                    .try_normalize(1e-12)?;
                let half_angle = tile_rays(tx, ty)
                    .map(|r| r.dot(&axis).clamp(-1.0, 1.0).acos())
                    .fold(0.0, f64::max);
                Some(Cone { axis, half_angle })
            })
            .collect();
        Tiles { across, cones }
    }

    /// The tile of pixel (`u`, `v`).
    #[inline]
    pub fn index(&self, u: usize, v: usize) -> usize {
        (v / TILE_PX) * self.across + u / TILE_PX
    }

    /// Per tile, bit `i` set where a ray of the tile may pass through sphere
    /// `i` of `spheres` (centre in the camera frame and radius, mm); bits
    /// past 64 are not kept ([`may_meet`] takes those as met).
    pub fn masks(&self, spheres: &[(Vector3<f32>, f32)]) -> Vec<u64> {
        let cones: Vec<Option<(Vector3<f64>, f64)>> = spheres
            .iter()
            .take(64)
            .map(|(c, r)| {
                let c = c.cast::<f64>();
                let (distance, r) = (c.norm(), *r as f64);
                // From inside the sphere every direction may meet it.
                (distance > r && r.is_finite()).then(|| (c / distance, (r / distance).asin()))
            })
            .collect();
        self.cones
            .iter()
            .map(|tile| {
                let Some(tile) = tile else { return 0 };
                cones.iter().enumerate().fold(0u64, |mask, (i, cone)| {
                    // The angle apart at most the sum of the spreads, compared
                    // by its cosine (cosine falls on [0, π]): no `acos` per
                    // tile and sphere.
                    let meets = cone.is_none_or(|(dir, spread)| {
                        let limit = tile.half_angle + spread + MARGIN_RAD;
                        limit >= std::f64::consts::PI || tile.axis.dot(&dir) >= limit.cos()
                    });
                    mask | (meets as u64) << i
                })
            })
            .collect()
    }
}

/// Whether primitive `i` may be met where the tile's mask is `mask`.
#[inline]
pub(super) fn may_meet(mask: u64, i: usize) -> bool {
    i >= 64 || (mask >> i) & 1 == 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rays of a pinhole camera of focal length `f` px, `w`×`h`.
    fn pinhole(w: usize, h: usize, f: f32) -> Vec<[f32; 3]> {
        (0..h)
            .flat_map(|v| {
                (0..w).map(move |u| {
                    let d = Vector3::new(u as f32 - w as f32 / 2.0, v as f32 - h as f32 / 2.0, f)
                        .normalize();
                    [d.x, d.y, d.z]
                })
            })
            .collect()
    }

    #[test]
    fn a_sphere_is_kept_exactly_where_rays_pass_through_it() {
        let (w, h) = (100, 60);
        let rays = pinhole(w, h, 80.0);
        let tiles = Tiles::new(&rays, w);
        let spheres = [
            (Vector3::new(10.0f32, -5.0, 300.0), 20.0f32),
            (Vector3::new(0.0, 0.0, -300.0), 20.0),
            (Vector3::new(0.0, 0.0, 5.0), 20.0),
        ];
        let masks = tiles.masks(&spheres);
        let mut kept = 0;
        for v in 0..h {
            for u in 0..w {
                let mask = masks[tiles.index(u, v)];
                let d = Vector3::from(rays[v * w + u]);
                for (i, (c, r)) in spheres.iter().enumerate() {
                    let along = d.dot(c);
                    let passes = along > 0.0 && (c.norm_squared() - along * along).sqrt() < *r;
                    assert!(!passes || may_meet(mask, i), "({u}, {v}) sphere {i}");
                }
                kept += may_meet(mask, 0) as usize;
                assert!(!may_meet(mask, 1), "behind the camera");
                assert!(may_meet(mask, 2), "around the camera");
            }
        }
        // The disc covers ≈ 280 px; its tiles, a few times that, not all 6,000.
        assert!(kept > 280 && kept < 2000, "{kept}");
        assert!(may_meet(0, 64));
    }
}
