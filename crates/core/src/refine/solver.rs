//! A damped Gauss–Newton (Levenberg–Marquardt) over a 6-DOF pose with a
//! robust loss, and the covariance of its solution.
//!
//! Six parameters and a few hundred residuals: the normal equations are a
//! 6×6 system solved by Cholesky, small enough to own (the
//! `levenberg-marquardt` crate builds on another nalgebra than the
//! project's). The pose is updated on the left, `t ← t + δ`,
//! `R ← exp([ω]×) R`, so the parameters are millimetres along Σ_H's axes and
//! radians about them, the frame the covariance is reported in.
//!
//! The loss is Huber's (quadratic up to `huber`, linear beyond) on residuals
//! below `cut`; a residual beyond `cut` is an outlier and carries no weight.

use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

/// A pose of Σ_M in Σ_H as the solver moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Pose {
    pub rotation: UnitQuaternion<f64>,
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The pose moved by `delta = (δ mm, ω rad)` on the left.
    fn moved(&self, delta: &Vector6<f64>) -> Pose {
        let omega = Vector3::new(delta[3], delta[4], delta[5]);
        Pose {
            rotation: UnitQuaternion::from_scaled_axis(omega) * self.rotation,
            translation: self.translation + Vector3::new(delta[0], delta[1], delta[2]),
        }
    }
}

/// Residuals of a least-squares problem over a [`Pose`].
pub(super) trait Residuals {
    /// Calls `sink(residual, d residual / d (δ, ω))` for every residual at
    /// `pose`, always in the same order.
    fn each(&self, pose: &Pose, sink: &mut dyn FnMut(f64, &Vector6<f64>));
}

/// The robust loss's scales, in the residuals' unit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Loss {
    /// Where Huber's loss turns from quadratic to linear.
    pub huber: f64,
    /// Residuals beyond this are outliers.
    pub cut: f64,
}

impl Loss {
    /// The IRLS weight of residual `e` (0 for an outlier).
    pub(super) fn weight(&self, e: f64) -> f64 {
        let a = e.abs();
        if a > self.cut {
            0.0
        } else if a > self.huber {
            self.huber / a
        } else {
            1.0
        }
    }

    /// The loss of residual `e` (an outlier's is the loss at the cut, so
    /// that discarding a residual is never a gain).
    fn cost(&self, e: f64) -> f64 {
        let a = e.abs().min(self.cut);
        if a > self.huber {
            self.huber * (a - 0.5 * self.huber)
        } else {
            0.5 * a * a
        }
    }
}

/// The weighted normal equations at one pose.
struct Normal {
    cost: f64,
    hessian: Matrix6<f64>,
    gradient: Vector6<f64>,
    /// Σ w e² and Σ w over the inliers.
    weighted_squares: f64,
    weights: f64,
}

fn normal(problem: &impl Residuals, pose: &Pose, loss: &Loss) -> Normal {
    let mut n = Normal {
        cost: 0.0,
        hessian: Matrix6::zeros(),
        gradient: Vector6::zeros(),
        weighted_squares: 0.0,
        weights: 0.0,
    };
    problem.each(pose, &mut |e, j| {
        n.cost += loss.cost(e);
        let w = loss.weight(e);
        if w > 0.0 {
            n.hessian += w * j * j.transpose();
            n.gradient += w * e * j;
            n.weighted_squares += w * e * e;
            n.weights += w;
        }
    });
    n
}

/// The solution of [`minimise`].
#[derive(Debug, Clone, Copy)]
pub(super) struct Solution {
    pub pose: Pose,
    /// Covariance of `(δ, ω)` at the solution: `s² (Jᵀ W J)⁻¹`, with `s²`
    /// the weighted residual variance, in the residuals' unit squared per
    /// parameter unit squared.
    pub covariance: Matrix6<f64>,
    /// `(Jᵀ W J)⁻¹` at the solution: how the solution moves when the
    /// residuals do (`δ = −(JᵀWJ)⁻¹ JᵀW δe`), in parameter units squared
    /// per residual unit squared.
    pub inverse_hessian: Matrix6<f64>,
}

/// Smallest ratio of the normal matrix's smallest eigenvalue to its largest
/// for the pose to count as constrained (two balls leave the rotation about
/// their line free).
const MIN_CONDITION: f64 = 1e-10;

/// A step shorter than this, millimetres, and …
const CONVERGED_MM: f64 = 2e-3;
/// … turning less than this, radians (a quarter of a micrometre at a ball
/// 50 mm from the marker's origin), moves the pose by nothing that matters:
/// the refined poses are good to tens of micrometres at best.
const CONVERGED_RAD: f64 = 5e-6;

/// Minimises the robust cost of `problem` from `start` for at most
/// `iterations` accepted or rejected steps; `None` when the problem does not
/// constrain all six parameters.
pub(super) fn minimise(
    problem: &impl Residuals,
    start: Pose,
    loss: &Loss,
    iterations: usize,
) -> Option<Solution> {
    let mut pose = start;
    let mut current = normal(problem, &pose, loss);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut damped = current.hessian;
        for i in 0..6 {
            damped[(i, i)] += lambda * current.hessian[(i, i)].max(1e-12);
        }
        let delta = damped.cholesky().map(|c| -c.solve(&current.gradient))?;
        let candidate = pose.moved(&delta);
        let next = normal(problem, &candidate, loss);
        // Converged when the step, taken or not, is below the tolerances:
        // a step refused that small means the minimum lies within it, and
        // more damping would only shorten it (the robust loss's kinks make
        // the last micrometres rise as often as fall).
        let small = delta.fixed_rows::<3>(0).norm() < CONVERGED_MM
            && delta.fixed_rows::<3>(3).norm() < CONVERGED_RAD;
        if next.cost < current.cost {
            (pose, current) = (candidate, next);
            lambda = (lambda * 0.1).max(1e-9);
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
        if small {
            break;
        }
    }
    let eigen = current.hessian.symmetric_eigenvalues();
    let (lo, hi) = (eigen.min(), eigen.max());
    if !(hi > 0.0 && lo > MIN_CONDITION * hi) || current.weights <= 6.0 {
        return None;
    }
    let variance = current.weighted_squares / (current.weights - 6.0);
    let inverse = current.hessian.cholesky()?.inverse();
    Some(Solution {
        pose,
        covariance: inverse * variance,
        inverse_hessian: inverse,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of a rigid body observed directly, with noise-free offsets:
    /// the residuals are the coordinate differences to the true points.
    struct Points {
        model: Vec<Vector3<f64>>,
        seen: Vec<Vector3<f64>>,
    }

    impl Residuals for Points {
        fn each(&self, pose: &Pose, sink: &mut dyn FnMut(f64, &Vector6<f64>)) {
            for (m, s) in self.model.iter().zip(&self.seen) {
                let rm = pose.rotation * m;
                let p = rm + pose.translation;
                for axis in 0..3 {
                    // d p / d δ = e_axis, d p / d ω = −[R m]× (row `axis`).
                    let mut j = Vector6::zeros();
                    j[axis] = 1.0;
                    let cross = -rm.cross_matrix();
                    for k in 0..3 {
                        j[3 + k] = cross[(axis, k)];
                    }
                    sink(p[axis] - s[axis], &j);
                }
            }
        }
    }

    #[test]
    fn a_rigid_body_is_found_and_an_outlier_ignored() {
        let model = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(100.0, 0.0, 0.0),
            Vector3::new(0.0, 80.0, 0.0),
            Vector3::new(30.0, 30.0, 50.0),
        ];
        let truth = Pose {
            rotation: UnitQuaternion::from_euler_angles(0.1, -0.05, 0.2),
            translation: Vector3::new(500.0, -20.0, 10.0),
        };
        let mut seen: Vec<_> = model
            .iter()
            .map(|m| truth.rotation * m + truth.translation)
            .collect();
        seen[3].x += 40.0;
        let start = Pose {
            rotation: UnitQuaternion::from_euler_angles(0.12, -0.03, 0.17),
            translation: Vector3::new(503.0, -18.0, 8.0),
        };
        let loss = Loss {
            huber: 1.0,
            cut: 10.0,
        };
        let fit = minimise(&Points { model, seen }, start, &loss, 50).unwrap();
        assert!((fit.pose.translation - truth.translation).norm() < 1e-6);
        // Exact despite the moved coordinate: it was an outlier.
        assert!(fit.pose.rotation.angle_to(&truth.rotation) < 1e-9);
    }

    #[test]
    fn two_points_leave_the_pose_unconstrained() {
        let model = vec![Vector3::zeros(), Vector3::new(100.0, 0.0, 0.0)];
        let seen = model.clone();
        let start = Pose {
            rotation: UnitQuaternion::identity(),
            translation: Vector3::zeros(),
        };
        let loss = Loss {
            huber: 1.0,
            cut: 10.0,
        };
        assert!(minimise(&Points { model, seen }, start, &loss, 10).is_none());
    }
}
