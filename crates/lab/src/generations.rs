//! How many RM-GA generations one control period holds, against population
//! size (section 5.2), measured on this machine, and its figure (Fig. 8).

use std::path::Path;
use std::time::Duration;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::TankScene;
use crate::error::Result;
use crate::plot::{DrawResult, png};
use seadock_core::acquisition::{AcquisitionConfig, PreparedFrame};
use seadock_core::error::ConfigError;
use seadock_core::estimator::{EstimatorConfig, PoseEstimator};
use seadock_core::ga::{GaParams, RmGa};
use seadock_core::optim::{Budget, SearchSpace};
use seadock_core::stats::quantile;

/// The populations of Fig. 8.
pub const FIG8_POPULATIONS: [usize; 11] = [10, 20, 40, 60, 80, 100, 160, 240, 320, 400, 500];

/// Checks that `populations` is not empty and that each lies in the range
/// RM-GA accepts ([`GaParams::POPULATIONS`]); the error names the field
/// `populations`.
///
/// ```
/// use seadock_lab::generations::check_populations;
/// assert!(check_populations(&[10, 40]).is_ok());
/// assert_eq!(check_populations(&[10, 1]).unwrap_err().field, "populations");
/// assert!(check_populations(&[]).is_err());
/// ```
pub fn check_populations(populations: &[usize]) -> Result<(), ConfigError> {
    let range = GaParams::POPULATIONS;
    if populations.is_empty() || populations.iter().any(|p| !range.contains(p)) {
        return Err(ConfigError::new(
            "populations",
            format!("give populations in {}..={}", range.start(), range.end()),
        ));
    }
    Ok(())
}

/// The generations the paper's PC completed in 33 ms at `population`: Fig. 8
/// falls as about 370 / population (37 at 10, 9 at 40, 1 from 360 on), and at
/// least one generation always ran.
///
/// ```
/// use seadock_lab::generations::paper_generations;
/// assert_eq!(paper_generations(10), 37);
/// assert_eq!(paper_generations(40), 9);
/// assert_eq!(paper_generations(500), 1);
/// ```
pub fn paper_generations(population: usize) -> u64 {
    ((370.0 / population as f64).round() as u64).max(1)
}

/// One row of the Fig. 8 table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationsRow {
    /// Chromosomes in the population.
    pub population: usize,
    /// Median generations per period over the measured periods.
    pub generations_median: f64,
    /// 10th percentile.
    pub generations_p10: f64,
    /// 90th percentile.
    pub generations_p90: f64,
    /// Periods measured.
    pub periods: usize,
    /// The paper's figure for this population (≈ 370 / population, ≥ 1).
    pub paper: u64,
}

/// Measures, for each population, the generations completed in `periods`
/// successive control periods of length `period` on the prepared `frames`
/// (cycled): each period re-evaluates the kept population on a new frame, then
/// evolves until the period ends, as `seadock track` does (without the 1.5 ms
/// of image preprocessing, done beforehand). Seeding and the coarse-to-fine
/// acquisition are off: this is RM-GA on Eq. (1).
///
/// Fails on an empty or out-of-range `populations`, no `periods` or no
/// `frames`, naming that field.
pub fn measure(
    scene: &TankScene,
    frames: &[PreparedFrame],
    populations: &[usize],
    periods: usize,
    period: Duration,
    seed: u64,
    mut progress: impl FnMut(),
) -> Result<Vec<GenerationsRow>> {
    check_populations(populations)?;
    if periods == 0 {
        return Err(ConfigError::new("periods", "must be at least 1").into());
    }
    if frames.is_empty() {
        return Err(ConfigError::new("frames", "give at least one prepared frame").into());
    }
    let mut rows = Vec::with_capacity(populations.len());
    for &population in populations {
        let ga = GaParams {
            population,
            ..GaParams::default()
        };
        let solver = RmGa::new(ga, SearchSpace::default(), seed)?;
        let config = EstimatorConfig {
            acquisition: AcquisitionConfig::paper(),
            ..EstimatorConfig::default()
        };
        let mut estimator =
            PoseEstimator::new(scene.rig.clone(), scene.marker.clone(), config, solver)?;
        // One unmeasured period warms caches and the population.
        estimator.track_prepared(&frames[0], Budget::WallClock(period));
        let counts: Vec<f64> = (0..periods)
            .map(|k| {
                let e = estimator
                    .track_prepared(&frames[(k + 1) % frames.len()], Budget::WallClock(period));
                e.generations as f64
            })
            .collect();
        rows.push(GenerationsRow {
            population,
            generations_median: quantile(&counts, 0.5).unwrap_or(0.0),
            generations_p10: quantile(&counts, 0.1).unwrap_or(0.0),
            generations_p90: quantile(&counts, 0.9).unwrap_or(0.0),
            periods,
            paper: paper_generations(population),
        });
        progress();
    }
    Ok(rows)
}

/// Fig. 8: generations per control period against population, this machine's
/// median with its 10–90 % spread beside the paper's, on a logarithmic axis.
pub fn fig8_png(path: &Path, rows: &[GenerationsRow]) -> Result<()> {
    png(path, (1000, 600), |root| draw_generations(root, rows))
}

fn draw_generations(
    area: &DrawingArea<BitMapBackend, Shift>,
    rows: &[GenerationsRow],
) -> DrawResult {
    let max_p = rows.iter().map(|r| r.population).max().unwrap_or(500) as f64 * 1.05;
    let max_g = rows.iter().map(|r| r.generations_p90).fold(40.0, f64::max) * 2.0;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "generations per 33 ms control period (Fig. 8)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max_p, (0.5..max_g).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("population")
        .y_desc("generations")
        .label_style(("sans-serif", 14))
        .draw()?;
    let ours = RGBColor(31, 119, 180);
    let paper = RGBColor(214, 39, 40);
    let line = |f: fn(&GenerationsRow) -> f64| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| (r.population as f64, f(r).max(0.5)))
            .collect()
    };
    chart
        .draw_series(LineSeries::new(
            line(|r| r.generations_median),
            ours.stroke_width(3),
        ))?
        .label("seadock, median")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], ours.stroke_width(3)));
    for f in [
        (|r: &GenerationsRow| r.generations_p10) as fn(&_) -> f64,
        |r| r.generations_p90,
    ] {
        chart.draw_series(LineSeries::new(line(f), ours.mix(0.5).stroke_width(1)))?;
    }
    chart.draw_series(
        line(|r| r.generations_median)
            .into_iter()
            .map(|p| Circle::new(p, 4, ours.filled())),
    )?;
    chart
        .draw_series(LineSeries::new(
            line(|r| r.paper as f64),
            paper.stroke_width(3),
        ))?
        .label("paper (i7-3517UE), ≈ 370 / population")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], paper.stroke_width(3)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_budget_follows_fig8() {
        assert_eq!(paper_generations(10), 37);
        assert_eq!(paper_generations(40), 9);
        assert_eq!(paper_generations(360), 1);
        assert_eq!(paper_generations(500), 1);
    }
}
