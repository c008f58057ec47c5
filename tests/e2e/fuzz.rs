//! Bad input, tried systematically: every built-in scene is mutated
//! (deleted keys, wrong types, NaN/Inf/negative/zero/huge numbers, empty
//! and enormous particle counts, unknown names, unknown keys) and run for
//! a few steps. Each case must either succeed with finite outputs or fail
//! with a typed error: never a panic, a hang or a NaN in a snapshot or the
//! conservation figures.
//!
//! `HYDROKIT_FUZZ_CASES` sets the number of cases (default 300; the full
//! verification run uses 10000), `HYDROKIT_FUZZ_STEPS` the steps each case
//! runs (default 3), `HYDROKIT_FUZZ_SEED` the generator's seed (default
//! fixed, so CI is reproducible). With `HYDROKIT_FUZZ_REPORT=1` the cases
//! are all run and the defects tallied and printed instead of failing at
//! the first (proptest then shrinks nothing).

use hydrokit::run::{run, RunOptions};
use hydrokit::scene::{Source, BUILT_IN};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;
use toml::{Table, Value};

/// Numbers that break ranges, and extreme ones that ranges accept.
const FLOATS: [f64; 20] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    -1.0,
    0.0,
    -0.0,
    1e300,
    1e-300,
    1e15,
    -1e15,
    1e30,
    1e-30,
    1e8,
    1e-8,
    1.000_000_1,
    0.999,
    0.5,
    3.0,
    100.0,
    f64::MIN_POSITIVE,
];
/// Integers, the particle counts among them: empty, tiny, negative and
/// beyond every limit (nothing large that a limit accepts, so each case
/// stays small).
const INTS: [i64; 9] = [0, 1, 2, 3, -1, 7, 1_000_000_000, i64::MAX, i64::MIN];
/// Names that are not names, and names of the wrong kind.
const STRINGS: [&str; 8] = [
    "bogus",
    "",
    "M4",
    "sph",
    "mesh",
    "sedov",
    "wendland-c6",
    "energy",
];

#[derive(Debug, Clone)]
enum Bad {
    Float(f64),
    Int(i64),
    Str(&'static str),
    Bool(bool),
    EmptyTable,
    Array,
}

impl Bad {
    fn value(&self) -> Value {
        match self {
            Bad::Float(v) => Value::Float(*v),
            Bad::Int(v) => Value::Integer(*v),
            Bad::Str(s) => Value::String(s.to_string()),
            Bad::Bool(b) => Value::Boolean(*b),
            Bad::EmptyTable => Value::Table(Table::new()),
            Bad::Array => Value::Array(vec![Value::Integer(1), Value::Float(2.0)]),
        }
    }
}

#[derive(Debug, Clone)]
enum Mutation {
    /// Delete the key at a path (a leaf or a whole table).
    Delete(Index),
    /// Overwrite the value at a path.
    Set(Index, Bad),
    /// Overwrite a number at a path with a bad number of its own kind.
    Number(Index, Bad),
    /// Add an unknown key to the table at a path (or the top).
    Unknown(Index),
    /// Multiply a float at a path by a factor: extreme values that the
    /// ranges accept, for the run-time paths.
    Scale(Index, f64),
}

/// Factors of [`Mutation::Scale`].
const FACTORS: [f64; 8] = [1e-9, 1e-3, 0.1, -1.0, 10.0, 1e3, 1e6, 1e12];

fn bad() -> impl Strategy<Value = Bad> {
    prop_oneof![
        3 => prop::sample::select(FLOATS.to_vec()).prop_map(Bad::Float),
        3 => prop::sample::select(INTS.to_vec()).prop_map(Bad::Int),
        2 => prop::sample::select(STRINGS.to_vec()).prop_map(Bad::Str),
        1 => any::<bool>().prop_map(Bad::Bool),
        1 => Just(Bad::EmptyTable),
        1 => Just(Bad::Array),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => any::<Index>().prop_map(Mutation::Delete),
        2 => (any::<Index>(), bad()).prop_map(|(i, b)| Mutation::Set(i, b)),
        7 => (any::<Index>(), bad()).prop_map(|(i, b)| Mutation::Number(i, b)),
        1 => any::<Index>().prop_map(Mutation::Unknown),
        4 => (any::<Index>(), prop::sample::select(FACTORS.to_vec()))
            .prop_map(|(i, f)| Mutation::Scale(i, f)),
    ]
}

/// A case: a built-in scene and one or two mutations.
fn case() -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    (0..BUILT_IN.len(), prop::collection::vec(mutation(), 1..3))
}

/// Every key path of a table, tables included, in a stable order.
fn paths(table: &Table, prefix: &[String], out: &mut Vec<Vec<String>>) {
    for (k, v) in table {
        let mut p = prefix.to_vec();
        p.push(k.clone());
        out.push(p.clone());
        if let Value::Table(t) = v {
            paths(t, &p, out);
        }
    }
}

fn parent<'a>(table: &'a mut Table, path: &[String]) -> Option<&'a mut Table> {
    let mut node = table;
    for part in &path[..path.len() - 1] {
        node = node.get_mut(part)?.as_table_mut()?;
    }
    Some(node)
}

/// The scene's TOML, shrunk to a few particles or cells, then mutated.
fn mutated(scene: usize, mutations: &[Mutation]) -> String {
    let (_, text) = BUILT_IN[scene];
    let mut table: Table = toml::from_str(text).unwrap();
    let dim = table["dimension"].as_integer().unwrap_or(1);
    let small = match dim {
        1 => 24,
        2 => 8,
        _ => 6,
    };
    if let Some(Value::Table(initial)) = table.get_mut("initial") {
        initial.insert("resolution".into(), Value::Integer(small));
    }
    for m in mutations {
        let mut all = Vec::new();
        paths(&table, &[], &mut all);
        match m {
            Mutation::Delete(i) => {
                let p = &all[i.index(all.len())];
                if let Some(t) = parent(&mut table, p) {
                    t.remove(p.last().unwrap());
                }
            }
            Mutation::Set(i, bad) => {
                let p = &all[i.index(all.len())];
                if let Some(t) = parent(&mut table, p) {
                    t.insert(p.last().unwrap().clone(), bad.value());
                }
            }
            Mutation::Number(i, bad) => {
                // Only numbers, each replaced by a number of its own kind.
                let numbers: Vec<&Vec<String>> = all
                    .iter()
                    .filter(|p| {
                        let mut node = Some(&table);
                        for part in &p[..p.len() - 1] {
                            node = node.and_then(|t| t.get(part)).and_then(Value::as_table);
                        }
                        matches!(
                            node.and_then(|t| t.get(p.last().unwrap())),
                            Some(Value::Float(_) | Value::Integer(_))
                        )
                    })
                    .collect();
                if numbers.is_empty() {
                    continue;
                }
                let p = numbers[i.index(numbers.len())].clone();
                if let Some(t) = parent(&mut table, &p) {
                    let key = p.last().unwrap().clone();
                    let v = match (&t[&key], bad) {
                        (Value::Integer(_), Bad::Int(v)) => Value::Integer(*v),
                        (Value::Float(_), Bad::Float(v)) => Value::Float(*v),
                        (Value::Float(_), Bad::Int(v)) => Value::Float(*v as f64),
                        (_, other) => other.value(),
                    };
                    t.insert(key, v);
                }
            }
            Mutation::Scale(i, factor) => {
                let floats: Vec<Vec<String>> = all
                    .iter()
                    .filter(|p| {
                        let mut node = Some(&table);
                        for part in &p[..p.len() - 1] {
                            node = node.and_then(|t| t.get(part)).and_then(Value::as_table);
                        }
                        matches!(
                            node.and_then(|t| t.get(p.last().unwrap())),
                            Some(Value::Float(_))
                        )
                    })
                    .cloned()
                    .collect();
                if floats.is_empty() {
                    continue;
                }
                let p = &floats[i.index(floats.len())];
                if let Some(t) = parent(&mut table, p) {
                    let key = p.last().unwrap().clone();
                    if let Some(Value::Float(v)) = t.get(&key).cloned() {
                        t.insert(key, Value::Float(v * factor));
                    }
                }
            }
            Mutation::Unknown(i) => {
                let tables: Vec<Vec<String>> = std::iter::once(Vec::new())
                    .chain(
                        all.iter()
                            .filter(|p| {
                                let mut node = Some(&table);
                                for part in p.iter() {
                                    node = node.and_then(|t| t.get(part)).and_then(Value::as_table);
                                }
                                node.is_some()
                            })
                            .cloned(),
                    )
                    .collect();
                let p = &tables[i.index(tables.len())];
                let mut node = &mut table;
                for part in p {
                    node = node.get_mut(part).and_then(Value::as_table_mut).unwrap();
                }
                node.insert("bogus_key".into(), Value::Integer(1));
            }
        }
    }
    toml::to_string(&table).unwrap_or_default()
}

/// What a case did.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// The scene was refused when read.
    Refused,
    /// The run failed with a typed error.
    Failed,
    /// The run succeeded with finite outputs.
    Ran,
}

/// A defect: what it was and the case's scene text.
#[derive(Debug, Clone)]
struct Defect {
    kind: &'static str,
    message: String,
}

fn temp(k: u64) -> PathBuf {
    std::env::temp_dir().join(format!("hydrokit-fuzz-{}-{k}", std::process::id()))
}

/// Runs one case for a few steps, with a time limit.
fn check(text: String, k: u64) -> Result<Outcome, Defect> {
    let (tx, rx) = mpsc::channel();
    let dir = temp(k);
    let out = dir.clone();
    let shown = text.clone();
    let spawned = std::thread::Builder::new()
        .name(format!("fuzz-case-{k}"))
        .spawn(move || {
            let result = std::panic::catch_unwind(move || run_case(&text, out));
            let _ = tx.send(result);
        });
    if let Err(e) = spawned {
        return Err(Defect {
            kind: "harness",
            message: e.to_string(),
        });
    }
    let result = match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(Ok(r)) => r,
        Ok(Err(panic)) => Err(Defect {
            kind: "panic",
            message: panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default(),
        }),
        Err(_) => Err(Defect {
            kind: "hang",
            message: "no result in 60 s".into(),
        }),
    };
    let _ = std::fs::remove_dir_all(&dir);
    result.map_err(|d| Defect {
        message: format!("{}\n--- scene ---\n{shown}", d.message),
        ..d
    })
}

fn run_case(text: &str, out: PathBuf) -> Result<Outcome, Defect> {
    if std::env::var_os("HYDROKIT_FUZZ_TRACE").is_some() {
        eprintln!("--- case ---\n{text}");
    }
    let source = Source {
        name: "fuzz".into(),
        text: text.to_string(),
        rewritten: true,
        dir: None,
    };
    let Ok(scene) = source.scene() else {
        return Ok(Outcome::Refused);
    };
    let options = RunOptions {
        out: Some(out),
        max_steps: Some(steps()),
        ..RunOptions::default()
    };
    let report = match run(&scene, &options) {
        Ok(r) => r,
        Err(e) => {
            let message = e.to_string();
            if message.trim().is_empty() {
                return Err(Defect {
                    kind: "empty error message",
                    message: format!("{e:?}"),
                });
            }
            return Ok(Outcome::Failed);
        }
    };
    let s = &report.summary;
    let c = &s.conservation;
    let figures = [
        ("final_time", s.final_time),
        ("mass", c.mass.final_),
        ("energy", c.energy.final_),
        ("mass drift", c.mass.relative_change),
        ("energy drift", c.energy.relative_change),
    ]
    .into_iter()
    .chain(
        c.momentum
            .iter()
            .map(|d| ("momentum drift", d.relative_change)),
    );
    for (name, v) in figures {
        if !v.is_finite() {
            return Err(Defect {
                kind: "non-finite summary figure",
                message: format!("{name} = {v}"),
            });
        }
    }
    for file in &report.files {
        if file.extension().is_some_and(|e| e == "csv") {
            let t = hydrokit::output::read_snapshot_csv(file).map_err(|e| Defect {
                kind: "unreadable snapshot",
                message: e.to_string(),
            })?;
            for (name, values) in &t.columns {
                if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                    return Err(Defect {
                        kind: "non-finite snapshot value",
                        message: format!("{} column {name}: {v}", file.display()),
                    });
                }
            }
        }
    }
    Ok(Outcome::Ran)
}

/// Steps per case (`HYDROKIT_FUZZ_STEPS`, default 3).
fn steps() -> u64 {
    std::env::var("HYDROKIT_FUZZ_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3)
}

/// The seed of the case generator (`HYDROKIT_FUZZ_SEED`, default fixed,
/// so a run is reproducible; set another to explore new cases).
fn seed() -> u64 {
    std::env::var("HYDROKIT_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x4859_4452_4f4b_4954)
}

fn config(cases: u32) -> Config {
    let mut config = Config::with_cases(cases);
    config.failure_persistence = None;
    config.max_shrink_iters = 200;
    config.rng_seed = proptest::test_runner::RngSeed::Fixed(seed());
    config
}

fn cases() -> u32 {
    std::env::var("HYDROKIT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

#[test]
fn mutated_scenes_run_or_fail_with_a_typed_error() {
    let n = cases();
    // A case's panic is caught and reported as a defect: keep it quiet,
    // and every other thread's as it was.
    let hook = std::sync::Arc::new(std::panic::take_hook());
    let forward = hook.clone();
    std::panic::set_hook(Box::new(move |info| {
        let name = std::thread::current().name().unwrap_or("").to_string();
        if !name.starts_with("fuzz-case-") {
            forward(info);
        }
    }));
    let mut runner = TestRunner::new(config(n));
    let report = std::env::var("HYDROKIT_FUZZ_REPORT").is_ok_and(|v| v == "1");
    let mut tally = std::collections::BTreeMap::<&str, u64>::new();
    let mut outcomes = std::collections::BTreeMap::<String, u64>::new();
    let mut examples = Vec::new();
    let mut k = 0u64;
    if report {
        let strategy = case();
        for _ in 0..n {
            let (scene, mutations) = strategy.new_tree(&mut runner).unwrap().current();
            k += 1;
            match check(mutated(scene, &mutations), k) {
                Ok(o) => *outcomes.entry(format!("{o:?}")).or_insert(0) += 1,
                Err(d) => {
                    *tally.entry(d.kind).or_insert(0) += 1;
                    if examples.len() < 20 {
                        examples.push(format!("[{}] {}", d.kind, d.message));
                    }
                }
            }
        }
        let _ = std::panic::take_hook();
        eprintln!("{n} cases: {outcomes:?}; defects {tally:?}");
        for e in &examples {
            eprintln!("{e}\n");
        }
        assert!(tally.is_empty(), "{} defects", tally.values().sum::<u64>());
        return;
    }
    let counter = std::sync::atomic::AtomicU64::new(k);
    let result = runner.run(&case(), |(scene, mutations)| {
        let k = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        match check(mutated(scene, &mutations), k) {
            Ok(_) => Ok(()),
            Err(d) => Err(TestCaseError::fail(format!("[{}] {}", d.kind, d.message))),
        }
    });
    let _ = std::panic::take_hook();
    drop(hook);
    if let Err(e) = result {
        panic!("{e}");
    }
}

#[test]
fn the_mutations_reach_every_outcome() {
    // The generator is not vacuous: across a few hundred cases some scenes
    // are refused, some runs fail and some run.
    let mut runner = TestRunner::new(config(1));
    let strategy = case();
    let mut seen = std::collections::BTreeSet::new();
    for k in 0..300 {
        let (scene, mutations) = strategy.new_tree(&mut runner).unwrap().current();
        if let Ok(o) = check(mutated(scene, &mutations), 1_000_000 + k) {
            seen.insert(format!("{o:?}"));
        }
    }
    assert_eq!(
        seen.into_iter().collect::<Vec<_>>(),
        ["Failed", "Ran", "Refused"]
    );
}
