//! The run directory of `jackson2d run SCENE --out DIR`: what a run writes there, and the checks
//! made before it writes anything.
//!
//! A run writes [`RUN_FILES`] and `snapshots/snap_NNNNN.vtu` (and, on a restart over a CSV file
//! of other columns, keeps that file as `NAME.N`; every file goes through a temporary
//! `.NAME.tmpPID`, [`crate::writers::atomic_write`]). A fresh run (no `--restart`) into a
//! directory that holds a run (any of those files or a snapshot) is refused: it would overwrite
//! part of that run and leave the rest beside its own (snapshots past its last one, another
//! scene's probes.csv). `--overwrite` removes exactly those files first ([`remove_run`]) and
//! keeps everything else in the directory (the user's own files, an `analysis/` of
//! `jackson2d analyse`, a sweep's `log.txt`). Every run, fresh or restarted, removes the
//! temporaries that a killed run left (`.checkpoint.bin.tmpPID` after a SIGKILL during a
//! checkpoint's write; [`remove_stale_temporaries`]).
//!
//! A restart (`--restart`) continues the run whose checkpoint is `DIR/checkpoint.bin`, so its
//! scene must be that run's. The checkpoint records the run's resolved scene
//! ([`crate::writers::checkpoint`]; one written before it did not: then `DIR/scene.resolved.toml`,
//! which every run writes when it starts, is the record). Both are compared as resolved scenes
//! ([`Scene::resolved_value`]: defaults filled in, `extends` merged, the mesh inlined), so that
//! the same scene given through another file, a base or overrides is the same. They may differ
//! only in [`CONTINUATION_KEYS`], the keys that say how far a run goes and what it writes, not
//! what it computes: `time.t_end`, `time.max_steps`, the two stopping rules `time.steady_tol`
//! and `collapse.stop_after_rest`, every `output.*` key, and the labels `scene.name` and
//! `scene.description` (the restart's summary.json and scene.resolved.toml carry the new ones).
//! (`--threads` and `--progress` are options of the command, not keys of the scene, and may
//! change too.) Anything else (a friction coefficient, a drag exponent, a density, the grid, the
//! initial state, the numerics and solvers) is refused: the run would go on with other physics than it
//! started with, under a scene.resolved.toml that says neither. The restart's `time.t_end` must
//! also lie after the checkpoint's time: a run cannot be continued backwards, and one that
//! reached its `t_end` has nothing to continue (unless its summary.json is missing: a run killed
//! after its last checkpoint is finished by the restart). A directory without a checkpoint is
//! refused with what to do instead: one that holds no run, and one whose run was stopped before
//! its first checkpoint, which starts again without `--restart`. Every refusal comes before
//! anything is written or created.

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::simulation::RunOptions;
use crate::writers::checkpoint;
use std::path::Path;

/// The files a run writes in its directory, besides its snapshots.
pub const RUN_FILES: &[&str] = &[
    "scene.resolved.toml",
    "series.pvd",
    "diagnostics.csv",
    "rejections.csv",
    "walls.csv",
    "probes.csv",
    "wellposed.csv",
    "summary.json",
    "checkpoint.bin",
];

/// Whether `name` is a snapshot's, `snap_NNNNN.vtu`.
fn is_snapshot(name: &str) -> bool {
    name.strip_prefix("snap_")
        .and_then(|r| r.strip_suffix(".vtu"))
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// Whether `name` is the temporary `.NAME.tmpPID` of an atomic write of a file `NAME` that
/// `is_ours` accepts; its PID if so.
fn temporary_of(name: &str, is_ours: impl Fn(&str) -> bool) -> Option<i32> {
    let (inner, pid) = name.strip_prefix('.')?.rsplit_once(".tmp")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) || !is_ours(inner) {
        return None;
    }
    pid.parse().ok()
}

/// Whether `name` is one of [`RUN_FILES`] or a CSV file of them that a restart kept (`NAME.N`).
fn is_run_file(name: &str) -> bool {
    RUN_FILES.contains(&name)
        || name.rsplit_once('.').is_some_and(|(base, n)| {
            base.ends_with(".csv")
                && RUN_FILES.contains(&base)
                && !n.is_empty()
                && n.bytes().all(|b| b.is_ascii_digit())
        })
}

/// The names of the files of a run in `dir` and its snapshots.
fn file_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.file_type().is_ok_and(|t| !t.is_dir()))
                .filter_map(|e| e.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// What of a run `out` holds: the [`RUN_FILES`] there and the number of snapshots (nothing for
/// a directory that does not exist, or that is not one).
fn run_contents(out: &Path) -> Vec<String> {
    let mut found: Vec<String> = RUN_FILES
        .iter()
        .filter(|f| out.join(f).is_file())
        .map(|f| f.to_string())
        .collect();
    let snaps = file_names(&out.join("snapshots"))
        .iter()
        .filter(|n| is_snapshot(n))
        .count();
    match snaps {
        0 => {}
        1 => found.push("1 snapshot".into()),
        n => found.push(format!("{n} snapshots")),
    }
    found
}

/// The checks of a run in `opts.out_dir` before anything is written: a restart's
/// ([`check_restart`]), or a fresh run's: the directory holds no run, unless `opts.overwrite`.
pub fn check(scene: &Scene, opts: &RunOptions) -> Result<()> {
    let out = &opts.out_dir;
    if opts.restart && opts.overwrite {
        return Err(Error::Input {
            file: out.clone(),
            message: "--restart continues the run in the directory and --overwrite replaces it: give one of them".into(),
        });
    }
    if opts.restart {
        return check_restart(scene, out);
    }
    let found = run_contents(out);
    if !opts.overwrite && !found.is_empty() {
        return Err(Error::Input {
            file: out.clone(),
            message: format!(
                "the directory holds a run ({}): give --restart to continue it, --overwrite to replace it (the files a run writes are removed first, nothing else), or another --out",
                found.join(", ")
            ),
        });
    }
    Ok(())
}

/// Prepare `opts.out_dir` for a run that passed [`check`] and whose model is built: with
/// `opts.overwrite`, remove the run it holds ([`remove_run`]); create it and its `snapshots/`;
/// remove the temporaries that killed processes left ([`remove_stale_temporaries`]).
pub fn open(opts: &RunOptions) -> Result<()> {
    let out = &opts.out_dir;
    if opts.overwrite {
        remove_run(out)?;
    }
    std::fs::create_dir_all(out.join("snapshots"))
        .map_err(|e| Error::output(out, format!("cannot create the output directory: {e}")))?;
    remove_stale_temporaries(out)
}

/// Whether a process `pid` exists (`kill(pid, 0)`: it does if that succeeds or is not
/// permitted).
fn alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    // SAFETY: signal 0 sends nothing; kill only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Remove the temporaries of atomic writes (`.NAME.tmpPID` of a run's file or snapshot) whose
/// process is gone: a run killed while it wrote a checkpoint or a snapshot leaves one (a
/// SIGKILL runs no clean-up). A temporary of a process that is alive is left to it, and nothing
/// but a run's temporaries is touched.
pub fn remove_stale_temporaries(out: &Path) -> Result<()> {
    let snaps = out.join("snapshots");
    let dirs: [(&Path, fn(&str) -> bool); 2] = [(out, is_run_file), (&snaps, is_snapshot)];
    for (dir, is_ours) in dirs {
        for name in file_names(dir) {
            let Some(pid) = temporary_of(&name, is_ours) else {
                continue;
            };
            if alive(pid) {
                continue;
            }
            let p = dir.join(&name);
            match std::fs::remove_file(&p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Error::output(
                        &p,
                        format!("cannot remove this temporary of a killed run: {e}"),
                    ));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// Remove the files a run writes from `out` (`--overwrite`): [`RUN_FILES`], the CSV files a
/// restart kept (`NAME.N`), the snapshots, the temporaries of atomic writes, and `snapshots/` if
/// that leaves it empty. Nothing else in the directory is touched.
pub fn remove_run(out: &Path) -> Result<()> {
    let remove = |p: &Path| {
        std::fs::remove_file(p)
            .map_err(|e| Error::output(p, format!("cannot remove it for --overwrite: {e}")))
    };
    for name in file_names(out) {
        if is_run_file(&name) || temporary_of(&name, is_run_file).is_some() {
            remove(&out.join(name))?;
        }
    }
    let snaps = out.join("snapshots");
    for name in file_names(&snaps) {
        if is_snapshot(&name) || temporary_of(&name, is_snapshot).is_some() {
            remove(&snaps.join(name))?;
        }
    }
    // a directory the user filled keeps its files
    let _ = std::fs::remove_dir(&snaps);
    Ok(())
}

/// The keys (and tables) of a scene that a restart may change: how far the run goes and what
/// it writes, and the labels of `[scene]`, which name the run and compute nothing. A key
/// matches itself and every key below it (`output` is every `output.*` key).
pub const CONTINUATION_KEYS: &[&str] = &[
    "time.t_end",
    "time.max_steps",
    "time.steady_tol",
    "collapse.stop_after_rest",
    "output",
    "scene.name",
    "scene.description",
];

/// The keys allowed to change, as a restart's message lists them.
const CONTINUATION_TEXT: &str = "time.t_end, time.max_steps, time.steady_tol, \
collapse.stop_after_rest, the output.* keys and the labels scene.name and scene.description (and \
the options --threads and --progress)";

/// At most this many differing keys are named in a restart's message.
const KEYS_NAMED: usize = 3;

/// One key whose value differs between two resolved scenes: (key, the run's, the restart's).
type Difference = (String, String, String);

/// Whether `key` is one of [`CONTINUATION_KEYS`] or lies below one.
fn may_change(key: &str) -> bool {
    CONTINUATION_KEYS.iter().any(|c| {
        key == *c
            || key
                .strip_prefix(c)
                .is_some_and(|r| r.starts_with('.') || r.starts_with('['))
    })
}

/// A value as a message shows it: a number, a string or a short array as in TOML, a table as
/// "(a table)", nothing as "(absent)".
fn show(v: Option<&toml::Value>) -> String {
    match v {
        None => "(absent)".into(),
        Some(toml::Value::Table(_)) => "(a table)".into(),
        Some(v) => {
            let s = v.to_string();
            if s.chars().count() > 80 {
                format!("{}...", s.chars().take(77).collect::<String>())
            } else {
                s
            }
        }
    }
}

/// A time in a message: as written in a scene (0.25) between 1e-3 and 1e6, else with an exponent;
/// the digits that read back as the same number either way.
fn seconds(t: f64) -> String {
    if t == 0.0 || (1e-3..1e6).contains(&t.abs()) {
        format!("{t}")
    } else {
        format!("{t:e}")
    }
}

/// Whether two TOML leaves are the same value (a float by its bits, so that NaN is NaN).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Float(x), toml::Value::Float(y)) => x.to_bits() == y.to_bits() || x == y,
        _ => a == b,
    }
}

/// Every key below `path` whose value differs between `a` (the run's) and `b` (the restart's),
/// in key order: tables key by key, arrays of the same length element by element.
fn differences(
    path: &str,
    a: Option<&toml::Value>,
    b: Option<&toml::Value>,
    out: &mut Vec<Difference>,
) {
    use toml::Value::{Array, Table};
    match (a, b) {
        (Some(Table(x)), Some(Table(y))) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                differences(&p, x.get(k), y.get(k), out);
            }
        }
        (Some(Array(x)), Some(Array(y))) if x.len() == y.len() => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                differences(&format!("{path}[{i}]"), Some(u), Some(v), out);
            }
        }
        (Some(u), Some(v)) if same(u, v) => {}
        (None, None) => {}
        _ => out.push((path.to_string(), show(a), show(b))),
    }
}

/// The keys outside [`CONTINUATION_KEYS`] in which the resolved scene `now` differs from the
/// run's, `run`.
pub fn scene_changes(run: &toml::Value, now: &toml::Value) -> Vec<Difference> {
    let mut d = Vec::new();
    differences("", Some(run), Some(now), &mut d);
    d.retain(|(k, ..)| !may_change(k));
    d
}

/// The checks of `--restart` in `out` before anything is written (a refused restart creates
/// nothing, not even `out`): there is a checkpoint (else the message says whether `out` holds no
/// run or one that stopped before its first checkpoint, which starts again without
/// `--restart`), its scene is `scene` up to [`CONTINUATION_KEYS`], and `scene`'s `time.t_end`
/// lies after its time.
pub fn check_restart(scene: &Scene, out: &Path) -> Result<()> {
    let ckpt = out.join("checkpoint.bin");
    if !ckpt.is_file() {
        let found = run_contents(out);
        if found.is_empty() {
            return Err(Error::Input {
                file: out.to_path_buf(),
                message: "--restart: the directory holds no run to continue (no checkpoint.bin): start the run without --restart".into(),
            });
        }
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "no checkpoint: the run in {} wrote none yet (it holds {}: it was stopped before its first output time and before output.checkpoint_every_s), so there is nothing to continue; start it again without --restart, with --overwrite to replace what it wrote",
                out.display(),
                found.join(", ")
            ),
        ));
    }
    let header = checkpoint::read_header(&ckpt)?;
    let resolved = out.join("scene.resolved.toml");
    let (text, source) = match header.get("scene").and_then(|s| s.as_str()) {
        Some(s) => (s.to_string(), "recorded in the checkpoint".to_string()),
        None => match std::fs::read_to_string(&resolved) {
            Ok(s) => (
                s,
                format!(
                    "the checkpoint, from an older jackson2d, records none: {} is the record",
                    resolved.display()
                ),
            ),
            Err(e) => {
                return Err(checkpoint::bad(
                    &ckpt,
                    &format!(
                        "the checkpoint, from an older jackson2d, records no scene and {} cannot be read ({e}): the run's scene is unknown and a restart cannot check that it continues it; run the scene without --restart (into another --out, or with --overwrite)",
                        resolved.display()
                    ),
                ));
            }
        },
    };
    let run = Scene::resolved_value_of(&text).map_err(|m| {
        checkpoint::bad(
            &ckpt,
            &format!("the run's scene ({source}) does not read with this jackson2d: {m}"),
        )
    })?;
    let now = scene
        .resolved_value()
        .map_err(|m| checkpoint::bad(&ckpt, &format!("the scene does not serialise: {m}")))?;
    let changes = scene_changes(&run, &now);
    if !changes.is_empty() {
        let mut named: Vec<String> = changes
            .iter()
            .take(KEYS_NAMED)
            .map(|(k, a, b)| format!("`{k}` = {b}, the run's {a}"))
            .collect();
        if changes.len() > KEYS_NAMED {
            named.push(format!("and {} more", changes.len() - KEYS_NAMED));
        }
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the scene is not the run's ({source}): {}. A restart continues the run's own scene and may change only {CONTINUATION_TEXT}; run the changed scene without --restart, into another --out (or with --overwrite)",
                named.join("; ")
            ),
        ));
    }
    let t = header.get("t").and_then(|t| t.as_f64()).unwrap_or(0.0);
    let t_end = scene.spec.time.t_end;
    let eps = 1e-12 * t_end;
    let (ts, te) = (seconds(t), seconds(t_end));
    if t > t_end + eps {
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the checkpoint is at t = {ts} s, after time.t_end = {te} s: a restart continues a run forward, to a time.t_end after {ts} s (--set time.t_end=T); to run the scene to {te} s, run it without --restart (into another --out, or with --overwrite)"
            ),
        ));
    }
    if t >= t_end - eps && out.join("summary.json").is_file() {
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the run reached time.t_end = {te} s already (its checkpoint is at t = {ts} s): nothing to continue; give a later time.t_end (--set time.t_end=T) to continue it"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str) -> toml::Value {
        toml::Value::Table(toml::from_str(text).unwrap())
    }

    #[test]
    fn the_names_of_a_runs_files() {
        assert!(is_snapshot("snap_00012.vtu") && !is_snapshot("snap_.vtu"));
        assert!(!is_snapshot("snap_0001.vtu.bak") && !is_snapshot("mine.vtu"));
        assert!(is_run_file("probes.csv") && is_run_file("diagnostics.csv.2"));
        assert!(!is_run_file("diagnostics.csv.x") && !is_run_file("notes.csv.1"));
        assert!(!is_run_file("summary.json.1") && !is_run_file("log.txt"));
        assert_eq!(
            temporary_of(".checkpoint.bin.tmp4242", is_run_file),
            Some(4242)
        );
        assert_eq!(temporary_of(".snap_00003.vtu.tmp17", is_snapshot), Some(17));
        assert_eq!(temporary_of(".checkpoint.bin.tmp", is_run_file), None);
        assert_eq!(temporary_of(".mine.txt.tmp12", is_run_file), None);
        assert_eq!(temporary_of("checkpoint.bin.tmp12", is_run_file), None);
    }

    #[test]
    fn the_continuation_keys_may_change_and_nothing_else() {
        assert!(may_change("time.t_end") && may_change("output") && may_change("output.every"));
        assert!(may_change("output.vtk_encoding.compress"));
        assert!(!may_change("time.t_end_x") && !may_change("time.dt_max"));
        assert!(!may_change("outputs") && !may_change("collapse.l_i"));
        assert!(may_change("scene.name") && may_change("scene.description"));
        assert!(!may_change("scene") && !may_change("scene.names"));
        let run = value(
            "[time]\nt_end = 1.0\n[output]\nevery = 0.1\n[grains]\nrho_s = 2500.0\n[[initial.phi]]\nvalue = 0.55\n",
        );
        let now = value(
            "[time]\nt_end = 2.0\nmax_steps = 5\n[grains]\nrho_s = 2600.0\n[[initial.phi]]\nvalue = 0.6\n[two_phase]\nxi = 1.0\n",
        );
        let d = scene_changes(&run, &now);
        let keys: Vec<&str> = d.iter().map(|(k, ..)| k.as_str()).collect();
        assert_eq!(keys, ["grains.rho_s", "initial.phi[0].value", "two_phase"]);
        assert_eq!((d[0].1.as_str(), d[0].2.as_str()), ("2500.0", "2600.0"));
        assert_eq!(
            (d[2].1.as_str(), d[2].2.as_str()),
            ("(absent)", "(a table)")
        );
        assert!(scene_changes(&run, &run).is_empty());
        // an array of another length is one difference
        let longer = value("[[initial.phi]]\nvalue = 0.55\n[[initial.phi]]\nvalue = 0.1\n");
        let shorter = value("[[initial.phi]]\nvalue = 0.55\n");
        let d = scene_changes(&shorter, &longer);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, "initial.phi");
    }
}
