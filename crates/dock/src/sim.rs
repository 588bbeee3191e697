//! The closed loop at the paper's 33 ms control period: the stereo pair is
//! rendered from the true relative pose → the estimator (its population kept
//! from frame to frame, a deterministic generation budget per frame) → the
//! pose, its health and the strategy → the controller → the thrusters → the
//! dynamics, integrated at a smaller step → the next frame. The estimate of
//! frame k acts in period k + 1 (one frame of latency, as on the real
//! system); a pose with fitness below 0.2 is not used (thrusters neutral).
//!
//! The world W: x north, y east, z down from the surface; the station's
//! marker at [`MARKER_DEPTH_MM`] with Σ_M's x_M pointing north (the face
//! looks south, toward the approaching vehicle).

use std::time::{Duration, Instant};

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use seadock_core::camera::StereoRig;
use seadock_core::error::ConfigError;
use seadock_core::estimator::{DETECTION_THRESHOLD, EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::geometry::MarkerPose;
use seadock_core::health::{CameraFaults, CameraWatch, HealthConfig, HealthMonitor};
use seadock_core::marker::MarkerModel;
use seadock_core::optim::{Budget, SearchSpace};
use seadock_sim::{FrameScene, RenderOptions, Renderer, SceneConfig, WaterConfig};

use crate::controller::{Controller, Gains, SetPoint, yaw_deg};
use crate::environment::{Current, Sea, Waves};
use crate::error::Result;
use crate::station::{Contact, DockGeometry};
use crate::strategy::{Action, Failure, Stage, Strategy, StrategyConfig};
use crate::telemetry::{GeneRow, TelemetryRow, TelemetrySink};
use crate::thruster::{NEUTRAL_V, ThrusterConfig, Thrusters, Voltages};
use crate::vehicle::{Vehicle, VehicleParams, VehicleState};

/// Depth of the marker's centre below the surface, mm: the paper measured
/// its light at 1 m (section 6.1.2) in 2.1 m of water.
pub const MARKER_DEPTH_MM: f64 = 1000.0;

/// Where the run starts, relative to the station: the vehicle this far
/// south of the marker (along −x_M) and to its side, heading away from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartPose {
    /// Distance from the marker along −x_M, mm.
    pub distance_mm: f64,
    /// Offset along y_M (east), mm.
    pub lateral_mm: f64,
    /// Offset along z (down), mm.
    pub depth_mm: f64,
    /// Heading from north, degrees (the marker is out of view beyond ±30°).
    pub heading_deg: f64,
}

impl Default for StartPose {
    /// 1.6 m out, 0.3 m to the west, heading 45° east of the station: the
    /// marker is out of both cameras' view.
    fn default() -> Self {
        StartPose {
            distance_mm: 1600.0,
            lateral_mm: -300.0,
            depth_mm: 100.0,
            heading_deg: 45.0,
        }
    }
}

/// The sea, the water and the start.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// Where the vehicle starts.
    pub start: StartPose,
    /// Waves and current.
    pub sea: Sea,
    /// The water the cameras look through.
    pub water: WaterConfig,
    /// Where the pilot of the approach aims, off the docking line: y, z (mm)
    /// and yaw (degrees) of the marker in Σ_H that the pilot believes centred.
    pub pilot_bias: [f64; 3],
}

impl Scenario {
    /// The paper's sea (section 6.1.2): 10 FTU, waves, a slow current.
    pub fn sea() -> Self {
        Scenario {
            start: StartPose::default(),
            sea: Sea {
                waves: Waves::default(),
                current: Current {
                    speed_mm_s: 40.0,
                    direction_deg: 100.0,
                },
            },
            water: WaterConfig::Turbid {
                ftu: 10.0,
                base: seadock_sim::water::jerlov::JerlovType::C1,
            },
            pilot_bias: [60.0, -40.0, 5.0],
        }
    }
}

/// How the pose is measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum SensorKind {
    /// Rendered stereo pairs and RM-GA: the system under test.
    Rendered,
    /// The true pose with Gaussian noise (σ in mm and degrees) wherever all
    /// balls are in both cameras' view: for tuning the controller, not for
    /// judging the system.
    Oracle {
        /// σ of x, y, z, mm.
        sigma_mm: f64,
        /// σ of the yaw, degrees.
        sigma_deg: f64,
    },
}

/// The estimator's settings in the loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorSettings {
    /// The rig's image size is 640×480 divided by this (1: the paper's).
    pub image_scale: u32,
    /// RM-GA generations per frame: the deterministic budget.
    pub generations: u64,
    /// RM-GA's population, selection and mutation.
    #[serde(skip)]
    pub ga: GaParams,
    /// Sensor noise of the rendered images, 8-bit DN.
    pub noise_sigma_dn: f32,
    /// Whether a frame after a detection is classified only round the
    /// marker's last image ([`EstimatorConfig::tracking_window`]).
    pub tracking_window: bool,
}

impl EstimatorSettings {
    /// The estimator's configuration for a docking loop, the simulated one
    /// and the vehicle's: the defaults, with the tracking window as set and
    /// no search again on a frame's faint maps
    /// ([`EstimatorConfig::faint_retry`]): a period's budget is all a frame
    /// may take.
    pub fn estimator_config(&self) -> EstimatorConfig {
        EstimatorConfig {
            tracking_window: self.tracking_window,
            faint_retry: false,
            ..EstimatorConfig::default()
        }
    }
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        EstimatorSettings {
            image_scale: 2,
            generations: 12,
            ga: GaParams::default(),
            noise_sigma_dn: 2.0,
            tracking_window: true,
        }
    }
}

/// Everything a docking run needs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DockConfig {
    /// Seeds the GA, the sensor noise and nothing else.
    pub seed: u64,
    /// The sea, the water, the start.
    pub scenario: Scenario,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The thrusters.
    pub thrusters: ThrusterConfig,
    /// The controller's gains.
    pub gains: Gains,
    /// The strategy.
    pub strategy: StrategyConfig,
    /// When the pose is healthy, degraded or stale.
    #[serde(skip)]
    pub health: HealthConfig,
    /// Station and rod.
    pub geometry: DockGeometry,
    /// The estimator in the loop.
    pub estimator: EstimatorSettings,
    /// How the pose is measured.
    pub sensor: SensorKind,
    /// Whether the marker is in the scene (false: a test that the vehicle
    /// never acts on a marker it cannot see).
    pub show_marker: bool,
    /// Whether the scripted pilot flies the approach (false: the vehicle
    /// waits with its thrusters neutral until the marker is detected).
    pub pilot: bool,
    /// The control period, s (33 ms).
    pub period_s: f64,
    /// Substeps of the dynamics per period.
    pub substeps: u32,
    /// Simulated seconds before the run fails as a timeout.
    pub timeout_s: f64,
}

impl Default for DockConfig {
    /// The sea scenario with the rendered sensor.
    fn default() -> Self {
        DockConfig {
            seed: 1,
            scenario: Scenario::sea(),
            vehicle: VehicleParams::bluerov2(),
            thrusters: ThrusterConfig::default(),
            gains: Gains::default(),
            strategy: StrategyConfig::default(),
            health: HealthConfig::default(),
            geometry: DockGeometry::default(),
            estimator: EstimatorSettings::default(),
            sensor: SensorKind::Rendered,
            show_marker: true,
            pilot: true,
            period_s: seadock_core::estimator::CONTROL_PERIOD.as_secs_f64(),
            substeps: 33,
            // The paper's docking took 55 s, 25 s of it the manual approach.
            timeout_s: 60.0,
        }
    }
}

impl DockConfig {
    /// Checks the settings, naming the field at fault.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(name, format!("must be positive, got {v}")))
            }
        };
        positive("timeout_s", self.timeout_s)?;
        positive("period_s", self.period_s)?;
        if !(1..=8).contains(&self.estimator.image_scale) {
            return Err(ConfigError::new(
                "image_scale",
                format!("must be 1..=8, got {}", self.estimator.image_scale),
            ));
        }
        if self.estimator.generations == 0 {
            return Err(ConfigError::new("generations", "must be at least 1"));
        }
        if self.substeps == 0 {
            return Err(ConfigError::new("substeps", "must be at least 1"));
        }
        let w = &self.scenario.sea.waves;
        if !(w.height_mm.is_finite() && w.height_mm >= 0.0 && w.height_mm < 1000.0) {
            return Err(ConfigError::new(
                "waves.height_mm",
                format!("must be 0 to 1000, got {}", w.height_mm),
            ));
        }
        positive("waves.period_s", w.period_s)?;
        let c = &self.scenario.sea.current;
        if !(c.speed_mm_s.is_finite() && (0.0..=1000.0).contains(&c.speed_mm_s)) {
            return Err(ConfigError::new(
                "current.speed_mm_s",
                format!("must be 0 to 1000, got {}", c.speed_mm_s),
            ));
        }
        self.estimator.ga.validate()
    }

    /// The paper's rig with its images divided by `image_scale`.
    pub fn rig(&self) -> StereoRig {
        StereoRig::paper_scaled(self.estimator.image_scale)
    }
}

/// What the pose sensor saw in one frame.
#[derive(Debug, Clone)]
pub struct Observation {
    /// Eq. (1) at the pose.
    pub fitness: f64,
    /// The estimated pose of Σ_M in Σ_H.
    pub pose: MarkerPose,
    /// Generations run.
    pub generations: u64,
    /// Evaluations made.
    pub evaluations: u64,
    /// The population after the frame, best first.
    pub genes: Vec<GeneRow>,
    /// The cameras' faults in the frame: with one, the pose is not used.
    pub camera_faults: CameraFaults,
}

/// The vehicle's situation in a frame, for the renderer's light.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// The world's down in Σ_H.
    pub down: [f32; 3],
    /// Depth of Σ_H's origin, mm.
    pub depth_mm: f32,
}

/// Measures the marker's pose in a frame.
pub trait PoseSensor {
    /// The observation of frame `period` with the marker truly at `truth`.
    fn observe(&mut self, period: u64, truth: &MarkerPose, view: &View) -> Result<Observation>;
}

/// The renderer and RM-GA: the pose as the system would measure it.
pub struct RenderedSensor {
    renderer: Renderer,
    scene: SceneConfig,
    options: RenderOptions,
    estimator: PoseEstimator,
    cameras: CameraWatch,
    generations: u64,
    seed: u64,
    /// Wall time spent rendering and estimating, by the marker's range.
    pub costs: CostByRange,
}

/// Wall time of the sensor's two parts, split by the marker's true range
/// (the norm of Σ_M's origin in Σ_H): near the station the balls fill more
/// of the view, so a period costs more there than at the start of an
/// approach; the split says where a run's time went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CostByRange {
    /// Each band of [`CostByRange::BANDS_MM`]: its periods and wall times.
    pub bands: [BandCost; 3],
}

/// The periods observed in one range band and their wall time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BandCost {
    /// Periods whose marker lay in the band.
    pub periods: u64,
    /// Time spent rendering their stereo pairs.
    pub render: Duration,
    /// Time spent estimating the pose in them.
    pub estimate: Duration,
}

impl CostByRange {
    /// The bands' lower and upper ranges, mm: the closest docking stage,
    /// the servoing and docking ramp, and the approach.
    pub const BANDS_MM: [(f64, f64); 3] = [(0.0, 450.0), (450.0, 700.0), (700.0, f64::INFINITY)];

    /// Adds one period at `range_mm`.
    fn add(&mut self, range_mm: f64, render: Duration, estimate: Duration) {
        let band = Self::BANDS_MM
            .iter()
            .position(|&(_, upper)| range_mm < upper)
            .unwrap_or(Self::BANDS_MM.len() - 1);
        let cost = &mut self.bands[band];
        cost.periods += 1;
        cost.render += render;
        cost.estimate += estimate;
    }

    /// All bands together.
    pub fn total(&self) -> BandCost {
        self.bands
            .iter()
            .fold(BandCost::default(), |sum, b| BandCost {
                periods: sum.periods + b.periods,
                render: sum.render + b.render,
                estimate: sum.estimate + b.estimate,
            })
    }
}

impl RenderedSensor {
    /// The sensor of `config`'s rig, water and estimator.
    pub fn new(config: &DockConfig) -> Result<Self> {
        let rig = config.rig();
        let marker = MarkerModel::default();
        let scene = SceneConfig {
            station: config.geometry.station,
            water: config.scenario.water.clone(),
            lighting: Default::default(),
        };
        let renderer = Renderer::new(rig.clone(), marker.clone(), &scene);
        let solver = RmGa::new(config.estimator.ga, SearchSpace::default(), config.seed)?;
        let estimator =
            PoseEstimator::new(rig, marker, config.estimator.estimator_config(), solver)?;
        Ok(RenderedSensor {
            renderer,
            scene,
            options: RenderOptions {
                noise_sigma_dn: config.estimator.noise_sigma_dn,
                show_marker: config.show_marker,
                ..RenderOptions::default()
            },
            estimator,
            cameras: CameraWatch::new(),
            generations: config.estimator.generations,
            seed: config.seed,
            costs: CostByRange::default(),
        })
    }

    /// The frame `period` as the cameras see it.
    pub fn render(
        &self,
        period: u64,
        truth: &MarkerPose,
        view: &View,
    ) -> Result<seadock_sim::StereoPair> {
        let mut frame = FrameScene::plain(&self.scene);
        frame.lighting.down = view.down;
        frame.lighting.depth_mm = view.depth_mm;
        let seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ period;
        Ok(self
            .renderer
            .render_scene(truth, &self.options, &frame, seed)?)
    }

    /// Estimates the pose in a rendered pair and reads the population.
    pub fn estimate(&mut self, period: u64, pair: &seadock_sim::StereoPair) -> Result<Observation> {
        observe_pair(
            &mut self.estimator,
            self.generations,
            period,
            &pair.left,
            &pair.right,
            &mut self.cameras,
        )
    }
}

/// One frame through `estimator` (RM-GA, its population kept from frame to
/// frame) for `generations` generations: the pose, its fitness and the
/// population, best first. The loop here and the live loop both observe
/// through it.
pub fn observe_pair(
    estimator: &mut PoseEstimator,
    generations: u64,
    period: u64,
    left: &image::RgbImage,
    right: &image::RgbImage,
    cameras: &mut CameraWatch,
) -> Result<Observation> {
    let e = estimator.track(left, right, Budget::Iterations(generations))?;
    let solver = estimator.solver();
    let population = solver.population();
    let top = solver_selected(population.len());
    let genes = population
        .iter()
        .enumerate()
        .filter_map(|(rank, ind)| {
            let pose = solver.decode(ind.chromosome).to_pose()?;
            let t = pose.translation_mm();
            Some(GeneRow {
                period,
                t_s: 0.0,
                rank: rank as u32,
                top: rank < top,
                x_mm: t.x,
                y_mm: t.y,
                z_mm: t.z,
                yaw_deg: yaw_deg(&pose),
                fitness: ind.fitness,
            })
        })
        .collect();
    Ok(Observation {
        fitness: e.fitness,
        pose: e.pose,
        generations: e.generations,
        evaluations: e.evaluations,
        genes,
        camera_faults: cameras.check(left, right),
    })
}

/// The share of the population the paper calls the top genes: its selection
/// rate, 0.6 (section 6.2.2).
fn solver_selected(population: usize) -> usize {
    GaParams {
        population,
        ..GaParams::default()
    }
    .selected()
}

impl PoseSensor for RenderedSensor {
    fn observe(&mut self, period: u64, truth: &MarkerPose, view: &View) -> Result<Observation> {
        // On a worker of the pool the frame's parallel loops run inline; from
        // any other thread each would be handed to the pool and waited for
        // (17 thread switches a period on one core, 2 this way).
        rayon::scope(|_| {
            let start = Instant::now();
            let pair = self.render(period, truth, view)?;
            let rendered = Instant::now();
            let observation = self.estimate(period, &pair)?;
            let range_mm = truth.translation_mm().norm();
            self.costs
                .add(range_mm, rendered - start, rendered.elapsed());
            Ok(observation)
        })
    }
}

/// The true pose with seeded Gaussian noise, detected when every ball is in
/// both cameras' view.
pub struct OracleSensor {
    rig: StereoRig,
    marker: MarkerModel,
    show_marker: bool,
    noise: [Normal<f64>; 2],
    rng: Pcg64Mcg,
}

impl OracleSensor {
    /// The oracle of `config`'s rig with noise σ `sigma_mm`, `sigma_deg`.
    pub fn new(config: &DockConfig, sigma_mm: f64, sigma_deg: f64) -> Self {
        let normal = |s: f64| {
            Normal::new(0.0, s.abs()).unwrap_or(Normal::new(0.0, 0.0).expect("σ = 0 is valid"))
        };
        OracleSensor {
            rig: config.rig(),
            marker: MarkerModel::default(),
            show_marker: config.show_marker,
            noise: [normal(sigma_mm), normal(sigma_deg)],
            rng: Pcg64Mcg::seed_from_u64(config.seed),
        }
    }
}

impl PoseSensor for OracleSensor {
    fn observe(&mut self, _: u64, truth: &MarkerPose, _: &View) -> Result<Observation> {
        let visible = self.show_marker
            && seadock_core::camera::Side::BOTH.iter().all(|&side| {
                let cam = self.rig.camera(side);
                let to_cam = self.rig.camera_from_vehicle(side) * *truth;
                self.marker.balls().iter().all(|b| {
                    let c = to_cam.apply(&b.center);
                    c.mm().z > 0.0 && cam.project(&c).is_some_and(|px| cam.contains(px))
                })
            });
        let mut n = |k: usize| self.noise[k].sample(&mut self.rng);
        let t = truth.translation_mm() + Vector3::new(n(0), n(0), n(0));
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, n(1).to_radians());
        Ok(Observation {
            fitness: if visible { 0.8 } else { 0.0 },
            pose: MarkerPose::from_parts(t, yaw * truth.rotation()),
            generations: 0,
            evaluations: 0,
            genes: Vec::new(),
            camera_faults: CameraFaults::default(),
        })
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// Whether the rod's tip entered the hole.
    pub docked: bool,
    /// Simulated time at the end, s (at docking when docked).
    pub time_s: f64,
    /// The last stage reached.
    pub stage: Stage,
    /// Why it failed, if it did.
    pub failure: Option<Failure>,
    /// Distance of the rod's axis from the hole's when the tip reached the
    /// face, mm (the insertion error), if it did.
    pub insertion_error_mm: Option<f64>,
    /// Times the marker was lost and re-acquired.
    pub reacquisitions: u32,
    /// Control periods simulated.
    pub periods: u64,
    /// Each stage's start, s.
    pub stage_times_s: Vec<(Stage, f64)>,
}

/// Where the scripted pilot heads first, mm in front of the marker.
const PILOT_AIM_MM: f64 = 750.0;
/// How near the pilot closes in, mm, when the marker stays undetected: as a
/// pilot approaches until the system detects it (section 6.1.4); murky
/// water hides the marker beyond half a metre.
const PILOT_NEAREST_MM: f64 = 450.0;
/// Seconds the pilot holds its first aim before closing in.
const PILOT_PATIENCE_S: f64 = 8.0;
/// How fast it then closes in, mm/s.
const PILOT_CREEP_MM_S: f64 = 30.0;

/// The pilot's aim `t_s` seconds into an approach.
fn pilot_aim_mm(t_s: f64) -> f64 {
    (PILOT_AIM_MM - PILOT_CREEP_MM_S * (t_s - PILOT_PATIENCE_S).max(0.0)).max(PILOT_NEAREST_MM)
}

/// The scripted pilot of the approach: steers on the true relative pose
/// toward [`pilot_aim_mm`] in front of the marker, off the docking line by
/// the scenario's bias, with half the controller's authority.
fn pilot_voltages(
    pilot: &mut Controller,
    bias: [f64; 3],
    truth: &MarkerPose,
    approach_s: f64,
    dt_s: f64,
) -> Voltages {
    let aim = SetPoint {
        x_mm: pilot_aim_mm(approach_s),
        y_mm: bias[0],
        z_mm: bias[1],
        yaw_deg: bias[2],
    };
    let Voltages(v) = pilot.voltages(truth, &aim, dt_s);
    Voltages(v.map(|x| x.clamp(NEUTRAL_V - 1.25, NEUTRAL_V + 1.25)))
}

/// Backing off: astern at half power, nothing else.
pub const BACK_OFF: Voltages = Voltages([NEUTRAL_V + 1.25, NEUTRAL_V, NEUTRAL_V, NEUTRAL_V]);

/// The marker's pose in Σ_H for the vehicle in `state`, the marker at
/// (0, 0, [`MARKER_DEPTH_MM`]) in W with Σ_M aligned to W.
pub fn relative_pose(state: &VehicleState) -> MarkerPose {
    let r = state.rotation();
    let p = state.position_m;
    let marker = Vector3::new(0.0, 0.0, MARKER_DEPTH_MM / 1000.0);
    let rel = r.inverse() * (marker - Vector3::from(p)) * 1000.0;
    MarkerPose::from_parts(rel, r.inverse())
}

/// The vehicle's start state for a scenario.
pub fn start_state(start: &StartPose) -> VehicleState {
    VehicleState::at_rest(
        [
            -start.distance_mm / 1000.0,
            start.lateral_mm / 1000.0,
            (MARKER_DEPTH_MM + start.depth_mm) / 1000.0,
        ],
        start.heading_deg,
    )
}

/// Runs one docking with `sensor`, writing every period to `sink`; calls
/// `progress` with the simulated time after each period.
pub fn run(
    config: &DockConfig,
    sensor: &mut dyn PoseSensor,
    sink: &mut dyn TelemetrySink,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome> {
    config.validate()?;
    let dt = config.period_s / config.substeps as f64;
    let mut vehicle = Vehicle::new(config.vehicle, start_state(&config.scenario.start));
    let mut thrusters = Thrusters::new(config.thrusters);
    let mut controller = Controller::new(config.gains);
    let mut pilot = Controller::new(config.gains.scaled(0.5));
    let mut strategy = Strategy::new(config.strategy);
    let mut health = HealthMonitor::new(config.health);
    let geometry = &config.geometry;
    let mut command = Voltages::NEUTRAL;
    let mut docked = false;
    let mut insertion_error = None;
    let mut period = 0u64;
    let mut t = 0.0;
    loop {
        let state = *vehicle.state();
        let truth = relative_pose(&state);
        let down = state.down_in_vehicle();
        let view = View {
            down: [down.x as f32, down.y as f32, down.z as f32],
            depth_mm: (state.position_m[2] * 1000.0) as f32,
        };
        let mut obs = sensor.observe(period, &truth, &view)?;
        let state_health = health.update_with_cameras(t, obs.fitness, &obs.camera_faults);
        let usable = obs.camera_faults.is_none() && obs.fitness >= DETECTION_THRESHOLD;
        let action = strategy.step(
            t,
            config.period_s,
            state_health,
            usable.then_some(&obs.pose),
        );
        let (next, set_x) = match action {
            Action::Servo(set) => {
                pilot.reset();
                let v = controller.voltages(&obs.pose, &set, config.period_s);
                (v, Some(set.x_mm))
            }
            other => {
                controller.reset();
                match other {
                    Action::Pilot if config.pilot => {
                        let bias = config.scenario.pilot_bias;
                        let since = t - strategy.approach_started_s();
                        let v = pilot_voltages(&mut pilot, bias, &truth, since, config.period_s);
                        (v, None)
                    }
                    Action::BackOff => (BACK_OFF, None),
                    _ => (Voltages::NEUTRAL, None),
                }
            }
        };
        // This period runs on the command of the previous frame.
        let mut placement = geometry.placement(&truth);
        for s in 0..config.substeps {
            let ts = t + s as f64 * dt;
            let wrench = thrusters.step(&command, dt);
            let fluid = config.scenario.sea.fluid_at(vehicle.state().position_m, ts);
            vehicle.step(&wrench, &fluid, dt);
            let pose = relative_pose(vehicle.state());
            let after = geometry.placement(&pose);
            match geometry.contact(&placement, &after, &pose) {
                Contact::Entered => {
                    docked = true;
                    insertion_error = Some(after.offset_mm);
                }
                Contact::Struck => {
                    insertion_error = Some(after.offset_mm);
                    strategy.fail(Failure::Collision);
                }
                Contact::Free => {}
            }
            placement = after;
            if docked || strategy.failure().is_some() {
                break;
            }
        }
        for g in &mut obs.genes {
            g.t_s = t;
        }
        let wrench = thrusters.wrench();
        let tt = truth.translation_mm();
        let row = TelemetryRow {
            true_x_mm: tt.x,
            true_y_mm: tt.y,
            true_z_mm: tt.z,
            true_yaw_deg: yaw_deg(&truth),
            thrust_surge_n: wrench.surge_n,
            thrust_sway_n: wrench.sway_n,
            thrust_heave_n: wrench.heave_n,
            thrust_yaw_nm: wrench.yaw_nm,
            roll_deg: state.attitude_rad[0].to_degrees(),
            pitch_deg: state.attitude_rad[1].to_degrees(),
            ..TelemetryRow::measured(
                period,
                round6(t),
                &strategy,
                state_health,
                &obs,
                usable,
                set_x,
                command.0,
                &placement,
            )
        };
        sink.record(&row, &obs.genes)?;
        command = next;
        period += 1;
        t = period as f64 * config.period_s;
        progress(t);
        if docked || strategy.failure().is_some() || action == Action::Stop {
            break;
        }
        if t >= config.timeout_s {
            strategy.fail(Failure::Timeout);
            break;
        }
    }
    let stage = if docked {
        Stage::Complete
    } else {
        strategy.stage()
    };
    Ok(Outcome {
        docked,
        time_s: round6(t),
        stage,
        failure: if docked { None } else { strategy.failure() },
        insertion_error_mm: insertion_error,
        reacquisitions: strategy.reacquisitions(),
        periods: period,
        stage_times_s: strategy
            .transitions()
            .iter()
            .map(|&(t, s)| (s, round6(t)))
            .collect(),
    })
}

/// Runs one docking with the sensor `config` names.
pub fn run_config(
    config: &DockConfig,
    sink: &mut dyn TelemetrySink,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome> {
    config.validate()?;
    match config.sensor {
        SensorKind::Rendered => run(config, &mut RenderedSensor::new(config)?, sink, progress),
        SensorKind::Oracle {
            sigma_mm,
            sigma_deg,
        } => run(
            config,
            &mut OracleSensor::new(config, sigma_mm, sigma_deg),
            sink,
            progress,
        ),
    }
}

/// Six decimals: times as the files write them.
fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_counts_in_its_range_band_and_in_the_total() {
        let ms = Duration::from_millis;
        let mut costs = CostByRange::default();
        costs.add(300.0, ms(4), ms(3));
        costs.add(450.0, ms(3), ms(2));
        costs.add(699.9, ms(3), ms(2));
        costs.add(2_000.0, ms(2), ms(1));
        let periods: Vec<u64> = costs.bands.iter().map(|b| b.periods).collect();
        assert_eq!(periods, [1, 2, 1]);
        assert_eq!(costs.bands[1].render, ms(6));
        let total = costs.total();
        assert_eq!(
            (total.periods, total.render, total.estimate),
            (4, ms(12), ms(8))
        );
    }
}
