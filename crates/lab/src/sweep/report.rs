//! The analysis a sweep writes beside its trials: the per-combination
//! statistics (`combinations.csv`), the equivalents of Tables 1 and 2
//! (`table1.csv`, `table2.csv`), the figures of [`super::figures`] and a
//! Markdown report (`report.md`) that sets them beside the paper's.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::analysis::{
    Combination, PAPER_TABLE1, best_of, combinations, optimum, paper_comparison, total_wall,
};
use super::config::{BudgetMode, SweepConfig};
use super::figures::figures;
use super::store::{TimingRecord, TrialRecord};
use crate::error::Result;
use crate::files::{CsvRow, fields, write_atomic, write_csv};

/// A row of `combinations.csv`: a combination's trials and quartiles.
#[derive(Serialize)]
struct CombinationRow {
    population: usize,
    #[serde(serialize_with = "fields::shortest")]
    selection_rate: f64,
    #[serde(serialize_with = "fields::shortest")]
    mutation_rate: f64,
    trials: usize,
    not_converged: usize,
    #[serde(serialize_with = "fields::fixed6")]
    median_s: f64,
    #[serde(serialize_with = "fields::fixed6")]
    q1_s: f64,
    #[serde(serialize_with = "fields::fixed6")]
    q3_s: f64,
}

impl From<&Combination> for CombinationRow {
    fn from(c: &Combination) -> Self {
        CombinationRow {
            population: c.population,
            selection_rate: c.selection_rate,
            mutation_rate: c.mutation_rate,
            trials: c.trials,
            not_converged: c.not_converged,
            median_s: c.seconds.median,
            q1_s: c.seconds.q1,
            q3_s: c.seconds.q3,
        }
    }
}

impl CsvRow for CombinationRow {
    const HEADER: &'static [&'static str] = &[
        "population",
        "selection_rate",
        "mutation_rate",
        "trials",
        "not_converged",
        "median_s",
        "q1_s",
        "q3_s",
    ];
}

/// A row of `table2.csv`, and the leading columns of `table1.csv`: the
/// fastest combination (of a population, or of all).
#[derive(Serialize)]
struct BestRow {
    population: usize,
    #[serde(serialize_with = "fields::shortest")]
    selection_rate: f64,
    #[serde(serialize_with = "fields::shortest")]
    mutation_rate: f64,
    #[serde(serialize_with = "fields::fixed6")]
    median_s: f64,
    #[serde(serialize_with = "fields::fixed6")]
    q1_s: f64,
    #[serde(serialize_with = "fields::fixed6")]
    q3_s: f64,
    not_converged: usize,
    trials: usize,
}

impl From<&Combination> for BestRow {
    fn from(c: &Combination) -> Self {
        BestRow {
            population: c.population,
            selection_rate: c.selection_rate,
            mutation_rate: c.mutation_rate,
            median_s: c.seconds.median,
            q1_s: c.seconds.q1,
            q3_s: c.seconds.q3,
            not_converged: c.not_converged,
            trials: c.trials,
        }
    }
}

const BEST_HEADER: [&str; 8] = [
    "population",
    "selection_rate",
    "mutation_rate",
    "median_s",
    "q1_s",
    "q3_s",
    "not_converged",
    "trials",
];

impl CsvRow for BestRow {
    const HEADER: &'static [&'static str] = &BEST_HEADER;
}

/// The trailing columns of `table1.csv`: the paper's combination for the
/// population as it fared here, with the Mann–Whitney p-value against the
/// fastest (empty where the paper has no such row).
#[derive(Serialize)]
struct PaperColumns {
    #[serde(serialize_with = "fields::opt_shortest")]
    paper_selection_rate: Option<f64>,
    #[serde(serialize_with = "fields::opt_shortest")]
    paper_mutation_rate: Option<f64>,
    #[serde(serialize_with = "fields::opt_shortest")]
    paper_s: Option<f64>,
    #[serde(serialize_with = "fields::opt_fixed6")]
    paper_combination_median_s: Option<f64>,
    paper_combination_not_converged: Option<usize>,
    #[serde(serialize_with = "fields::opt_fixed4")]
    mann_whitney_p: Option<f64>,
}

/// A row of `table1.csv`: a population's fastest combination, then the
/// paper's.
type Table1Row = (BestRow, PaperColumns);

impl CsvRow for Table1Row {
    const HEADER: &'static [&'static str] = &[
        BEST_HEADER[0],
        BEST_HEADER[1],
        BEST_HEADER[2],
        BEST_HEADER[3],
        BEST_HEADER[4],
        BEST_HEADER[5],
        BEST_HEADER[6],
        BEST_HEADER[7],
        "paper_selection_rate",
        "paper_mutation_rate",
        "paper_s",
        "paper_combination_median_s",
        "paper_combination_not_converged",
        "mann_whitney_p",
    ];
}

/// Seconds for a table: three decimals, or "never" past the horizon.
fn seconds(s: f64) -> String {
    if s.is_finite() {
        format!("{s:.3}")
    } else {
        "never".into()
    }
}

/// "median [q1, q3]" of a combination's seconds to converge.
fn spread(c: &Combination) -> String {
    let q = c.seconds;
    format!(
        "{} [{}, {}]",
        seconds(q.median),
        seconds(q.q1),
        seconds(q.q3)
    )
}

/// Writes `combinations.csv`, `table1.csv`, `table2.csv`, the figures and
/// `report.md` into `dir`.
pub(crate) fn write(
    dir: &Path,
    config: &SweepConfig,
    trials: &[TrialRecord],
    timings: &[TimingRecord],
) -> Result<()> {
    let combos = combinations(config, trials, timings);
    let rows: Vec<CombinationRow> = combos.iter().map(CombinationRow::from).collect();
    write_csv(&dir.join("combinations.csv"), &rows)?;
    let table1: Vec<Table1Row> = config
        .populations
        .iter()
        .filter_map(|&p| {
            let best = best_of(&combos, p)?;
            let paper = paper_comparison(&combos, p);
            let paper = PaperColumns {
                paper_selection_rate: paper.map(|(c, ..)| c.selection_rate),
                paper_mutation_rate: paper.map(|(c, ..)| c.mutation_rate),
                paper_s: paper.map(|(_, s, _)| s),
                paper_combination_median_s: paper.map(|(c, ..)| c.seconds.median),
                paper_combination_not_converged: paper.map(|(c, ..)| c.not_converged),
                mann_whitney_p: paper.and_then(|(.., p)| p),
            };
            Some((BestRow::from(best), paper))
        })
        .collect();
    write_csv(&dir.join("table1.csv"), &table1)?;
    let optimum = optimum(&combos);
    let table2: Vec<BestRow> = optimum.into_iter().map(BestRow::from).collect();
    write_csv(&dir.join("table2.csv"), &table2)?;

    let figures = figures(dir, config, &combos)?;
    write_atomic(
        &dir.join("report.md"),
        markdown(config, trials, &combos, optimum, timings, &figures),
    )
}

fn markdown(
    config: &SweepConfig,
    trials: &[TrialRecord],
    combos: &[Combination],
    optimum: Option<&Combination>,
    timings: &[TimingRecord],
    figures: &[String],
) -> String {
    let mut md = String::new();
    let budget = match config.budget {
        BudgetMode::Paper => "the paper's: the generations per 33 ms frame that its PC managed (Fig. 8, ≈ 370 / population)".to_string(),
        BudgetMode::Native => "this machine's: the generations it completes per 33 ms frame, measured at the start".to_string(),
    };
    let generations: Vec<String> = config
        .populations
        .iter()
        .filter_map(|&p| {
            let g = trials
                .iter()
                .find(|r| r.id.population == p)?
                .generations_per_frame;
            Some(format!("{p}: {g}"))
        })
        .collect();
    let _ = writeln!(md, "# RM-GA parameter sweep (section 5.3)\n");
    let _ = writeln!(
        md,
        "Section 5.1's static scene (marker 415 mm ahead, clear water, frames differing only by sensor noise), \
         RM-GA from a random population without seeding, {} trials per combination, a {} s horizon ({} frames), seed {}. \
         Budget: {budget} (population: generations per frame: {}). A trial converges at the first frame whose best \
         fitness reaches 0.6; trials that never do count as slower than any that do. Compute time of all trials: {:.1} s.\n",
        config.trials,
        config.horizon_s,
        config.frames(),
        config.seed,
        generations.join(", "),
        total_wall(timings).as_secs_f64()
    );
    let _ = writeln!(
        md,
        "## Table 1: the fastest combination of each population\n"
    );
    let _ = writeln!(
        md,
        "| population | seadock: selection, mutation | median [IQR] s | not converged | paper: selection, mutation | paper: time s | paper's combination here: median [IQR] s, not converged | Mann–Whitney p | verdict |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for &p in &config.populations {
        let Some(best) = best_of(combos, p) else {
            continue;
        };
        let ours = format!(
            "| {p} | {}, {} | {} | {}/{} |",
            best.selection_rate,
            best.mutation_rate,
            spread(best),
            best.not_converged,
            best.trials
        );
        let theirs = match (
            PAPER_TABLE1.iter().find(|r| r.0 == p),
            paper_comparison(combos, p),
        ) {
            (Some(&(_, s, m, t)), Some((c, _, pv))) => {
                let same = c.selection_rate == best.selection_rate
                    && c.mutation_rate == best.mutation_rate;
                let verdict = match pv {
                    _ if same => "same combination".to_string(),
                    Some(v) if v < 0.05 => {
                        format!("seadock's is faster beyond the noise (p = {v:.3})")
                    }
                    Some(v) => format!("within the noise (p = {v:.2})"),
                    None => "no difference measurable".to_string(),
                };
                format!(
                    " {s}, {m} | {t} | {}, {}/{} | {} | {verdict} |",
                    spread(c),
                    c.not_converged,
                    c.trials,
                    pv.map_or("–".into(), |v| format!("{v:.3}"))
                )
            }
            _ => " – | – | – | – | – |".to_string(),
        };
        let _ = writeln!(md, "{ours}{theirs}");
    }
    let _ = writeln!(md, "\n## Table 2: the optimum\n");
    match optimum {
        Some(o) => {
            let _ = writeln!(
                md,
                "seadock: population {}, selection rate {}, mutation rate {}: median [IQR] {} s, {}/{} not converged. \
                 The paper (Table 2): population 40, selection rate 0.6, mutation rate 0.1, 0.125 s.\n",
                o.population,
                o.selection_rate,
                o.mutation_rate,
                spread(o),
                o.not_converged,
                o.trials
            );
        }
        None => md.push_str("No trial ran.\n\n"),
    }
    let _ = writeln!(md, "## Figures\n");
    for f in figures {
        let _ = writeln!(md, "![{f}]({f})\n");
    }
    let _ = writeln!(md, "## Every combination\n");
    let _ = writeln!(
        md,
        "| population | selection | mutation | median s | IQR s | not converged | median compute ms/trial |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for c in combos {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {}–{} | {}/{} | {} |",
            c.population,
            c.selection_rate,
            c.mutation_rate,
            seconds(c.seconds.median),
            seconds(c.seconds.q1),
            seconds(c.seconds.q3),
            c.not_converged,
            c.trials,
            c.wall_ms_median.map_or("–".into(), |w| format!("{w:.1}"))
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::tests::assert_header;
    use crate::stats::Quartiles;

    #[test]
    fn table_headers_name_their_columns() {
        let c = Combination {
            population: 40,
            selection_rate: 0.6,
            mutation_rate: 0.1,
            trials: 2,
            not_converged: 1,
            seconds: Quartiles {
                q1: 0.5,
                median: 0.5,
                q3: f64::INFINITY,
            },
            samples: vec![0.5, f64::INFINITY],
            wall_ms_median: None,
            median_curve: vec![0.6],
        };
        assert_header(&CombinationRow::from(&c));
        assert_header(&BestRow::from(&c));
        let paper = PaperColumns {
            paper_selection_rate: Some(0.6),
            paper_mutation_rate: Some(0.1),
            paper_s: Some(0.125),
            paper_combination_median_s: Some(0.5),
            paper_combination_not_converged: Some(1),
            mann_whitney_p: None,
        };
        assert_header(&(BestRow::from(&c), paper));
    }
}
