//! The per-frame loop of dual-eye pose estimation (Fig. 6b): each stereo frame
//! is preprocessed into hue-class maps, the kept population is re-evaluated on
//! it, evolved for the frame's budget, and the best gene is the frame's pose.

use std::time::{Duration, Instant};

use image::RgbImage;

use crate::camera::StereoRig;
use crate::error::{Error, Result};
use crate::fitness::{FitnessModel, FrameFitness, SamplePattern};
use crate::ga::{GaParams, RmGa, SearchSpace};
use crate::geometry::{LeftOptical, MarkerPose, Point, PoseParams};
use crate::marker::MarkerModel;
use crate::optim::Solver;
use crate::seeding::Seeder;
use crate::vision::{ScaledFrame, StereoFrame, Vision};

/// The paper's detection threshold: below it the pose is not used (section 6.1.4).
pub const DETECTION_THRESHOLD: f64 = 0.2;
/// The paper's "good" fitness, the convergence criterion of section 5.3.
pub const GOOD_FITNESS: f64 = 0.6;
/// The fitness at a coarse scale from which the search moves to the next
/// finer one.
pub const PROMOTION_FITNESS: f64 = 0.8;

/// The default scales of the coarse-to-fine acquisition: dilation radii in
/// pixels, coarsest first.
pub const COARSE_SCALES_PX: [u32; 3] = [64, 24, 8];

/// The paper's control period, 33 ms (30 fps).
pub const CONTROL_PERIOD: Duration = Duration::from_millis(33);

/// How far to evolve on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// A fixed number of generations: deterministic for a given seed.
    Generations(u64),
    /// As many generations as fit in this wall-clock time (at least one).
    WallClock(Duration),
}

impl Budget {
    /// Checks that the budget allows at least one generation.
    pub fn validate(&self) -> Result<()> {
        match self {
            Budget::Generations(0) => Err(Error::parameter("--generations", "must be at least 1")),
            Budget::WallClock(d) if d.is_zero() => {
                Err(Error::parameter("--budget-ms", "must be positive"))
            }
            _ => Ok(()),
        }
    }
}

/// The outcome of one frame.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// Whether the best fitness reached the detection threshold.
    pub detected: bool,
    /// The best gene's fitness, Eq. (1), on this frame.
    pub fitness: f64,
    /// The best gene's pose of Σ_M in Σ_H.
    pub pose: MarkerPose,
    /// Each ball's centre at that pose in the left camera's optical frame.
    pub balls: Vec<(String, Point<LeftOptical>)>,
    /// Generations evolved on this frame.
    pub generations: u64,
    /// Fitness evaluations on this frame.
    pub evaluations: u64,
    /// Time spent on this frame from the decoded images to the pose.
    pub elapsed: Duration,
}

/// Settings of the RM-GA estimator.
#[derive(Debug, Clone)]
pub struct EstimatorConfig {
    /// GA parameters.
    pub ga: GaParams,
    /// Search space.
    pub space: SearchSpace,
    /// Seed of the GA's random stream.
    pub seed: u64,
    /// Detection threshold on the fitness.
    pub threshold: f64,
    /// The fitness's sample pattern.
    pub pattern: SamplePattern,
    /// Whether each frame adds a blob-triangulated pose to the population
    /// (see [`crate::seeding`]); off, the search is the paper's RM-GA alone.
    pub seeding: bool,
    /// Dilation radii of the coarse-to-fine acquisition, coarsest first;
    /// empty for Eq. (1) alone, as the paper.
    pub coarse_scales_px: Vec<u32>,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            ga: GaParams::default(),
            space: SearchSpace::default(),
            seed: 0,
            threshold: DETECTION_THRESHOLD,
            pattern: SamplePattern::default(),
            seeding: true,
            coarse_scales_px: COARSE_SCALES_PX.to_vec(),
        }
    }
}

/// A dual-eye pose estimator: vision, fitness and a solver (RM-GA by default)
/// whose state is carried from frame to frame.
pub struct PoseEstimator<S: Solver = RmGa> {
    vision: Vision,
    frame: ScaledFrame,
    core: Core<S>,
}

/// Everything but the images: what runs on a prepared frame.
struct Core<S> {
    rig: StereoRig,
    marker: MarkerModel,
    model: FitnessModel,
    solver: S,
    threshold: f64,
    seeder: Option<Seeder>,
    /// Dilation radii of the coarse-to-fine acquisition, coarsest first.
    scales: Vec<u32>,
    /// Index into `scales`; `scales.len()` is Eq. (1) itself.
    level: usize,
}

impl PoseEstimator<RmGa> {
    /// The RM-GA estimator for a rig and marker.
    pub fn new(rig: StereoRig, marker: MarkerModel, config: EstimatorConfig) -> Result<Self> {
        let solver = RmGa::new(config.ga, config.space, config.seed)?;
        let mut estimator =
            Self::with_solver(rig, marker, config.pattern, solver, config.threshold)?;
        estimator.set_seeding(config.seeding);
        estimator.set_coarse_scales(&config.coarse_scales_px);
        Ok(estimator)
    }
}

impl<S: Solver> PoseEstimator<S> {
    /// An estimator around any solver.
    pub fn with_solver(
        rig: StereoRig,
        marker: MarkerModel,
        pattern: SamplePattern,
        solver: S,
        threshold: f64,
    ) -> Result<Self> {
        if !(threshold.is_finite() && (-1.0..=1.0).contains(&threshold)) {
            return Err(Error::parameter(
                "--threshold",
                format!("must be in [-1, 1], got {threshold}"),
            ));
        }
        Ok(PoseEstimator {
            vision: Vision::new(&rig, &marker),
            frame: ScaledFrame::new(StereoFrame::for_rig(&rig), &[]),
            core: Core {
                model: FitnessModel::new(&rig, &marker, pattern),
                rig,
                marker,
                solver,
                threshold,
                seeder: None,
                scales: Vec::new(),
                level: 0,
            },
        })
    }

    /// Turns seeding from colour blobs on or off.
    pub fn set_seeding(&mut self, on: bool) {
        let core = &mut self.core;
        core.seeder = on.then(|| Seeder::new(&core.rig, &core.marker));
    }

    /// Sets the dilation radii of the coarse-to-fine acquisition, coarsest
    /// first (empty: search with Eq. (1) alone, as the paper); the search
    /// starts again at the coarsest scale.
    pub fn set_coarse_scales(&mut self, radii_px: &[u32]) {
        self.core.scales = radii_px.iter().copied().filter(|&r| r > 0).collect();
        self.core.level = 0;
        let fine = std::mem::replace(
            &mut self.frame,
            ScaledFrame::new(StereoFrame::for_rig(&self.core.rig), &[]),
        );
        self.frame = ScaledFrame::new(fine.fine().clone(), &self.core.scales);
    }

    /// The solver, for inspecting its state (RM-GA's population).
    pub fn solver(&self) -> &S {
        &self.core.solver
    }

    /// The fitness model.
    pub fn model(&self) -> &FitnessModel {
        &self.core.model
    }

    /// The last frame's hue-class maps.
    pub fn frame(&self) -> &StereoFrame {
        self.frame.fine()
    }

    /// One video frame: preprocess the pair, re-evaluate the kept population on
    /// it and evolve it for `budget`.
    pub fn track(&mut self, left: &RgbImage, right: &RgbImage, budget: Budget) -> Result<Estimate> {
        self.estimate_still(left, right, budget, None)
    }

    /// A still pair, treated as a static video: evolve for `budget` in all,
    /// stopping early once the best fitness has not improved for `patience`
    /// generations (when given). [`PoseEstimator::track`] is this without
    /// patience: a frame of video is a still pair with its own budget.
    pub fn estimate_still(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        budget: Budget,
        patience: Option<u64>,
    ) -> Result<Estimate> {
        let start = Instant::now();
        self.vision.prepare_scaled(left, right, &mut self.frame)?;
        Ok(self.core.run(&self.frame, budget, patience, start))
    }

    /// One frame already prepared by [`Vision::prepare`] (an experiment
    /// replaying the same frames many times prepares them, and their
    /// dilations, once); `elapsed` then leaves the preprocessing out.
    pub fn track_prepared(&mut self, frame: &ScaledFrame, budget: Budget) -> Estimate {
        self.core.run(frame, budget, None, Instant::now())
    }
}

impl<S: Solver> Core<S> {
    /// The scale the search is at: a dilation radius, 0 for Eq. (1) itself.
    fn dilation(&self) -> u32 {
        self.scales.get(self.level).copied().unwrap_or(0)
    }

    fn run(
        &mut self,
        frame: &ScaledFrame,
        budget: Budget,
        patience: Option<u64>,
        start: Instant,
    ) -> Estimate {
        let (g0, e0) = (self.solver.iterations(), self.solver.evaluations());
        let fine = self.scales.len();
        let maps = frame.at(self.dilation());
        self.solver
            .rescore(&FrameFitness::dilated(&self.model, &maps, self.dilation()));
        if self.level == fine && fine > 0 && self.solver.best().fitness < self.threshold {
            // The marker is lost: search again from the coarsest scale.
            self.level = 0;
            let maps = frame.at(self.dilation());
            self.solver
                .rescore(&FrameFitness::dilated(&self.model, &maps, self.dilation()));
        }
        if let Some(pose) = self
            .seeder
            .as_mut()
            .and_then(|s| s.hypothesis(frame.fine()))
        {
            self.solver.seed(&PoseParams::from_pose(&pose));
        }
        let (mut best, mut since_improvement, mut done) = (self.solver.best().fitness, 0u64, 0u64);
        let mut maps = frame.at(self.dilation());
        loop {
            let more = match budget {
                Budget::Generations(n) => done < n,
                Budget::WallClock(d) => done == 0 || start.elapsed() < d,
            };
            if !more || patience.is_some_and(|p| since_improvement >= p) {
                break;
            }
            self.solver
                .step(&FrameFitness::dilated(&self.model, &maps, self.dilation()));
            done += 1;
            let f = self.solver.best().fitness;
            if self.level < fine && f >= PROMOTION_FITNESS {
                // Good enough at this scale: continue at the next finer one.
                self.level += 1;
                maps = frame.at(self.dilation());
                self.solver
                    .rescore(&FrameFitness::dilated(&self.model, &maps, self.dilation()));
                (best, since_improvement) = (self.solver.best().fitness, 0);
            } else if f > best {
                (best, since_improvement) = (f, 0);
            } else {
                since_improvement += 1;
            }
        }
        // The reported fitness is always Eq. (1) itself: at a coarse scale it
        // costs one more evaluation.
        let (fitness, extra) = if self.level == fine {
            (self.solver.best().fitness, 0)
        } else {
            (
                self.model
                    .evaluate(frame.fine(), &self.solver.best().params),
                1,
            )
        };
        let mut estimate = self.estimate(fitness, start, g0, e0);
        estimate.evaluations += extra;
        estimate
    }

    fn estimate(&self, fitness: f64, start: Instant, g0: u64, e0: u64) -> Estimate {
        let best = self.solver.best();
        let pose = best.params.to_pose().unwrap_or_else(|| {
            PoseParams {
                epsilon: [0.0; 3],
                ..best.params
            }
            .to_pose()
            .expect("ε = 0 is valid")
        });
        let balls = self
            .marker
            .balls()
            .iter()
            .zip(
                self.marker
                    .centres_in(&(self.rig.left_from_vehicle() * pose)),
            )
            .map(|(b, c)| (b.name.clone(), c))
            .collect();
        Estimate {
            detected: fitness >= self.threshold,
            fitness,
            pose,
            balls,
            generations: self.solver.iterations() - g0,
            evaluations: self.solver.evaluations() - e0,
            elapsed: start.elapsed(),
        }
    }
}
