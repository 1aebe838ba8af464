//! Parameter sweeps: one scene, a grid of `--set` overrides, run as child processes
//! (`jackson2d sweep SWEEP.toml`; the file's keys are in SCENES.md, "Sweeps").
//!
//! A parameter study (003: 13 Stokes numbers times 3 initial packings) is one scene and the
//! Cartesian product of a few axes of overrides, each axis one scene key (or several keys that
//! move together) and its values. A sweep expands the product, checks every run's scene with the
//! scene loader before anything runs, gives each run a stable directory `run_NNNN` (its index in
//! the product, row-major, the first axis slowest) and writes the manifest `sweep.json`. It then
//! runs `jackson2d run` (the same binary) once per run, at most `--jobs` at a time, each with its
//! output in its run directory and its stdout and stderr in `RUN_DIR/log.txt`, and gathers one
//! table of the runs' `summary.json` files (`summaries.csv`, `summaries.json`). For a cluster it
//! writes the same runs as a Slurm job array or a GNU parallel job list instead
//! (`--emit slurm|parallel`); every cluster task is `jackson2d sweep SWEEP.toml --only INDEX`, so
//! the rules below hold there too.
//!
//! Runs are child processes, not threads: a run that fails or aborts does not take the sweep with
//! it, each run has its own thread pool (`--threads`), and `jackson2d run` stays the one way a
//! run is made (its output directory is the same as a run by hand).
//!
//! # The resume rule
//!
//! The state of a run is read from its directory only, so a sweep killed in any way (SIGKILL
//! included) resumes by running the same command again:
//!
//! * `summary.json` exists: the run is finished, **done** if its `completed` is true, else
//!   **failed**; it is not started again (a failed run only with `--retry-failed`, from scratch).
//! * no `summary.json`, but `exit.json` exists: the run's process ended on its own with a
//!   non-zero status (or a signal other than SIGINT, SIGTERM or SIGHUP) before writing a
//!   summary; it is **failed**, as above.
//! * otherwise a directory that exists is **incomplete** (the sweep was interrupted while it
//!   ran): with `checkpoint.bin` (every run kind, one-velocity and two-phase, writes one and can
//!   restart from it) it is continued with `jackson2d run --restart`; else it is run again from scratch in the same
//!   directory, everything in it but `log.txt` and `run.lock` removed first (`run` refuses a
//!   directory that holds a run, and `run --overwrite` would keep the sweep's `exit.json`).
//! * no directory: **pending**, run from scratch.
//!
//! Every start of a child appends a line `index unix_time mode pid` to `SWEEP_DIR/starts.log`
//! (mode `fresh` or `restart`), so that it can be checked that no finished run was started twice.
//! While its child runs, the sweep holds an exclusive `flock` on `RUN_DIR/run.lock`: two sweeps
//! (or two cluster tasks) never run the same run at once; the second skips it.
//!
//! The manifest guards the directories: if `sweep.json` exists and a run index present in both
//! maps to another scene, other overrides or a scene that resolves differently (the scene file, a
//! base or a mesh file was edited), the sweep refuses to run instead of mixing runs.
//!
//! # Signals
//!
//! On SIGINT, SIGTERM or SIGHUP the sweep stops starting runs, sends SIGTERM to its running
//! children (SIGKILL after 10 s), waits for them, gathers and exits with 128 + the signal. The
//! children stay in the sweep's process group (a Ctrl-C reaches them too) and, on Linux, get
//! SIGTERM from the kernel if the sweep dies without cleaning up (`PR_SET_PDEATHSIG`). The
//! handler only stores the signal number in an atomic (async-signal-safe); it is installed with
//! `libc::sigaction`, already a dependency, so no signal crate is needed.

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::writers::atomic_write;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The most runs one sweep may expand to.
pub const MAX_RUNS: usize = 1_000_000;

/// A sweep file as written (`SWEEP.toml`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// the scene, relative to the sweep file (or absolute)
    pub scene: String,
    /// the sweep directory, relative to the sweep file (or absolute); `--out` replaces it
    pub out: String,
    /// free text
    #[serde(default)]
    pub description: String,
    /// `key=value` overrides applied to every run, before the axes'
    #[serde(default)]
    pub set: Vec<String>,
    /// the axes of the product, the first one slowest
    pub axis: Vec<AxisSpec>,
}

/// One `[[axis]]` table: `key` or `keys`, and exactly one of `values`, `logspace`, `linspace`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub key: Option<String>,
    pub keys: Option<Vec<String>>,
    pub values: Option<Vec<toml::Value>>,
    pub logspace: Option<Span>,
    pub linspace: Option<Span>,
}

/// `{ from, to, n }`: n points from `from` to `to`, both included. Ends written as integers
/// whose points all come out integral give integer points (`linspace = { from = 1, to = 4, n =
/// 4 }` over `mesh.refine`, an integer key, is 1, 2, 3, 4, not 1.0, ...); otherwise the points are
/// floats.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Span {
    pub from: End,
    pub to: End,
    pub n: usize,
}

/// An end of a [`Span`]: its value, and whether the sweep file wrote it as an integer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    pub value: f64,
    pub integer: bool,
}

impl<'de> Deserialize<'de> for End {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = End;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number")
            }
            fn visit_i64<E>(self, v: i64) -> std::result::Result<End, E> {
                Ok(End {
                    value: v as f64,
                    integer: true,
                })
            }
            fn visit_u64<E>(self, v: u64) -> std::result::Result<End, E> {
                Ok(End {
                    value: v as f64,
                    integer: true,
                })
            }
            fn visit_f64<E>(self, v: f64) -> std::result::Result<End, E> {
                Ok(End {
                    value: v,
                    integer: false,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// The points of a span as TOML values: integers where both ends were written as integers and
/// every point is an integer (within the doubles that hold every integer, |x| <= 2^53), floats
/// otherwise.
fn span_values(s: &Span, x: Vec<f64>) -> Vec<toml::Value> {
    const EXACT: f64 = 9_007_199_254_740_992.0;
    let integral =
        s.from.integer && s.to.integer && x.iter().all(|v| v.fract() == 0.0 && v.abs() <= EXACT);
    x.into_iter()
        .map(|v| {
            if integral {
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            }
        })
        .collect()
}

/// An expanded axis: its keys and its points (one value per key at each point).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub keys: Vec<String>,
    pub points: Vec<Vec<toml::Value>>,
}

/// One run of the product.
#[derive(Clone, Debug)]
pub struct Run {
    /// index in the product (row-major, the first axis slowest)
    pub index: usize,
    /// the run directory's name, `run_NNNN`
    pub dir: String,
    /// (key, value) for every key of every axis, in axis order
    pub values: Vec<(String, toml::Value)>,
    /// the sweep's `set`, then `key=value` for every axis key: the `--set` arguments of the run
    pub overrides: Vec<String>,
    /// the scene can continue from a checkpoint (every scene can, since the two-phase restart of
    /// 2026-12-17; kept in the manifest)
    pub restartable: bool,
    /// FNV-1a hash of the resolved scene (the scene file, its bases, mesh and the overrides)
    pub fingerprint: String,
}

/// A loaded and checked sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// the sweep file
    pub file: PathBuf,
    pub spec: SweepFile,
    /// the scene file (resolved against the sweep file's directory)
    pub scene: PathBuf,
    /// the sweep directory
    pub out: PathBuf,
    pub axes: Vec<Axis>,
    pub runs: Vec<Run>,
}

fn input_err(file: &Path, message: impl Into<String>) -> Error {
    Error::Input {
        file: file.to_path_buf(),
        message: message.into(),
    }
}

/// n points from `from` to `to` evenly spaced in log: `from * (to/from)^(i/(n-1))`. The ends are
/// `from` and `to` exactly, the points between are rounded to 15 significant digits (so that the
/// decades of `logspace(0.01, 100, 5)` are the doubles nearest 0.1, 1, 10 and not a few ulps
/// off).
pub fn logspace(from: f64, to: f64, n: usize) -> Vec<f64> {
    let (a, b) = (from.log10(), to.log10());
    (0..n)
        .map(|i| match i {
            0 => from,
            i if i + 1 == n => to,
            i => round_15(10f64.powf(a + (b - a) * i as f64 / (n - 1) as f64)),
        })
        .collect()
}

/// n points from `from` to `to` evenly spaced: `(from (n-1-i) + to i) / (n-1)`, the ends exact,
/// the points between rounded to 15 significant digits (`linspace(0.1, 1, 11)` gives the doubles
/// nearest 0.19, 0.28, ...).
pub fn linspace(from: f64, to: f64, n: usize) -> Vec<f64> {
    let m = (n - 1) as f64;
    (0..n)
        .map(|i| match i {
            0 => from,
            i if i + 1 == n => to,
            i => round_15((from * (m - i as f64) + to * i as f64) / m),
        })
        .collect()
}

fn round_15(x: f64) -> f64 {
    format!("{x:.14e}").parse().unwrap_or(x)
}

/// A value as `--set` reads it back (TOML text; floats in their shortest exact form).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) if x.is_nan() => "nan".into(),
        toml::Value::Float(x) if x.is_infinite() => if *x > 0.0 { "inf" } else { "-inf" }.into(),
        toml::Value::Float(x) => format!("{x:?}"),
        other => other.to_string(),
    }
}

/// A value as a table cell: strings without their quotes, everything else as [`value_text`].
pub fn value_cell(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => value_text(other),
    }
}

/// A serde error of the sweep file as "key `axis[0].logspace.n`: message" (`prefix`: the path of
/// the deserialised value in the file).
fn serde_err(file: &Path, prefix: &str, e: &toml::de::Error) -> Error {
    let (key, msg) = crate::scene::toml_error_key(e, prefix);
    crate::scene::keyed_serde_error(file, &key, msg)
}

fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The key of a `key=value` override (trimmed), or `None` without `=`.
fn override_key(o: &str) -> Option<&str> {
    o.split_once('=').map(|(k, _)| k.trim())
}

impl AxisSpec {
    fn expand(&self, file: &Path, k: usize) -> Result<Axis> {
        let at = |key: &str, msg: &str| input_err(file, format!("key `axis[{k}].{key}`: {msg}"));
        let keys = match (&self.key, &self.keys) {
            (Some(key), None) => vec![key.clone()],
            (None, Some(keys)) if !keys.is_empty() => keys.clone(),
            (None, Some(_)) => return Err(at("keys", "must name at least one scene key")),
            _ => {
                return Err(input_err(
                    file,
                    format!(
                        "axis[{k}]: give exactly one of `key` (one scene key) and `keys` (scene keys that move together)"
                    ),
                ));
            }
        };
        for key in &keys {
            if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) || key.contains('=') {
                return Err(at(
                    if self.key.is_some() { "key" } else { "keys" },
                    &format!(
                        "`{key}` is not a scene key (a dotted path of table names and a key, e.g. fluid.eta)"
                    ),
                ));
            }
        }
        let given = [
            self.values.is_some(),
            self.logspace.is_some(),
            self.linspace.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(input_err(
                file,
                format!(
                    "axis[{k}] (`{}`): give exactly one of `values = [...]`, `logspace = {{ from, to, n }}` and `linspace = {{ from, to, n }}`",
                    keys.join("`, `")
                ),
            ));
        }
        let points: Vec<Vec<toml::Value>> = if let Some(values) = &self.values {
            if values.is_empty() {
                return Err(at("values", "must hold at least one value"));
            }
            if self.keys.is_some() {
                let mut points = Vec::with_capacity(values.len());
                for (j, v) in values.iter().enumerate() {
                    match v {
                        toml::Value::Array(a) if a.len() == keys.len() => points.push(a.clone()),
                        _ => {
                            return Err(at(
                                &format!("values[{j}]"),
                                &format!(
                                    "= {}: with `keys` every value must be an array of {} values, one per key ({})",
                                    value_text(v),
                                    keys.len(),
                                    keys.join(", ")
                                ),
                            ));
                        }
                    }
                }
                points
            } else {
                values.iter().map(|v| vec![v.clone()]).collect()
            }
        } else {
            if self.keys.is_some() {
                return Err(at(
                    "keys",
                    "`keys` takes `values` (one array of values per point), not a range",
                ));
            }
            let (name, s, log) = match (&self.logspace, &self.linspace) {
                (Some(s), _) => ("logspace", s, true),
                (_, Some(s)) => ("linspace", s, false),
                _ => unreachable!("one of the three is given"),
            };
            let (from, to) = (s.from.value, s.to.value);
            let ok = if log {
                from.is_finite() && to.is_finite() && from > 0.0 && to > 0.0
            } else {
                from.is_finite() && to.is_finite()
            };
            if !ok {
                return Err(at(
                    name,
                    &format!(
                        "from = {}, to = {}: must be finite numbers{}",
                        from,
                        to,
                        if log { " > 0" } else { "" }
                    ),
                ));
            }
            if s.n < 2 {
                return Err(at(
                    &format!("{name}.n"),
                    &format!("= {}: must be an integer >= 2", s.n),
                ));
            }
            let x = if log {
                logspace(from, to, s.n)
            } else {
                linspace(from, to, s.n)
            };
            span_values(s, x).into_iter().map(|v| vec![v]).collect()
        };
        Ok(Axis { keys, points })
    }
}

impl Sweep {
    /// Read a sweep file, expand it and check every run's scene; `out` replaces the file's `out`.
    pub fn load(path: &Path, out: Option<&Path>) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| input_err(path, format!("cannot read the sweep file: {e}")))?;
        let doc: toml::Table = toml::from_str(&text)
            .map_err(|e| input_err(path, format!("malformed TOML: {}", e.to_string().trim())))?;
        // the axes one by one first, so that an error names the axis by its index
        if let Some(toml::Value::Array(axes)) = doc.get("axis") {
            for (k, a) in axes.iter().enumerate() {
                AxisSpec::deserialize(a.clone())
                    .map_err(|e| serde_err(path, &format!("axis[{k}]"), &e))?;
            }
        }
        let spec =
            SweepFile::deserialize(toml::Value::Table(doc)).map_err(|e| serde_err(path, "", &e))?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        let scene = base.join(&spec.scene);
        if !scene.is_file() {
            return Err(Error::Value {
                file: path.to_path_buf(),
                key: "scene".into(),
                value: format!("\"{}\"", spec.scene),
                allowed: format!(
                    "a readable scene file, relative to the sweep file ({} is not a file)",
                    scene.display()
                ),
            });
        }
        let out = match out {
            Some(o) => o.to_path_buf(),
            None => base.join(&spec.out),
        };
        if spec.axis.is_empty() {
            return Err(input_err(
                path,
                "key `axis`: give at least one [[axis]] table",
            ));
        }
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for (j, o) in spec.set.iter().enumerate() {
            let Some(k) = override_key(o) else {
                return Err(input_err(
                    path,
                    format!("key `set[{j}]` = \"{o}\": expected \"key=value\""),
                ));
            };
            seen.insert(k.to_string(), format!("set[{j}]"));
        }
        let mut axes = Vec::with_capacity(spec.axis.len());
        for (k, a) in spec.axis.iter().enumerate() {
            let axis = a.expand(path, k)?;
            for key in &axis.keys {
                if let Some(other) = seen.insert(key.clone(), format!("axis[{k}]")) {
                    return Err(input_err(
                        path,
                        format!(
                            "axis[{k}]: key `{key}` is also set by {other}: a key may be set in one place only"
                        ),
                    ));
                }
            }
            axes.push(axis);
        }
        let mut n: usize = 1;
        for a in &axes {
            n = n
                .checked_mul(a.points.len())
                .filter(|&n| n <= MAX_RUNS)
                .ok_or_else(|| {
                    input_err(
                        path,
                        format!("the axes expand to more than {MAX_RUNS} runs"),
                    )
                })?;
        }
        let mut runs = Vec::with_capacity(n);
        // scene errors grouped by message: (message, first run's assignments, count)
        let mut rejected: Vec<(String, String, usize)> = Vec::new();
        for index in 0..n {
            let mut digits = vec![0; axes.len()];
            let mut rem = index;
            for (d, a) in digits.iter_mut().zip(&axes).rev() {
                *d = rem % a.points.len();
                rem /= a.points.len();
            }
            let mut values = Vec::new();
            let mut overrides = spec.set.clone();
            let mut assigned = Vec::new();
            for (k, (a, &d)) in axes.iter().zip(&digits).enumerate() {
                for (key, v) in a.keys.iter().zip(&a.points[d]) {
                    overrides.push(format!("{key}={}", value_text(v)));
                    assigned.push(format!("axis[{k}] `{key}` = {}", value_text(v)));
                    values.push((key.clone(), v.clone()));
                }
            }
            let dir = format!("run_{index:04}");
            let checked = Scene::load(&scene, &overrides).and_then(|s| {
                if s.spec.two_phase.is_some() {
                    s.two_phase_model()?;
                } else {
                    s.model()?;
                }
                Ok(s)
            });
            match checked {
                Ok(s) => {
                    let resolved = s.resolved_toml();
                    let body = resolved.split_once('\n').map_or("", |(_, b)| b);
                    runs.push(Run {
                        index,
                        dir,
                        values,
                        overrides,
                        // every kind of scene restarts from its checkpoint (the two-phase
                        // runs since 2026-12-17); the flag stays in the manifest
                        restartable: true,
                        fingerprint: fnv1a(body),
                    });
                }
                Err(e) => {
                    let msg = e.to_string();
                    match rejected.iter_mut().find(|r| r.0 == msg) {
                        Some(r) => r.2 += 1,
                        None => rejected.push((msg, format!("{dir}: {}", assigned.join(", ")), 1)),
                    }
                }
            }
        }
        if !rejected.is_empty() {
            let total: usize = rejected.iter().map(|r| r.2).sum();
            let mut m = format!("{total} of {n} runs rejected by the scene loader:");
            for (msg, first, count) in rejected.iter().take(5) {
                let more = match count {
                    1 => String::new(),
                    2 => " (and 1 more run with the same message)".into(),
                    c => format!(" (and {} more runs with the same message)", c - 1),
                };
                let _ = write!(m, "\n  {first}{more}:\n    {msg}");
            }
            if rejected.len() > 5 {
                let _ = write!(m, "\n  ... {} more messages", rejected.len() - 5);
            }
            return Err(input_err(path, m));
        }
        Ok(Self {
            file: path.to_path_buf(),
            spec,
            scene,
            out,
            axes,
            runs,
        })
    }

    pub fn run_dir(&self, run: &Run) -> PathBuf {
        self.out.join(&run.dir)
    }

    /// Every key of every axis, in axis order (the axis columns of the summaries).
    pub fn axis_keys(&self) -> Vec<String> {
        self.axes
            .iter()
            .flat_map(|a| a.keys.iter().cloned())
            .collect()
    }

    /// The manifest, `sweep.json`.
    pub fn manifest(&self) -> serde_json::Value {
        let runs: Vec<serde_json::Value> = self
            .runs
            .iter()
            .map(|r| {
                serde_json::json!({
                    "index": r.index,
                    "dir": r.dir,
                    "overrides": r.overrides,
                    "values": values_json(&r.values),
                    "restartable": r.restartable,
                    "scene_fingerprint": r.fingerprint,
                })
            })
            .collect();
        let axes: Vec<serde_json::Value> = self
            .axes
            .iter()
            .map(|a| {
                let points: Vec<Vec<serde_json::Value>> = a
                    .points
                    .iter()
                    .map(|p| p.iter().map(toml_to_json).collect())
                    .collect();
                serde_json::json!({ "keys": a.keys, "points": points })
            })
            .collect();
        serde_json::json!({
            "sweep_file": self.file.display().to_string(),
            "scene": self.spec.scene,
            "scene_path": self.scene.display().to_string(),
            "description": self.spec.description,
            "set": self.spec.set,
            "axes": axes,
            "runs": runs,
        })
    }

    /// Refuse an existing `sweep.json` whose runs differ from this expansion at a common index.
    pub fn check_manifest(&self) -> Result<()> {
        let path = self.out.join("sweep.json");
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(());
        };
        let old: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| input_err(&path, format!("unreadable manifest: {e}")))?;
        let refuse = |what: String| {
            input_err(
                &path,
                format!(
                    "{what}: this directory holds runs of another expansion; give the sweep another `out` (or --out), or remove {} to accept the change",
                    path.display()
                ),
            )
        };
        let old_scene = old["scene"].as_str().unwrap_or("");
        if old_scene != self.spec.scene {
            return Err(refuse(format!(
                "the manifest's scene is \"{old_scene}\", {} now names \"{}\"",
                self.file.display(),
                self.spec.scene
            )));
        }
        for o in old["runs"].as_array().into_iter().flatten() {
            let Some(i) = o["index"].as_u64().map(|i| i as usize) else {
                continue;
            };
            let Some(r) = self.runs.get(i) else { continue };
            let ov: Vec<&str> = o["overrides"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            if ov != r.overrides {
                return Err(refuse(format!(
                    "run {i} ({}) had the overrides [{}], the sweep file now gives [{}]",
                    r.dir,
                    ov.join(", "),
                    r.overrides.join(", ")
                )));
            }
            if o["scene_fingerprint"].as_str() != Some(r.fingerprint.as_str()) {
                return Err(refuse(format!(
                    "run {i} ({}): the scene resolves differently from when the run was planned (the scene, a base or its mesh file was edited, or the defaults of jackson2d changed)",
                    r.dir
                )));
            }
        }
        Ok(())
    }

    fn write_manifest(&self) -> Result<()> {
        let path = self.out.join("sweep.json");
        let text = serde_json::to_string_pretty(&self.manifest())
            .map_err(|e| Error::output(&path, e))?
            + "\n";
        if std::fs::read_to_string(&path).ok().as_deref() == Some(text.as_str()) {
            return Ok(());
        }
        atomic_write(&path, text.as_bytes())
    }
}

fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// A run's axis values as a JSON object, key to value.
fn values_json(values: &[(String, toml::Value)]) -> serde_json::Value {
    values
        .iter()
        .map(|(k, v)| (k.clone(), toml_to_json(v)))
        .collect::<serde_json::Map<_, _>>()
        .into()
}

/// The state of a run directory (the resume rule, module documentation).
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    Done,
    /// finished without completing: the reason
    Failed(String),
    /// started and interrupted; `checkpoint`: `checkpoint.bin` is there
    Incomplete {
        checkpoint: bool,
    },
    /// never started
    Pending,
}

impl Status {
    /// done, failed or pending (an incomplete run is pending).
    pub fn label(&self) -> &'static str {
        match self {
            Status::Done => "done",
            Status::Failed(_) => "failed",
            Status::Incomplete { .. } | Status::Pending => "pending",
        }
    }
}

/// The state of the run in `dir`.
pub fn status(dir: &Path) -> Status {
    let summary = dir.join("summary.json");
    if summary.exists() {
        return match read_json(&summary) {
            Ok(v) if v["completed"].as_bool() == Some(true) => Status::Done,
            Ok(v) => Status::Failed(format!(
                "completed = false: {}",
                v["stop_reason"].as_str().unwrap_or("(no stop_reason)")
            )),
            Err(e) => Status::Failed(e.to_string()),
        };
    }
    let exit = dir.join("exit.json");
    if exit.exists() {
        let why = read_json(&exit)
            .ok()
            .and_then(|v| v["reason"].as_str().map(String::from))
            .unwrap_or_else(|| "exit.json".into());
        return Status::Failed(why);
    }
    if dir.is_dir() {
        Status::Incomplete {
            checkpoint: dir.join("checkpoint.bin").is_file(),
        }
    } else {
        Status::Pending
    }
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::output(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::output(path, e))
}

/// How a run is started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    Fresh,
    Restart,
}

impl Start {
    pub fn label(self) -> &'static str {
        match self {
            Start::Fresh => "fresh",
            Start::Restart => "restart",
        }
    }
}

/// What the sweep does with a run in state `s`: `None` leaves it as it is.
pub fn plan(s: &Status, restartable: bool, retry_failed: bool) -> Option<Start> {
    match s {
        Status::Done => None,
        Status::Failed(_) if retry_failed => Some(Start::Fresh),
        Status::Failed(_) => None,
        Status::Incomplete { checkpoint: true } if restartable => Some(Start::Restart),
        Status::Incomplete { .. } | Status::Pending => Some(Start::Fresh),
    }
}

/// What the command does besides running.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// run the pending runs, then gather
    Run,
    /// print the plan, write nothing
    DryRun,
    /// write the summaries only
    GatherOnly,
    /// write a cluster job list, run nothing
    Emit(Emit),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emit {
    /// `SWEEP_DIR/sweep.slurm`, a Slurm job array
    Slurm,
    /// `SWEEP_DIR/jobs.txt`, one command per pending run for GNU parallel
    Parallel,
}

/// The options of `jackson2d sweep`.
#[derive(Clone, Debug)]
pub struct Options {
    /// replaces the sweep file's `out`
    pub out: Option<PathBuf>,
    /// runs at the same time (default: available cores / threads, at least 1)
    pub jobs: Option<usize>,
    /// worker threads of each run (`run --threads`; 0: all cores)
    pub threads: usize,
    pub retry_failed: bool,
    /// only these run indices
    pub only: Option<Vec<usize>>,
    pub mode: Mode,
}

/// The outcome of a sweep command.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// selected runs done, failed and not finished at the end
    pub done: usize,
    pub failed: usize,
    pub pending: usize,
    /// children started
    pub started: usize,
    /// the signal that stopped the sweep
    pub interrupted: Option<i32>,
    /// running was asked for (a run left failed or pending is then an error)
    pub ran: bool,
}

impl Report {
    /// 128 + the signal if interrupted, 1 if runs were asked for and some are not done, else 0.
    pub fn exit_code(&self) -> std::process::ExitCode {
        match self.interrupted {
            Some(sig) => std::process::ExitCode::from((128 + sig).clamp(0, 255) as u8),
            None if self.ran && (self.failed > 0 || self.pending > 0) => {
                std::process::ExitCode::from(1)
            }
            None => std::process::ExitCode::SUCCESS,
        }
    }
}

/// `jackson2d sweep`: load and check the sweep, then run, gather, emit or print the plan.
pub fn sweep(file: &Path, opts: &Options) -> Result<Report> {
    let sw = Sweep::load(file, opts.out.as_deref())?;
    let selected: Vec<usize> = match &opts.only {
        Some(only) => {
            let mut set = BTreeSet::new();
            for &i in only {
                if i >= sw.runs.len() {
                    return Err(Error::Value {
                        file: file.to_path_buf(),
                        key: "--only".into(),
                        value: i.to_string(),
                        allowed: format!(
                            "run indices in 0..={} (the sweep has {} runs)",
                            sw.runs.len() - 1,
                            sw.runs.len()
                        ),
                    });
                }
                set.insert(i);
            }
            set.into_iter().collect()
        }
        None => (0..sw.runs.len()).collect(),
    };
    sw.check_manifest()?;
    let threads = opts.threads;
    let jobs = opts.jobs.unwrap_or_else(|| {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        cores.checked_div(threads).map_or(1, |j| j.max(1))
    });
    if jobs == 0 {
        return Err(Error::Value {
            file: file.to_path_buf(),
            key: "--jobs".into(),
            value: "0".into(),
            allowed: "an integer >= 1".into(),
        });
    }
    match opts.mode {
        Mode::DryRun => Ok(print_plan(&sw, &selected, opts.retry_failed, jobs, threads)),
        Mode::GatherOnly => {
            let rows = gather(&sw);
            write_summaries(&sw, &rows)?;
            let r = count(&sw, &selected);
            println!(
                "sweep: {} runs: {} done, {} failed, {} pending; wrote {}",
                sw.runs.len(),
                r.done,
                r.failed,
                r.pending,
                sw.out.join("summaries.csv").display()
            );
            Ok(r)
        }
        Mode::Emit(kind) => {
            create_dir(&sw.out)?;
            sw.write_manifest()?;
            let exe = current_exe()?;
            let path = match kind {
                Emit::Slurm => {
                    let only = opts.only.as_ref().map(|_| selected.as_slice());
                    emit_slurm(&sw, &exe, only, threads, opts.retry_failed)?
                }
                Emit::Parallel => emit_parallel(&sw, &exe, &selected, threads, opts.retry_failed)?,
            };
            println!("sweep: wrote {}", path.display());
            Ok(count(&sw, &selected))
        }
        Mode::Run => {
            create_dir(&sw.out)?;
            sw.write_manifest()?;
            let mut r = execute(&sw, &selected, jobs, threads, opts.retry_failed)?;
            if opts.only.is_none() {
                let rows = gather(&sw);
                write_summaries(&sw, &rows)?;
            }
            let c = count(&sw, &selected);
            (r.done, r.failed, r.pending) = (c.done, c.failed, c.pending);
            r.ran = true;
            println!(
                "sweep: {} runs: {} done, {} failed, {} pending{}",
                selected.len(),
                r.done,
                r.failed,
                r.pending,
                if opts.only.is_none() {
                    format!("; summaries: {}", sw.out.join("summaries.csv").display())
                } else {
                    String::new()
                }
            );
            Ok(r)
        }
    }
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::output(dir, format!("cannot create the sweep directory: {e}")))
}

fn current_exe() -> Result<PathBuf> {
    std::env::current_exe()
        .map_err(|e| Error::Other(format!("cannot find the jackson2d binary: {e}")))
}

fn count(sw: &Sweep, selected: &[usize]) -> Report {
    let mut r = Report::default();
    for &i in selected {
        match status(&sw.run_dir(&sw.runs[i])) {
            Status::Done => r.done += 1,
            Status::Failed(_) => r.failed += 1,
            _ => r.pending += 1,
        }
    }
    r
}

fn print_plan(sw: &Sweep, selected: &[usize], retry: bool, jobs: usize, threads: usize) -> Report {
    println!(
        "sweep {}: {} runs of {} in {} ({jobs} jobs x {threads} threads); nothing is run (--dry-run)",
        sw.file.display(),
        sw.runs.len(),
        sw.scene.display(),
        sw.out.display()
    );
    for &i in selected {
        let run = &sw.runs[i];
        let s = status(&sw.run_dir(run));
        let action = match (plan(&s, run.restartable, retry), &s) {
            (Some(start), _) => start.label().to_string(),
            (None, Status::Done) => "done".into(),
            (None, Status::Failed(why)) => format!("failed ({why}; --retry-failed reruns it)"),
            (None, _) => "-".into(),
        };
        let values: Vec<String> = run
            .values
            .iter()
            .map(|(k, v)| format!("{k}={}", value_text(v)))
            .collect();
        println!("{}  {action}  {}", run.dir, values.join(" "));
    }
    count(sw, selected)
}

fn unix_time() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Quote for a POSIX shell (single quotes).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn abs(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// The command of one cluster task: the sweep restricted to `only`.
fn task_command(sw: &Sweep, exe: &Path, only: &str, threads: usize, retry: bool) -> String {
    let mut c = format!(
        "{} sweep {} --out {} --only {only} --threads {threads}",
        shell_quote(&exe.display().to_string()),
        shell_quote(&abs(&sw.file).display().to_string()),
        shell_quote(&abs(&sw.out).display().to_string()),
    );
    if retry {
        c.push_str(" --retry-failed");
    }
    c
}

/// Write `SWEEP_DIR/sweep.slurm`: a job array with one task per run of the manifest (or per run
/// of `only`).
fn emit_slurm(
    sw: &Sweep,
    exe: &Path,
    only: Option<&[usize]>,
    threads: usize,
    retry: bool,
) -> Result<PathBuf> {
    let array = match only {
        Some(i) => i
            .iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(","),
        None => format!("0-{}", sw.runs.len() - 1),
    };
    let out = abs(&sw.out);
    let name: String = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into())
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(
        s,
        "# The sweep {} as a Slurm job array: task i runs run i of the manifest {}\n# (a finished run is not run again). Written by `jackson2d sweep --emit slurm`.\n# Submit: sbatch {}\n# Then gather: {} sweep {} --out {} --gather-only",
        sw.file.display(),
        out.join("sweep.json").display(),
        shell_quote(&out.join("sweep.slurm").display().to_string()),
        shell_quote(&exe.display().to_string()),
        shell_quote(&abs(&sw.file).display().to_string()),
        shell_quote(&out.display().to_string()),
    );
    let _ = writeln!(s, "#SBATCH --job-name={name}");
    let _ = writeln!(s, "#SBATCH --array={array}");
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", threads.max(1));
    let log = out.join("slurm-%A_%a.out").display().to_string();
    if !log.contains(char::is_whitespace) {
        let _ = writeln!(s, "#SBATCH --output={log}");
    }
    let _ = writeln!(
        s,
        "exec {}",
        task_command(sw, exe, "\"$SLURM_ARRAY_TASK_ID\"", threads, retry)
    );
    let path = sw.out.join("sweep.slurm");
    atomic_write(&path, s.as_bytes())?;
    Ok(path)
}

/// Write `SWEEP_DIR/jobs.txt`: one command line per run that a sweep would start now.
fn emit_parallel(
    sw: &Sweep,
    exe: &Path,
    selected: &[usize],
    threads: usize,
    retry: bool,
) -> Result<PathBuf> {
    let mut s = String::new();
    for &i in selected {
        let run = &sw.runs[i];
        if plan(&status(&sw.run_dir(run)), run.restartable, retry).is_some() {
            s.push_str(&task_command(sw, exe, &i.to_string(), threads, retry));
            s.push('\n');
        }
    }
    let path = sw.out.join("jobs.txt");
    atomic_write(&path, s.as_bytes())?;
    Ok(path)
}

/// One row of the summaries.
#[derive(Clone, Debug)]
pub struct Row {
    pub index: usize,
    pub dir: String,
    /// done, failed or pending
    pub status: &'static str,
    pub values: Vec<(String, toml::Value)>,
    /// the run's summary.json, if it has one
    pub summary: Option<serde_json::Value>,
}

/// Read every run's state and summary.
pub fn gather(sw: &Sweep) -> Vec<Row> {
    sw.runs
        .iter()
        .map(|r| {
            let dir = sw.run_dir(r);
            Row {
                index: r.index,
                dir: r.dir.clone(),
                status: status(&dir).label(),
                values: r.values.clone(),
                summary: read_json(&dir.join("summary.json")).ok(),
            }
        })
        .collect()
}

/// The scalar fields of a JSON object, nested objects flattened as `a.b` (arrays skipped,
/// `null`, which is how a NaN is written, as an empty cell).
pub fn flatten(v: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(x, &key, out);
            }
        }
        serde_json::Value::Array(_) => {}
        serde_json::Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        serde_json::Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// A CSV cell (RFC 4180 quoting where needed).
pub fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.trim() != s {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The text of summaries.csv: index, dir, status, one column per axis key, then the union over
/// the runs of the scalar fields of summary.json, sorted.
pub fn summaries_csv(axis_keys: &[String], rows: &[Row]) -> String {
    let flat: Vec<BTreeMap<String, String>> = rows
        .iter()
        .map(|r| {
            let mut m = BTreeMap::new();
            if let Some(s) = &r.summary {
                flatten(s, "", &mut m);
            }
            m
        })
        .collect();
    let fields: BTreeSet<&String> = flat.iter().flat_map(|m| m.keys()).collect();
    let mut header: Vec<String> = vec!["index".into(), "dir".into(), "status".into()];
    header.extend(axis_keys.iter().cloned());
    header.extend(fields.iter().map(|s| s.to_string()));
    let mut text = header
        .iter()
        .map(|h| csv_cell(h))
        .collect::<Vec<_>>()
        .join(",");
    text.push('\n');
    for (r, m) in rows.iter().zip(&flat) {
        let mut cells = vec![r.index.to_string(), r.dir.clone(), r.status.to_string()];
        for key in axis_keys {
            cells.push(
                r.values
                    .iter()
                    .find(|(k, _)| k == key)
                    .map_or(String::new(), |(_, v)| value_cell(v)),
            );
        }
        for f in &fields {
            cells.push(m.get(*f).cloned().unwrap_or_default());
        }
        text.push_str(
            &cells
                .iter()
                .map(|c| csv_cell(c))
                .collect::<Vec<_>>()
                .join(","),
        );
        text.push('\n');
    }
    text
}

/// Write `summaries.csv` and `summaries.json` into the sweep directory.
pub fn write_summaries(sw: &Sweep, rows: &[Row]) -> Result<()> {
    create_dir(&sw.out)?;
    atomic_write(
        &sw.out.join("summaries.csv"),
        summaries_csv(&sw.axis_keys(), rows).as_bytes(),
    )?;
    let json: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "index": r.index,
                "dir": r.dir,
                "status": r.status,
                "values": values_json(&r.values),
                "summary": r.summary,
            })
        })
        .collect();
    let path = sw.out.join("summaries.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::output(&path, e))? + "\n";
    atomic_write(&path, text.as_bytes())
}

mod signals {
    use std::sync::atomic::{AtomicI32, Ordering};

    static CAUGHT: AtomicI32 = AtomicI32::new(0);

    extern "C" fn on_signal(sig: libc::c_int) {
        CAUGHT.store(sig, Ordering::SeqCst);
    }

    /// Catch SIGINT, SIGTERM and SIGHUP: the handler only records the signal.
    pub fn install() {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: a zeroed sigaction is valid; the handler only stores to an atomic, which is
            // async-signal-safe.
            unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(sig, &sa, std::ptr::null_mut());
            }
        }
    }

    /// The signal caught, if any.
    pub fn caught() -> Option<i32> {
        match CAUGHT.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }
}

/// An exclusive, non-blocking `flock` on `RUN_DIR/run.lock`, held while the file is open.
fn try_lock(dir: &Path) -> Result<Option<File>> {
    use std::os::unix::io::AsRawFd;
    let path = dir.join("run.lock");
    let f = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| Error::output(&path, e))?;
    // SAFETY: flock on a file descriptor we own.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    Ok((r == 0).then_some(f))
}

/// Empty a run directory for a fresh start, keeping `log.txt` and the lock.
fn clean(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::output(dir, e))?;
    for e in entries.flatten() {
        let name = e.file_name();
        if name == "log.txt" || name == "run.lock" {
            continue;
        }
        let p = e.path();
        let res = if p.is_dir() && !p.is_symlink() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        res.map_err(|e| Error::output(&p, format!("cannot clear for a fresh start: {e}")))?;
    }
    Ok(())
}

fn append_line(path: &Path, line: &str) -> Result<()> {
    let mut f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::output(path, e))?;
    f.write_all(line.as_bytes())
        .map_err(|e| Error::output(path, e))
}

struct Running {
    index: usize,
    child: Child,
    _lock: File,
    t0: Instant,
}

/// The running children. Dropped (an error, a panic, a signal), it stops them: SIGTERM, then
/// SIGKILL after 10 s, and waits for them, so that no run goes on without its sweep.
#[derive(Default)]
struct Pool {
    running: Vec<Running>,
}

impl Pool {
    fn stop(&mut self) {
        if self.running.is_empty() {
            return;
        }
        for j in &self.running {
            // SAFETY: kill(2) on the pid of a child that has not been reaped.
            unsafe {
                libc::kill(j.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline
            && self
                .running
                .iter_mut()
                .any(|j| matches!(j.child.try_wait(), Ok(None)))
        {
            std::thread::sleep(Duration::from_millis(20));
        }
        for j in &mut self.running {
            let _ = j.child.kill();
            let _ = j.child.wait();
        }
        self.running.clear();
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The counts on every progress line.
struct Tally {
    t0: Instant,
    done: usize,
    failed: usize,
}

impl Tally {
    fn say(&self, what: &str, running: usize, waiting: usize) {
        println!(
            "[{:8.1} s] {what}  (running {running}, done {}, failed {}, waiting {waiting})",
            self.t0.elapsed().as_secs_f64(),
            self.done,
            self.failed
        );
    }
}

fn record_exit(dir: &Path, code: Option<i32>, signal: Option<i32>, reason: &str) -> Result<()> {
    let rec = serde_json::json!({
        "code": code,
        "signal": signal,
        "reason": reason,
        "unix_time": unix_time(),
    });
    atomic_write(&dir.join("exit.json"), format!("{rec:#}\n").as_bytes())
}

/// Why a child's exit makes its run failed (`None`: it did not end on its own).
fn exit_failure(st: ExitStatus) -> Option<String> {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(0), _) => Some("the run exited with status 0 without writing summary.json".into()),
        (Some(c), _) => Some(format!("the run exited with status {c}")),
        (None, Some(s)) if [libc::SIGINT, libc::SIGTERM, libc::SIGHUP].contains(&s) => None,
        (None, Some(s)) => Some(format!("the run was killed by signal {s}")),
        (None, None) => None,
    }
}

fn spawn(
    sw: &Sweep,
    run: &Run,
    exe: &Path,
    threads: usize,
    start: Start,
    log: File,
) -> std::io::Result<Child> {
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&sw.scene)
        .arg("--out")
        .arg(sw.run_dir(run));
    for o in &run.overrides {
        cmd.arg("--set").arg(o);
    }
    cmd.args(["--threads", &threads.to_string(), "--progress", "lines"]);
    if start == Start::Restart {
        cmd.arg("--restart");
    }
    cmd.stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl and getppid are async-signal-safe; nothing is allocated.
        let parent = unsafe { libc::getpid() };
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0
                    || libc::getppid() != parent
                {
                    return Err(std::io::Error::other(
                        "the sweep exited before the run started",
                    ));
                }
                Ok(())
            });
        }
    }
    cmd.spawn()
}

/// Run the selected runs that are not finished, at most `jobs` at a time.
fn execute(
    sw: &Sweep,
    selected: &[usize],
    jobs: usize,
    threads: usize,
    retry: bool,
) -> Result<Report> {
    use std::os::unix::process::ExitStatusExt;
    let exe = current_exe()?;
    let starts = sw.out.join("starts.log");
    if !starts.exists() {
        append_line(&starts, "# index unix_time mode pid\n")?;
    }
    let todo = |i: usize| {
        let run = &sw.runs[i];
        plan(&status(&sw.run_dir(run)), run.restartable, retry).is_some()
    };
    let mut queue: std::collections::VecDeque<usize> =
        selected.iter().copied().filter(|&i| todo(i)).collect();
    let mut r = count(sw, selected);
    println!(
        "sweep {}: {} runs in {}: {} done, {} failed{}, {} to run; {} jobs x {threads} threads",
        sw.file.display(),
        selected.len(),
        sw.out.display(),
        r.done,
        r.failed,
        if retry && r.failed > 0 {
            " (to be retried)"
        } else {
            ""
        },
        queue.len(),
        jobs.min(queue.len().max(1)),
    );
    // failed runs to be retried are counted again when they end
    let mut tally = Tally {
        t0: Instant::now(),
        done: r.done,
        failed: if retry { 0 } else { r.failed },
    };
    signals::install();
    let mut pool = Pool::default();
    let mut stop = None;
    loop {
        stop = stop.or_else(signals::caught);
        // reap
        let mut k = 0;
        while k < pool.running.len() {
            let Some(st) = pool.running[k]
                .child
                .try_wait()
                .map_err(|e| Error::Other(format!("waiting for a run: {e}")))?
            else {
                k += 1;
                continue;
            };
            let job = pool.running.swap_remove(k);
            let run = &sw.runs[job.index];
            let dir = sw.run_dir(run);
            let took = job.t0.elapsed().as_secs_f64();
            if matches!(status(&dir), Status::Incomplete { .. })
                && stop.is_none()
                && let Some(why) = exit_failure(st)
            {
                record_exit(&dir, st.code(), st.signal(), &why)?;
            }
            let (n, w) = (pool.running.len(), queue.len());
            match status(&dir) {
                Status::Done => {
                    tally.done += 1;
                    tally.say(&format!("finished {} in {took:.1} s", run.dir), n, w);
                }
                Status::Failed(why) => {
                    tally.failed += 1;
                    let log = dir.join("log.txt");
                    let what = format!(
                        "failed   {} in {took:.1} s: {why} (see {})",
                        run.dir,
                        log.display()
                    );
                    tally.say(&what, n, w);
                }
                _ => tally.say(
                    &format!("stopped  {} after {took:.1} s ({st})", run.dir),
                    n,
                    w,
                ),
            }
        }
        if let Some(sig) = stop {
            if !pool.running.is_empty() {
                println!(
                    "sweep: caught signal {sig}: stopping {} running runs (they resume on the next sweep)",
                    pool.running.len()
                );
                pool.stop();
            }
            break;
        }
        // start
        while pool.running.len() < jobs {
            let Some(i) = queue.pop_front() else { break };
            let run = &sw.runs[i];
            let dir = sw.run_dir(run);
            std::fs::create_dir_all(&dir).map_err(|e| Error::output(&dir, e))?;
            let Some(lock) = try_lock(&dir)? else {
                let what = format!("skipped  {}: another process is running it", run.dir);
                tally.say(&what, pool.running.len(), queue.len());
                continue;
            };
            // the state may have changed before the lock was taken
            let Some(start) = plan(&status(&dir), run.restartable, retry) else {
                continue;
            };
            if start == Start::Fresh {
                clean(&dir)?;
            }
            let log_path = dir.join("log.txt");
            let mut log = OpenOptions::new()
                .create(true)
                .append(true)
                .open(&log_path)
                .map_err(|e| Error::output(&log_path, e))?;
            let _ = writeln!(
                log,
                "--- jackson2d sweep: {} started at unix time {:.3} ({}) with {}",
                run.dir,
                unix_time(),
                start.label(),
                run.overrides.join(" ")
            );
            let child = match spawn(sw, run, &exe, threads, start, log) {
                Ok(c) => c,
                Err(e) => {
                    record_exit(&dir, None, None, &format!("cannot start the run: {e}"))?;
                    tally.failed += 1;
                    let what = format!("failed   {}: cannot start: {e}", run.dir);
                    tally.say(&what, pool.running.len(), queue.len());
                    continue;
                }
            };
            append_line(
                &starts,
                &format!("{i} {:.3} {} {}\n", unix_time(), start.label(), child.id()),
            )?;
            r.started += 1;
            pool.running.push(Running {
                index: i,
                child,
                _lock: lock,
                t0: Instant::now(),
            });
            let what = format!("started  {} ({})", run.dir, start.label());
            tally.say(&what, pool.running.len(), queue.len());
        }
        if pool.running.is_empty() && queue.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    println!(
        "sweep: wall {:.1} s, {} runs started",
        tally.t0.elapsed().as_secs_f64(),
        r.started
    );
    r.interrupted = stop;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaces_are_exact_at_the_ends_and_decimal_between() {
        assert_eq!(logspace(0.01, 100.0, 5), vec![0.01, 0.1, 1.0, 10.0, 100.0]);
        assert_eq!(linspace(0.0, 1.0, 11)[3], 0.3);
        let l = logspace(6e-3, 60.0, 13);
        assert_eq!((l[0], l[12]), (6e-3, 60.0));
        for w in l.windows(2) {
            assert!((w[1] / w[0] / 10f64.powf(1.0 / 3.0) - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn value_text_reads_back_as_toml() {
        for v in [
            toml::Value::Float(1e-20),
            toml::Value::Float(0.1),
            toml::Value::Float(2.0),
            toml::Value::Float(f64::INFINITY),
            toml::Value::Integer(3),
            toml::Value::String("di\"rect".into()),
            toml::Value::Boolean(true),
        ] {
            let t: toml::Table = toml::from_str(&format!("v = {}", value_text(&v))).unwrap();
            assert_eq!(t["v"], v, "{}", value_text(&v));
        }
    }

    #[test]
    fn csv_flatten_and_quote() {
        let s = serde_json::json!({"a": 1.5, "b": null, "c": {"d": "x,y"}, "e": [1, 2], "f": true});
        let mut m = BTreeMap::new();
        flatten(&s, "", &mut m);
        let keys: Vec<&str> = m.keys().map(|k| k.as_str()).collect();
        assert_eq!(keys, ["a", "b", "c.d", "f"]);
        assert_eq!(csv_cell(&m["c.d"]), "\"x,y\"");
        assert_eq!(m["b"], "");
        assert_eq!(shell_quote("a b'c"), "'a b'\\''c'");
        assert_eq!(shell_quote("/x/y-1.toml"), "/x/y-1.toml");
    }

    #[test]
    fn the_plan_follows_the_resume_rule() {
        let f = Status::Failed("x".into());
        assert_eq!(plan(&Status::Done, true, true), None);
        assert_eq!(plan(&f, true, false), None);
        assert_eq!(plan(&f, true, true), Some(Start::Fresh));
        let ck = Status::Incomplete { checkpoint: true };
        assert_eq!(plan(&ck, true, false), Some(Start::Restart));
        assert_eq!(plan(&ck, false, false), Some(Start::Fresh));
        assert_eq!(plan(&Status::Pending, true, false), Some(Start::Fresh));
    }
}
