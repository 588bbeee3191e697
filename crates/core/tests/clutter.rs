//! Clear water round a cluttered station (`SceneRandomizer`: panel paint and
//! fouling, open water, floats, hoses, poles, fish, particles, JPEG), the
//! scenes where a float, a hose or growth of a ball's colour, or a panel's
//! edge against the water, can take a ball's place.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use seadock_core::camera::StereoRig;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::marker::MarkerModel;
use seadock_core::method::PoseMethod;
use seadock_core::optim::{Budget, SearchSpace, Termination};
use seadock_sim::{
    PoseSampler, RenderOptions, Renderer, SceneConfig, SceneRandomizer, WaterConfig,
};

/// Per seeded scene: whether RM-GA (the robustness experiment's settings,
/// 1,500 generations) detected the marker, and its worst ball's error, mm.
fn run(seeds: std::ops::Range<u64>) -> Vec<(bool, f64)> {
    let scenes = Scenes::new(SceneConfig::default());
    seeds.map(|seed| scenes.estimated(seed, true)).collect()
}

/// The renderer and scene randomizer of one water.
struct Scenes {
    renderer: Renderer,
    randomizer: SceneRandomizer,
}

impl Scenes {
    fn new(scene: SceneConfig) -> Self {
        let renderer = Renderer::new(StereoRig::paper(), MarkerModel::default(), &scene);
        let randomizer = SceneRandomizer::new(scene);
        Scenes {
            renderer,
            randomizer,
        }
    }

    /// [`run`]'s outcome of one seeded scene, the marker shown or not.
    fn estimated(&self, seed: u64, show_marker: bool) -> (bool, f64) {
        let Scenes {
            renderer,
            randomizer,
        } = self;
        let (rig, marker) = (renderer.rig().clone(), renderer.marker());
        let truth = PoseSampler::default().sample(&mut Pcg64Mcg::seed_from_u64(seed), &rig, marker);
        let drawn = randomizer.scene(seed, &truth, &rig, marker);
        let options = RenderOptions {
            show_marker,
            ..RenderOptions::default()
        };
        let pair = renderer
            .render_scene(&truth, &options, &drawn.frame, seed)
            .unwrap();
        let solver = RmGa::new(GaParams::default(), SearchSpace::default(), seed).unwrap();
        let mut estimator =
            PoseEstimator::new(rig, marker.clone(), EstimatorConfig::default(), solver).unwrap();
        let e = estimator
            .estimate(
                &pair.left,
                &pair.right,
                Budget::Iterations(1500),
                Termination::default(),
            )
            .unwrap();
        (e.detected, marker.worst_ball_distance_mm(&e.pose, &truth))
    }
}

/// Before the seeder ranked its blobs by how ball-like they are and let Eq.
/// (1) choose among its hypotheses, and before the background followed the
/// panel's edge against the water, 9 of these 16 scenes were placed within
/// 2 mm (the rest 4–115 mm off, on a float, a hose or a flood of red over a
/// rusty panel); now 12 (13 before the refinement's stop rules and the
/// best-seed rule of the same build moved one scene, the eleventh, from 0.1
/// to 19 mm).
#[test]
fn most_cluttered_clear_scenes_are_placed_within_two_millimetres() {
    let frames = run(0..16);
    let close = frames.iter().filter(|f| f.0 && f.1 <= 2.0).count();
    let shown: Vec<String> = frames
        .iter()
        .map(|(d, e)| format!("{}{e:.1}", if *d { "" } else { "miss " }))
        .collect();
    eprintln!("within 2 mm: {close}/16: {}", shown.join(" "));
    assert!(close >= 12, "within 2 mm: {close}/16: {}", shown.join(" "));
}

/// The marker-absent cluttered frames of `seadock robustness` on which the
/// best gene scored Eq. (1) ≥ 0.2 on growth, a float and a hose with one
/// ball on nothing (Jerlov I and IB: frame 1,000,007; 1C: 1,000,006). A
/// pose that no image shows a ball at is not reported while the population
/// holds one that every ball's image shows.
#[test]
fn a_pose_with_a_ball_on_nothing_is_no_detection() {
    for (water, seed) in [("I", 1_000_007), ("IB", 1_000_007), ("1C", 1_000_006)] {
        let scene = SceneConfig {
            water: water.parse::<WaterConfig>().unwrap(),
            ..SceneConfig::default()
        };
        let (detected, _) = Scenes::new(scene).estimated(seed, false);
        assert!(!detected, "{water}, frame {seed}: a false detection");
    }
}
