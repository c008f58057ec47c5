//! `target/verify/report.md`: the table of every figure, grouped by case,
//! with the cases' plots (profiles against exact solutions, log-log
//! convergence with fitted slopes, stability curves) as SVG files beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hydrokit::output::{plot_svg, Curve, Panel, Scale, Style};

use super::{fmt_num, fmt_threshold, Row};

/// One SVG figure of the report.
#[derive(Debug, Clone)]
pub struct Plot {
    /// The case that made it (set by the driver).
    pub case: String,
    /// File name inside the report folder, e.g. `sph-sod-profile.svg`.
    pub file: String,
    /// Title drawn on the figure.
    pub title: String,
    /// Label of the shared x axis.
    pub x_label: String,
    /// The panels, stacked.
    pub panels: Vec<Panel>,
    /// The line under the figure in the report.
    pub caption: String,
}

/// A log-log convergence panel: each `(label, ns, errors, slope)` as
/// markers joined by lines, with the fitted power law `c N^(−slope)`
/// through the data's geometric mean drawn as a line.
pub fn convergence_panel(y_label: &str, series: &[(String, Vec<usize>, Vec<f64>, f64)]) -> Panel {
    let mut curves = Vec::new();
    for (label, ns, errs, slope) in series {
        let x: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
        let m = x.len() as f64;
        let (lx, ly) = (
            x.iter().map(|v| v.ln()).sum::<f64>() / m,
            errs.iter().map(|v| v.ln()).sum::<f64>() / m,
        );
        let fit: Vec<f64> = x
            .iter()
            .map(|v| (ly - slope * (v.ln() - lx)).exp())
            .collect();
        curves.push(Curve::new(
            &format!("{label} (slope {slope:.2})"),
            x.clone(),
            errs.clone(),
            Style::LineMarkers,
        ));
        curves.push(Curve::new("", x, fit, Style::Line));
    }
    Panel::new(y_label, curves).with_scales(Scale::Log, Scale::Log)
}

/// Writes the SVGs and `report.md` into `dir`; returns the report's path.
pub fn write(
    dir: &Path,
    mode: &str,
    elapsed: f64,
    rows: &[Row],
    timings: &[(String, f64)],
    plots: &[Plot],
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let mut md = String::new();
    let passed = rows.iter().filter(|r| r.passes() == Some(true)).count();
    let failed = rows.iter().filter(|r| r.passes() == Some(false)).count();
    let _ = writeln!(md, "# hydrokit verification report\n");
    let _ = writeln!(
        md,
        "Mode: {mode}; {} cases in {elapsed:.1} s; **{passed} passed, {failed} failed**, {} reported without a threshold.\n",
        timings.len(),
        rows.len() - passed - failed
    );
    let _ = writeln!(
        md,
        "Every judged figure states its tolerance and where the tolerance comes from; a reported figure (`-`) is measured for the reader.\n"
    );
    for (case, seconds) in timings {
        let _ = writeln!(md, "## {case} ({seconds:.1} s)\n");
        let _ = writeln!(md, "| figure | value | tolerance | result | basis |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        for row in rows.iter().filter(|r| &r.case == case) {
            let result = match row.passes() {
                Some(true) => "pass",
                Some(false) => "**FAIL**",
                None => "-",
            };
            match &row.figure {
                Ok(f) => {
                    let _ = writeln!(
                        md,
                        "| {} | {} | {} | {result} | {} |",
                        cell(&f.name),
                        fmt_num(f.value),
                        cell(&fmt_threshold(f.threshold)),
                        cell(f.basis)
                    );
                }
                Err(msg) => {
                    let _ = writeln!(md, "| run | error | - | {result} | {} |", cell(msg));
                }
            }
        }
        let _ = writeln!(md);
        for plot in plots.iter().filter(|p| &p.case == case) {
            match plot_svg(
                &dir.join(&plot.file),
                &plot.title,
                &plot.x_label,
                &plot.panels,
            ) {
                Ok(()) => {
                    let _ = writeln!(
                        md,
                        "![{}]({})\n\n*{}*\n",
                        plot.title, plot.file, plot.caption
                    );
                }
                Err(e) => {
                    let _ = writeln!(md, "(plot {} not drawn: {e})\n", plot.file);
                }
            }
        }
    }
    let path = dir.join("report.md");
    std::fs::write(&path, md).map_err(|e| e.to_string())?;
    Ok(path)
}

/// A table cell: pipes escaped.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}
