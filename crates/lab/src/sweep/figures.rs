//! The sweep's figures in the manner of Figs. 9–14: the median best fitness
//! against time of every combination, a figure per population and a panel
//! per selection rate (Figs. 9–13), and the fastest combination of each
//! population together (Fig. 14).

use std::path::Path;

use super::analysis::{Combination, best_of};
use super::config::SweepConfig;
use crate::FPS;
use crate::error::Result;
use crate::plot::{Panel, Rgb, Series, panels_png};

const PALETTE: [Rgb; 6] = [
    Rgb(31, 119, 180),
    Rgb(255, 127, 14),
    Rgb(44, 160, 44),
    Rgb(214, 39, 40),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
];

/// Figs. 9–13 (one per population: a panel per selection rate, a curve per
/// mutation rate) and Fig. 14 (each population's fastest combination);
/// returns the file names.
pub(crate) fn figures(
    dir: &Path,
    config: &SweepConfig,
    combos: &[Combination],
) -> Result<Vec<String>> {
    let time = |k: usize| (k + 1) as f64 / FPS;
    let curve = |c: &Combination| {
        c.median_curve
            .iter()
            .enumerate()
            .map(|(k, f)| (time(k), *f))
            .collect::<Vec<_>>()
    };
    let good = |n: usize| Series {
        label: "0.6",
        points: vec![(time(0), 0.6), (time(n.max(1) - 1), 0.6)],
        color: Rgb(120, 120, 120),
    };
    let frames = config.frames();
    let mut names = Vec::new();
    let labels: Vec<String> = config
        .mutation_rates
        .iter()
        .map(|m| format!("mutation {m}"))
        .collect();
    for (i, &p) in config.populations.iter().enumerate() {
        let titles: Vec<String> = config
            .selection_rates
            .iter()
            .map(|s| format!("population {p}, selection rate {s}"))
            .collect();
        let panels: Vec<Panel> = config
            .selection_rates
            .iter()
            .zip(&titles)
            .map(|(&s, title)| {
                let mut series: Vec<Series> = config
                    .mutation_rates
                    .iter()
                    .zip(&labels)
                    .enumerate()
                    .filter_map(|(k, (&m, label))| {
                        let c = combos.iter().find(|c| c.is(p, s, m))?;
                        Some(Series {
                            label,
                            points: curve(c),
                            color: PALETTE[k % PALETTE.len()],
                        })
                    })
                    .collect();
                series.push(good(frames));
                Panel {
                    title,
                    x_label: "t [s]",
                    x_names: &[],
                    y_label: "median best fitness",
                    series,
                }
            })
            .collect();
        let name = format!("fig{:02}_population_{p}.png", 9 + i);
        let cols = panels.len().min(2);
        panels_png(
            &dir.join(&name),
            (1200, 420 * panels.len().div_ceil(2) as u32),
            panels.len().div_ceil(2),
            cols.max(1),
            &panels,
        )?;
        names.push(name);
    }
    let best: Vec<(String, &Combination)> = config
        .populations
        .iter()
        .filter_map(|&p| {
            best_of(combos, p).map(|c| {
                (
                    format!("P {p}: s {} m {}", c.selection_rate, c.mutation_rate),
                    c,
                )
            })
        })
        .collect();
    let mut series: Vec<Series> = best
        .iter()
        .enumerate()
        .map(|(k, (label, c))| Series {
            label,
            points: curve(c),
            color: PALETTE[k % PALETTE.len()],
        })
        .collect();
    series.push(good(frames));
    let panel = Panel {
        title: "fastest combination of each population (Fig. 14)",
        x_label: "t [s]",
        x_names: &[],
        y_label: "median best fitness",
        series,
    };
    let name = "fig14_best.png".to_string();
    panels_png(&dir.join(&name), (1000, 600), 1, 1, &[panel])?;
    names.push(name);
    Ok(names)
}
