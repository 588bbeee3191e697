//! The analysis a sweep writes beside its trials: the per-combination
//! statistics (`combinations.csv`), the equivalents of Tables 1 and 2
//! (`table1.csv`, `table2.csv`), the figures of [`super::figures`] and a
//! Markdown report (`report.md`) that sets them beside the paper's.

use std::fmt::Write as _;
use std::path::Path;

use super::analysis::{
    Combination, PAPER_TABLE1, best_of, combinations, optimum, paper_comparison, total_wall,
};
use super::config::{BudgetMode, SweepConfig};
use super::figures::figures;
use super::store::{TimingRecord, TrialRecord};
use crate::error::{Error, Result};

/// Seconds for a table: three decimals, or "never" past the horizon.
fn seconds(s: f64) -> String {
    if s.is_finite() {
        format!("{s:.3}")
    } else {
        "never".into()
    }
}

/// The quartiles of a combination's seconds to converge as CSV fields
/// `median,q1,q3`.
fn quartile_fields(c: &Combination) -> String {
    let q = c.seconds;
    format!("{:.6},{:.6},{:.6}", q.median, q.q1, q.q3)
}

/// The leading fields of `table1.csv` and `table2.csv`:
/// `population,selection_rate,mutation_rate,median_s,q1_s,q3_s,not_converged,trials`.
fn combination_fields(c: &Combination) -> String {
    format!(
        "{},{},{},{},{},{}",
        c.population,
        c.selection_rate,
        c.mutation_rate,
        quartile_fields(c),
        c.not_converged,
        c.trials
    )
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
pub fn write(
    dir: &Path,
    config: &SweepConfig,
    trials: &[TrialRecord],
    timings: &[TimingRecord],
) -> Result<()> {
    let combos = combinations(config, trials, timings);
    let save = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))
    };
    let mut csv = String::from(
        "population,selection_rate,mutation_rate,trials,not_converged,median_s,q1_s,q3_s\n",
    );
    for c in &combos {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{}",
            c.population,
            c.selection_rate,
            c.mutation_rate,
            c.trials,
            c.not_converged,
            quartile_fields(c)
        );
    }
    save("combinations.csv", csv)?;

    let mut table1 = String::from(
        "population,selection_rate,mutation_rate,median_s,q1_s,q3_s,not_converged,trials,paper_selection_rate,paper_mutation_rate,paper_s,paper_combination_median_s,paper_combination_not_converged,mann_whitney_p\n",
    );
    for &p in &config.populations {
        let Some(best) = best_of(&combos, p) else {
            continue;
        };
        let _ = write!(table1, "{}", combination_fields(best));
        match (
            PAPER_TABLE1.iter().find(|r| r.0 == p),
            paper_comparison(&combos, p),
        ) {
            (Some((_, s, m, t)), Some((theirs, _, pv))) => {
                let pv = pv.map_or(String::new(), |v| format!("{v:.4}"));
                let _ = writeln!(
                    table1,
                    ",{s},{m},{t},{:.6},{},{pv}",
                    theirs.seconds.median, theirs.not_converged
                );
            }
            _ => table1.push_str(",,,,,,\n"),
        }
    }
    save("table1.csv", table1)?;

    let optimum = optimum(&combos);
    let mut table2 = String::from(
        "population,selection_rate,mutation_rate,median_s,q1_s,q3_s,not_converged,trials\n",
    );
    if let Some(o) = optimum {
        let _ = writeln!(table2, "{}", combination_fields(o));
    }
    save("table2.csv", table2)?;

    let figures = figures(dir, config, &combos)?;
    save(
        "report.md",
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
