//! The search space of the pose (Fig. 3 of the paper): one closed interval
//! per pose parameter of φ = (x, y, z, ε1, ε2, ε3). How a solver samples or
//! quantises it is the solver's business (RM-GA's 12-bit genes live in
//! [`crate::ga`]).

use crate::error::ConfigError;
use crate::geometry::PoseParams;

/// A closed interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// `[lo, hi]`.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Interval { lo, hi }
    }

    /// Whether `value` lies in the interval.
    pub fn contains(&self, value: f64) -> bool {
        (self.lo..=self.hi).contains(&value)
    }

    /// The value of the interval nearest to zero.
    fn nearest_zero(&self) -> f64 {
        0.0f64.clamp(self.lo, self.hi)
    }
}

/// The search space (Fig. 3): positions of Σ_M in Σ_H in millimetres and the
/// quaternion's vector part.
///
/// ```
/// use seadock_core::optim::{Interval, SearchSpace};
/// let space = SearchSpace::default();
/// assert!(space.validate().is_ok());
/// // No unit quaternion has ε1 and ε2 both near 1: nothing to search.
/// let empty = SearchSpace { e1: Interval::new(0.9, 1.0), e2: Interval::new(0.9, 1.0), ..space };
/// assert_eq!(empty.validate().unwrap_err().field, "space.e1");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSpace {
    /// x_H interval, mm.
    pub x_mm: Interval,
    /// y_H interval, mm.
    pub y_mm: Interval,
    /// z_H interval, mm.
    pub z_mm: Interval,
    /// ε1 interval.
    pub e1: Interval,
    /// ε2 interval.
    pub e2: Interval,
    /// ε3 interval.
    pub e3: Interval,
}

impl Default for SearchSpace {
    /// Table 2's search area: x ∈ [200, 1000] mm, y ∈ [−200, 200] mm,
    /// z ∈ [−400, 400] mm; ε1, ε2 ∈ [−0.2, 0.2] (±23° of roll and pitch),
    /// ε3 ∈ [−0.5, 0.5] (±60° of yaw).
    fn default() -> Self {
        SearchSpace {
            x_mm: Interval::new(200.0, 1000.0),
            y_mm: Interval::new(-200.0, 200.0),
            z_mm: Interval::new(-400.0, 400.0),
            e1: Interval::new(-0.2, 0.2),
            e2: Interval::new(-0.2, 0.2),
            e3: Interval::new(-0.5, 0.5),
        }
    }
}

impl SearchSpace {
    /// The six intervals in the order of φ, with their field paths.
    pub fn intervals(&self) -> [(&'static str, Interval); 6] {
        [
            ("space.x_mm", self.x_mm),
            ("space.y_mm", self.y_mm),
            ("space.z_mm", self.z_mm),
            ("space.e1", self.e1),
            ("space.e2", self.e2),
            ("space.e3", self.e3),
        ]
    }

    /// Checks that every interval is finite and non-empty, that ε stays in
    /// [−1, 1], and that the space holds at least one unit quaternion.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (i, (field, iv)) in self.intervals().into_iter().enumerate() {
            if !(iv.lo.is_finite() && iv.hi.is_finite() && iv.lo < iv.hi) {
                return Err(ConfigError::new(
                    field,
                    format!("needs finite lo < hi, got [{}, {}]", iv.lo, iv.hi),
                ));
            }
            if i >= 3 && (iv.lo < -1.0 || iv.hi > 1.0) {
                return Err(ConfigError::new(
                    field,
                    "quaternion components lie in [-1, 1]",
                ));
            }
        }
        let nearest: f64 = [self.e1, self.e2, self.e3]
            .iter()
            .map(|iv| iv.nearest_zero().powi(2))
            .sum();
        if nearest > 1.0 {
            return Err(ConfigError::new(
                "space.e1",
                format!(
                    "no unit quaternion has its vector part in ε1 × ε2 × ε3 = \
                     [{}, {}] × [{}, {}] × [{}, {}] (|ε| > 1 everywhere)",
                    self.e1.lo, self.e1.hi, self.e2.lo, self.e2.hi, self.e3.lo, self.e3.hi
                ),
            ));
        }
        Ok(())
    }

    /// Whether the pose lies in the space.
    pub fn contains(&self, phi: &PoseParams) -> bool {
        let values = [
            phi.position_mm[0],
            phi.position_mm[1],
            phi.position_mm[2],
            phi.epsilon[0],
            phi.epsilon[1],
            phi.epsilon[2],
        ];
        self.intervals()
            .iter()
            .zip(values)
            .all(|((_, iv), v)| iv.contains(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_intervals_name_their_field() {
        let nan = SearchSpace {
            y_mm: Interval::new(f64::NAN, 1.0),
            ..SearchSpace::default()
        };
        assert_eq!(nan.validate().unwrap_err().field, "space.y_mm");
        let wide = SearchSpace {
            e3: Interval::new(-1.5, 0.5),
            ..SearchSpace::default()
        };
        assert_eq!(wide.validate().unwrap_err().field, "space.e3");
    }

    #[test]
    fn a_space_touching_the_unit_sphere_is_valid() {
        // ε = (0.6, 0.8, 0) is a unit quaternion's vector part (w = 0).
        let space = SearchSpace {
            e1: Interval::new(0.6, 0.7),
            e2: Interval::new(0.8, 0.9),
            e3: Interval::new(0.0, 0.1),
            ..SearchSpace::default()
        };
        assert!(space.validate().is_ok());
    }

    #[test]
    fn containment() {
        let space = SearchSpace::default();
        let inside = PoseParams {
            position_mm: [600.0, 0.0, 0.0],
            epsilon: [0.0, 0.1, -0.3],
        };
        assert!(space.contains(&inside));
        let outside = PoseParams {
            position_mm: [100.0, 0.0, 0.0],
            ..inside
        };
        assert!(!space.contains(&outside));
    }
}
