//! What a docking run logs as it goes: one [`TelemetryRow`] per control
//! period (time, stage, health, true and estimated pose, fitness, voltages,
//! thrusts, generations, gene statistics), written to `telemetry.csv` and
//! `telemetry.jsonl` and flushed per row; and every gene of every period
//! (`genes.csv`) for the paper's Figs. 21–23.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use seadock_core::health::{CameraFault, Health};

use crate::controller::yaw_deg;
use crate::error::{DockError, Result};
use crate::sim::Observation;
use crate::station::TipPlacement;
use crate::strategy::Strategy;

/// One control period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TelemetryRow {
    /// Period index, 0-based.
    pub period: u64,
    /// Time of the frame, s.
    pub t_s: f64,
    /// The strategy's stage.
    pub stage: &'static str,
    /// The estimate's health.
    pub health: &'static str,
    /// Whether the vehicle is backing off after losing the marker.
    pub backing_off: bool,
    /// True marker position in Σ_H, mm.
    pub true_x_mm: f64,
    /// True y, mm.
    pub true_y_mm: f64,
    /// True z, mm.
    pub true_z_mm: f64,
    /// True yaw of Σ_M in Σ_H, degrees.
    pub true_yaw_deg: f64,
    /// Estimated x, mm.
    pub est_x_mm: f64,
    /// Estimated y, mm.
    pub est_y_mm: f64,
    /// Estimated z, mm.
    pub est_z_mm: f64,
    /// Estimated yaw, degrees.
    pub est_yaw_deg: f64,
    /// Eq. (1) at the estimate.
    pub fitness: f64,
    /// Whether the estimate is used (fitness ≥ 0.2, both cameras fine).
    pub detected: bool,
    /// The left camera's fault (`frozen`, `black`, `saturated`; empty when
    /// fine).
    pub left_camera_fault: &'static str,
    /// The right camera's fault.
    pub right_camera_fault: &'static str,
    /// The set point's x_d, mm (empty when not servoing).
    pub set_x_mm: Option<f64>,
    /// Voltage v1 (surge) applied in this period, V.
    pub v_surge: f64,
    /// Voltage v2 (sway), V.
    pub v_sway: f64,
    /// Voltage v4 (heave), V.
    pub v_heave: f64,
    /// Voltage v3 (yaw), V.
    pub v_yaw: f64,
    /// Surge thrust at the period's end, N.
    pub thrust_surge_n: f64,
    /// Sway thrust, N.
    pub thrust_sway_n: f64,
    /// Heave thrust, N.
    pub thrust_heave_n: f64,
    /// Yaw moment, N·m.
    pub thrust_yaw_nm: f64,
    /// RM-GA generations on this frame.
    pub generations: u64,
    /// Fitness evaluations on this frame.
    pub evaluations: u64,
    /// Gap from the rod's tip to the station's face, mm.
    pub rod_gap_mm: f64,
    /// Distance of the rod's axis from the hole's, mm.
    pub rod_offset_mm: f64,
    /// Vehicle roll, degrees (the waves' residual).
    pub roll_deg: f64,
    /// Vehicle pitch, degrees.
    pub pitch_deg: f64,
    /// Mean x of all genes, mm (Fig. 24).
    pub genes_mean_x_mm: f64,
    /// Mean y of all genes, mm.
    pub genes_mean_y_mm: f64,
    /// Mean z of all genes, mm.
    pub genes_mean_z_mm: f64,
    /// Mean yaw of all genes, degrees.
    pub genes_mean_yaw_deg: f64,
    /// Standard deviation of x over all genes, mm (Fig. 25).
    pub genes_std_x_mm: f64,
    /// Standard deviation of y, mm.
    pub genes_std_y_mm: f64,
    /// Standard deviation of z, mm.
    pub genes_std_z_mm: f64,
    /// Standard deviation of yaw, degrees.
    pub genes_std_yaw_deg: f64,
}

impl TelemetryRow {
    /// A period's row from what the loop measured and commanded: the
    /// estimate `obs` (its genes already stamped with the period's time),
    /// whether it was used (`detected`), the set point (if servoing) and the voltages
    /// sent. What only a simulation knows (the true pose, the thrusts) and
    /// the attitude are NaN; a simulation sets them on the row.
    #[allow(clippy::too_many_arguments)]
    pub fn measured(
        period: u64,
        t_s: f64,
        strategy: &Strategy,
        health: Health,
        obs: &Observation,
        detected: bool,
        set_x_mm: Option<f64>,
        volts: [f64; 4],
        placement: &TipPlacement,
    ) -> Self {
        let (mean, std) = gene_statistics(&obs.genes);
        let et = obs.pose.translation_mm();
        TelemetryRow {
            period,
            t_s,
            stage: strategy.stage().name(),
            health: health.name(),
            backing_off: strategy.backing_off(t_s),
            true_x_mm: f64::NAN,
            true_y_mm: f64::NAN,
            true_z_mm: f64::NAN,
            true_yaw_deg: f64::NAN,
            est_x_mm: et.x,
            est_y_mm: et.y,
            est_z_mm: et.z,
            est_yaw_deg: yaw_deg(&obs.pose),
            fitness: obs.fitness,
            detected,
            left_camera_fault: obs.camera_faults.left.map_or("", CameraFault::name),
            right_camera_fault: obs.camera_faults.right.map_or("", CameraFault::name),
            set_x_mm,
            v_surge: volts[0],
            v_sway: volts[1],
            v_heave: volts[2],
            v_yaw: volts[3],
            thrust_surge_n: f64::NAN,
            thrust_sway_n: f64::NAN,
            thrust_heave_n: f64::NAN,
            thrust_yaw_nm: f64::NAN,
            generations: obs.generations,
            evaluations: obs.evaluations,
            rod_gap_mm: placement.gap_mm,
            rod_offset_mm: placement.offset_mm,
            roll_deg: f64::NAN,
            pitch_deg: f64::NAN,
            genes_mean_x_mm: mean[0],
            genes_mean_y_mm: mean[1],
            genes_mean_z_mm: mean[2],
            genes_mean_yaw_deg: mean[3],
            genes_std_x_mm: std[0],
            genes_std_y_mm: std[1],
            genes_std_z_mm: std[2],
            genes_std_yaw_deg: std[3],
        }
    }
}

/// One gene of one period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GeneRow {
    /// Period index.
    pub period: u64,
    /// Time of the frame, s.
    pub t_s: f64,
    /// Rank in the population, 0 = best.
    pub rank: u32,
    /// Whether the gene is among the top share selected (60 %).
    pub top: bool,
    /// x, mm.
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// z, mm.
    pub z_mm: f64,
    /// Yaw, degrees.
    pub yaw_deg: f64,
    /// The gene's fitness on this frame.
    pub fitness: f64,
}

/// The mean and standard deviation of each of x, y, z, yaw over `genes`.
pub fn gene_statistics(genes: &[GeneRow]) -> ([f64; 4], [f64; 4]) {
    if genes.is_empty() {
        return ([f64::NAN; 4], [f64::NAN; 4]);
    }
    let n = genes.len() as f64;
    let value = |g: &GeneRow, k: usize| [g.x_mm, g.y_mm, g.z_mm, g.yaw_deg][k];
    let mut mean = [0.0; 4];
    let mut std = [0.0; 4];
    for k in 0..4 {
        mean[k] = genes.iter().map(|g| value(g, k)).sum::<f64>() / n;
        std[k] = (genes
            .iter()
            .map(|g| (value(g, k) - mean[k]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
    }
    (mean, std)
}

/// Where a run's rows go.
pub trait TelemetrySink {
    /// One period and its genes.
    fn record(&mut self, row: &TelemetryRow, genes: &[GeneRow]) -> Result<()>;
}

/// Keeps nothing (campaign runs keep only their outcome).
pub struct Discard;

impl TelemetrySink for Discard {
    fn record(&mut self, _: &TelemetryRow, _: &[GeneRow]) -> Result<()> {
        Ok(())
    }
}

/// Keeps the rows in memory.
#[derive(Default)]
pub struct Collect {
    /// The periods so far.
    pub rows: Vec<TelemetryRow>,
    /// Their genes.
    pub genes: Vec<GeneRow>,
}

impl TelemetrySink for Collect {
    fn record(&mut self, row: &TelemetryRow, genes: &[GeneRow]) -> Result<()> {
        self.rows.push(row.clone());
        self.genes.extend_from_slice(genes);
        Ok(())
    }
}

/// `telemetry.csv`, `telemetry.jsonl` and `genes.csv` in a directory, each
/// row flushed as it is written; the rows are also kept for the report.
pub struct TelemetryFiles {
    csv: (csv::Writer<File>, PathBuf),
    jsonl: (BufWriter<File>, PathBuf),
    genes: (csv::Writer<BufWriter<File>>, PathBuf),
    /// The rows written.
    pub kept: Collect,
}

fn create(path: &Path) -> Result<File> {
    File::create(path).map_err(|e| DockError::io(path, e))
}

fn csv_error(path: &Path, e: csv::Error) -> DockError {
    DockError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl TelemetryFiles {
    /// Creates (replacing) the three files in `dir`.
    pub fn create(dir: &Path) -> Result<Self> {
        let csv_path = dir.join("telemetry.csv");
        let jsonl_path = dir.join("telemetry.jsonl");
        let genes_path = dir.join("genes.csv");
        Ok(TelemetryFiles {
            csv: (csv::Writer::from_writer(create(&csv_path)?), csv_path),
            jsonl: (BufWriter::new(create(&jsonl_path)?), jsonl_path),
            genes: (
                csv::Writer::from_writer(BufWriter::new(create(&genes_path)?)),
                genes_path,
            ),
            kept: Collect::default(),
        })
    }

    /// Flushes the genes' buffer (the per-period files are flushed per row).
    pub fn finish(&mut self) -> Result<()> {
        let (w, path) = (&mut self.genes.0, &self.genes.1);
        w.flush().map_err(|e| DockError::io(path, e))
    }
}

impl TelemetrySink for TelemetryFiles {
    fn record(&mut self, row: &TelemetryRow, genes: &[GeneRow]) -> Result<()> {
        let (w, path) = (&mut self.csv.0, &self.csv.1);
        w.serialize(row).map_err(|e| csv_error(path, e))?;
        w.flush().map_err(|e| DockError::io(path, e))?;
        let (w, path) = (&mut self.jsonl.0, &self.jsonl.1);
        serde_json::to_writer(&mut *w, row).map_err(|e| DockError::io(path, e.into()))?;
        w.write_all(b"\n").map_err(|e| DockError::io(path, e))?;
        w.flush().map_err(|e| DockError::io(path, e))?;
        let (w, path) = (&mut self.genes.0, &self.genes.1);
        for g in genes {
            w.serialize(g).map_err(|e| csv_error(path, e))?;
        }
        self.kept.record(row, genes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gene_statistics_are_the_population_mean_and_deviation() {
        let g = |x: f64| GeneRow {
            period: 0,
            t_s: 0.0,
            rank: 0,
            top: true,
            x_mm: x,
            y_mm: 2.0 * x,
            z_mm: 0.0,
            yaw_deg: 1.0,
            fitness: 0.5,
        };
        let (mean, std) = gene_statistics(&[g(1.0), g(3.0)]);
        assert_eq!(mean, [2.0, 4.0, 0.0, 1.0]);
        assert_eq!(std, [1.0, 2.0, 0.0, 0.0]);
        assert!(gene_statistics(&[]).0[0].is_nan());
    }
}
