//! The sample pattern of a ball model (Fig. 4c): rings of inner points, which
//! should show the ball's hue, and outer points, which should not.

use crate::error::ConfigError;
#[cfg(doc)]
use crate::fitness::FitnessModel;

/// Which part of the ball model a sample point belongs to (Fig. 4c).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// S_in: should show the ball's hue.
    Inner,
    /// S_out: the background envelope, should not.
    Outer,
}

/// A ring of sample points at radius `relative · ρ + pixels`, ρ the ball's
/// apparent radius in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ring {
    /// Inner or outer.
    pub region: Region,
    /// Radius as a fraction of ρ.
    pub relative: f32,
    /// Radius offset in pixels (negative: inward).
    pub pixels: f32,
    /// Number of points, evenly spaced in angle.
    pub points: u16,
    /// Angular offset of the first point, as a fraction of the spacing.
    pub phase: f32,
}

/// The sample points of one ball model (Fig. 4c), as rings.
///
/// Stored point by point, inner points first, as separate arrays of
/// direction and radius terms, so that the hot path computes all of a ball's
/// pixel indices in one vectorisable pass.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplePattern {
    pub(super) cos: Vec<f32>,
    pub(super) sin: Vec<f32>,
    pub(super) relative: Vec<f32>,
    pub(super) pixels: Vec<f32>,
    /// Inner points come first: this many.
    pub(super) inner: usize,
    /// Largest ring radius as `(relative, pixels)`, for the bounding box.
    pub(super) reach: (f32, f32),
}

impl SamplePattern {
    /// A pattern from its rings. Inner and outer points must be equally many,
    /// so that an image without the marker scores 0; a bad pattern is a
    /// [`ConfigError`] of the estimator's `pattern`.
    ///
    /// ```
    /// use seadock_core::fitness::{Region, Ring, SamplePattern};
    ///
    /// let ring = |region, relative, points| Ring { region, relative, pixels: 0.0, points, phase: 0.0 };
    /// let pattern = SamplePattern::new(&[ring(Region::Inner, 0.5, 8), ring(Region::Outer, 1.5, 8)])?;
    /// assert_eq!(pattern.points_per_ball(), 16);
    /// // For a ball imaged 10 px wide, the inner ring lies 5 px from its centre.
    /// let (region, u, v) = pattern.points(10.0)[0];
    /// assert_eq!((region, u, v), (Region::Inner, 5.0, 0.0));
    ///
    /// let err = SamplePattern::new(&[ring(Region::Inner, 0.5, 8), ring(Region::Outer, 1.5, 4)]);
    /// assert_eq!(err.unwrap_err().field, "pattern");
    /// # Ok::<(), seadock_core::error::ConfigError>(())
    /// ```
    pub fn new(rings: &[Ring]) -> Result<Self, ConfigError> {
        let mut pattern = SamplePattern {
            cos: Vec::new(),
            sin: Vec::new(),
            relative: Vec::new(),
            pixels: Vec::new(),
            inner: 0,
            reach: (0.0, 0.0),
        };
        for ring in rings {
            if ring.points == 0
                || !(ring.relative.is_finite() && ring.pixels.is_finite() && ring.phase.is_finite())
            {
                return Err(ConfigError::new(
                    "pattern",
                    format!("ring {ring:?} needs points and finite radii"),
                ));
            }
            if ring.relative < 0.0 || (ring.region == Region::Inner && ring.relative > 1.0) {
                return Err(ConfigError::new(
                    "pattern",
                    format!("ring {ring:?}: relative radii lie in 0.. ρ, inner ones in 0..1 ρ"),
                ));
            }
            pattern.reach = (
                pattern.reach.0.max(ring.relative),
                pattern.reach.1.max(ring.pixels),
            );
        }
        for region in [Region::Inner, Region::Outer] {
            for ring in rings.iter().filter(|r| r.region == region) {
                let step = std::f32::consts::TAU / ring.points as f32;
                for k in 0..ring.points {
                    let theta = (k as f32 + ring.phase) * step;
                    pattern.cos.push(theta.cos());
                    pattern.sin.push(theta.sin());
                    pattern.relative.push(ring.relative);
                    pattern.pixels.push(ring.pixels);
                }
            }
            if region == Region::Inner {
                pattern.inner = pattern.cos.len();
            }
        }
        let outer = pattern.cos.len() - pattern.inner;
        if pattern.inner == 0 || pattern.inner != outer {
            return Err(ConfigError::new(
                "pattern",
                format!(
                    "a pattern needs as many inner as outer points (has {} and {outer})",
                    pattern.inner
                ),
            ));
        }
        Ok(pattern)
    }

    /// Sample points per ball.
    pub fn points_per_ball(&self) -> usize {
        self.cos.len()
    }

    /// The points for a circular ball image of radius `rho_px` centred at the
    /// origin, in pixels: what [`FitnessModel::evaluate`] reads.
    pub fn points(&self, rho_px: f64) -> Vec<(Region, f64, f64)> {
        (0..self.cos.len())
            .map(|j| {
                let region = if j < self.inner {
                    Region::Inner
                } else {
                    Region::Outer
                };
                let r = (self.relative[j] as f64 * rho_px + self.pixels[j] as f64).max(0.0);
                (region, r * self.cos[j] as f64, r * self.sin[j] as f64)
            })
            .collect()
    }
}

impl Default for SamplePattern {
    /// The shipped pattern: 24 inner and 24 outer points per ball. Rings of
    /// 12 points 0.6 px inside and outside the edge make the fitness fall as
    /// soon as the model slides a fraction of a pixel off the ball; rings 2 px
    /// inside and outside steepen the slope around them; sparse rings at 0.4 ρ
    /// and 1.5 ρ give partial credit to poses up to about a ball radius off.
    /// Both regions are whole 8-point blocks for the AVX2 kernel.
    fn default() -> Self {
        let ring = |region, relative, pixels, points, phase| Ring {
            region,
            relative,
            pixels,
            points,
            phase,
        };
        use Region::{Inner, Outer};
        SamplePattern::new(&[
            ring(Inner, 0.4, 0.0, 4, 0.0),
            ring(Inner, 1.0, -2.0, 8, 0.5),
            ring(Inner, 1.0, -0.6, 12, 0.0),
            ring(Outer, 1.0, 0.6, 12, 0.5),
            ring(Outer, 1.0, 2.0, 8, 0.0),
            ring(Outer, 1.5, 0.0, 4, 0.5),
        ])
        .expect("the shipped pattern is balanced")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_must_balance_inner_and_outer_points() {
        let ring = |region, points| Ring {
            region,
            relative: 0.5,
            pixels: 0.0,
            points,
            phase: 0.0,
        };
        assert!(SamplePattern::new(&[ring(Region::Inner, 8), ring(Region::Outer, 6)]).is_err());
        assert!(SamplePattern::new(&[ring(Region::Inner, 8), ring(Region::Outer, 8)]).is_ok());
        assert_eq!(SamplePattern::default().points_per_ball(), 48);
    }
}
