//! Running a [`Solver`] on an [`Objective`]: budgets, termination conditions
//! and observers, after argmin's executor.
//!
//! A [`Spend`] is a [`Budget`] being spent from a start (a control period, a
//! still pair): several runs may draw on one spend, as the coarse-to-fine
//! acquisition does when it moves to a finer scale in mid-frame. A run stops
//! when the spend is exhausted, when the best fitness reaches a target, or
//! when it has not improved for a number of iterations (patience).
//!
//! A wall-clock spend is a deadline: an iteration starts only if it is
//! expected to end in time, the expectation being the slowest iteration the
//! spend has seen and a quarter more (generations of one population differ
//! by about that), so that the result is out by the deadline rather than one
//! iteration after it.

use std::cell::Cell;
use std::time::{Duration, Instant};

use super::{Candidate, Objective, Solver};
use crate::error::ConfigError;

/// How far a search may run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// A fixed number of iterations (RM-GA: generations): deterministic for a
    /// given seed and input.
    Iterations(u64),
    /// Iterations until this many objective evaluations have been made (the
    /// last iteration may overshoot by its own evaluations); deterministic.
    Evaluations(u64),
    /// As many iterations as fit in this wall-clock time: the paper's "as
    /// many generations as possible within the control period". The first
    /// iteration of a spend always runs; a further one only if, at the pace
    /// of the slowest one so far and a quarter more, it ends within the time.
    WallClock(Duration),
}

impl Budget {
    /// Checks that the budget allows at least one iteration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Budget::Iterations(0) => {
                Err(ConfigError::new("budget.iterations", "must be at least 1"))
            }
            Budget::Evaluations(0) => {
                Err(ConfigError::new("budget.evaluations", "must be at least 1"))
            }
            Budget::WallClock(d) if d.is_zero() => {
                Err(ConfigError::new("budget.wall_clock", "must be positive"))
            }
            _ => Ok(()),
        }
    }
}

/// A budget being spent by a solver from a start.
#[derive(Debug, Clone)]
pub struct Spend {
    budget: Budget,
    start: Instant,
    iterations0: u64,
    evaluations0: u64,
    /// The slowest iteration made on this spend: what the next one is
    /// expected to take (shared by the runs drawing on the spend).
    slowest: Cell<Duration>,
}

impl Spend {
    /// Starts spending `budget` on `solver` now; wall-clock time counts from
    /// `start` (which may lie before, for example when the frame arrived).
    pub fn start<S: Solver + ?Sized>(budget: Budget, solver: &S, start: Instant) -> Self {
        Spend {
            budget,
            start,
            iterations0: solver.iterations(),
            evaluations0: solver.evaluations(),
            slowest: Cell::new(Duration::ZERO),
        }
    }

    /// Iterations `solver` has made since the start.
    pub fn iterations<S: Solver + ?Sized>(&self, solver: &S) -> u64 {
        solver.iterations() - self.iterations0
    }

    /// Evaluations `solver` has made since the start.
    pub fn evaluations<S: Solver + ?Sized>(&self, solver: &S) -> u64 {
        solver.evaluations() - self.evaluations0
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    /// Whether the budget allows no further iteration (a wall-clock one: not
    /// one that would end after the deadline at the pace seen so far).
    pub fn exhausted<S: Solver + ?Sized>(&self, solver: &S) -> bool {
        match self.budget {
            Budget::Iterations(n) => self.iterations(solver) >= n,
            Budget::Evaluations(n) => self.evaluations(solver) >= n,
            Budget::WallClock(d) => {
                let next = self.slowest.get().mul_f64(1.25);
                self.iterations(solver) > 0 && self.elapsed() + next > d
            }
        }
    }

    /// Records that an iteration took `took`, for the wall-clock budget's
    /// expectation of the next.
    pub fn record_iteration(&self, took: Duration) {
        self.slowest.set(self.slowest.get().max(took));
    }
}

/// Conditions that end a run before its budget.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Termination {
    /// Stop as soon as the best fitness reaches this value.
    pub target_fitness: Option<f64>,
    /// Stop once the best fitness has not improved for this many iterations.
    pub patience: Option<u64>,
}

impl Termination {
    /// Checks that the patience, when given, is at least one iteration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self.patience {
            Some(0) => Err(ConfigError::new("budget.patience", "must be at least 1")),
            _ => Ok(()),
        }
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The budget was spent.
    Budget,
    /// The best fitness reached [`Termination::target_fitness`].
    Target,
    /// The best fitness did not improve for [`Termination::patience`] iterations.
    Patience,
}

/// Where a run stands after an iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Iterations of the current spend so far.
    pub iterations: u64,
    /// Evaluations of the current spend so far.
    pub evaluations: u64,
    /// Time since the spend started.
    pub elapsed: Duration,
    /// The best candidate after the iteration.
    pub best: Candidate,
}

/// Sees the solver after every iteration (for example RM-GA's population,
/// for the per-generation gene statistics of the paper's Figs. 21–25).
pub trait Observer<S: ?Sized> {
    /// Called after each iteration.
    fn observe(&mut self, solver: &S, progress: &Progress);
}

/// The observer that observes nothing.
impl<S: ?Sized> Observer<S> for () {
    fn observe(&mut self, _solver: &S, _progress: &Progress) {}
}

impl<S: ?Sized, F: FnMut(&S, &Progress)> Observer<S> for F {
    fn observe(&mut self, solver: &S, progress: &Progress) {
        self(solver, progress)
    }
}

/// Runs a solver on one objective until its spend, target or patience ends
/// the run.
///
/// ```
/// use std::time::Instant;
/// use seadock_core::ga::{GaParams, RmGa};
/// use seadock_core::geometry::PoseParams;
/// use seadock_core::optim::{Budget, Executor, SearchSpace, Spend, Stop, Termination};
///
/// // A bowl with its top at x = 600 mm stands in for Eq. (1).
/// let bowl = |p: &PoseParams| 1.0 - ((p.position_mm[0] - 600.0) / 400.0).abs();
/// let mut ga = RmGa::new(GaParams::default(), SearchSpace::default(), 1)?;
/// let spend = Spend::start(Budget::Iterations(500), &ga, Instant::now());
/// let target = Termination { target_fitness: Some(0.99), patience: None };
/// let stop = Executor::new(&mut ga, &spend).termination(target).run(&bowl, &mut ());
/// assert_eq!(stop, Stop::Target);
/// # Ok::<(), seadock_core::error::ConfigError>(())
/// ```
pub struct Executor<'a, S: ?Sized> {
    solver: &'a mut S,
    spend: &'a Spend,
    termination: Termination,
}

impl<'a, S: Solver + ?Sized> Executor<'a, S> {
    /// An executor stepping `solver` on the budget of `spend`, without a
    /// termination condition.
    pub fn new(solver: &'a mut S, spend: &'a Spend) -> Self {
        Executor {
            solver,
            spend,
            termination: Termination::default(),
        }
    }

    /// Sets the termination conditions.
    pub fn termination(mut self, termination: Termination) -> Self {
        self.termination = termination;
        self
    }

    /// Steps the solver on `objective`, showing each iteration to `observer`,
    /// until the run stops; says why.
    pub fn run<O: Objective + ?Sized>(self, objective: &O, observer: &mut dyn Observer<S>) -> Stop {
        let Executor {
            solver,
            spend,
            termination,
        } = self;
        let (mut best, mut since_improvement) = (solver.best().fitness, 0u64);
        loop {
            if spend.exhausted(solver) {
                return Stop::Budget;
            }
            if termination.patience.is_some_and(|p| since_improvement >= p) {
                return Stop::Patience;
            }
            let began = Instant::now();
            solver.step(objective);
            spend.record_iteration(began.elapsed());
            let current = solver.best();
            observer.observe(
                solver,
                &Progress {
                    iterations: spend.iterations(solver),
                    evaluations: spend.evaluations(solver),
                    elapsed: spend.elapsed(),
                    best: current,
                },
            );
            if termination
                .target_fitness
                .is_some_and(|t| current.fitness >= t)
            {
                return Stop::Target;
            }
            if current.fitness > best {
                (best, since_improvement) = (current.fitness, 0);
            } else {
                since_improvement += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PoseParams;

    /// A solver whose fitness follows a script, one value per iteration.
    struct Scripted {
        values: Vec<f64>,
        at: usize,
        evaluations: u64,
    }

    impl Solver for Scripted {
        fn rescore<O: Objective + ?Sized>(&mut self, _objective: &O) {}
        fn step<O: Objective + ?Sized>(&mut self, _objective: &O) {
            self.at += 1;
            self.evaluations += 10;
        }
        fn seed(&mut self, _phi: &PoseParams) {}
        fn best(&self) -> Candidate {
            Candidate {
                params: PoseParams {
                    position_mm: [0.0; 3],
                    epsilon: [0.0; 3],
                },
                fitness: self.values[self.at.min(self.values.len() - 1)],
            }
        }
        fn evaluations(&self) -> u64 {
            self.evaluations
        }
        fn iterations(&self) -> u64 {
            self.at as u64
        }
    }

    fn scripted(values: &[f64]) -> Scripted {
        Scripted {
            values: values.to_vec(),
            at: 0,
            evaluations: 0,
        }
    }

    fn run(s: &mut Scripted, budget: Budget, termination: Termination) -> Stop {
        let spend = Spend::start(budget, s, Instant::now());
        Executor::new(s, &spend)
            .termination(termination)
            .run(&|_: &PoseParams| 0.0, &mut ())
    }

    #[test]
    fn budgets_count_iterations_and_evaluations() {
        let mut s = scripted(&[0.0; 100]);
        assert_eq!(
            run(&mut s, Budget::Iterations(7), Termination::default()),
            Stop::Budget
        );
        assert_eq!(s.iterations(), 7);
        let mut s = scripted(&[0.0; 100]);
        assert_eq!(
            run(&mut s, Budget::Evaluations(25), Termination::default()),
            Stop::Budget
        );
        assert_eq!(s.evaluations(), 30, "the third iteration overshoots");
        let mut s = scripted(&[0.0; 100]);
        run(
            &mut s,
            Budget::WallClock(Duration::from_nanos(1)),
            Termination::default(),
        );
        assert_eq!(
            s.iterations(),
            1,
            "a wall-clock budget allows one iteration"
        );
    }

    #[test]
    fn a_wall_clock_spend_starts_no_iteration_expected_to_end_late() {
        let s = scripted(&[0.0; 10]);
        let spend = Spend::start(
            Budget::WallClock(Duration::from_secs(60)),
            &s,
            Instant::now(),
        );
        assert!(!spend.exhausted(&s), "the first iteration always runs");
        let mut s = s;
        s.step(&|_: &PoseParams| 0.0);
        spend.record_iteration(Duration::from_secs(1));
        assert!(!spend.exhausted(&s), "a second of a minute fits");
        spend.record_iteration(Duration::from_secs(50));
        assert!(
            spend.exhausted(&s),
            "an iteration as slow as the slowest would end late"
        );
    }

    #[test]
    fn patience_counts_iterations_without_improvement() {
        // Improves at iterations 1 and 3, then never again.
        let mut s = scripted(&[0.0, 0.1, 0.1, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]);
        let t = Termination {
            patience: Some(3),
            ..Termination::default()
        };
        assert_eq!(run(&mut s, Budget::Iterations(100), t), Stop::Patience);
        assert_eq!(s.iterations(), 6);
    }

    #[test]
    fn a_target_ends_the_run_and_observers_see_every_iteration() {
        let mut s = scripted(&[0.0, 0.3, 0.5, 0.85, 0.9]);
        let spend = Spend::start(Budget::Iterations(100), &s, Instant::now());
        let mut seen = Vec::new();
        let stop = Executor::new(&mut s, &spend)
            .termination(Termination {
                target_fitness: Some(0.8),
                patience: None,
            })
            .run(&|_: &PoseParams| 0.0, &mut |_: &Scripted, p: &Progress| {
                seen.push((p.iterations, p.best.fitness))
            });
        assert_eq!(stop, Stop::Target);
        assert_eq!(seen, vec![(1, 0.3), (2, 0.5), (3, 0.85)]);
    }

    #[test]
    fn empty_budgets_and_patience_are_refused() {
        assert_eq!(
            Budget::Iterations(0).validate().unwrap_err().field,
            "budget.iterations"
        );
        assert_eq!(
            Budget::WallClock(Duration::ZERO)
                .validate()
                .unwrap_err()
                .field,
            "budget.wall_clock"
        );
        let t = Termination {
            patience: Some(0),
            ..Termination::default()
        };
        assert_eq!(t.validate().unwrap_err().field, "budget.patience");
    }
}
