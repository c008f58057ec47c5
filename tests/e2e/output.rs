//! Tests of `hydrokit::output`: CSV snapshots, the JSON summary and SVG
//! plots, through the public API and the files on disk.

use std::fs;
use std::path::Path;

use hydrokit::output::{
    plot_svg, read_snapshot_csv, read_summary, write_snapshot_csv, write_summary, Conservation,
    Curve, Drift, ErrorNorm, OutputError, Panel, Scale, SnapshotRecord, StageCount, Stop,
    StopReason, Style, Summary, Table,
};

use crate::common;
use common::TempDir;

/// The names of the entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn awkward() -> Vec<f64> {
    vec![
        1e-300,
        -0.0,
        0.0,
        1.0 / 3.0,
        -2.0 / 3.0,
        9007199254740993.0, // 2^53 + 1 rounds to 2^53
        123456789012345678.0,
        1e22,
        f64::MAX,
        f64::MIN_POSITIVE,
        5e-324,
        0.1 + 0.2,
        -1e-7,
        std::f64::consts::PI,
    ]
}

fn table_1d(n: usize) -> Table {
    let mut t = Table::new();
    let x: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) / n as f64).collect();
    t.push("x", x.clone()).unwrap();
    t.push(
        "rho",
        x.iter()
            .map(|&x| if x < 0.5 { 1.0 } else { 0.125 })
            .collect(),
    )
    .unwrap();
    t.push("vx", vec![0.0; n]).unwrap();
    t.push(
        "p",
        x.iter().map(|&x| if x < 0.5 { 1.0 } else { 0.1 }).collect(),
    )
    .unwrap();
    t.push(
        "u",
        x.iter().map(|&x| if x < 0.5 { 2.5 } else { 2.0 }).collect(),
    )
    .unwrap();
    t
}

#[test]
fn csv_round_trip_is_bit_exact_for_awkward_values() {
    let dir = TempDir::new("csv-exact");
    let values = awkward();
    let mut t = Table::new();
    t.push("x", values.clone()).unwrap();
    t.push("rho", values.iter().rev().copied().collect())
        .unwrap();
    t.push("p", values.iter().map(|v| -v).collect()).unwrap();
    let path = write_snapshot_csv(dir.path(), 3, &t).unwrap();
    let back = read_snapshot_csv(&path).unwrap();
    assert_eq!(back.names().collect::<Vec<_>>(), ["x", "rho", "p"]);
    assert_eq!(back.len(), values.len());
    for (name, original) in &t.columns {
        let read = back.column(name).unwrap();
        for (k, (a, b)) in original.iter().zip(read).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{name}[{k}]: wrote {a:e}, read {b:e}"
            );
        }
    }
}

#[test]
fn csv_keeps_non_finite_values() {
    let dir = TempDir::new("csv-nonfinite");
    let mut t = Table::new();
    t.push("x", vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
        .unwrap();
    let path = write_snapshot_csv(dir.path(), 0, &t).unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "x\nNaN\ninf\n-inf\n");
    let back = read_snapshot_csv(&path).unwrap();
    let x = back.column("x").unwrap();
    assert!(x[0].is_nan());
    assert_eq!(x[1], f64::INFINITY);
    assert_eq!(x[2], f64::NEG_INFINITY);
}

#[test]
fn csv_file_name_and_header_follow_design() {
    let dir = TempDir::new("csv-header");
    let out = dir.path().join("run/out"); // created on demand
    let t = table_1d(4);
    let path = write_snapshot_csv(&out, 7, &t).unwrap();
    assert_eq!(path, out.join("snapshot_0007.csv"));
    let text = fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "x,rho,vx,p,u");
    assert_eq!(lines.len(), 5);
    assert_eq!(lines[1], "0.125,1,0,1,2.5");
    assert!(text.ends_with('\n'));
    // More than four digits when the index needs them.
    let path = write_snapshot_csv(&out, 12345, &t).unwrap();
    assert_eq!(path.file_name().unwrap(), "snapshot_12345.csv");
}

#[test]
fn csv_header_only_table_round_trips() {
    let dir = TempDir::new("csv-empty-rows");
    let mut t = Table::new();
    t.push("x", vec![]).unwrap();
    t.push("rho", vec![]).unwrap();
    let path = write_snapshot_csv(dir.path(), 0, &t).unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "x,rho\n");
    assert_eq!(read_snapshot_csv(&path).unwrap(), t);
}

#[test]
fn mismatched_column_lengths_are_refused() {
    let mut t = table_1d(4);
    let err = t.push("m", vec![1.0; 3]).unwrap_err();
    assert!(matches!(
        err,
        OutputError::ColumnLength {
            expected: 4,
            found: 3,
            ..
        }
    ));
    assert!(err.to_string().contains("`m`"), "{err}");
    assert_eq!(t.num_columns(), 5, "a refused column is not added");

    // A table assembled by hand is checked when written, and nothing is left.
    let dir = TempDir::new("csv-mismatch");
    let bad = Table {
        columns: vec![("x".into(), vec![1.0, 2.0]), ("rho".into(), vec![1.0])],
    };
    let err = write_snapshot_csv(dir.path(), 0, &bad).unwrap_err();
    assert!(matches!(err, OutputError::ColumnLength { .. }), "{err}");
    let dup = Table {
        columns: vec![("x".into(), vec![1.0]), ("x".into(), vec![1.0])],
    };
    assert!(matches!(
        write_snapshot_csv(dir.path(), 0, &dup),
        Err(OutputError::DuplicateColumn { .. })
    ));
    assert!(matches!(
        write_snapshot_csv(dir.path(), 0, &Table::new()),
        Err(OutputError::EmptyTable { .. })
    ));
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
}

#[test]
fn bad_column_names_are_refused() {
    let mut t = Table::new();
    for name in ["", "rho,p", "ρ", "say \"x\"", "x\n"] {
        let err = t.push(name, vec![]).unwrap_err();
        assert!(
            matches!(err, OutputError::InvalidColumnName { .. }),
            "{name:?}: {err}"
        );
    }
    t.push("x", vec![]).unwrap();
    assert!(matches!(
        t.push("x", vec![]),
        Err(OutputError::DuplicateColumn { .. })
    ));
}

#[test]
fn unwritable_directory_is_an_error_naming_the_path() {
    let dir = TempDir::new("csv-unwritable");
    // A directory below a regular file cannot be created, even by root.
    let blocker = dir.path().join("not-a-directory");
    fs::write(&blocker, "x").unwrap();
    let target = blocker.join("out");
    let err = write_snapshot_csv(&target, 0, &table_1d(2)).unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }), "{err}");
    let message = err.to_string();
    assert!(
        message.contains(&target.display().to_string()),
        "message does not name {}: {message}",
        target.display()
    );
    assert!(message.contains("create directory"), "{message}");

    let err = write_summary(&target, &summary()).unwrap_err();
    assert!(
        err.to_string().contains(&target.display().to_string()),
        "{err}"
    );
}

#[test]
fn reading_a_malformed_snapshot_names_file_and_line() {
    let dir = TempDir::new("csv-malformed");
    let path = dir.path().join("snapshot_0000.csv");
    fs::write(&path, "x,rho\n1,2\n3,abc\n").unwrap();
    let err = read_snapshot_csv(&path).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(err, OutputError::Parse { line: 3, .. }),
        "{message}"
    );
    assert!(message.contains(&path.display().to_string()), "{message}");
    assert!(message.contains("abc"), "{message}");

    fs::write(&path, "x,rho\n1,2,3\n").unwrap();
    assert!(matches!(
        read_snapshot_csv(&path),
        Err(OutputError::Parse { line: 2, .. })
    ));
    fs::write(&path, "").unwrap();
    assert!(matches!(
        read_snapshot_csv(&path),
        Err(OutputError::Parse { line: 1, .. })
    ));
    fs::write(&path, "x,x\n1,2\n").unwrap();
    assert!(matches!(
        read_snapshot_csv(&path),
        Err(OutputError::Parse { line: 1, .. })
    ));
    // CRLF line ends and spaces are accepted.
    fs::write(&path, "x, rho\r\n1, 2\r\n").unwrap();
    let t = read_snapshot_csv(&path).unwrap();
    assert_eq!(t.column("rho"), Some(&[2.0][..]));
    let missing = dir.path().join("missing.csv");
    let err = read_snapshot_csv(&missing).unwrap_err();
    assert!(err.to_string().contains("missing.csv"), "{err}");
}

#[test]
fn no_temporary_files_are_left_behind() {
    let dir = TempDir::new("atomic");
    let t = table_1d(10);
    write_snapshot_csv(dir.path(), 0, &t).unwrap();
    write_snapshot_csv(dir.path(), 1, &t).unwrap();
    // Overwriting replaces the file.
    write_snapshot_csv(dir.path(), 1, &table_1d(3)).unwrap();
    write_summary(dir.path(), &summary()).unwrap();
    plot_svg(&dir.path().join("sod.svg"), "Sod", "x", &sod_panels()).unwrap();
    assert_eq!(
        entries(dir.path()),
        [
            "snapshot_0000.csv",
            "snapshot_0001.csv",
            "sod.svg",
            "summary.json"
        ]
    );
    let back = read_snapshot_csv(&dir.path().join("snapshot_0001.csv")).unwrap();
    assert_eq!(back.len(), 3);
}

fn summary() -> Summary {
    Summary {
        scene: "sod".into(),
        method: "sph".into(),
        dimension: 1,
        particles: Some(450),
        cells: None,
        steps: 1234,
        final_time: 0.2,
        wall_seconds: 1.5,
        updates_per_second: 450.0 * 1234.0 / 1.5,
        conservation: Conservation {
            mass: Drift::new(0.5625, 0.5625),
            momentum: vec![Drift::with_scale(0.0, 1e-15, 0.3)],
            energy: Drift::new(2.0, 2.0 - 1e-9),
        },
        stages: vec![StageCount {
            name: "density".into(),
            calls: 1234,
        }],
        errors: vec![ErrorNorm {
            quantity: "rho".into(),
            l1: 3.2e-3,
        }],
        snapshots: vec![SnapshotRecord {
            index: 0,
            time: 0.0,
            file: "snapshot_0000.csv".into(),
            files: vec!["snapshot_0000.csv".into()],
        }],
        stop: Some(Stop {
            reason: StopReason::EndTime,
            step: 1234,
            time: 0.2,
            message: None,
            snapshot: Vec::new(),
        }),
    }
}

#[test]
fn summary_json_parses_back_with_the_design_keys() {
    let dir = TempDir::new("summary");
    let s = summary();
    let path = write_summary(dir.path(), &s).unwrap();
    assert_eq!(path, dir.path().join("summary.json"));
    let text = fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("\n  \"scene\": \"sod\""),
        "not pretty:\n{text}"
    );
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "scene",
        "method",
        "dimension",
        "particles",
        "cells",
        "steps",
        "final_time",
        "wall_seconds",
        "updates_per_second",
        "conservation",
        "stages",
        "errors",
        "snapshots",
        "stop",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["stop"]["reason"], "end-time");
    assert_eq!(v["snapshots"][0]["files"][0], "snapshot_0000.csv");
    assert_eq!(v["scene"], "sod");
    assert_eq!(v["method"], "sph");
    assert_eq!(v["particles"], 450);
    assert!(v["cells"].is_null());
    assert_eq!(v["final_time"], 0.2);
    for quantity in ["mass", "energy"] {
        for key in ["initial", "final", "relative_change"] {
            assert!(
                v["conservation"][quantity][key].is_number(),
                "conservation.{quantity}.{key}"
            );
        }
    }
    assert_eq!(v["conservation"]["momentum"][0]["final"], 1e-15);
    let rel = v["conservation"]["energy"]["relative_change"]
        .as_f64()
        .unwrap();
    assert!((rel + 5e-10).abs() < 1e-15, "{rel}");
    assert_eq!(read_summary(&path).unwrap(), s);
}

#[test]
fn summary_writes_null_for_non_finite_numbers() {
    let dir = TempDir::new("summary-nan");
    let mut s = summary();
    s.wall_seconds = 0.0;
    s.updates_per_second = f64::INFINITY;
    s.conservation.energy = Drift::new(1.0, f64::NAN);
    let path = write_summary(dir.path(), &s).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    assert!(v["updates_per_second"].is_null());
    assert!(v["conservation"]["energy"]["final"].is_null());
    assert!(v["conservation"]["energy"]["relative_change"].is_null());
    let back = read_summary(&path).unwrap();
    assert!(back.updates_per_second.is_nan());
    assert!(back.conservation.energy.final_.is_nan());
    assert_eq!(back.conservation.energy.initial, 1.0);
}

#[test]
fn reading_a_bad_summary_names_the_file() {
    let dir = TempDir::new("summary-bad");
    let path = dir.path().join("summary.json");
    fs::write(&path, "{\"scene\": 3}").unwrap();
    let err = read_summary(&path).unwrap_err();
    assert!(matches!(err, OutputError::Json { .. }), "{err}");
    assert!(err.to_string().contains("summary.json"), "{err}");
}

/// The contents of the SVG's `<text>` elements, trimmed.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let start = t.find('>')? + 1;
            let end = t.find("</text>")?;
            Some(t[start..end].trim().to_string())
        })
        .collect()
}

fn sod_panels() -> Vec<Panel> {
    let n = 300;
    let x: Vec<f64> = (0..n).map(|i| -0.5 + (i as f64 + 0.5) / n as f64).collect();
    let step = |l: f64, r: f64| x.iter().map(|&x| if x < 0.0 { l } else { r }).collect();
    let exact_x = vec![-0.5, 0.0, 0.0, 0.5];
    ["rho", "v", "P"]
        .iter()
        .zip([(1.0, 0.125), (0.0, 0.0), (1.0, 0.1)])
        .map(|(name, (l, r))| {
            Panel::new(
                name,
                vec![
                    Curve::new("SPH particles", x.clone(), step(l, r), Style::Markers),
                    Curve::new("exact", exact_x.clone(), vec![l, l, r, r], Style::Line),
                ],
            )
        })
        .collect()
}

#[test]
fn plot_writes_an_svg_with_title_labels_and_legend() {
    let dir = TempDir::new("plot");
    let path = dir.path().join("figures/sod.svg");
    plot_svg(&path, "Sod shock tube, t = 0.2", "x", &sod_panels()).unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    assert!(
        svg.len() > 10_000,
        "suspiciously small SVG: {} bytes",
        svg.len()
    );
    assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..100]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("width=\"800\""), "three panels are 800 wide");
    let texts = svg_texts(&svg);
    for text in [
        "Sod shock tube, t = 0.2",
        "SPH particles",
        "exact",
        "rho",
        "v",
        "P",
        "x",
    ] {
        assert!(
            texts.iter().any(|t| t == text),
            "SVG lacks {text:?}: {texts:?}"
        );
    }
    assert!(svg.contains("<circle"), "markers are drawn");
    assert!(svg.contains("<polyline"), "lines are drawn");
    // The shared x label appears once, under the bottom panel.
    assert_eq!(texts.iter().filter(|t| *t == "x").count(), 1);
}

#[test]
fn plot_escapes_markup_in_text() {
    let dir = TempDir::new("plot-escape");
    let path = dir.path().join("e.svg");
    let panels = [Panel::new(
        "a < b",
        vec![Curve::new(
            "R & D",
            vec![0.0, 1.0],
            vec![0.0, 1.0],
            Style::Line,
        )],
    )];
    plot_svg(&path, "<title>", "x", &panels).unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    assert!(svg.contains("&lt;title&gt;"), "title not escaped");
    assert!(svg.contains("R &amp; D"));
    assert!(!svg.contains("<title>"));
}

#[test]
fn log_log_convergence_plot_and_grid() {
    let dir = TempDir::new("plot-log");
    let n = vec![32.0, 64.0, 128.0, 256.0, 512.0];
    let err_sph: Vec<f64> = n.iter().map(|n: &f64| 0.5 / n).collect();
    let err_mesh: Vec<f64> = n.iter().map(|n: &f64| 2.0 / (n * n)).collect();
    let convergence = Panel::new(
        "L1 error (rho)",
        vec![
            Curve::new("SPH", n.clone(), err_sph.clone(), Style::LineMarkers),
            Curve::new("mesh", n.clone(), err_mesh.clone(), Style::LineMarkers),
        ],
    )
    .with_scales(Scale::Log, Scale::Log);
    let path = dir.path().join("convergence.svg");
    plot_svg(
        &path,
        "Convergence",
        "resolution",
        std::slice::from_ref(&convergence),
    )
    .unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    let texts = svg_texts(&svg);
    for text in ["Convergence", "SPH", "mesh", "resolution", "L1 error (rho)"] {
        assert!(
            texts.iter().any(|t| t == text),
            "SVG lacks {text:?}: {texts:?}"
        );
    }
    // Four panels make a 2 × 2 grid, wider than a stack.
    let grid = vec![
        convergence.clone(),
        convergence.clone(),
        convergence.clone(),
        convergence,
    ];
    let path = dir.path().join("grid.svg");
    plot_svg(&path, "Grid", "resolution", &grid).unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    assert!(svg.contains("width=\"1200\""), "{}", &svg[..200]);
    let texts = svg_texts(&svg);
    assert_eq!(
        texts.iter().filter(|t| *t == "resolution").count(),
        2,
        "one x label per column"
    );
}

#[test]
fn log_axis_refuses_non_positive_data() {
    let dir = TempDir::new("plot-refuse");
    let path = dir.path().join("bad.svg");
    let panel = Panel::new(
        "error",
        vec![Curve::new(
            "SPH",
            vec![1.0, 2.0, 4.0],
            vec![0.1, 0.0, 0.01],
            Style::Markers,
        )],
    )
    .with_scales(Scale::Log, Scale::Log);
    let err = plot_svg(&path, "t", "n", std::slice::from_ref(&panel)).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, OutputError::PlotData { .. }), "{message}");
    assert!(message.contains("logarithmic"), "{message}");
    assert!(message.contains("y[1]"), "{message}");
    assert!(message.contains("SPH"), "{message}");
    assert!(message.contains(&path.display().to_string()), "{message}");
    // The same data on a linear y axis are fine; a negative x on the log x
    // axis is not.
    let mut linear = panel.clone().with_scales(Scale::Log, Scale::Linear);
    plot_svg(&path, "t", "n", &[linear.clone()]).unwrap();
    linear.curves[0].x[0] = -1.0;
    let err = plot_svg(&dir.path().join("bad2.svg"), "t", "n", &[linear]).unwrap_err();
    assert!(err.to_string().contains("x[0]"), "{err}");
    assert!(!dir.path().join("bad2.svg").exists());
}

#[test]
fn plot_refuses_empty_mismatched_and_non_finite_data() {
    let dir = TempDir::new("plot-bad-data");
    let path = dir.path().join("bad.svg");
    let check = |panels: &[Panel], needle: &str| {
        let err = plot_svg(&path, "t", "x", panels).unwrap_err();
        assert!(matches!(err, OutputError::PlotData { .. }), "{err}");
        assert!(err.to_string().contains(needle), "{needle:?} not in: {err}");
    };
    check(&[], "no panels");
    check(&[Panel::new("rho", vec![])], "no curves");
    check(
        &[Panel::new(
            "rho",
            vec![Curve::new("a", vec![], vec![], Style::Line)],
        )],
        "no points",
    );
    check(
        &[Panel::new(
            "rho",
            vec![Curve::new("a", vec![1.0, 2.0], vec![1.0], Style::Line)],
        )],
        "2 x values but 1 y values",
    );
    check(
        &[Panel::new(
            "rho",
            vec![Curve::new(
                "a",
                vec![1.0, 2.0],
                vec![1.0, f64::NAN],
                Style::Line,
            )],
        )],
        "not finite",
    );
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn plot_handles_constant_data() {
    let dir = TempDir::new("plot-constant");
    let path = dir.path().join("flat.svg");
    let panels = [Panel::new(
        "v",
        vec![Curve::new("", vec![0.5], vec![0.0], Style::Markers)],
    )];
    plot_svg(&path, "flat", "x", &panels).unwrap();
    assert!(fs::read_to_string(&path).unwrap().contains("flat"));
}

#[cfg(feature = "hdf5")]
mod hdf5_snapshots {
    use super::*;
    use hydrokit_cli::hdf5::{write_snapshot_hdf5, Hdf5Header};

    fn sph_table_2d(n: usize) -> Table {
        let mut t = Table::new();
        let f = |k: f64| {
            (0..n)
                .map(move |i| k * (i as f64 + 1.0) / 3.0)
                .collect::<Vec<_>>()
        };
        for (name, k) in [
            ("x", 1.0),
            ("y", 2.0),
            ("vx", -1.0),
            ("vy", 0.5),
            ("m", 1e-3),
            ("h", 0.05),
            ("rho", 1.0),
            ("u", 2.5),
            ("p", 0.4),
            ("alpha", 0.1),
        ] {
            t.push(name, f(k)).unwrap();
        }
        t
    }

    #[test]
    fn swift_layout_writes_and_reads_back() {
        let _files = crate::common::hdf5_files_open();
        let dir = TempDir::new("hdf5");
        let n = 7;
        let t = sph_table_2d(n);
        let path = dir.path().join("snap/snapshot_0001.hdf5");
        let header = Hdf5Header {
            time: 0.125,
            box_size: vec![1.0, 0.5],
            dimension: 2,
            particles: n,
            periodic: true,
        };
        write_snapshot_hdf5(&path, &header, &t).unwrap();
        assert_eq!(entries(path.parent().unwrap()), ["snapshot_0001.hdf5"]);

        let file = hdf5::File::open(&path).unwrap();
        let h = file.group("Header").unwrap();
        let read_f64 = |name: &str| h.attr(name).unwrap().read_raw::<f64>().unwrap();
        assert_eq!(read_f64("Time"), [0.125]);
        assert_eq!(read_f64("BoxSize"), [1.0, 0.5, 1.0]);
        assert_eq!(read_f64("MassTable"), [0.0; 6]);
        assert_eq!(h.attr("Dimension").unwrap().read_raw::<i32>().unwrap(), [2]);
        assert_eq!(
            h.attr("NumPart_ThisFile")
                .unwrap()
                .read_raw::<u64>()
                .unwrap(),
            [7, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            h.attr("NumPart_Total").unwrap().read_raw::<u64>().unwrap(),
            [7, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            h.attr("Flag_Entropy_ICs")
                .unwrap()
                .read_raw::<u32>()
                .unwrap(),
            [0; 6]
        );
        assert!(file.group("Units").is_ok());

        let part = file.group("PartType0").unwrap();
        let coords = part.dataset("Coordinates").unwrap();
        assert_eq!(coords.shape(), [n, 3]);
        let c = coords.read_raw::<f64>().unwrap();
        let x = t.column("x").unwrap();
        let y = t.column("y").unwrap();
        for k in 0..n {
            assert_eq!(c[3 * k..3 * k + 3], [x[k], y[k], 0.0], "row {k}");
        }
        let v = part.dataset("Velocities").unwrap();
        assert_eq!(v.shape(), [n, 3]);
        let v = v.read_raw::<f64>().unwrap();
        assert_eq!(
            v[3..6],
            [t.column("vx").unwrap()[1], t.column("vy").unwrap()[1], 0.0]
        );
        for (dataset, column) in [
            ("Masses", "m"),
            ("SmoothingLengths", "h"),
            ("Densities", "rho"),
            ("InternalEnergies", "u"),
            ("Pressures", "p"),
            ("alpha", "alpha"),
        ] {
            let ds = part.dataset(dataset).unwrap();
            assert_eq!(ds.shape(), [n], "{dataset}");
            assert_eq!(
                ds.read_raw::<f64>().unwrap(),
                t.column(column).unwrap(),
                "{dataset}"
            );
        }
        let ids = part
            .dataset("ParticleIDs")
            .unwrap()
            .read_raw::<u64>()
            .unwrap();
        assert_eq!(ids, (1..=n as u64).collect::<Vec<_>>());
        let rho = part.dataset("Densities").unwrap();
        assert_eq!(
            rho.attr("U_L exponent").unwrap().read_raw::<f32>().unwrap(),
            [-3.0]
        );
    }

    #[test]
    fn bad_hdf5_input_is_refused_without_leaving_files() {
        let _files = crate::common::hdf5_files_open();
        let dir = TempDir::new("hdf5-bad");
        let path = dir.path().join("s.hdf5");
        let t = sph_table_2d(3);
        let good = Hdf5Header {
            time: 0.0,
            box_size: vec![1.0, 1.0],
            dimension: 2,
            particles: 3,
            periodic: true,
        };
        let cases = [
            (
                Hdf5Header {
                    particles: 4,
                    ..good.clone()
                },
                "4 particles",
            ),
            (
                Hdf5Header {
                    dimension: 4,
                    ..good.clone()
                },
                "dimension 4",
            ),
            (
                Hdf5Header {
                    box_size: vec![1.0],
                    ..good.clone()
                },
                "box_size",
            ),
            (
                Hdf5Header {
                    dimension: 1,
                    box_size: vec![1.0],
                    ..good.clone()
                },
                "column `y`",
            ),
            (
                Hdf5Header {
                    dimension: 3,
                    box_size: vec![1.0; 3],
                    ..good.clone()
                },
                "no `z` column",
            ),
        ];
        for (header, needle) in cases {
            let err = write_snapshot_hdf5(&path, &header, &t).unwrap_err();
            assert!(err.to_string().contains(needle), "{needle:?} not in {err}");
            assert!(err.to_string().contains("s.hdf5"), "{err}");
        }
        let mut bad_ids = t.clone();
        bad_ids.push("id", vec![1.0, 2.5, 3.0]).unwrap();
        let err = write_snapshot_hdf5(&path, &good, &bad_ids).unwrap_err();
        assert!(err.to_string().contains("id[1]"), "{err}");
        assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
    }
}
