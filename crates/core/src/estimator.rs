//! The per-frame loop of dual-eye pose estimation (Fig. 6b): each stereo frame
//! is preprocessed into hue-class maps, the kept population is re-evaluated on
//! it, evolved for the frame's budget, and the best gene is the frame's pose
//! (the best that every ball's image shows, where the best does not and the
//! population holds one, unless [`EstimatorConfig::every_ball_shown`] is
//! off), optionally refined afterwards.
//!
//! The estimator is generic over the [`Solver`] (RM-GA by default); how the
//! search acquires the marker is [`crate::acquisition`]'s, how it is run for
//! a budget [`crate::optim::Executor`]'s, and what happens after it
//! [`crate::refine`]'s. This module only puts them in order.

use std::time::{Duration, Instant};

use image::RgbImage;

use crate::acquisition::{AcquisitionConfig, CoarseToFine, PreparedFrame, Seeder};
use crate::camera::{Side, StereoRig};
use crate::error::{ConfigError, Result};
use crate::fitness::{FitnessModel, FrameFitness, SamplePattern};
use crate::ga::RmGa;
use crate::geometry::{LeftOptical, MarkerPose, Point, PoseParams};
use crate::marker::MarkerModel;
use crate::optim::{Budget, Candidate, Executor, Observer, Solver, Spend, Stop, Termination};
use crate::refine::{
    BallVisibility, FrameEvidence, PoseUncertainty, RefineMethod, Refinement, RefinementPolicy,
    Refiner,
};
use crate::vision::{ColourModel, PixelWindow, StereoFrame, Vision};

/// The paper's detection threshold: below it the pose is not used (section 6.1.4).
pub const DETECTION_THRESHOLD: f64 = 0.2;
/// The paper's "good" fitness, the convergence criterion of section 5.3.
pub const GOOD_FITNESS: f64 = 0.6;

/// The paper's control period, 33 ms (30 fps).
pub const CONTROL_PERIOD: Duration = Duration::from_millis(33);

/// The outcome of one frame.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// Whether the fitness reached the detection threshold.
    pub detected: bool,
    /// The fitness, Eq. (1), of the reported pose on this frame.
    pub fitness: f64,
    /// The reported pose of Σ_M in Σ_H: the best gene (see the module's
    /// docs), or its refinement.
    pub pose: MarkerPose,
    /// Each ball's centre at that pose in the left camera's optical frame.
    pub balls: Vec<(String, Point<LeftOptical>)>,
    /// The solver's iterations on this frame (RM-GA: generations).
    pub generations: u64,
    /// Fitness evaluations on this frame.
    pub evaluations: u64,
    /// Time spent on this frame from the decoded images to the pose.
    pub elapsed: Duration,
    /// What ended the search on this frame.
    pub stop: Stop,
    /// What the refinement stage did.
    pub refinement: Refinement,
    /// The reported pose's uncertainty, when a refiner measured it (a
    /// refined pose that was kept).
    pub uncertainty: Option<PoseUncertainty>,
    /// How much of each ball the refiner saw, in the marker's ball order;
    /// empty when no refined pose was kept.
    pub visibility: Vec<BallVisibility>,
    /// Whether the frame was searched again on its faint maps
    /// ([`EstimatorConfig::faint_retry`]); the fitness is then theirs.
    pub faint: bool,
}

/// Settings of the estimator, whatever its solver.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// Detection threshold on the fitness.
    pub threshold: f64,
    /// The fitness's sample pattern.
    pub pattern: SamplePattern,
    /// How pixels are told to show a ball's colour.
    pub colour: ColourModel,
    /// How the marker is acquired and re-acquired.
    pub acquisition: AcquisitionConfig,
    /// When a refined pose is kept.
    pub refinement: RefinementPolicy,
    /// The refiner [`PoseEstimator::new`] installs after the search.
    pub refine: RefineMethod,
    /// Whether a frame that follows a detection is classified only inside a
    /// window round the marker's image at the detected pose
    /// ([`PixelWindow`]; [`WINDOW_MARGIN_RADII`] ball radii and
    /// [`WINDOW_MARGIN_PX`] beside it): a few times less work per frame of
    /// video, for a search that stays near the last pose until a frame
    /// without a detection, which the next frame then searches whole. Every
    /// [`WINDOW_REFRESH_FRAMES`]th frame is classified whole all the same,
    /// so that a wrong detection cannot hold the window away from the marker.
    pub tracking_window: bool,
    /// Whether a best gene with a ball that falls on an image but that no
    /// image shows ([`FitnessModel::unseen_balls`]: a ball on nothing, a
    /// pose fitted to clutter) is passed over for the best gene that shows
    /// every ball, when the population holds one. Off, the reported gene is
    /// always the best by Eq. (1), as in the paper (its section 5 curves).
    pub every_ball_shown: bool,
    /// Whether a veiled frame in which the search found no marker is
    /// searched again, for the same budget, on maps that read fainter
    /// colours ([`crate::vision::BackgroundClassifier::faint`]; relative colours only).
    /// Through turbid water a ball's corrected saturation falls below what
    /// a panel's stains show in clear water: a floor low enough for the
    /// balls everywhere finds stains in clear water, so the fainter maps
    /// are read only where the usual ones found nothing, with a floor
    /// scaled by the frame's contrast. A lost frame then costs up to twice
    /// its budget: the docking loop, whose period is its budget, leaves it
    /// off.
    pub faint_retry: bool,
}

/// How many frames in a row a [`EstimatorConfig::tracking_window`] may
/// classify before one is classified whole (the seeder then sees every
/// blob): four times a second at 30 fps.
pub const WINDOW_REFRESH_FRAMES: u32 = 8;

/// The margin of a [`EstimatorConfig::tracking_window`] beyond the balls'
/// images, in ball image radii: the fitness's outer samples (1.5 radii
/// out) of poses half a radius from the last, the motion of a frame.
pub const WINDOW_MARGIN_RADII: f64 = 2.0;
/// The margin's part in pixels, for a marker far away.
pub const WINDOW_MARGIN_PX: f64 = 12.0;

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            threshold: DETECTION_THRESHOLD,
            pattern: SamplePattern::default(),
            colour: ColourModel::default(),
            acquisition: AcquisitionConfig::default(),
            refinement: RefinementPolicy::default(),
            refine: RefineMethod::default(),
            tracking_window: false,
            every_ball_shown: true,
            faint_retry: true,
        }
    }
}

impl EstimatorConfig {
    /// Checks every setting, naming the field at fault.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        if !(self.threshold.is_finite() && (-1.0..=1.0).contains(&self.threshold)) {
            return Err(ConfigError::new(
                "threshold",
                format!("must be in [-1, 1], got {}", self.threshold),
            ));
        }
        self.acquisition.validate()?;
        self.refinement.validate()
    }
}

/// A dual-eye pose estimator: vision, fitness, acquisition and a solver
/// (RM-GA by default) whose state is carried from frame to frame, and an
/// optional refinement stage.
///
/// ```
/// use seadock_core::camera::StereoRig;
/// use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
/// use seadock_core::ga::{GaParams, RmGa};
/// use seadock_core::marker::MarkerModel;
/// use seadock_core::optim::{Budget, SearchSpace};
///
/// let solver = RmGa::new(GaParams::default(), SearchSpace::default(), 0)?;
/// let (rig, marker) = (StereoRig::paper(), MarkerModel::default());
/// let mut estimator = PoseEstimator::new(rig, marker, EstimatorConfig::default(), solver)?;
/// // Two blank images: nothing to find, on the usual maps nor on the
/// // faint ones that a frame without contrast is searched again on.
/// let blank = image::RgbImage::new(640, 480);
/// let estimate = estimator.track(&blank, &blank, Budget::Iterations(20))?;
/// assert!(!estimate.detected && estimate.faint);
/// assert_eq!(estimate.generations, 2 * 20);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct PoseEstimator<S: Solver = RmGa> {
    vision: Vision,
    frame: PreparedFrame,
    core: Core<S>,
    tracking_window: bool,
    faint_retry: bool,
    /// Where to classify the next frame (left, right), after a detection.
    windows: Option<[PixelWindow; 2]>,
    /// Frames classified in a window since the last whole one.
    windowed: u32,
}

/// Everything but the images: what runs on a prepared frame.
struct Core<S> {
    rig: StereoRig,
    marker: MarkerModel,
    model: FitnessModel,
    solver: S,
    threshold: f64,
    every_ball_shown: bool,
    seeder: Option<Seeder>,
    schedule: CoarseToFine,
    refiner: Option<Box<dyn Refiner>>,
    policy: RefinementPolicy,
    observer: Option<Box<dyn Observer<S> + Send>>,
    /// What the work after the search (the fine-scale Eq. (1), the
    /// refinement) has recently taken: a wall-clock budget keeps it back so
    /// that the estimate, not only the search, is out by the deadline.
    finish_reserve: Duration,
}

impl<S: Solver> PoseEstimator<S> {
    /// An estimator for a rig and marker around `solver`.
    pub fn new(
        rig: StereoRig,
        marker: MarkerModel,
        config: EstimatorConfig,
        solver: S,
    ) -> std::result::Result<Self, ConfigError> {
        config.validate()?;
        let acquisition = &config.acquisition;
        let scales = &acquisition.coarse_scales_px;
        let refiner = config.refine.build(&rig, &marker);
        Ok(PoseEstimator {
            vision: Vision::with_colour(&rig, &marker, config.colour),
            frame: PreparedFrame::new(StereoFrame::for_rig(&rig), scales),
            core: Core {
                model: FitnessModel::new(&rig, &marker, config.pattern),
                seeder: acquisition.seeding.then(|| Seeder::new(&rig, &marker)),
                schedule: CoarseToFine::from_config(acquisition),
                rig,
                marker,
                solver,
                threshold: config.threshold,
                every_ball_shown: config.every_ball_shown,
                refiner,
                policy: config.refinement,
                observer: None,
                finish_reserve: Duration::ZERO,
            },
            tracking_window: config.tracking_window,
            faint_retry: config.faint_retry,
            windows: None,
            windowed: 0,
        })
    }

    /// Sets the refinement stage after the search, replacing the one of
    /// [`EstimatorConfig::refine`].
    pub fn set_refiner(&mut self, refiner: Box<dyn Refiner>) {
        self.core.refiner = Some(refiner);
    }

    /// Shows every iteration of the solver to `observer`.
    pub fn set_observer(&mut self, observer: Box<dyn Observer<S> + Send>) {
        self.core.observer = Some(observer);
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

    /// A raw stereo pair prepared for this estimator's rig, marker and scales,
    /// to be searched any number of times ([`PoseEstimator::track_prepared`]).
    pub fn prepare(&self, left: &RgbImage, right: &RgbImage) -> Result<PreparedFrame> {
        let mut frame = PreparedFrame::new(
            StereoFrame::for_rig(&self.core.rig),
            self.core.schedule.scales_px(),
        );
        self.vision.prepare_scaled(left, right, frame.refill())?;
        Ok(frame)
    }

    /// One video frame: preprocess the pair, re-evaluate the kept population on
    /// it and evolve it for `budget`.
    pub fn track(&mut self, left: &RgbImage, right: &RgbImage, budget: Budget) -> Result<Estimate> {
        self.estimate_still(left, right, budget, Termination::default())
    }

    /// A still pair, treated as a static video: evolve for `budget` in all,
    /// or until `termination` ends the search on Eq. (1) (its patience also
    /// applies at the coarse scales). [`PoseEstimator::track`] is this
    /// without a termination: a frame of video is a still pair with its own
    /// budget.
    pub fn estimate_still(
        &mut self,
        left: &RgbImage,
        right: &RgbImage,
        budget: Budget,
        termination: Termination,
    ) -> Result<Estimate> {
        let start = Instant::now();
        let windows = self.windows.take();
        let within = match &windows {
            Some([l, r]) if self.windowed < WINDOW_REFRESH_FRAMES => {
                self.windowed += 1;
                [Some(l), Some(r)]
            }
            _ => {
                self.windowed = 0;
                [None, None]
            }
        };
        self.vision
            .prepare_scaled_within(left, right, self.frame.refill(), within)?;
        let mut estimate =
            self.core
                .run(&self.frame, Some([left, right]), budget, termination, start);
        if !estimate.detected && self.faint_retry && self.vision.faint_applies(left, right) {
            // A veiled frame in which the usual maps show no marker: searched
            // again, on the faint maps, for a budget of its own (a wall-clock
            // one counted from now).
            self.vision
                .prepare_faint(left, right, self.frame.refill())?;
            let first = estimate;
            estimate = self.core.run(
                &self.frame,
                Some([left, right]),
                budget,
                termination,
                Instant::now(),
            );
            estimate.generations += first.generations;
            estimate.evaluations += first.evaluations;
            estimate.elapsed = start.elapsed();
            estimate.faint = true;
        }
        if self.tracking_window && estimate.detected {
            self.windows = self.core.windows_at(&estimate.pose);
        }
        Ok(estimate)
    }

    /// The tracking windows round the last frame's detection (left, right),
    /// with a [`EstimatorConfig::tracking_window`]: where the next frame is
    /// classified, unless it is one of the whole ones.
    pub fn tracking_windows(&self) -> Option<&[PixelWindow; 2]> {
        self.windows.as_ref()
    }

    /// One frame already prepared (by [`PoseEstimator::prepare`], or by an
    /// experiment replaying the same frames many times); `elapsed` then
    /// leaves the preprocessing out.
    pub fn track_prepared(&mut self, frame: &PreparedFrame, budget: Budget) -> Estimate {
        self.estimate_prepared(frame, budget, Termination::default())
    }

    /// [`PoseEstimator::estimate_still`] on a prepared frame.
    pub fn estimate_prepared(
        &mut self,
        frame: &PreparedFrame,
        budget: Budget,
        termination: Termination,
    ) -> Estimate {
        self.core
            .run(frame, None, budget, termination, Instant::now())
    }
}

impl<S: Solver> Core<S> {
    /// Both cameras' tracking windows round the marker at `pose`; `None`
    /// when a ball is behind a camera or a camera's window would hold no
    /// pixel.
    fn windows_at(&self, pose: &MarkerPose) -> Option<[PixelWindow; 2]> {
        let radius = self
            .marker
            .balls()
            .iter()
            .map(|b| b.radius_mm())
            .fold(0.0, f64::max);
        let window = |side: Side| {
            let centres = self
                .marker
                .centres_in(&(self.rig.camera_from_vehicle(side) * *pose));
            PixelWindow::around(
                self.rig.camera(side),
                &centres,
                radius,
                WINDOW_MARGIN_RADII,
                WINDOW_MARGIN_PX,
            )
        };
        Some([window(Side::Left)?, window(Side::Right)?])
    }

    /// A wall-clock budget less the time the finish after the search is
    /// expected to take (never below a tenth of the budget, so the search
    /// always has some); other budgets as they are.
    fn kept_back(&self, budget: Budget) -> Budget {
        match budget {
            Budget::WallClock(d) => {
                Budget::WallClock(d.saturating_sub(self.finish_reserve).max(d / 10))
            }
            other => other,
        }
    }

    /// Re-scores the solver on the frame at the schedule's current scale.
    fn rescore(&mut self, frame: &PreparedFrame) {
        let d = self.schedule.dilation_px();
        let maps = frame.scales().at(d);
        self.solver
            .rescore(&FrameFitness::dilated(&self.model, &maps, d));
    }

    fn run(
        &mut self,
        frame: &PreparedFrame,
        images: Option<[&RgbImage; 2]>,
        budget: Budget,
        termination: Termination,
        start: Instant,
    ) -> Estimate {
        let spend = Spend::start(self.kept_back(budget), &self.solver, start);
        self.schedule.skip_flooded(frame);
        self.rescore(frame);
        if self.schedule.is_fine()
            && self.solver.best().fitness < self.threshold
            && self.schedule.lost()
        {
            // The marker is lost: search again from the coarsest scale that
            // does not flood (unless all do: the search is on Eq. (1) already).
            self.schedule.skip_flooded(frame);
            if !self.schedule.is_fine() {
                self.rescore(frame);
            }
        }
        let mut seeded = None;
        if let Some(seeder) = self.seeder.as_mut() {
            // The completions of two balls are for acquiring the marker: a
            // population that holds it needs none.
            let acquiring = self.solver.best().fitness < self.threshold;
            let hypotheses = frame.hypotheses(seeder, &self.model, acquiring);
            for pose in hypotheses {
                self.solver.seed(&PoseParams::from_pose(pose));
            }
            if let Some(first) = hypotheses.first() {
                let phi = PoseParams::from_pose(first);
                seeded = Some((self.model.evaluate(frame.fine(), &phi), phi));
            }
        }
        let mut no_observer = ();
        let stop = loop {
            let d = self.schedule.dilation_px();
            let maps = frame.scales().at(d);
            let target = match self.schedule.promotion_target() {
                Some(promotion) => Some(promotion),
                None => termination.target_fitness,
            };
            let stop = Executor::new(&mut self.solver, &spend)
                .termination(Termination {
                    target_fitness: target,
                    patience: termination.patience,
                })
                .run(
                    &FrameFitness::dilated(&self.model, &maps, d),
                    match self.observer.as_deref_mut() {
                        Some(observer) => observer,
                        None => &mut no_observer,
                    },
                );
            if stop == Stop::Target && self.schedule.promote() {
                // Good enough at this scale: continue at the next finer one
                // that does not flood.
                self.schedule.skip_flooded(frame);
                self.rescore(frame);
                continue;
            }
            break stop;
        };
        let searched = Instant::now();
        let fine = frame.fine();
        // The reported fitness is always Eq. (1) itself: at a coarse scale it
        // costs one more evaluation.
        let eq1 = |c: &Candidate| {
            if self.schedule.is_fine() {
                (c.fitness, 0)
            } else {
                (self.model.evaluate(fine, &c.params), 1)
            }
        };
        let best = self.solver.best();
        let (mut fitness, mut extra) = eq1(&best);
        extra += seeded.is_some() as u64;
        let mut params = best.params;
        // The search never reports worse than its best seed: on the coarse
        // scales a float or growth of a ball's colour can outscore the marker
        // and draw the population off it before the budget ends.
        if let Some((f, phi)) = seeded
            && f > fitness
        {
            (fitness, params) = (f, phi);
            self.solver.seed(&phi);
        }
        // A pose that places a ball on nothing is no marker's pose (a float
        // and a growth of two balls' colours score as two balls): the best
        // gene that every ball's image shows is reported instead, if the
        // population holds one.
        if self.every_ball_shown
            && fitness >= self.threshold
            && self.model.unseen_balls(fine, &params) != 0
            && let Some(shown) = self
                .solver
                .best_where(|phi| self.model.unseen_balls(fine, phi) == 0)
        {
            let (f, e) = eq1(&shown);
            (fitness, params, extra) = (f, shown.params, extra + e);
        }
        let mut pose = params.to_pose().unwrap_or_else(|| {
            PoseParams {
                epsilon: [0.0; 3],
                ..params
            }
            .to_pose()
            .expect("ε = 0 is valid")
        });
        let mut refinement = Refinement::NotRun;
        let (mut uncertainty, mut visibility) = (None, Vec::new());
        if let Some(refiner) = self.refiner.as_mut()
            && fitness >= self.threshold
        {
            let evidence = FrameEvidence {
                images,
                classes: fine,
            };
            refinement = match refiner.refine(&evidence, &pose) {
                None => Refinement::Declined,
                Some(refined) => {
                    let phi = PoseParams::from_pose(&refined.pose);
                    let f = self.model.evaluate(fine, &phi);
                    extra += 1;
                    if self.policy.keeps(fitness, f) && f >= self.threshold {
                        (pose, fitness) = (refined.pose, f);
                        (uncertainty, visibility) = (refined.uncertainty, refined.visibility);
                        // The refined pose joins the population for the next frame.
                        self.solver.seed(&phi);
                        Refinement::Accepted
                    } else {
                        Refinement::Rejected
                    }
                }
            };
        }
        let balls = self
            .marker
            .named_centres_in(&(self.rig.left_from_vehicle() * pose));
        // A decaying maximum: one slow finish (a lost time slice) widens the
        // reserve at once and is forgotten over a few dozen frames.
        self.finish_reserve = searched.elapsed().max(self.finish_reserve.mul_f64(0.95));
        Estimate {
            detected: fitness >= self.threshold,
            fitness,
            pose,
            balls,
            generations: spend.iterations(&self.solver),
            evaluations: spend.evaluations(&self.solver) + extra,
            elapsed: start.elapsed(),
            stop,
            refinement,
            uncertainty,
            visibility,
            faint: false,
        }
    }
}
