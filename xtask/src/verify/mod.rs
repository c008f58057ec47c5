//! The verification suite: each case prepares its set-up, runs, and analyses
//! the outcome into figures, each with its threshold and the reason for it.
//!
//! A new case is a type implementing [`Case`] plus one line in [`registry`];
//! the driver, the table and the exit status need no change.

mod grid;
mod kernel;
mod mesh;
mod report;
mod sph;

pub use sph::{drive, scene};

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

/// How much of each sweep to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The reduced sweep CI runs (`--quick`).
    Quick,
    /// Every resolution and sample.
    Full,
}

/// Command-line options of `cargo xtask verify`.
#[derive(Debug, Default)]
pub struct Options {
    quick: bool,
    cases: Vec<String>,
    list: bool,
    tolerances: bool,
}

impl Options {
    /// Parses the arguments after `verify`.
    pub fn parse(args: &[String]) -> Result<Self, String> {
        let mut opts = Options::default();
        let mut it = args.iter();
        while let Some(arg) = it.next() {
            match arg.as_str() {
                "--quick" => opts.quick = true,
                "--list" => opts.list = true,
                "--tolerances" => opts.tolerances = true,
                "--case" => match it.next() {
                    Some(name) => opts.cases.push(name.clone()),
                    None => return Err("--case needs a NAME".into()),
                },
                other => return Err(format!("unknown argument `{other}`")),
            }
        }
        Ok(opts)
    }
}

/// What a figure must satisfy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// value ≤ limit (errors).
    AtMost(f64),
    /// value ≥ limit (rates, minima).
    AtLeast(f64),
    /// |value − expected| ≤ tol (published figures).
    Within {
        /// The reference value.
        expected: f64,
        /// The allowed deviation.
        tol: f64,
    },
    /// Reported for the reader, not judged.
    Report,
}

/// One measured number with its threshold and where the threshold comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// What was measured, e.g. `3-D |∫W dV − 1|`.
    pub name: String,
    /// The measurement.
    pub value: f64,
    /// What it must satisfy.
    pub threshold: Threshold,
    /// Why this threshold: the method's order, a published figure, round-off.
    pub basis: &'static str,
}

/// A tolerance a case declares: the threshold its judged figures of one
/// kind must meet and where it comes from. Judged figures are made from
/// these ([`Tol::figure`]), the driver refuses a judged figure whose
/// threshold is not declared, and the declared list is an insta snapshot,
/// so a tolerance cannot loosen or disappear without a reviewed change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tol {
    /// Which figures it judges, e.g. `plateau rho / exact - 1`.
    pub what: &'static str,
    /// What they must satisfy.
    pub threshold: Threshold,
    /// Why: the method's order, a published figure, round-off.
    pub basis: &'static str,
}

impl Tol {
    /// A declared tolerance.
    pub const fn new(what: &'static str, threshold: Threshold, basis: &'static str) -> Self {
        Self {
            what,
            threshold,
            basis,
        }
    }

    /// A figure judged against this tolerance.
    pub fn figure(&self, name: impl Into<String>, value: f64) -> Figure {
        Figure {
            name: name.into(),
            value,
            threshold: self.threshold,
            basis: self.basis,
        }
    }
}

impl Figure {
    /// A figure reported for the reader, not judged.
    pub fn report(name: impl Into<String>, value: f64, basis: &'static str) -> Self {
        Figure {
            name: name.into(),
            value,
            threshold: Threshold::Report,
            basis,
        }
    }

    /// `Some(pass)` for judged figures, `None` for reported ones. NaN fails.
    pub fn passes(&self) -> Option<bool> {
        let v = self.value;
        match self.threshold {
            Threshold::AtMost(limit) => Some(v <= limit),
            Threshold::AtLeast(limit) => Some(v >= limit),
            Threshold::Within { expected, tol } => Some((v - expected).abs() <= tol),
            Threshold::Report => None,
        }
    }
}

/// A verification case in the Athena++ regression-suite shape:
/// prepare → run → analyse, with the thresholds in `analyse`.
pub trait Case {
    /// What `prepare` builds (initial conditions, parameters, sample points).
    type Setup;
    /// What `run` hands to `analyse`.
    type Outcome;
    /// Unique name, `group/item`, matched by `--case`.
    fn name(&self) -> String;
    /// The tolerances its judged figures use.
    fn tolerances(&self) -> Vec<Tol>;
    /// Whether `--quick` runs it (false: full run only).
    fn quick(&self) -> bool {
        true
    }
    /// Builds the set-up for the mode.
    fn prepare(&self, mode: Mode) -> Self::Setup;
    /// Does the work.
    fn run(&self, setup: Self::Setup) -> Result<Self::Outcome, String>;
    /// Turns the outcome into judged figures.
    fn analyse(&self, outcome: &Self::Outcome) -> Vec<Figure>;
}

/// What a case leaves for the report besides its figures: plots.
#[derive(Debug, Default)]
pub struct Extras {
    /// Plots for `target/verify/report.md`.
    pub plots: Vec<report::Plot>,
}

/// A case whose run measures and judges in one function (for cases whose
/// figures are computed as they are measured): `run` returns the figures,
/// made from the declared tolerances, and may add plots to the report.
pub struct Simple {
    name: &'static str,
    tolerances: &'static [Tol],
    quick: bool,
    body: Body,
}

/// The function of a [`Simple`] case.
pub type Body = fn(Mode, &mut Extras) -> Result<Vec<Figure>, String>;

impl Simple {
    /// A case named `name`, judged by `tolerances`, running `body`, part
    /// of `--quick`.
    pub fn new(name: &'static str, tolerances: &'static [Tol], body: Body) -> Self {
        Self {
            name,
            tolerances,
            quick: true,
            body,
        }
    }

    /// The same, run only in the full suite.
    pub fn full_only(name: &'static str, tolerances: &'static [Tol], body: Body) -> Self {
        Self {
            quick: false,
            ..Self::new(name, tolerances, body)
        }
    }
}

/// Object-safe face of a case, so the registry can hold mixed cases.
pub trait Runnable {
    /// The case's name.
    fn name(&self) -> String;
    /// The tolerances its judged figures use.
    fn tolerances(&self) -> Vec<Tol>;
    /// Whether `--quick` runs it.
    fn quick(&self) -> bool;
    /// prepare, run, analyse.
    fn execute(&self, mode: Mode, extras: &mut Extras) -> Result<Vec<Figure>, String>;
}

impl<C: Case> Runnable for C {
    fn name(&self) -> String {
        Case::name(self)
    }
    fn tolerances(&self) -> Vec<Tol> {
        Case::tolerances(self)
    }
    fn quick(&self) -> bool {
        Case::quick(self)
    }
    fn execute(&self, mode: Mode, _extras: &mut Extras) -> Result<Vec<Figure>, String> {
        let setup = self.prepare(mode);
        let outcome = self.run(setup)?;
        Ok(self.analyse(&outcome))
    }
}

impl Runnable for Simple {
    fn name(&self) -> String {
        self.name.to_string()
    }
    fn tolerances(&self) -> Vec<Tol> {
        self.tolerances.to_vec()
    }
    fn quick(&self) -> bool {
        self.quick
    }
    fn execute(&self, mode: Mode, extras: &mut Extras) -> Result<Vec<Figure>, String> {
        (self.body)(mode, extras)
    }
}

/// Checks a case's figures against its declared tolerances: a judged
/// figure with an undeclared threshold, or a declared tolerance that no
/// figure used, is an error message each.
pub fn audit(tolerances: &[Tol], figures: &[Figure]) -> Vec<String> {
    let mut problems = Vec::new();
    for f in figures.iter().filter(|f| f.threshold != Threshold::Report) {
        if !tolerances
            .iter()
            .any(|t| t.threshold == f.threshold && t.basis == f.basis)
        {
            problems.push(format!(
                "figure `{}` is judged against an undeclared tolerance {} ({})",
                f.name,
                fmt_threshold(f.threshold),
                f.basis
            ));
        }
    }
    for t in tolerances {
        if !figures
            .iter()
            .any(|f| t.threshold == f.threshold && t.basis == f.basis)
        {
            problems.push(format!(
                "declared tolerance `{}` ({}) judged no figure",
                t.what,
                fmt_threshold(t.threshold)
            ));
        }
    }
    problems
}

/// The declared tolerances of every case as a table: the insta snapshot
/// that keeps them from loosening silently.
pub fn tolerance_table(cases: &[Box<dyn Runnable>]) -> String {
    let mut out = String::new();
    for case in cases {
        let _ = writeln!(
            out,
            "{}{}",
            case.name(),
            if case.quick() {
                ""
            } else {
                "  [full run only]"
            }
        );
        for t in case.tolerances() {
            let _ = writeln!(
                out,
                "    {}: {}  ({})",
                t.what,
                fmt_threshold(t.threshold),
                t.basis
            );
        }
    }
    out
}

/// Every case, in the order they are printed.
pub fn registry() -> Vec<Box<dyn Runnable>> {
    let mut cases: Vec<Box<dyn Runnable>> = Vec::new();
    kernel::register(&mut cases);
    grid::register(&mut cases);
    mesh::register(&mut cases);
    sph::register(&mut cases);
    cases
}

/// Least-squares slope of log(error) against log(1/N): the convergence
/// order of a resolution sweep.
pub fn slope(ns: &[usize], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = ns.iter().map(|&n| (1.0 / n as f64).ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let m = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// One table row: the case it came from and the figure (or the run error).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The case name.
    pub case: String,
    /// The figure, or `Err` with the message of a case that failed to run.
    pub figure: Result<Figure, String>,
}

impl Row {
    fn passes(&self) -> Option<bool> {
        match &self.figure {
            Ok(f) => f.passes(),
            Err(_) => Some(false),
        }
    }
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_finite() && (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.3e}")
    }
}

fn fmt_threshold(t: Threshold) -> String {
    match t {
        Threshold::AtMost(l) => format!("<= {}", fmt_num(l)),
        Threshold::AtLeast(l) => format!(">= {}", fmt_num(l)),
        Threshold::Within { expected, tol } => {
            format!("{} ± {}", fmt_num(expected), fmt_num(tol))
        }
        Threshold::Report => "(reported)".into(),
    }
}

/// Renders the rows as an aligned text table followed by the closing count
/// line `verify: N passed, M failed`.
pub fn render(rows: &[Row]) -> String {
    let header = ["case", "figure", "value", "tolerance", "result", "basis"];
    let cells: Vec<[String; 6]> = rows
        .iter()
        .map(|row| {
            let result = match row.passes() {
                Some(true) => "pass",
                Some(false) => "FAIL",
                None => "-",
            }
            .to_string();
            match &row.figure {
                Ok(f) => [
                    row.case.clone(),
                    f.name.clone(),
                    fmt_num(f.value),
                    fmt_threshold(f.threshold),
                    result,
                    f.basis.to_string(),
                ],
                Err(msg) => [
                    row.case.clone(),
                    "run".into(),
                    "error".into(),
                    "-".into(),
                    result,
                    msg.clone(),
                ],
            }
        })
        .collect();
    let mut width = header.map(|h| h.chars().count());
    for c in &cells {
        for (w, s) in width.iter_mut().zip(c) {
            *w = (*w).max(s.chars().count());
        }
    }
    let mut out = String::new();
    let line = |out: &mut String, c: &[String]| {
        let mut s = String::new();
        for (i, (cell, w)) in c.iter().zip(width).enumerate() {
            if i + 1 == c.len() {
                s.push_str(cell);
            } else {
                let pad = w - cell.chars().count();
                s.push_str(cell);
                s.extend(std::iter::repeat_n(' ', pad + 2));
            }
        }
        let _ = writeln!(out, "{}", s.trim_end());
    };
    line(&mut out, &header.map(String::from));
    line(&mut out, &width.map(|w| "-".repeat(w)));
    for c in &cells {
        line(&mut out, c);
    }
    let passed = rows.iter().filter(|r| r.passes() == Some(true)).count();
    let failed = rows.iter().filter(|r| r.passes() == Some(false)).count();
    let reported = rows.iter().filter(|r| r.passes().is_none()).count();
    let _ = writeln!(out, "\n{reported} figures reported without a threshold");
    let _ = writeln!(out, "verify: {passed} passed, {failed} failed");
    out
}

/// Runs the selected cases, prints the table and writes
/// `target/verify/report.md`; exit status 1 on a failure.
pub fn main(opts: &Options) -> ExitCode {
    let all = registry();
    if opts.list {
        for case in &all {
            let tag = if case.quick() {
                ""
            } else {
                "  (full run only)"
            };
            println!("{}{tag}", case.name());
        }
        return ExitCode::SUCCESS;
    }
    if opts.tolerances {
        print!("{}", tolerance_table(&all));
        return ExitCode::SUCCESS;
    }
    let selected: Vec<_> = all
        .iter()
        .filter(|c| opts.cases.is_empty() || opts.cases.iter().any(|n| c.name().contains(n)))
        .collect();
    if selected.is_empty() {
        let known: Vec<_> = all.iter().map(|c| c.name()).collect();
        eprintln!(
            "error: no case matches {:?}; known cases: {}",
            opts.cases,
            known.join(", ")
        );
        return ExitCode::from(2);
    }
    let mode = if opts.quick { Mode::Quick } else { Mode::Full };
    let start = Instant::now();
    let mut rows = Vec::new();
    let mut extras = Extras::default();
    let mut timings = Vec::new();
    let mut skipped = Vec::new();
    for case in selected {
        let name = case.name();
        // A case named with --case runs whatever the mode.
        if mode == Mode::Quick && !case.quick() && opts.cases.is_empty() {
            skipped.push(name);
            continue;
        }
        let t0 = Instant::now();
        let plots_before = extras.plots.len();
        eprintln!("verify: {name} ...");
        // A panic anywhere in a case is a failure of that case, not of the
        // suite: the other cases still run and report.
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            case.execute(mode, &mut extras)
        }))
        .unwrap_or_else(|p| {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panicked: {msg}"))
        });
        match result {
            Ok(figures) => {
                let problems = audit(&case.tolerances(), &figures);
                rows.extend(figures.into_iter().map(|f| Row {
                    case: name.clone(),
                    figure: Ok(f),
                }));
                rows.extend(problems.into_iter().map(|p| Row {
                    case: name.clone(),
                    figure: Err(p),
                }));
            }
            Err(msg) => rows.push(Row {
                case: name.clone(),
                figure: Err(msg),
            }),
        }
        for plot in &mut extras.plots[plots_before..] {
            plot.case = name.clone();
        }
        timings.push((name, t0.elapsed().as_secs_f64()));
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mode_name = if opts.quick { "quick" } else { "full" };
    // The count line closes the output, so the mode goes first.
    println!(
        "mode: {mode_name}, {} cases, {elapsed:.1} s\n",
        timings.len()
    );
    if !skipped.is_empty() {
        println!("full run only, skipped: {}\n", skipped.join(", "));
    }
    let table = render(&rows);
    let dir = std::path::Path::new("target/verify");
    match report::write(dir, mode_name, elapsed, &rows, &timings, &extras.plots) {
        Ok(path) => eprintln!("verify: report in {}", path.display()),
        Err(e) => rows.push(Row {
            case: "report".into(),
            figure: Err(format!("cannot write {}: {e}", dir.display())),
        }),
    }
    print!("{table}");
    if rows.iter().any(|r| r.passes() == Some(false)) {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig(name: &str, value: f64, threshold: Threshold) -> Figure {
        Figure {
            name: name.into(),
            value,
            threshold,
            basis: "test",
        }
    }

    /// The registered cases: one cannot disappear without this changing.
    #[test]
    fn case_list() {
        let names: Vec<String> = registry().iter().map(|c| c.name()).collect();
        insta::assert_snapshot!(names.join("\n"));
    }

    #[test]
    fn thresholds_judge_and_nan_fails() {
        assert_eq!(
            fig("a", 1e-12, Threshold::AtMost(1e-10)).passes(),
            Some(true)
        );
        assert_eq!(
            fig("a", 1e-9, Threshold::AtMost(1e-10)).passes(),
            Some(false)
        );
        assert_eq!(
            fig("a", f64::NAN, Threshold::AtMost(1.0)).passes(),
            Some(false)
        );
        assert_eq!(
            fig("a", f64::NAN, Threshold::AtLeast(1.0)).passes(),
            Some(false)
        );
        assert_eq!(fig("a", 1.9, Threshold::AtLeast(1.8)).passes(), Some(true));
        let w = Threshold::Within {
            expected: 57.9,
            tol: 0.05,
        };
        assert_eq!(fig("a", 57.906, w).passes(), Some(true));
        assert_eq!(fig("a", 58.0, w).passes(), Some(false));
        assert_eq!(fig("a", f64::NAN, w).passes(), Some(false));
        assert_eq!(fig("a", 3.0, Threshold::Report).passes(), None);
    }

    #[test]
    fn table_layout() {
        let rows = vec![
            Row {
                case: "kernel/m4".into(),
                figure: Ok(fig("3-D |∫W dV − 1|", 2.2e-16, Threshold::AtMost(1e-10))),
            },
            Row {
                case: "kernel/m4".into(),
                figure: Ok(fig(
                    "3-D neighbours",
                    57.906,
                    Threshold::Within {
                        expected: 57.9,
                        tol: 0.05,
                    },
                )),
            },
            Row {
                case: "kernel/m5".into(),
                figure: Ok(fig("3-D γ", 2.5, Threshold::Report)),
            },
            Row {
                case: "sod/sph".into(),
                figure: Err("particle 7: h did not converge".into()),
            },
        ];
        insta::assert_snapshot!(render(&rows));
    }

    #[test]
    fn options() {
        let o = Options::parse(&["--quick".into(), "--case".into(), "kernel".into()]).unwrap();
        assert!(o.quick && o.cases == ["kernel"]);
        assert!(Options::parse(&["--case".into()]).is_err());
        assert!(Options::parse(&["--fast".into()]).is_err());
    }

    /// Every case's declared tolerances: loosening or dropping one changes
    /// this snapshot.
    #[test]
    fn tolerances() {
        insta::assert_snapshot!(tolerance_table(&registry()));
    }

    #[test]
    fn audit_finds_undeclared_and_unused() {
        const A: Tol = Tol::new("a", Threshold::AtMost(1.0), "x");
        const B: Tol = Tol::new("b", Threshold::AtLeast(2.0), "y");
        assert!(audit(&[A], &[A.figure("a1", 0.5), A.figure("a2", 0.7)]).is_empty());
        let loosened = Figure {
            threshold: Threshold::AtMost(2.0),
            ..A.figure("a1", 0.5)
        };
        let p = audit(&[A], &[A.figure("a0", 0.1), loosened]);
        assert_eq!(p.len(), 1);
        assert!(p[0].contains("a1") && p[0].contains("undeclared"), "{p:?}");
        let p = audit(
            &[A, B],
            &[A.figure("a", 0.1), Figure::report("r", 1.0, "z")],
        );
        assert_eq!(p.len(), 1);
        assert!(p[0].contains("`b`") && p[0].contains("no figure"), "{p:?}");
    }

    #[test]
    fn case_names_are_unique() {
        let mut names: Vec<_> = registry().iter().map(|c| c.name()).collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
    }
}
