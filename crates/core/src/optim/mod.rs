//! The seam between the pose search and what it optimises: an [`Objective`]
//! scores a pose, a [`Solver`] keeps state and improves it one iteration at a
//! time, so that RM-GA (or another optimiser) can be stepped as far as each
//! control period allows and carried over to the next frame. The
//! [`SearchSpace`] bounds the pose; the [`Executor`] runs a solver for a
//! [`Budget`] until a [`Termination`] condition, showing every iteration to
//! an [`Observer`].

mod executor;
mod space;

pub use executor::{Budget, Executor, Observer, Progress, Spend, Stop, Termination};
pub use space::{Interval, SearchSpace};

use crate::geometry::PoseParams;

/// A function of the pose to maximise; for seadock, Eq. (1) on one frame.
pub trait Objective {
    /// The objective's value at `phi` (higher is better).
    fn fitness(&self, phi: &PoseParams) -> f64;
}

impl<F: Fn(&PoseParams) -> f64> Objective for F {
    fn fitness(&self, phi: &PoseParams) -> f64 {
        self(phi)
    }
}

/// A pose and its objective value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The pose φ.
    pub params: PoseParams,
    /// Its objective value.
    pub fitness: f64,
}

/// An optimiser whose state persists across objectives (video frames).
pub trait Solver {
    /// Re-evaluates the kept state on a new objective: a new frame arrived.
    fn rescore<O: Objective + ?Sized>(&mut self, objective: &O);

    /// One iteration (for RM-GA, one generation) on `objective`.
    fn step<O: Objective + ?Sized>(&mut self, objective: &O);

    /// Places a candidate (a prior estimate, a hypothesis) into the state,
    /// to be evaluated with the next step.
    fn seed(&mut self, phi: &PoseParams);

    /// The best candidate of the current state.
    fn best(&self) -> Candidate;

    /// The best candidate of the current state that `accept` takes, if
    /// any; by default the best one, if taken.
    fn best_where(&self, mut accept: impl FnMut(&PoseParams) -> bool) -> Option<Candidate> {
        let best = self.best();
        accept(&best.params).then_some(best)
    }

    /// Objective evaluations so far.
    fn evaluations(&self) -> u64;

    /// Iterations so far.
    fn iterations(&self) -> u64;
}
