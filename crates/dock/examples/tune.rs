//! The tuning run behind `Gains::default()`: a grid of gains, each scored
//! over the same seeded campaign of sea runs (random start, waves, current,
//! pilot bias) with the pose measured by the oracle sensor (the truth, one
//! frame late, with noise like RM-GA's), ranked by success and then by the
//! median time to dock.
//!
//! `cargo run --release -p seadock-dock --example tune [RUNS]`

use rayon::prelude::*;
use seadock_dock::campaign::{CampaignConfig, CampaignSummary, Ranges, RunRow};
use seadock_dock::controller::Gains;
use seadock_dock::sim::{DockConfig, SensorKind, run_config};
use seadock_dock::telemetry::Discard;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: usize = std::env::args().nth(1).map_or(Ok(40), |s| s.parse())?;
    // The reference the grid scales: a first guess from the vehicle's
    // steady speeds (full sway, 4.9 N, for a 65 mm error) and damping.
    let base = Gains {
        x_v_per_mm: 0.012,
        y_v_per_mm: 0.03,
        z_v_per_mm: 0.04,
        yaw_v_per_deg: 0.2,
        x_v_per_mm_s: 0.01,
        y_v_per_mm_s: 0.02,
        z_v_per_mm_s: 0.02,
        yaw_v_per_deg_s: 0.05,
    };
    let mut grid = Vec::new();
    for lateral_p in [1.0, 1.5, 2.0, 3.0] {
        for lateral_d in [2.0, 3.0, 4.0, 6.0] {
            for surge in [0.5, 1.0, 2.0] {
                grid.push((lateral_p, lateral_d, surge));
            }
        }
    }
    // (success rate, median time, grid point, gains)
    type Scored = (f64, f64, (f64, f64, f64), Gains);
    let mut scored: Vec<Scored> = grid
        .par_iter()
        .map(|&(lp, ld, s)| {
            let gains = Gains {
                x_v_per_mm: base.x_v_per_mm * s,
                x_v_per_mm_s: base.x_v_per_mm_s * s,
                y_v_per_mm: base.y_v_per_mm * lp,
                z_v_per_mm: base.z_v_per_mm * lp,
                yaw_v_per_deg: base.yaw_v_per_deg * lp,
                y_v_per_mm_s: base.y_v_per_mm_s * ld,
                z_v_per_mm_s: base.z_v_per_mm_s * ld,
                yaw_v_per_deg_s: base.yaw_v_per_deg_s * ld,
            };
            let campaign = CampaignConfig {
                seed: 2026,
                runs,
                ranges: Ranges::default(),
                base: DockConfig {
                    gains,
                    sensor: SensorKind::Oracle {
                        sigma_mm: 3.0,
                        sigma_deg: 0.5,
                    },
                    ..DockConfig::default()
                },
            };
            let rows: Vec<RunRow> = (0..runs)
                .map(|i| {
                    let run = campaign.run(i);
                    let o = run_config(&run, &mut Discard, &mut |_| {}).expect("valid run");
                    RunRow {
                        run: i,
                        seed: run.seed,
                        docked: o.docked,
                        failure: o.failure.map_or(String::new(), |f| f.name().into()),
                        stage: o.stage.name().into(),
                        time_s: o.time_s,
                        insertion_error_mm: o.insertion_error_mm,
                        reacquisitions: o.reacquisitions,
                        start_distance_mm: 0.0,
                        start_lateral_mm: 0.0,
                        start_heading_deg: 0.0,
                        wave_height_mm: 0.0,
                        wave_period_s: 0.0,
                        wave_direction_deg: 0.0,
                        current_mm_s: 0.0,
                        current_direction_deg: 0.0,
                        ftu: 0.0,
                    }
                })
                .collect();
            let tally = CampaignSummary::of(&rows, runs);
            let time = tally.median_time_to_dock_s.unwrap_or(f64::INFINITY);
            (tally.success_rate, time, (lp, ld, s), gains)
        })
        .collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.total_cmp(&b.1)));
    println!("lateral_p lateral_d surge  success  median_time_s");
    for (rate, time, (lp, ld, s), _) in &scored {
        println!("{lp:9} {ld:9} {s:5}  {rate:7.3}  {time:13.2}");
    }
    println!("best: {:?}", scored[0].3);
    Ok(())
}
