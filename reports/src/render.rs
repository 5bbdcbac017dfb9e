//! A [`Report`] written out: report.md (tables, SVGs beside it), report.csv (one row per
//! group), report.json (everything, per-trial errors included) and report.html (one
//! self-contained file, SVGs inline).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::record::Outcome;
use crate::report::{GroupRow, Report};
use crate::svg::{distribution_chart, escape, success_chart};

/// The charts, by file name.
pub fn charts(report: &Report) -> Vec<(&'static str, String)> {
    let success: Vec<_> = report
        .groups
        .iter()
        .map(|g| (g.key.label(), g.success_rate, g.wilson_low, g.wilson_high))
        .collect();
    let series = |f: fn(&GroupRow) -> &Vec<f64>| -> Vec<(String, Vec<f64>)> {
        report
            .groups
            .iter()
            .filter(|g| !f(g).is_empty())
            .map(|g| (g.key.label(), f(g).clone()))
            .collect()
    };
    let mut out = vec![
        (
            "success.svg",
            success_chart("Success rate per part, backend and policy", &success),
        ),
        (
            "translation_error.svg",
            distribution_chart(
                "Hole estimate error, translation (mean of |x|, |y|)",
                "mm",
                &series(|g| &g.translation_errors_mm),
            ),
        ),
        (
            "rotation_error.svg",
            distribution_chart(
                "Hole estimate error, rotation (mean of |alpha|, |beta|, |gamma|)",
                "deg",
                &series(|g| &g.rotation_errors_deg),
            ),
        ),
    ];
    let registration = series(|g| &g.registration_times_ms);
    if !registration.is_empty() {
        out.push((
            "registration_time.svg",
            distribution_chart("Registration time per trial", "ms", &registration),
        ));
    }
    out
}

fn pct(v: f64) -> String {
    format!("{:.1}", 100.0 * v)
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".into()
    }
}

/// Rows of the groups table: header, then one per group (shared by md and html).
fn group_table(report: &Report) -> Vec<Vec<String>> {
    let mut rows = vec![
        [
            "part",
            "clearance mm",
            "backend",
            "policy",
            "pipeline",
            "trials",
            "success %",
            "95 % CI",
            "inserted",
            "jammed",
            "timeout",
            "sim_fault",
            "error",
            "est. err mm",
            "est. err deg",
            "max pen mm",
            "wall s/trial",
            "reg. ms mean / p95",
            "both sides in tilt %",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for g in &report.groups {
        let mut row = vec![
            g.key.part.clone(),
            num(g.clearance_mm, 1),
            g.key.backend.clone(),
            g.key.policy.clone(),
            g.pipeline.clone(),
            g.trials.to_string(),
            pct(g.success_rate),
            format!("{}–{}", pct(g.wilson_low), pct(g.wilson_high)),
        ];
        for o in Outcome::ALL {
            row.push(g.outcomes.get(o.name()).copied().unwrap_or(0).to_string());
        }
        row.extend([
            num(g.translation_mae_mm, 3),
            num(g.rotation_mae_deg, 2),
            num(g.max_penetration_mm, 4),
            num(g.wall_time_per_trial_s, 1),
            if g.registration_times_ms.is_empty() {
                "–".into()
            } else {
                format!(
                    "{} / {}",
                    num(g.registration_mean_ms, 1),
                    num(g.registration_p95_ms, 1)
                )
            },
            g.observed_both_sides_tilt.map_or_else(|| "–".into(), pct),
        ]);
        rows.push(row);
    }
    rows
}

/// A p-value with three decimals, or in scientific notation below 0.001 (where three
/// decimals would read as zero).
fn p_value(p: f64) -> String {
    if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

fn paired_table(report: &Report) -> Vec<Vec<String>> {
    let mut rows = vec![
        [
            "part",
            "backend",
            "strategy",
            "pairs",
            "both inserted",
            "direct only",
            "strategy only",
            "neither",
            "McNemar p (exact)",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for p in &report.paired {
        rows.push(vec![
            p.part.clone(),
            p.backend.clone(),
            p.strategy.clone(),
            p.pairs.to_string(),
            p.both.to_string(),
            p.direct_only.to_string(),
            p.strategy_only.to_string(),
            p.neither.to_string(),
            p_value(p.mcnemar_p),
        ]);
    }
    rows
}

fn markdown_table(out: &mut String, rows: &[Vec<String>]) {
    for (i, row) in rows.iter().enumerate() {
        let _ = writeln!(out, "| {} |", row.join(" | "));
        if i == 0 {
            let _ = writeln!(out, "|{}", " --- |".repeat(row.len()));
        }
    }
}

const ABOUT: &str = "Success is full depth within tolerance, inside the time limit and below the jam \
force. Intervals are 95 % Wilson score intervals. The paired table counts trials that both \
policies ran on the same draw; McNemar's exact test asks whether the discordant pairs \
favour one policy more than chance would. Estimate errors are those of the final hole \
estimate over all trials: the baseline keeps the nominal pose, so its error is the draw, and \
a manifold trial whose search failed keeps it too (the run's Table I averages registered \
trials only).";

pub fn markdown(report: &Report) -> String {
    let mut out = String::from("# Insertion report\n\n");
    let _ = writeln!(out, "Runs: {}\n", report.runs.join(", "));
    let _ = writeln!(out, "{ABOUT}\n\n## Success per part, backend and policy\n");
    markdown_table(&mut out, &group_table(report));
    if !report.paired.is_empty() {
        out.push_str("\n## Paired outcomes (each strategy vs direct)\n\n");
        markdown_table(&mut out, &paired_table(report));
    }
    out.push_str("\n## Plots\n\n");
    for (name, _) in charts(report) {
        let _ = writeln!(out, "![{name}]({name})\n");
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

pub fn csv(report: &Report) -> String {
    let mut out = String::from(
        "part,clearance_mm,backend,policy,trials,inserted,success_rate,wilson_low,wilson_high,\
         jammed,timeout,sim_fault,error,translation_mae_mm,rotation_mae_deg,max_penetration_mm,\
         wall_time_per_trial_s,sim_time_per_trial_s,registration_mean_ms,registration_p95_ms,\
         pipeline\n",
    );
    for g in &report.groups {
        let count = |o: Outcome| g.outcomes.get(o.name()).copied().unwrap_or(0);
        let fields = [
            csv_field(&g.key.part),
            g.clearance_mm.to_string(),
            csv_field(&g.key.backend),
            csv_field(&g.key.policy),
            g.trials.to_string(),
            g.inserted.to_string(),
            g.success_rate.to_string(),
            g.wilson_low.to_string(),
            g.wilson_high.to_string(),
            count(Outcome::Jammed).to_string(),
            count(Outcome::Timeout).to_string(),
            count(Outcome::SimFault).to_string(),
            count(Outcome::Error).to_string(),
            g.translation_mae_mm.to_string(),
            g.rotation_mae_deg.to_string(),
            g.max_penetration_mm.to_string(),
            g.wall_time_per_trial_s.to_string(),
            g.sim_time_per_trial_s.to_string(),
            g.registration_mean_ms.to_string(),
            g.registration_p95_ms.to_string(),
            csv_field(&g.pipeline),
        ];
        let _ = writeln!(out, "{}", fields.join(","));
    }
    out
}

fn html_table(out: &mut String, rows: &[Vec<String>]) {
    out.push_str("<table>");
    for (i, row) in rows.iter().enumerate() {
        let cell = if i == 0 { "th" } else { "td" };
        out.push_str("<tr>");
        for v in row {
            let _ = write!(out, "<{cell}>{}</{cell}>", escape(v));
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
}

/// One well-formed (XHTML-style) file: styles and SVGs inline, nothing fetched.
pub fn html(report: &Report) -> String {
    let mut out = String::from(
        "<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\"><head><meta charset=\"utf-8\"/>\
         <title>Insertion report</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}\
         table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}\
         th{background:#f3f3f3}td:nth-child(-n+4){text-align:left}</style></head><body><h1>Insertion report</h1>",
    );
    let _ = write!(
        out,
        "<p>Runs: {}</p><p>{}</p><h2>Success per part, backend and policy</h2>",
        escape(&report.runs.join(", ")),
        escape(ABOUT)
    );
    html_table(&mut out, &group_table(report));
    if !report.paired.is_empty() {
        out.push_str("<h2>Paired outcomes (each strategy vs direct)</h2>");
        html_table(&mut out, &paired_table(report));
    }
    out.push_str("<h2>Plots</h2>");
    for (_, svg) in charts(report) {
        let _ = write!(out, "<figure>{svg}</figure>");
    }
    out.push_str("</body></html>\n");
    out
}

/// Writes every format into `dir`; returns the files written.
pub fn write_all(report: &Report, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let json = serde_json::to_string_pretty(report).map_err(std::io::Error::other)? + "\n";
    let mut files = vec![
        ("report.md", markdown(report)),
        ("report.csv", csv(report)),
        ("report.json", json),
        ("report.html", html(report)),
    ];
    files.extend(charts(report).into_iter().map(|(n, s)| (n, s + "\n")));
    let mut written = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_small_p_value_is_not_printed_as_zero() {
        assert_eq!(super::p_value(0.774_2), "0.774");
        assert_eq!(super::p_value(1.2e-7), "1.2e-7");
        assert_eq!(super::p_value(1.0), "1.000");
    }
}
