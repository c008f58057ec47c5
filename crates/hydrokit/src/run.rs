//! The run driver: builds a scene's pipeline, steps it to the end time,
//! writes snapshots when due, the summary and the plot; writes checkpoints
//! on a schedule, at an interrupt and at a step-limit stop, and resumes
//! from them ([`resume`]) to the same final state, bit for bit.

use crate::checkpoint::{
    Checkpoint, CheckpointError, CheckpointEvery, DriverState, CHECKPOINT_FILE,
};
use crate::output::{
    plot_svg, snapshot_files, snapshot_name, write_pvd, write_snapshot, write_summary,
    Conservation, Curve, Drift, ErrorNorm, OutputError, Panel, SnapshotRecord, StageCount, Stop,
    StopReason, Style, Summary, Table,
};
use crate::scene::{Format, Method, Scene, Source};
use crate::sim::{Comparison, Conserved, SimError, Simulation};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;
use thiserror::Error;

/// A run that failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// The pipeline could not be built or went unstable. When outputs were
    /// requested, the last good state was written first (`snapshot`).
    #[error("{error}{}", .snapshot.as_ref().map(|p| format!(" (last good state written to {})", p.display())).unwrap_or_default())]
    Sim {
        /// What went wrong.
        error: SimError,
        /// The snapshot of the last good state, if written.
        snapshot: Option<PathBuf>,
    },
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Writing, reading or using a checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Checkpoints were asked for without an output directory to put
    /// them in.
    #[error("checkpoints need an output directory (RunOptions::out)")]
    CheckpointWithoutOutput,
    /// The run was interrupted (SIGINT, SIGTERM or the caller's flag)
    /// after a whole step; with outputs on, a checkpoint and a snapshot of
    /// the state were written first.
    #[error("interrupted at step {step} (t = {time}){}{}", .checkpoint.as_ref().map(|p| format!(": checkpoint written to {} (continue with `hydrokit resume {}`)", p.display(), p.display())).unwrap_or_else(|| ": no output directory, nothing written".into()), .snapshot.as_ref().map(|p| format!(", last state in {}", p.display())).unwrap_or_default())]
    Interrupted {
        /// Steps completed.
        step: u64,
        /// The time reached.
        time: f64,
        /// The checkpoint written.
        checkpoint: Option<PathBuf>,
        /// The snapshot of the state at the interrupt.
        snapshot: Option<PathBuf>,
    },
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output directory (None: no files).
    pub out: Option<PathBuf>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
    /// Stop after this many steps (overrides the scene's `max_steps`).
    pub max_steps: Option<u64>,
    /// Write `DIR/checkpoint.hkc` on this schedule, and when the run stops
    /// at `max_steps` before its end time (needs `out`). A resumed run
    /// keeps the checkpoint's schedule when this is None.
    pub checkpoint_every: Option<CheckpointEvery>,
    /// Checked after every step: once true, the run writes a checkpoint
    /// and a snapshot (with `out`) and stops with
    /// [`RunError::Interrupted`].
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The summary (also written as summary.json).
    pub summary: Summary,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The last checkpoint written, with its size in bytes.
    pub checkpoint: Option<(PathBuf, u64)>,
}

/// The index of the snapshot of the last state of a run stopped by its step
/// limit before its end time.
pub const STOP_SNAPSHOT: usize = 9997;
/// The index of the snapshot written at an interrupt (the last good state
/// of an unstable run is 9999).
pub const INTERRUPT_SNAPSHOT: usize = 9998;
/// The index of the snapshot of the last good state of an unstable run.
pub const FAILURE_SNAPSHOT: usize = 9999;

/// Builds the pipeline a scene needs.
pub fn build(scene: &Scene) -> Result<Box<dyn Simulation>, SimError> {
    match scene.method {
        Method::Sph => crate::sph_run::build(scene),
        Method::Mesh => crate::mesh_run::build(scene),
    }
}

fn table(sim: &dyn Simulation) -> Result<Table, OutputError> {
    let mut t = Table::new();
    for (name, values) in sim.columns() {
        t.push(&name, values)?;
    }
    Ok(t)
}

fn conservation(a: &Conserved, b: &Conserved) -> Conservation {
    // Momentum drifts are measured against Σ m |v| at the start when the
    // total momentum itself is zero (as in a symmetric blast).
    Conservation {
        mass: Drift::new(a.mass, b.mass),
        momentum: a
            .momentum
            .iter()
            .zip(&b.momentum)
            .map(|(&x, &y)| Drift::with_scale(x, y, a.mass.abs().max(f64::MIN_POSITIVE)))
            .collect(),
        energy: Drift::new(a.energy, b.energy),
    }
}

/// Runs a scene to its end time.
pub fn run(scene: &Scene, options: &RunOptions) -> Result<RunReport, RunError> {
    run_with(scene, options, &build)
}

/// The pipeline builder a run uses: [`build`] on one process; the
/// distributed runs of `hydrokit-cli`'s `mpi` feature pass their own.
pub type Builder = dyn Fn(&Scene) -> Result<Box<dyn Simulation>, SimError>;

/// [`run`] with the pipeline from `build`.
pub fn run_with(
    scene: &Scene,
    options: &RunOptions,
    build: &Builder,
) -> Result<RunReport, RunError> {
    let sim = build(scene).map_err(|error| RunError::Sim {
        error,
        snapshot: None,
    })?;
    let mut driver = Driver::new(scene.clone(), sim, options, None)?;
    driver.write_initial()?;
    driver.go()
}

/// Continues the run saved in a checkpoint file to its end time. Outputs
/// go to `options.out`, by default the checkpoint's directory, continuing
/// its snapshot sequence; the checkpoint schedule is the checkpoint's
/// unless `options.checkpoint_every` is set.
pub fn resume(path: &Path, options: &RunOptions) -> Result<RunReport, RunError> {
    resume_with(path, options, &build)
}

/// [`resume`] with the pipeline from `build`.
pub fn resume_with(
    path: &Path,
    options: &RunOptions,
    build: &Builder,
) -> Result<RunReport, RunError> {
    let ck = crate::checkpoint::read(path)?;
    let located = RunError::Checkpoint;
    let source = Source {
        name: format!("the scene in checkpoint {}", path.display()),
        text: ck.scene.clone(),
        rewritten: true,
        // The scene's file paths were made absolute when it was written.
        dir: None,
    };
    let scene = source.scene().map_err(|source| {
        located(CheckpointError::Scene {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
    })?;
    let mut sim = build(&scene).map_err(|source| {
        located(CheckpointError::Build {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
    })?;
    sim.restore_state(&ck.sim).map_err(|source| {
        located(CheckpointError::State {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
    })?;
    let mut options = options.clone();
    if options.out.is_none() {
        options.out = Some(match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        });
    }
    if options.checkpoint_every.is_none() {
        options.checkpoint_every = ck.driver.checkpoint_every;
    }
    let driver = Driver::new(scene, sim, &options, Some(&ck.driver))?;
    driver.go()
}

/// The state of a run between steps: the pipeline, the output schedule,
/// the checkpoint schedule.
struct Driver<'a> {
    scene: Scene,
    sim: Box<dyn Simulation>,
    options: &'a RunOptions,
    /// Output times: evenly spaced, the end included; t = 0 when > 1.
    times: Vec<f64>,
    next_out: usize,
    outputs: u64,
    records: Vec<SnapshotRecord>,
    files: Vec<PathBuf>,
    initial: Conserved,
    /// Wall time of earlier parts of the run (before a resume).
    wall_before: f64,
    started: Instant,
    last_checkpoint: Instant,
    checkpoints: u64,
    checkpoint: Option<(PathBuf, u64)>,
    /// The step of the last checkpoint written, so none is written twice.
    checkpoint_step: Option<u64>,
}

impl<'a> Driver<'a> {
    fn new(
        scene: Scene,
        sim: Box<dyn Simulation>,
        options: &'a RunOptions,
        saved: Option<&DriverState>,
    ) -> Result<Self, RunError> {
        if options.checkpoint_every.is_some() && options.out.is_none() {
            return Err(RunError::CheckpointWithoutOutput);
        }
        let n_out = scene.output.snapshots;
        let times: Vec<f64> = if n_out == 1 {
            vec![scene.t_end]
        } else {
            (0..n_out)
                .map(|k| scene.t_end * k as f64 / (n_out - 1) as f64)
                .collect()
        };
        let now = Instant::now();
        let mut d = Self {
            initial: sim.conserved(),
            scene,
            sim,
            options,
            times,
            next_out: 0,
            outputs: 0,
            records: Vec::new(),
            files: Vec::new(),
            wall_before: 0.0,
            started: now,
            last_checkpoint: now,
            checkpoints: 0,
            checkpoint: None,
            checkpoint_step: None,
        };
        if let Some(s) = saved {
            d.next_out = usize::try_from(s.next_output).unwrap_or(usize::MAX);
            d.outputs = s.outputs;
            d.records = s
                .snapshots
                .iter()
                .map(|(index, time, file)| {
                    let index = usize::try_from(*index).unwrap_or(usize::MAX);
                    SnapshotRecord {
                        index,
                        time: *time,
                        file: file.clone(),
                        files: snapshot_files(
                            index,
                            &d.scene.output.formats,
                            d.scene.method == Method::Sph,
                        ),
                    }
                })
                .collect();
            d.initial = Conserved {
                mass: s.initial_mass,
                momentum: s.initial_momentum.clone(),
                energy: s.initial_energy,
            };
            d.wall_before = s.wall_seconds;
            d.checkpoints = s.checkpoints;
            d.checkpoint_step = Some(d.sim.steps());
        }
        Ok(d)
    }

    /// Writes snapshot `index` of the current state in every format of the
    /// scene, if outputs are on; a recorded snapshot joins the summary's
    /// list (and the VTK collection `snapshots.pvd`).
    fn snapshot(&mut self, index: usize, record: bool) -> Result<Vec<PathBuf>, OutputError> {
        let Some(dir) = &self.options.out else {
            return Ok(Vec::new());
        };
        let formats = &self.scene.output.formats;
        let files = write_snapshot(
            dir,
            index,
            formats,
            self.sim.time(),
            self.sim.steps(),
            &self.sim.geometry(),
            &table(self.sim.as_ref())?,
        )?;
        if record {
            let names: Vec<String> = files.iter().map(|p| file_name(p)).collect();
            self.records.push(SnapshotRecord {
                index,
                time: self.sim.time(),
                file: names.first().cloned().unwrap_or_default(),
                files: names,
            });
            self.files.extend(files.iter().cloned());
            if formats.contains(&Format::Vtk) {
                let particles = self.scene.method == Method::Sph;
                let series: Vec<(f64, String)> = self
                    .records
                    .iter()
                    .map(|r| (r.time, snapshot_name(r.index, Format::Vtk, particles)))
                    .collect();
                let pvd = dir.join(PVD_FILE);
                write_pvd(&pvd, &series)?;
                if !self.files.contains(&pvd) {
                    self.files.push(pvd);
                }
            }
        }
        Ok(files)
    }

    /// The stop record of the current state.
    fn stop(&self, reason: StopReason, message: Option<String>, snapshot: &[PathBuf]) -> Stop {
        Stop {
            reason,
            step: self.sim.steps(),
            time: self.sim.time(),
            message,
            snapshot: snapshot.iter().map(|p| file_name(p)).collect(),
        }
    }

    /// The snapshot at t = 0 when the schedule has one.
    fn write_initial(&mut self) -> Result<(), RunError> {
        if self.times[0] <= 0.0 {
            self.snapshot(0, true)?;
            self.outputs += 1;
            self.next_out = 1;
        }
        Ok(())
    }

    fn wall_seconds(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// Writes `DIR/checkpoint.hkc` (outputs on), unless one was written
    /// at this step already.
    fn write_checkpoint(&mut self) -> Result<Option<PathBuf>, RunError> {
        let Some(dir) = &self.options.out else {
            return Ok(None);
        };
        let path = dir.join(CHECKPOINT_FILE);
        if self.checkpoint_step == Some(self.sim.steps()) && path.exists() {
            return Ok(Some(path));
        }
        std::fs::create_dir_all(dir).map_err(|e| CheckpointError::Io {
            action: "create the directory of",
            path: path.clone(),
            message: e.to_string(),
        })?;
        let scene = toml::to_string(&self.scene).map_err(|e| CheckpointError::Encode {
            message: format!("the scene: {e}"),
        })?;
        let ck = Checkpoint {
            hydrokit: env!("CARGO_PKG_VERSION").to_string(),
            scene,
            sim: self.sim.save_state(),
            driver: DriverState {
                next_output: self.next_out as u64,
                outputs: self.outputs,
                snapshots: self
                    .records
                    .iter()
                    .map(|r| (r.index as u64, r.time, r.file.clone()))
                    .collect(),
                initial_mass: self.initial.mass,
                initial_momentum: self.initial.momentum.clone(),
                initial_energy: self.initial.energy,
                wall_seconds: self.wall_seconds(),
                checkpoint_every: self.options.checkpoint_every,
                checkpoints: self.checkpoints + 1,
            },
        };
        let size = crate::checkpoint::write(&path, &ck)?;
        self.checkpoints += 1;
        self.checkpoint_step = Some(self.sim.steps());
        self.last_checkpoint = Instant::now();
        self.checkpoint = Some((path.clone(), size));
        Ok(Some(path))
    }

    /// Whether the schedule asks for a checkpoint now.
    fn checkpoint_due(&self, t_before: f64) -> bool {
        if self.sim.time() >= self.scene.t_end {
            // The run is over: nothing to continue.
            return false;
        }
        match self.options.checkpoint_every {
            // A multiple of the interval passed during the last step.
            Some(CheckpointEvery::SimTime(dt)) => {
                (self.sim.time() / dt).floor() > (t_before / dt).floor()
            }
            Some(CheckpointEvery::WallMinutes(m)) => {
                self.last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m
            }
            None => false,
        }
    }

    fn interrupted(&self) -> bool {
        self.options
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Writes a checkpoint and a snapshot, and the error that stops.
    fn interrupt(&mut self) -> RunError {
        let checkpoint = match self.write_checkpoint() {
            Ok(p) => p,
            Err(e) => return e,
        };
        let snapshot = match self.snapshot(INTERRUPT_SNAPSHOT, false) {
            Ok(p) => p,
            Err(e) => return e.into(),
        };
        let stop = self.stop(
            StopReason::Interrupted,
            Some("interrupted (SIGINT, SIGTERM or the caller's flag) after a whole step".into()),
            &snapshot,
        );
        if let Err(e) = self.write_stop_summary(stop) {
            return e.into();
        }
        RunError::Interrupted {
            step: self.sim.steps(),
            time: self.sim.time(),
            checkpoint,
            snapshot: snapshot.first().cloned(),
        }
    }

    /// Writes the last good state and the summary saying why the run
    /// stopped (when outputs are on), and wraps the error.
    fn fail(&mut self, error: SimError) -> RunError {
        // The last good state, apart from the regular ones. Writing it is
        // best effort: the error that stopped the run is the one to report.
        let snapshot = self.snapshot(FAILURE_SNAPSHOT, false).unwrap_or_default();
        let stop = self.stop(StopReason::Error, Some(error.to_string()), &snapshot);
        let _ = self.write_stop_summary(stop);
        RunError::Sim {
            error,
            snapshot: snapshot.first().cloned(),
        }
    }

    /// The summary of a run that stops with an error or an interrupt.
    fn write_stop_summary(&mut self, stop: Stop) -> Result<(), OutputError> {
        let summary = self.summary(stop, &self.sim.compare());
        if let Some(dir) = &self.options.out {
            write_summary(dir, &summary)?;
        }
        Ok(())
    }

    /// The smallest timestep the run accepts.
    fn dt_floor(&self) -> f64 {
        self.scene
            .numerics
            .dt_min
            .unwrap_or(DT_FLOOR_OF_END_TIME * self.scene.t_end)
    }

    fn collapse(&self, dt: f64, floor: f64) -> SimError {
        let (element, index) = self.sim.dt_limiter();
        SimError::TimestepCollapse {
            step: self.sim.steps(),
            time: self.sim.time(),
            dt,
            floor,
            element,
            index,
        }
    }

    /// Steps to the end time (or the step limit), then the summary. A
    /// snapshot or checkpoint that cannot be written stops the run with a
    /// summary saying so (best effort: the file system may be what failed).
    fn go(mut self) -> Result<RunReport, RunError> {
        match self.advance() {
            Ok(stop) => self.finish(stop),
            Err(e) => {
                if matches!(e, RunError::Output(_) | RunError::Checkpoint(_)) {
                    let stop = self.stop(StopReason::Error, Some(e.to_string()), &[]);
                    let _ = self.write_stop_summary(stop);
                }
                Err(e)
            }
        }
    }

    /// The stepping loop of [`Driver::go`]: how the run stopped.
    fn advance(&mut self) -> Result<Stop, RunError> {
        let max_steps = self.options.max_steps.or(self.scene.numerics.max_steps);
        let t_end = self.scene.t_end;
        let bar = progress_bar(self.options.progress, &self.scene);
        let floor = self.dt_floor();
        while self.sim.time() < t_end && max_steps.is_none_or(|m| self.sim.steps() < m) {
            if self.interrupted() {
                return Err(self.interrupt());
            }
            let target = self.times.get(self.next_out).copied().unwrap_or(t_end);
            let dt = match self.sim.dt() {
                Ok(dt) => dt,
                Err(error) => return Err(self.fail(error)),
            };
            let t_before = self.sim.time();
            // A step below the floor, or one too small to move the time
            // (which would never end), is a collapse.
            if dt < floor || (t_before + dt == t_before && dt < target - t_before) {
                let error = self.collapse(dt, floor.max(f64::EPSILON * t_before));
                return Err(self.fail(error));
            }
            // Land exactly on the next output time.
            let remaining = target - t_before;
            let (h, lands) = if dt >= remaining {
                (remaining, true)
            } else {
                (dt, false)
            };
            if h.is_nan() || h <= 0.0 {
                self.next_out += 1;
                continue;
            }
            if let Err(error) = self.sim.step(h) {
                return Err(self.fail(error));
            }
            if lands {
                self.snapshot(self.next_out, true)?;
                self.outputs += 1;
                self.next_out += 1;
            }
            if self.checkpoint_due(t_before) {
                self.write_checkpoint()?;
            }
            if let Some(bar) = &bar {
                bar.set_position((1000.0 * self.sim.time() / t_end) as u64);
                bar.set_message(format!(
                    "t = {:.4e}  step {}  dt = {:.3e}",
                    self.sim.time(),
                    self.sim.steps(),
                    h
                ));
            }
        }
        if let Some(bar) = &bar {
            bar.finish_and_clear();
        }
        // A signal during the last step leaves a finished run finished.
        if self.interrupted() && self.sim.time() < t_end {
            return Err(self.interrupt());
        }
        // Stopped by the step limit before the end: the last state, and a
        // checkpoint to go on from when checkpoints are on.
        let stop = if self.sim.time() < t_end {
            if self.options.checkpoint_every.is_some() {
                self.write_checkpoint()?;
            }
            let snapshot = self.snapshot(STOP_SNAPSHOT, false)?;
            self.files.extend(snapshot.iter().cloned());
            let limit = max_steps.unwrap_or_default();
            let message =
                format!("stopped by the step limit ({limit} steps) before t_end = {t_end}");
            self.stop(StopReason::MaxSteps, Some(message), &snapshot)
        } else {
            self.stop(StopReason::EndTime, None, &[])
        };
        Ok(stop)
    }

    /// The summary of the run so far, ending with `stop`; `comparisons` are
    /// the state's against the exact solution.
    fn summary(&self, stop: Stop, comparisons: &[Comparison]) -> Summary {
        let sim = self.sim.as_ref();
        let scene = &self.scene;
        let wall = self.wall_seconds();
        let mut stages: Vec<StageCount> = sim
            .stages()
            .into_iter()
            .map(|(name, calls)| StageCount { name, calls })
            .collect();
        stages.push(StageCount {
            name: "snapshot-output".into(),
            calls: self.outputs,
        });
        let elements = sim.elements();
        let summary = Summary {
            scene: scene.name.clone(),
            method: sim.method().into(),
            dimension: sim.dimension(),
            particles: (sim.method() == "sph").then_some(elements),
            cells: (sim.method() == "mesh").then_some(elements),
            steps: sim.steps(),
            final_time: sim.time(),
            wall_seconds: wall,
            updates_per_second: if wall > 0.0 {
                elements as f64 * sim.steps() as f64 / wall
            } else {
                0.0
            },
            conservation: conservation(&self.initial, &sim.conserved()),
            stages,
            errors: comparisons
                .iter()
                .map(|c| ErrorNorm {
                    quantity: c.quantity.clone(),
                    l1: c.l1,
                })
                .collect(),
            snapshots: self.records.clone(),
            stop: Some(stop),
        };
        summary
    }

    fn finish(mut self, stop: Stop) -> Result<RunReport, RunError> {
        let comparisons = self.sim.compare();
        let summary = self.summary(stop, &comparisons);
        let sim = self.sim.as_ref();
        let scene = &self.scene;
        let mut files = std::mem::take(&mut self.files);
        if let Some(dir) = &self.options.out {
            files.push(write_summary(dir, &summary)?);
            if scene.output.plot && !comparisons.is_empty() {
                let path = dir.join(format!("{}.svg", scene.name));
                let panels: Vec<Panel> = comparisons
                    .iter()
                    .map(|c| {
                        Panel::new(
                            &c.quantity,
                            vec![
                                Curve::new(
                                    &format!("{} {}", scene.name, sim.method()),
                                    c.numerical.x.clone(),
                                    c.numerical.y.clone(),
                                    Style::Markers,
                                ),
                                Curve::new(
                                    "exact",
                                    c.exact.x.clone(),
                                    c.exact.y.clone(),
                                    Style::Line,
                                ),
                            ],
                        )
                    })
                    .collect();
                let title = format!("{} at t = {:.4}", scene.name, sim.time());
                plot_svg(&path, &title, &comparisons[0].abscissa, &panels)?;
                files.push(path);
            }
        }
        if let Some((path, _)) = &self.checkpoint {
            files.push(path.clone());
        }
        Ok(RunReport {
            summary,
            files,
            checkpoint: self.checkpoint,
        })
    }
}

/// The ParaView collection listing a run's VTK snapshots with their times.
pub const PVD_FILE: &str = "snapshots.pvd";

/// A path's file name as text.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The default timestep floor as a fraction of the end time (a run that
/// would need more than 10¹² steps has collapsed).
pub const DT_FLOOR_OF_END_TIME: f64 = 1e-12;

fn progress_bar(wanted: bool, scene: &Scene) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !wanted || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(1000);
    let style = indicatif::ProgressStyle::with_template(
        "{prefix} [{bar:30}] {percent:>3}%  {msg}  ETA {eta}",
    )
    .ok()?
    .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(scene.name.clone());
    Some(bar)
}

/// The summary as the few lines the CLI prints at the end.
pub fn summary_text(s: &Summary, out: Option<&Path>) -> String {
    let mut t = String::new();
    let elements = s.particles.or(s.cells).unwrap_or(0);
    let kind = if s.particles.is_some() {
        "particles"
    } else {
        "cells"
    };
    t += &format!(
        "{}: {} {}-D, {} {kind}, {} steps to t = {:.6}, {:.2} s wall, {:.3e} {} updates/s\n",
        s.scene,
        s.method,
        s.dimension,
        elements,
        s.steps,
        s.final_time,
        s.wall_seconds,
        s.updates_per_second,
        if s.particles.is_some() {
            "particle"
        } else {
            "cell"
        }
    );
    let c = &s.conservation;
    t += &format!(
        "conservation: mass {:+.3e}, energy {:+.3e}, momentum [{}] (relative change)\n",
        c.mass.relative_change,
        c.energy.relative_change,
        c.momentum
            .iter()
            .map(|d| format!("{:+.3e}", d.relative_change))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !s.errors.is_empty() {
        t += &format!(
            "L1 error vs exact: {}\n",
            s.errors
                .iter()
                .map(|e| format!("{} {:.4e}", e.quantity, e.l1))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    t += &format!(
        "stages: {}\n",
        s.stages
            .iter()
            .map(|st| format!("{} {}", st.name, st.calls))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(stop) = s
        .stop
        .as_ref()
        .filter(|st| st.reason != StopReason::EndTime)
    {
        t += &format!(
            "stopped at step {}, t = {:.6}: {}{}\n",
            stop.step,
            stop.time,
            stop.message.as_deref().unwrap_or("before the end time"),
            if stop.snapshot.is_empty() {
                String::new()
            } else {
                format!("; last state in {}", stop.snapshot.join(", "))
            }
        );
    }
    if let Some(dir) = out {
        t += &format!("outputs in {}\n", dir.display());
    }
    t
}
