//! The generic drawing helpers: line panels on a grid ([`panels_png`]) and a
//! white canvas written as PNG, drawn with plotters into a buffer with a
//! bundled font; and the figures of the core's data (a track, the sample
//! pattern). The experiments' figures live beside their data
//! ([`crate::generations`], the sweep's report).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use seadock_core::fitness::{Region, SamplePattern};
use seadock_core::report::{FrameRecord, TruthRecord};

/// A series of `(x, y)` points with its legend and colour.
pub struct Series<'a> {
    /// Legend text.
    pub label: &'a str,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: Rgb,
}

/// An 8-bit RGB colour (the plotting library's own type stays inside this
/// module).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl From<Rgb> for RGBColor {
    fn from(Rgb(r, g, b): Rgb) -> Self {
        RGBColor(r, g, b)
    }
}

/// One panel of a figure.
pub struct Panel<'a> {
    /// Title above the panel.
    pub title: &'a str,
    /// x-axis label.
    pub x_label: &'a str,
    /// Names of the whole x values 0, 1, 2, … (categories such as waters)
    /// written at their ticks instead of the numbers; empty: numbers.
    pub x_names: &'a [String],
    /// y-axis label.
    pub y_label: &'a str,
    /// The series drawn.
    pub series: Vec<Series<'a>>,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font makes plots independent of the fonts installed.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws panels on a grid of `rows` × `cols` into a PNG of `size` pixels.
///
/// ```
/// use seadock_lab::plot::{Panel, Rgb, Series, panels_png};
/// let panel = Panel {
///     title: "a line",
///     x_label: "x",
///     x_names: &[],
///     y_label: "y",
///     series: vec![Series { label: "y = 2x", points: vec![(0.0, 0.0), (1.0, 2.0)], color: Rgb(31, 119, 180) }],
/// };
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("line.png");
/// panels_png(&path, (400, 300), 1, 1, &[panel])?;
/// assert_eq!(image::image_dimensions(&path)?, (400, 300));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn panels_png(
    path: &Path,
    size: (u32, u32),
    rows: usize,
    cols: usize,
    panels: &[Panel],
) -> Result<()> {
    png(path, size, |root| {
        for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// What a drawing step returns: plotters' errors, boxed.
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Draws on a white canvas of `size` pixels with `draw` and writes it as PNG
/// (text in the bundled font).
pub fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> DrawResult,
) -> Result<()> {
    register_font();
    let mut buffer = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        draw(&root).map_err(|e| plot_error(path, e))?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    let image = image::RgbImage::from_raw(size.0, size.1, buffer)
        .ok_or_else(|| plot_error(path, "the canvas is not the image's size"))?;
    image.save(path).map_err(|e| plot_error(path, e))
}

fn draw_panel(area: &DrawingArea<BitMapBackend, Shift>, panel: &Panel) -> DrawResult {
    let all = panel.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))?;
    let name = |x: &f64| {
        let i = x.round();
        match panel.x_names.get(i as usize) {
            Some(name) if (x - i).abs() < 1e-6 && i >= 0.0 => name.clone(),
            _ => String::new(),
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .label_style(("sans-serif", 13));
    if !panel.x_names.is_empty() {
        mesh.x_labels(panel.x_names.len()).x_label_formatter(&name);
    }
    mesh.draw()?;
    for s in &panel.series {
        let color = RGBColor::from(s.color);
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], color.stroke_width(2)));
    }
    if panel.series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    Ok(())
}

/// Yaw (rotation about z_H) of a `[w, x, y, z]` quaternion, degrees (ZYX).
pub fn yaw_deg(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y))
        .atan2(1.0 - 2.0 * (y * y + z * z))
        .to_degrees()
}

/// Every `stride`th item of a stream, at most `capacity` of them: when full,
/// every other item is dropped and the stride doubles. A figure of a run of
/// any length is drawn from it in fixed memory (a plot has far fewer pixels
/// than a soak has frames).
///
/// ```
/// use seadock_lab::plot::Thinned;
/// let mut t = Thinned::new(4);
/// (0..10).for_each(|i| t.push(i));
/// assert_eq!(t.items(), &[0, 4, 8]);
/// ```
#[derive(Debug, Clone)]
pub struct Thinned<T> {
    items: Vec<T>,
    capacity: usize,
    stride: usize,
    seen: usize,
}

impl<T> Thinned<T> {
    /// An empty buffer keeping at most `capacity` (at least 2) items.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Thinned {
            items: Vec::with_capacity(capacity),
            capacity,
            stride: 1,
            seen: 0,
        }
    }

    /// Offers the next item of the stream.
    pub fn push(&mut self, item: T) {
        if self.seen.is_multiple_of(self.stride) {
            if self.items.len() == self.capacity {
                let mut keep = false;
                self.items.retain(|_| {
                    keep = !keep;
                    keep
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.items.push(item);
            }
        }
        self.seen += 1;
    }

    /// The items kept, in stream order.
    pub fn items(&self) -> &[T] {
        &self.items
    }
}

/// The track figure in the manner of Figs. 18 and 19: x, y, z and yaw of the
/// estimate against time (with the truth when known), the fitness with the
/// paper's 0.2 and 0.6 lines, and the worst ball's error when the truth is known.
pub fn track_png(
    path: &Path,
    records: &[FrameRecord],
    truth: Option<&[TruthRecord]>,
) -> Result<()> {
    const EST: Rgb = Rgb(31, 119, 180);
    const TRUE: Rgb = Rgb(214, 39, 40);
    let t = |r: &FrameRecord| r.t_s;
    let axis = |k: usize| -> Vec<(f64, f64)> {
        records
            .iter()
            .map(|r| (t(r), r.estimate.pose.position_mm[k]))
            .collect()
    };
    let truth_axis = |k: usize| -> Option<Vec<(f64, f64)>> {
        truth.map(|tr| tr.iter().map(|r| (r.t_s, r.pose.position_mm[k])).collect())
    };
    let mut panels = Vec::new();
    for (k, title) in [(0, "x (surge)"), (1, "y (sway)"), (2, "z (heave)")] {
        let mut series = vec![Series {
            label: "estimate",
            points: axis(k),
            color: EST,
        }];
        if let Some(points) = truth_axis(k) {
            series.push(Series {
                label: "truth",
                points,
                color: TRUE,
            });
        }
        panels.push(Panel {
            title,
            x_label: "t [s]",
            x_names: &[],
            y_label: "mm",
            series,
        });
    }
    let mut yaw = vec![Series {
        label: "estimate",
        points: records
            .iter()
            .map(|r| (t(r), yaw_deg(r.estimate.pose.quaternion_wxyz)))
            .collect(),
        color: EST,
    }];
    if let Some(tr) = truth {
        yaw.push(Series {
            label: "truth",
            points: tr
                .iter()
                .map(|r| (r.t_s, yaw_deg(r.pose.quaternion_wxyz)))
                .collect(),
            color: TRUE,
        });
    }
    panels.push(Panel {
        title: "yaw (about z_H)",
        x_label: "t [s]",
        x_names: &[],
        y_label: "deg",
        series: yaw,
    });
    let (t0, t1) = (
        records.first().map_or(0.0, t),
        records.last().map_or(1.0, t),
    );
    panels.push(Panel {
        title: "fitness, Eq. (1)",
        x_label: "t [s]",
        x_names: &[],
        y_label: "F",
        series: vec![
            Series {
                label: "best gene",
                points: records.iter().map(|r| (t(r), r.estimate.fitness)).collect(),
                color: EST,
            },
            Series {
                label: "0.6 good",
                points: vec![(t0, 0.6), (t1, 0.6)],
                color: Rgb(44, 160, 44),
            },
            Series {
                label: "0.2 detected",
                points: vec![(t0, 0.2), (t1, 0.2)],
                color: Rgb(255, 127, 14),
            },
        ],
    });
    match truth {
        Some(tr) => panels.push(Panel {
            title: "worst ball centre error",
            x_label: "t [s]",
            x_names: &[],
            y_label: "mm",
            series: vec![Series {
                label: "error",
                points: records
                    .iter()
                    .zip(tr)
                    .map(|(r, tr)| {
                        let worst = r.estimate.worst_ball_error_mm(tr);
                        (t(r), worst)
                    })
                    .collect(),
                color: EST,
            }],
        }),
        None => panels.push(Panel {
            title: "generations per frame",
            x_label: "t [s]",
            x_names: &[],
            y_label: "generations",
            series: vec![Series {
                label: "generations",
                points: records
                    .iter()
                    .map(|r| (t(r), r.estimate.generations as f64))
                    .collect(),
                color: EST,
            }],
        }),
    }
    panels_png(path, (1500, 800), 2, 3, &panels)
}

/// The sample pattern (Fig. 4c) drawn on a ball image of radius `rho_px`,
/// beside `profiles`: the fitness against an offset from the true pose.
pub fn sample_pattern_png(
    path: &Path,
    pattern: &SamplePattern,
    rho_px: f64,
    profiles: &[Panel],
) -> Result<()> {
    png(path, (1500, 500), |root| {
        let areas = root.split_evenly((1, 1 + profiles.len()));
        draw_pattern(&areas[0], pattern, rho_px)?;
        for (area, panel) in areas[1..].iter().zip(profiles) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

fn draw_pattern(
    area: &DrawingArea<BitMapBackend, Shift>,
    pattern: &SamplePattern,
    rho: f64,
) -> DrawResult {
    let points = pattern.points(rho);
    let reach = points
        .iter()
        .map(|(_, x, y)| x.hypot(*y))
        .fold(rho, f64::max)
        * 1.1;
    // Room above and below so that the plot is square and the ball round.
    let (w, h) = area.dim_in_pixel();
    let (caption, x_labels, y_labels, margin) = (28, 30, 40, 8);
    let plot = w as i32 - y_labels - 2 * margin;
    let spare = (h as i32 - plot - caption - x_labels - 2 * margin).max(0);
    let area = area.margin(spare / 2, spare / 2, 0, 0);
    let title = format!("pattern at ρ = {rho:.0} px: inner red, outer blue");
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", 18))
        .margin(margin)
        .x_label_area_size(x_labels)
        .y_label_area_size(y_labels)
        .build_cartesian_2d(-reach..reach, -reach..reach)?;
    chart
        .configure_mesh()
        .x_desc("px")
        .y_desc("px")
        .label_style(("sans-serif", 13))
        .draw()?;
    let ball = RGBColor(200, 40, 40);
    chart.draw_series(std::iter::once(Polygon::new(
        (0..=90)
            .map(|k| {
                let a = k as f64 / 90.0 * std::f64::consts::TAU;
                (rho * a.cos(), rho * a.sin())
            })
            .collect::<Vec<_>>(),
        ball.mix(0.25).filled(),
    )))?;
    let inner = points
        .iter()
        .filter(|p| p.0 == Region::Inner)
        .map(|p| (p.1, p.2));
    let outer = points
        .iter()
        .filter(|p| p.0 == Region::Outer)
        .map(|p| (p.1, p.2));
    chart.draw_series(inner.map(|p| Circle::new(p, 4, ball.filled())))?;
    let background = RGBColor(31, 119, 180);
    chart.draw_series(outer.map(|p| Circle::new(p, 4, background.filled())))?;
    Ok(())
}
