//! A docking run's report: the paper's Figs. 18 (fitness), 19 (x, y, z, yaw
//! with the stage lines and the ±30 mm / 7° bands), 21–23 (all genes, the
//! top 60 %, the bottom 40 %) and 24–25 (the genes' mean and standard
//! deviation) drawn from its telemetry, and `report.md` showing them beside
//! the paper's description.

use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use seadock_lab::plot::{DrawResult, png};

use crate::error::Result;
use crate::sim::{DockConfig, Outcome};
use crate::strategy::Stage;
use crate::telemetry::{GeneRow, TelemetryRow};

/// A gene's axis in Figs. 21–23: its name, its y label and its value.
type GeneAxis = (&'static str, &'static str, fn(&GeneRow) -> f64);

/// A labelled, coloured line.
type Line<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// A panel: lines, points, horizontal reference lines and the stage lines.
struct PanelSpec<'a> {
    title: &'a str,
    y_label: &'a str,
    lines: Vec<Line<'a>>,
    points: Vec<(f64, f64)>,
    hlines: Vec<f64>,
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREY: RGBColor = RGBColor(120, 120, 120);
const BAND: RGBColor = RGBColor(214, 39, 40);

/// Draws `panels` on a grid of `rows` × `cols` with the stage lines at
/// `stages` (time, label) into the PNG `path`.
fn figure(
    path: &Path,
    size: (u32, u32),
    grid: (usize, usize),
    panels: &[PanelSpec],
    stages: &[(f64, &str)],
    t_end: f64,
) -> Result<()> {
    png(path, size, |root| {
        for (area, panel) in root.split_evenly(grid).iter().zip(panels) {
            draw(area, panel, stages, t_end)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn draw(
    area: &DrawingArea<BitMapBackend, Shift>,
    panel: &PanelSpec,
    stages: &[(f64, &str)],
    t_end: f64,
) -> DrawResult {
    let ys = panel
        .lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.1))
        .chain(panel.points.iter().map(|p| p.1))
        .chain(panel.hlines.iter().copied())
        .filter(|y| y.is_finite());
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in ys {
        (y0, y1) = (y0.min(y), y1.max(y));
    }
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", 17))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..t_end.max(1e-3), y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(panel.y_label)
        // The major grid only: the fine one doubles the files' size.
        .max_light_lines(0)
        .label_style(("sans-serif", 12))
        .draw()?;
    for &(t, label) in stages {
        chart.draw_series(LineSeries::new([(t, y0), (t, y1)], GREY.stroke_width(1)))?;
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (t, y1),
            ("sans-serif", 12).into_font().color(&GREY),
        )))?;
    }
    for &h in &panel.hlines {
        chart.draw_series(LineSeries::new(
            [(0.0, h), (t_end, h)],
            BAND.stroke_width(1),
        ))?;
    }
    if !panel.points.is_empty() {
        chart.draw_series(
            panel
                .points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&p| Circle::new(p, 1, BLACK.mix(0.25).filled())),
        )?;
    }
    for (label, color, points) in &panel.lines {
        let color = *color;
        chart
            .draw_series(LineSeries::new(
                points.iter().copied().filter(|p| p.1.is_finite()),
                color.stroke_width(2),
            ))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2)));
    }
    if panel.lines.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()?;
    }
    Ok(())
}

/// The figures' files, in the report's order.
pub const FIGURES: [&str; 7] = [
    "fig18_fitness.png",
    "fig19_pose.png",
    "fig21_genes_all.png",
    "fig22_genes_top.png",
    "fig23_genes_bottom.png",
    "fig24_genes_mean.png",
    "fig25_genes_std.png",
];

fn series(rows: &[TelemetryRow], f: impl Fn(&TelemetryRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter().map(|r| (r.t_s, f(r))).collect()
}

/// The stage lines as Fig. 19 draws them, lettered.
fn stage_lines(outcome: &Outcome) -> Vec<(f64, &'static str)> {
    let mut lines: Vec<(f64, &'static str)> = outcome
        .stage_times_s
        .iter()
        .filter(|(s, _)| *s != Stage::Approach)
        .map(|&(s, t)| {
            let label = match s {
                Stage::Servo => "servo",
                Stage::Docking => "docking",
                Stage::Complete => "complete",
                Stage::Approach => "approach",
            };
            (t, label)
        })
        .collect();
    if outcome.docked {
        lines.push((outcome.time_s, "docked"));
    }
    lines
}

/// Draws the seven figures of a run into `dir`.
pub fn figures(
    dir: &Path,
    rows: &[TelemetryRow],
    genes: &[GeneRow],
    outcome: &Outcome,
) -> Result<()> {
    let stages = stage_lines(outcome);
    let t_end = rows.last().map_or(1.0, |r| r.t_s.max(1.0));
    let fit = PanelSpec {
        title: "Fig. 18: fitness, Eq. (1)",
        y_label: "fitness",
        lines: vec![("fitness", BLUE, series(rows, |r| r.fitness))],
        points: vec![],
        hlines: vec![0.2],
    };
    figure(
        &dir.join(FIGURES[0]),
        (1000, 420),
        (1, 1),
        &[fit],
        &stages,
        t_end,
    )?;
    let pose = |title,
                y_label,
                est: fn(&TelemetryRow) -> f64,
                truth: fn(&TelemetryRow) -> f64,
                band: Vec<f64>| PanelSpec {
        title,
        y_label,
        lines: vec![
            (
                "estimate",
                BLUE,
                series(rows, |r| if r.detected { est(r) } else { f64::NAN }),
            ),
            ("truth", ORANGE, series(rows, truth)),
        ],
        points: vec![],
        hlines: band,
    };
    let panels = [
        pose(
            "Fig. 19a: x",
            "x (mm)",
            |r| r.est_x_mm,
            |r| r.true_x_mm,
            vec![600.0, 350.0],
        ),
        pose(
            "Fig. 19b: y",
            "y (mm)",
            |r| r.est_y_mm,
            |r| r.true_y_mm,
            vec![-30.0, 30.0],
        ),
        pose(
            "Fig. 19c: z",
            "z (mm)",
            |r| r.est_z_mm,
            |r| r.true_z_mm,
            vec![-30.0, 30.0],
        ),
        pose(
            "Fig. 19d: yaw",
            "yaw (deg)",
            |r| r.est_yaw_deg,
            |r| r.true_yaw_deg,
            vec![-7.0, 7.0],
        ),
    ];
    figure(
        &dir.join(FIGURES[1]),
        (1200, 800),
        (2, 2),
        &panels,
        &stages,
        t_end,
    )?;
    for (file, title, select) in [
        (
            FIGURES[2],
            "Fig. 21, all genes",
            (|_: &GeneRow| true) as fn(&GeneRow) -> bool,
        ),
        (FIGURES[3], "Fig. 22, top 60 %", |g: &GeneRow| g.top),
        (FIGURES[4], "Fig. 23, bottom 40 %", |g: &GeneRow| !g.top),
    ] {
        let pick = |f: fn(&GeneRow) -> f64| -> Vec<(f64, f64)> {
            genes
                .iter()
                .filter(|g| select(g))
                .map(|g| (g.t_s, f(g)))
                .collect()
        };
        let axes: [GeneAxis; 4] = [
            ("x", "x (mm)", |g| g.x_mm),
            ("y", "y (mm)", |g| g.y_mm),
            ("z", "z (mm)", |g| g.z_mm),
            ("yaw", "yaw (deg)", |g| g.yaw_deg),
        ];
        let titles = axes.map(|(axis, _, _)| format!("{title}: {axis}"));
        let panels: Vec<PanelSpec> = axes
            .iter()
            .zip(&titles)
            .map(|(&(_, y_label, f), title)| PanelSpec {
                title,
                y_label,
                lines: vec![],
                points: pick(f),
                hlines: vec![],
            })
            .collect();
        figure(
            &dir.join(file),
            (1200, 800),
            (2, 2),
            &panels,
            &stages,
            t_end,
        )?;
    }
    let line = |title, y_label, f: fn(&TelemetryRow) -> f64| PanelSpec {
        title,
        y_label,
        lines: vec![("all genes", BLUE, series(rows, f))],
        points: vec![],
        hlines: vec![],
    };
    let mean = [
        line("Fig. 24a: mean of x", "x (mm)", |r| r.genes_mean_x_mm),
        line("Fig. 24b: mean of y", "y (mm)", |r| r.genes_mean_y_mm),
        line("Fig. 24c: mean of z", "z (mm)", |r| r.genes_mean_z_mm),
        line("Fig. 24d: mean of yaw", "yaw (deg)", |r| {
            r.genes_mean_yaw_deg
        }),
    ];
    let std = [
        line("Fig. 25a: s.d. of x", "x (mm)", |r| r.genes_std_x_mm),
        line("Fig. 25b: s.d. of y", "y (mm)", |r| r.genes_std_y_mm),
        line("Fig. 25c: s.d. of z", "z (mm)", |r| r.genes_std_z_mm),
        line("Fig. 25d: s.d. of yaw", "yaw (deg)", |r| {
            r.genes_std_yaw_deg
        }),
    ];
    for (file, panels) in [(FIGURES[5], &mean), (FIGURES[6], &std)] {
        figure(&dir.join(file), (1200, 800), (2, 2), panels, &stages, t_end)?;
    }
    Ok(())
}

/// Largest standard deviation of each of x, y, z, yaw over the run's
/// periods once servoing (the paper: within 250 mm, 300 mm, 140 mm, 10°).
fn max_std(rows: &[TelemetryRow]) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for r in rows.iter().filter(|r| r.stage != Stage::Approach.name()) {
        for (k, v) in [
            r.genes_std_x_mm,
            r.genes_std_y_mm,
            r.genes_std_z_mm,
            r.genes_std_yaw_deg,
        ]
        .into_iter()
        .enumerate()
        {
            if v.is_finite() {
                m[k] = m[k].max(v);
            }
        }
    }
    m
}

/// `report.md`: the outcome, the stages' times and the figures beside the
/// paper's description of its own.
pub fn markdown(config: &DockConfig, rows: &[TelemetryRow], outcome: &Outcome) -> String {
    let mut s = String::new();
    let w = &config.scenario.sea.waves;
    let c = &config.scenario.sea.current;
    let _ = writeln!(s, "# Sea docking simulation (section 6)\n");
    let _ = writeln!(
        s,
        "Seed {}; water `{}`; waves {:.0} mm high, {:.1} s period, toward {:.0}°; current {:.0} mm/s toward {:.0}°; \
         RM-GA with {} generations per 33 ms frame on {}×{} images.\n",
        config.seed,
        water_name(&config.scenario.water),
        w.height_mm,
        w.period_s,
        w.direction_deg,
        c.speed_mm_s,
        c.direction_deg,
        config.estimator.generations,
        640 / config.estimator.image_scale,
        480 / config.estimator.image_scale,
    );
    let result = if outcome.docked {
        format!(
            "**Docked** at {:.2} s: the rod's tip entered the Ø130 mm hole {:.1} mm from its axis (clearance {:.0} mm).",
            outcome.time_s,
            outcome.insertion_error_mm.unwrap_or(f64::NAN),
            config.geometry.clearance_mm()
        )
    } else {
        format!(
            "**Not docked**: {} at {:.2} s in stage {}.",
            outcome.failure.map_or("ended", |f| f.name()),
            outcome.time_s,
            outcome.stage.name()
        )
    };
    let _ = writeln!(
        s,
        "{result} Marker lost and re-acquired {} times.\n",
        outcome.reacquisitions
    );
    let _ = writeln!(s, "| stage | entered at (s) |\n|---|---|");
    for (stage, t) in &outcome.stage_times_s {
        let _ = writeln!(s, "| {} | {:.2} |", stage.name(), t);
    }
    let detected = rows.iter().filter(|r| r.detected).count();
    let servo: Vec<&TelemetryRow> = rows
        .iter()
        .filter(|r| r.detected && r.stage != "approach")
        .collect();
    let err = |f: fn(&TelemetryRow) -> f64| {
        let mut v: Vec<f64> = servo.iter().map(|r| f(r).abs()).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let _ = writeln!(
        s,
        "\n{} of {} frames detected (fitness ≥ 0.2). Median |estimate − truth| while servoing: \
         x {:.1} mm, y {:.1} mm, z {:.1} mm, yaw {:.2}°.\n",
        detected,
        rows.len(),
        err(|r| r.est_x_mm - r.true_x_mm),
        err(|r| r.est_y_mm - r.true_y_mm),
        err(|r| r.est_z_mm - r.true_z_mm),
        err(|r| r.est_yaw_deg - r.true_yaw_deg),
    );
    let sd = max_std(rows);
    let sections = [
        (
            "Fig. 18: fitness",
            "The paper: below 0.2 during the manual approach, the pose is not used; above 0.6 once servoing starts.",
        ),
        (
            "Fig. 19: x, y, z and yaw",
            "The paper: servoing to 600 mm; docking starts when y, z are within ±30 mm and the yaw within 7° \
             for 165 ms (red lines); x then ramps to 350 mm and the rod is inserted. The estimate is drawn only \
             where it is used (fitness ≥ 0.2).",
        ),
        (
            "Fig. 21: all genes",
            "The paper: every gene stays within the search area; dark bands are the converged top genes.",
        ),
        (
            "Fig. 22: top 60 % of genes",
            "The paper: they converge to the true pose after acquisition.",
        ),
        (
            "Fig. 23: bottom 40 % of genes",
            "The paper: they stay spread over the search space, so that a fast motion is not missed.",
        ),
        (
            "Fig. 24: mean of the genes",
            "The paper: its shape follows the best gene's pose of Fig. 19.",
        ),
        (
            "Fig. 25: standard deviation of the genes",
            "The paper: within 250 mm (x), 300 mm (y), 140 mm (z) and 10° (yaw).",
        ),
    ];
    for ((title, paper), file) in sections.iter().zip(FIGURES) {
        let _ = writeln!(s, "## {title}\n\n{paper}\n\n![{title}]({file})\n");
        if file == FIGURES[6] {
            let _ = writeln!(
                s,
                "Here, the largest standard deviation after acquisition: x {:.0} mm, y {:.0} mm, z {:.0} mm, yaw {:.1}°.\n",
                sd[0], sd[1], sd[2], sd[3]
            );
        }
    }
    s
}

fn water_name(w: &seadock_sim::WaterConfig) -> String {
    match w {
        seadock_sim::WaterConfig::Turbid { ftu, base } => format!("{ftu} FTU on {base}"),
        other => format!("{other:?}"),
    }
}
