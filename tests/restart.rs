//! Crash safety and restarts of a run directory.
//!
//! * A run killed with SIGKILL leaves a readable run directory: every snapshot that series.pvd
//!   lists exists and reads back with vtkio, diagnostics.csv holds a header and whole rows only,
//!   nothing references a temporary (dot) file, and `--restart` continues to t_end.
//! * A run stopped half-way and continued with `--restart` ends where the uninterrupted run
//!   ends: the same steps, summary numbers, snapshot times and final fields. The default
//!   preconditioner policy reuses Cholesky factors, which a checkpoint does not hold, so both
//!   runs use `precond = "direct"` (and one thread) to agree bit for bit.
//!
//! The scenes are a 40 x 12 dry collapse (480 cells), a fraction of a second of CPU each.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use vtkio::model::{Attribute, DataSet};

const BIN: &str = env!("CARGO_BIN_EXE_jackson2d");

const ARRAYS: &[&str] = &[
    "phi",
    "velocity",
    "pressure",
    "granular_pressure",
    "viscosity",
    "shear_rate",
    "inertial_number",
    "friction",
    "density",
];

/// Deterministic linear solves (see the module comment).
const DETERMINISTIC: &[&str] = &[
    "--set",
    "numerics.momentum_solver.precond=\"direct\"",
    "--set",
    "numerics.pressure_solver.precond=\"direct\"",
];

fn write_scene(dir: &Path) -> PathBuf {
    std::fs::write(
        dir.join("scene.toml"),
        common::small_collapse_scene("restart collapse", 1.0, 0.1),
    )
    .unwrap();
    std::fs::write(dir.join("mesh.toml"), common::small_collapse_mesh(40, 12)).unwrap();
    dir.join("scene.toml")
}

fn command(scene: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--threads", "1", "--progress", "quiet"])
        .args(extra);
    c
}

#[track_caller]
fn run_ok(scene: &Path, out: &Path, extra: &[&str]) {
    let o = command(scene, out, extra).output().unwrap();
    assert!(
        o.status.success(),
        "run into {} failed ({:?}):\n{}",
        out.display(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The (time, file) entries of a series.pvd, checking that the collection is complete XML.
fn read_pvd(dir: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(dir.join("series.pvd")).unwrap();
    assert!(text.starts_with("<?xml"), "series.pvd:\n{text}");
    assert!(
        text.trim_end().ends_with("</VTKFile>"),
        "series.pvd:\n{text}"
    );
    let attr = |line: &str, key: &str| -> Option<String> {
        let p = line.find(&format!("{key}=\""))?;
        let rest = &line[p + key.len() + 2..];
        Some(rest[..rest.find('"')?].to_string())
    };
    text.lines()
        .filter(|l| l.contains("<DataSet"))
        .map(|l| {
            let t: f64 = attr(l, "timestep").unwrap().parse().unwrap();
            (t, attr(l, "file").unwrap())
        })
        .collect()
}

/// The cell arrays of a snapshot, by name, read back through vtkio.
fn read_vtu(path: &Path) -> Vec<(String, Vec<f64>)> {
    let vtk = vtkio::Vtk::import(path)
        .unwrap_or_else(|e| panic!("{} does not read back: {e}", path.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("{} is not an unstructured grid", path.display())
    };
    assert_eq!(pieces.len(), 1);
    let piece = pieces[0].load_piece_data(None).unwrap();
    assert_eq!(piece.cells.types.len(), 480, "{}", path.display());
    piece
        .data
        .cell
        .iter()
        .map(|a| match a {
            Attribute::DataArray(d) => (d.name.clone(), d.data.clone().cast_into::<f64>().unwrap()),
            Attribute::Field { name, .. } => panic!("unexpected field {name}"),
        })
        .collect()
}

/// Check the listed snapshots: each exists, is no temporary, reads back with all the arrays.
fn check_snapshots(dir: &Path, entries: &[(f64, String)]) {
    for (t, f) in entries {
        let name = Path::new(f).file_name().unwrap().to_str().unwrap();
        assert!(
            !name.starts_with('.'),
            "series.pvd lists a temporary file {f}"
        );
        assert!(name.ends_with(".vtu"), "{f}");
        let p = dir.join(f);
        assert!(
            p.is_file(),
            "series.pvd lists {f} (t = {t}), which does not exist"
        );
        let arrays = read_vtu(&p);
        let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ARRAYS, "{f}");
        for (n, v) in &arrays {
            let ncomp = if n == "velocity" { 3 } else { 1 };
            assert_eq!(v.len(), 480 * ncomp, "{f}: {n}");
            assert!(v.iter().all(|x| x.is_finite()), "{f}: {n} is not finite");
        }
    }
}

/// The rows of diagnostics.csv: a header, then whole rows of numbers with one value per column.
fn read_csv(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    assert!(text.ends_with('\n'), "diagnostics.csv ends in a torn row");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    assert_eq!(header[..3], ["t", "dt", "step"]);
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(k, l)| {
            let v: Vec<f64> = l
                .split(',')
                .map(|s| {
                    s.parse()
                        .unwrap_or_else(|_| panic!("row {}: `{s}` is not a number: {l}", k + 1))
                })
                .collect();
            assert_eq!(
                v.len(),
                header.len(),
                "row {} has {} values: {l}",
                k + 1,
                v.len()
            );
            v
        })
        .collect();
    (header, rows)
}

/// Consecutive steps, increasing times.
fn check_rows(rows: &[Vec<f64>]) {
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[2], (k + 1) as f64, "row {} is step {}", k + 1, r[2]);
        if k > 0 {
            assert!(
                r[0] > rows[k - 1][0],
                "time does not increase at row {}",
                k + 1
            );
        }
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Relative closeness for the restart comparisons: bitwise is expected, 1e-12 is accepted.
fn close(a: f64, b: f64, scale: f64) -> bool {
    a.to_bits() == b.to_bits() || (a - b).abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE)
}

/// The dot-named files in `dir` and `dir/snapshots` (temporaries of atomic writes).
fn temporaries(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for d in [dir.to_path_buf(), dir.join("snapshots")] {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with('.') {
                    v.push(n);
                }
            }
        }
    }
    v
}

#[test]
fn a_killed_run_leaves_readable_output_and_restarts() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let out = tmp.path().join("killed");
    // 50 snapshots; each is written and synced, so the run lasts long enough to be killed
    let mut child = command(&scene, &out, &["--set", "output.every=0.02"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    common::kill_after_snapshots(&mut child, &out, 3, 30);
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the run finished before the kill: {status}"
    );
    assert!(
        !out.join("summary.json").exists(),
        "the run finished before the kill"
    );

    let entries = read_pvd(&out);
    assert!(entries.len() >= 3, "{entries:?}");
    check_snapshots(&out, &entries);
    for w in entries.windows(2) {
        assert!(
            w[1].0 > w[0].0,
            "snapshot times do not increase: {entries:?}"
        );
    }
    let (header, rows) = read_csv(&out);
    assert_eq!(header.len(), 29, "{header:?}");
    assert!(!rows.is_empty());
    check_rows(&rows);
    // a temporary file may be left by the kill, but nothing may point at one
    let tmps = temporaries(&out);
    for t in &tmps {
        assert!(
            !entries.iter().any(|(_, f)| f.ends_with(t.as_str())),
            "series.pvd references the temporary {t}"
        );
    }
    assert!(out.join("checkpoint.bin").is_file());

    // continue to t_end
    run_ok(&scene, &out, &["--set", "output.every=0.02", "--restart"]);
    let s = summary(&out);
    assert_eq!(s["completed"], true, "{s}");
    assert!((s["t_end"].as_f64().unwrap() - 1.0).abs() < 1e-12, "{s}");
    let entries = read_pvd(&out);
    check_snapshots(&out, &entries);
    for w in entries.windows(2) {
        assert!(w[1].0 >= w[0].0, "snapshot times go back: {entries:?}");
    }
    let last = entries.last().unwrap();
    assert!((last.0 - 1.0).abs() < 1e-9, "{entries:?}");
    let (_, rows) = read_csv(&out);
    check_rows(&rows);
    assert_eq!(rows.len() as u64, s["steps"].as_u64().unwrap());
}

/// Compare the run directories of an uninterrupted and a restarted run.
fn compare_runs(a: &Path, b: &Path) {
    let (sa, sb) = (summary(a), summary(b));
    let mut bad = Vec::new();
    for key in [
        "cells",
        "steps",
        "completed",
        "stop_reason",
        "rejected_steps",
        "momentum_factorisations",
        "pressure_factorisations",
        "picard_unconverged_steps",
    ] {
        if sa[key] != sb[key] {
            bad.push(format!("{key}: {} vs {}", sa[key], sb[key]));
        }
    }
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let mut floats: Vec<(String, f64, f64)> = [
        "t_end",
        "max_mass_error",
        "grain_outflow",
        "phi_min",
        "phi_max",
        "picard_iters_per_step",
        "picard_change_max",
        "picard_change_geomean",
        "max_ill_posed_fraction",
    ]
    .iter()
    .map(|k| (k.to_string(), num(&sa[*k]), num(&sb[*k])))
    .collect();
    for (k, v) in sa["collapse"].as_object().unwrap() {
        floats.push((format!("collapse.{k}"), num(v), num(&sb["collapse"][k])));
    }
    for (k, x, y) in &floats {
        // phi_min and phi_max are O(1) quantities whose extremes may be round-off (-1e-18): compare
        // them on the scale 1; the mass error and the outflow are sums of round-off: absolutely
        let scale = match k.as_str() {
            "phi_min" | "phi_max" => 1.0,
            _ => x.abs().max(y.abs()),
        };
        let same = (x.is_nan() && y.is_nan()) || close(*x, *y, scale);
        let same = same
            || (["max_mass_error", "grain_outflow"].contains(&k.as_str()) && (x - y).abs() < 1e-13);
        if !same {
            bad.push(format!("{k}: {x:e} vs {y:e}"));
        }
    }

    // snapshot times (the restarted run may add one at the stop, and must add none else)
    let (ea, eb) = (read_pvd(a), read_pvd(b));
    let tb: Vec<f64> = eb.iter().map(|e| e.0).collect();
    for (t, _) in &ea {
        if !tb.iter().any(|u| close(*t, *u, 1.0)) {
            bad.push(format!("snapshot t = {t} missing after the restart"));
        }
    }
    if eb.len() > ea.len() + 1 {
        bad.push(format!(
            "{} snapshots after the restart, {} without: {tb:?}",
            eb.len(),
            ea.len()
        ));
    }

    // diagnostics: the same steps at the same times
    let (_, ra) = read_csv(a);
    let (_, rb) = read_csv(b);
    check_rows(&ra);
    check_rows(&rb);
    if ra.len() != rb.len() {
        bad.push(format!("{} diagnostics rows vs {}", ra.len(), rb.len()));
    }
    for (k, (x, y)) in ra.iter().zip(&rb).enumerate() {
        if !close(x[0], y[0], 1.0) || !close(x[1], y[1], x[1].abs()) {
            bad.push(format!(
                "row {}: t, dt = {}, {} vs {}, {}",
                k + 1,
                x[0],
                x[1],
                y[0],
                y[1]
            ));
            break;
        }
    }

    // the final fields
    let fa = read_vtu(&a.join(&ea.last().unwrap().1));
    let fb = read_vtu(&b.join(&eb.last().unwrap().1));
    let mut bitwise = true;
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for (p, q) in x.iter().zip(y) {
            bitwise &= p.to_bits() == q.to_bits();
            worst = worst.max((p - q).abs());
        }
        if worst > 1e-12 * scale.max(f64::MIN_POSITIVE) {
            bad.push(format!(
                "final {name}: max |difference| {worst:.3e} (max |value| {scale:.3e})"
            ));
        }
    }
    eprintln!(
        "final fields of {} and {}: {}",
        a.display(),
        b.display(),
        if bitwise {
            "bitwise equal"
        } else {
            "not bitwise equal"
        }
    );
    assert!(
        bad.is_empty(),
        "the restarted run differs from the uninterrupted one:\n  {}",
        bad.join("\n  ")
    );
}

/// The step at which the uninterrupted run reached the snapshot time `t`.
fn step_at(dir: &Path, t: f64) -> u64 {
    let (_, rows) = read_csv(dir);
    let r = rows
        .iter()
        .find(|r| (r[0] - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no step ends at t = {t}"));
    r[2] as u64
}

#[test]
fn a_restart_half_way_matches_the_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    run_ok(&scene, &a, DETERMINISTIC);
    let steps = summary(&a)["steps"].as_u64().unwrap();
    assert!(steps > 10, "{steps} steps");
    // stop between two snapshots, then continue
    let mut half = steps / 2;
    let (_, rows) = read_csv(&a);
    let snaps: Vec<f64> = read_pvd(&a).iter().map(|e| e.0).collect();
    while snaps
        .iter()
        .any(|t| (rows[half as usize - 1][0] - t).abs() < 1e-9)
    {
        half += 1;
    }
    let stop = format!("time.max_steps={half}");
    run_ok(
        &scene,
        &b,
        &[DETERMINISTIC, &["--set", stop.as_str()]].concat(),
    );
    assert_eq!(summary(&b)["steps"].as_u64(), Some(half));
    assert_eq!(summary(&b)["completed"], true);
    run_ok(&scene, &b, &[DETERMINISTIC, &["--restart"]].concat());
    compare_runs(&a, &b);
}

#[test]
fn a_restart_from_a_snapshot_checkpoint_matches_the_uninterrupted_run() {
    // a killed run continues from the checkpoint of its last snapshot: stop exactly there
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    run_ok(&scene, &a, DETERMINISTIC);
    // t = 0.6 = 6 x 0.1 (in floating point 0.6000000000000001)
    let k = step_at(&a, 0.6);
    let stop = format!("time.max_steps={k}");
    run_ok(
        &scene,
        &b,
        &[DETERMINISTIC, &["--set", stop.as_str()]].concat(),
    );
    assert_eq!(read_pvd(&b).len(), 7, "{:?}", read_pvd(&b));
    run_ok(&scene, &b, &[DETERMINISTIC, &["--restart"]].concat());
    compare_runs(&a, &b);
}

/// The exit status and stderr of a run.
fn outcome(scene: &Path, out: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let o = command(scene, out, extra).output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The names and contents of the files of a run directory and its snapshots (what a refused
/// command must leave as it was).
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for d in [dir.to_path_buf(), dir.join("snapshots")] {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                if e.path().is_file() {
                    let name = e.path().strip_prefix(dir).unwrap().display().to_string();
                    v.push((name, std::fs::read(e.path()).unwrap()));
                }
            }
        }
    }
    v.sort();
    v
}

/// A refusal: exit status 2, `error: ` and every needle on stderr, the directory unchanged.
#[track_caller]
fn refused(scene: &Path, out: &Path, extra: &[&str], needles: &[&str]) -> String {
    let before = contents(out);
    let (code, err) = outcome(scene, out, extra);
    assert_eq!(code, Some(2), "expected exit status 2; stderr:\n{err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "stderr does not contain {n:?}:\n{err}");
    }
    assert!(
        contents(out) == before,
        "the refused run changed {}",
        out.display()
    );
    err
}

/// A restart continues the run's own scene: one whose physics, grid or numerics differ is
/// refused with exit status 2, a message that names the checkpoint, the first differing keys
/// with both values and what may change, and the run directory left as it was; so is a
/// `time.t_end` at or before the checkpoint's time. The continuation keys (`time.t_end`,
/// `time.max_steps`, `output.*`) and the labels (`scene.name`, `scene.description`) may
/// change. A checkpoint of an older jackson2d records no scene: then the directory's
/// scene.resolved.toml is the record.
#[test]
fn a_restart_with_another_scene_or_an_earlier_t_end_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let out = tmp.path().join("run");
    run_ok(&scene, &out, &["--set", "time.t_end=0.2"]);
    let ckpt = out.join("checkpoint.bin").display().to_string();
    let may = "may change only time.t_end, time.max_steps";
    let later = ["--set", "time.t_end=0.4", "--restart"];
    for (set, key) in [
        (
            "grains.rheology.mu_s=0.4",
            "`grains.rheology.mu_s` = 0.4, the run's 0.32",
        ),
        ("grains.rho_s=2.0", "`grains.rho_s` = 2.0, the run's 1.0"),
        ("mesh.refine=2", "`mesh.refine` = 2, the run's 1"),
        (
            "numerics.momentum_solver.precond=\"direct\"",
            "`numerics.momentum_solver.precond` = \"direct\", the run's \"auto\"",
        ),
        ("time.dt_max=0.01", "`time.dt_max` = 0.01, the run's inf"),
    ] {
        refused(
            &scene,
            &out,
            &[&later[..], &["--set", set]].concat(),
            &[&ckpt, "the scene is not the run's", key, may],
        );
    }
    // another scene file on the same grid: a taller column
    let other = tmp.path().join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&scene)
            .unwrap()
            .replace("y = [0.0, 0.5]", "y = [0.0, 0.6]")
            .replace("h_i = 0.5", "h_i = 0.6"),
    )
    .unwrap();
    refused(
        &other,
        &out,
        &later,
        &[
            &ckpt,
            "`collapse.h_i` = 0.6, the run's 0.5",
            "`initial.phi[0].y[1]` = 0.6",
        ],
    );
    // a t_end before the checkpoint's time, and at it
    refused(
        &scene,
        &out,
        &["--set", "time.t_end=0.1", "--restart"],
        &[
            &ckpt,
            "the checkpoint is at t = 0.2",
            "after time.t_end = 0.1 s",
            "--set time.t_end=T",
        ],
    );
    refused(
        &scene,
        &out,
        &["--set", "time.t_end=0.2", "--restart"],
        &[
            &ckpt,
            "reached time.t_end = 0.2 s already",
            "nothing to continue",
        ],
    );
    // a run killed after its last checkpoint, before its summary: the restart finishes it
    std::fs::remove_file(out.join("summary.json")).unwrap();
    run_ok(&scene, &out, &["--set", "time.t_end=0.2", "--restart"]);
    assert_eq!(summary(&out)["completed"], true);
    // the continuation keys may change, and so may the labels of [scene] (not physics)
    run_ok(
        &scene,
        &out,
        &[
            "--set",
            "time.t_end=0.3",
            "--set",
            "output.every=0.05",
            "--set",
            "output.vtk=false",
            "--set",
            "scene.name=\"renamed\"",
            "--set",
            "scene.description=\"the same run, another label\"",
            "--restart",
        ],
    );
    assert!((summary(&out)["t_end"].as_f64().unwrap() - 0.3).abs() < 1e-12);
    assert_eq!(summary(&out)["name"], "renamed");
    let resolved = std::fs::read_to_string(out.join("scene.resolved.toml")).unwrap();
    assert!(resolved.contains("another label"), "{resolved}");

    // a checkpoint of an older jackson2d (no scene in its header): scene.resolved.toml decides
    let grid = jackson2d::scene::Scene::load(&scene, &[])
        .unwrap()
        .grid()
        .unwrap();
    let path = out.join("checkpoint.bin");
    let state = jackson2d::state::State::read_checkpoint(&grid, &path).unwrap();
    state.write_checkpoint(&grid, &path).unwrap();
    assert!(
        jackson2d::writers::checkpoint::read_header(&path)
            .unwrap()
            .get("scene")
            .is_none()
    );
    refused(
        &scene,
        &out,
        &[
            "--set",
            "time.t_end=0.4",
            "--set",
            "grains.rheology.mu_s=0.4",
            "--restart",
        ],
        &[
            &ckpt,
            "`grains.rheology.mu_s` = 0.4",
            "scene.resolved.toml is the record",
        ],
    );
    std::fs::rename(
        out.join("scene.resolved.toml"),
        tmp.path().join("resolved.toml"),
    )
    .unwrap();
    refused(
        &scene,
        &out,
        &later,
        &[&ckpt, "records no scene", "scene.resolved.toml"],
    );
    std::fs::rename(
        tmp.path().join("resolved.toml"),
        out.join("scene.resolved.toml"),
    )
    .unwrap();
    run_ok(
        &scene,
        &out,
        &[
            "--set",
            "time.t_end=0.4",
            "--set",
            "output.vtk=false",
            "--restart",
        ],
    );
    assert!((summary(&out)["t_end"].as_f64().unwrap() - 0.4).abs() < 1e-12);
}

/// The snapshots/ file names of a run directory, sorted.
fn snapshot_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A fresh run into a directory that holds a run is refused (exit status 2, the directory
/// named, with --restart, --overwrite and another --out as the ways on) and leaves it as it
/// was; any one file of a run is enough. `--overwrite` removes exactly what a run writes and
/// keeps everything else: no snapshot of the old run stays beside the new ones, no other run's
/// probes.csv beside this one's files.
#[test]
fn a_fresh_run_into_a_run_directory_is_refused_and_overwrite_replaces_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let out = tmp.path().join("run");
    let five = ["--set", "time.t_end=0.2", "--set", "output.every=0.05"];
    let three = ["--set", "time.t_end=0.2", "--set", "output.every=0.1"];
    run_ok(&scene, &out, &five);
    assert_eq!(read_pvd(&out).len(), 5);
    let dir = out.display().to_string();
    let ways = [
        "give --restart to continue it",
        "--overwrite to replace it",
        "or another --out",
    ];
    refused(
        &scene,
        &out,
        &three,
        &[
            &[
                dir.as_str(),
                "holds a run",
                "series.pvd",
                "checkpoint.bin",
                "5 snapshots",
            ],
            &ways[..],
        ]
        .concat(),
    );
    // one file of a run is a run
    for f in [
        "summary.json",
        "checkpoint.bin",
        "probes.csv",
        "snapshots/snap_00000.vtu",
    ] {
        let d = tmp.path().join(format!("one_{}", f.replace('/', "_")));
        std::fs::create_dir_all(d.join("snapshots")).unwrap();
        std::fs::write(d.join(f), "x").unwrap();
        refused(
            &scene,
            &d,
            &three,
            &[&[d.to_str().unwrap(), "holds a run"], &ways[..]].concat(),
        );
    }
    // an empty snapshots/ and the user's files are not
    let d = tmp.path().join("mine");
    std::fs::create_dir_all(d.join("snapshots")).unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    run_ok(&scene, &d, &three);

    // --overwrite: the user's files stay, the run's files (a two-phase run's too) go
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("snapshots/mine.vtu"), "mine").unwrap();
    std::fs::create_dir_all(out.join("analysis")).unwrap();
    std::fs::write(out.join("analysis/report.md"), "mine").unwrap();
    for f in [
        "probes.csv",
        "wellposed.csv",
        "diagnostics.csv.1",
        ".summary.json.tmp99",
    ] {
        std::fs::write(out.join(f), "another run's").unwrap();
    }
    run_ok(&scene, &out, &[&three[..], &["--overwrite"]].concat());
    assert_eq!(
        snapshot_names(&out),
        [
            "mine.vtu",
            "snap_00000.vtu",
            "snap_00001.vtu",
            "snap_00002.vtu"
        ]
    );
    assert_eq!(read_pvd(&out).len(), 3);
    for f in ["notes.txt", "snapshots/mine.vtu", "analysis/report.md"] {
        assert_eq!(std::fs::read_to_string(out.join(f)).unwrap(), "mine", "{f}");
    }
    for f in [
        "probes.csv",
        "wellposed.csv",
        "diagnostics.csv.1",
        ".summary.json.tmp99",
    ] {
        assert!(!out.join(f).exists(), "{f} was left");
    }
    let (_, rows) = read_csv(&out);
    check_rows(&rows);
    assert_eq!(rows.len() as u64, summary(&out)["steps"].as_u64().unwrap());
    // --overwrite and --restart together: refused by the command line
    let (code, err) = outcome(&scene, &out, &["--overwrite", "--restart"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--overwrite") && err.contains("--restart"),
        "{err}"
    );
}

/// `--restart` without a checkpoint: into a directory that holds no run (it is not created,
/// and no empty snapshots/ is left in one that exists), and into a run killed before its first
/// checkpoint (the initial snapshot and the first rows written, no checkpoint.bin): exit status 2
/// and what to do instead, which works.
#[test]
fn a_restart_without_a_checkpoint_says_what_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let new = tmp.path().join("new");
    let (code, err) = outcome(&scene, &new, &["--restart"]);
    assert_eq!(code, Some(2), "{err}");
    for n in [
        new.to_str().unwrap(),
        "holds no run to continue",
        "without --restart",
    ] {
        assert!(err.contains(n), "no {n:?} in\n{err}");
    }
    assert!(
        !new.exists(),
        "the refused restart created {}",
        new.display()
    );
    std::fs::create_dir(&new).unwrap();
    let (code, _) = outcome(&scene, &new, &["--restart"]);
    assert_eq!(code, Some(2));
    assert_eq!(
        std::fs::read_dir(&new).unwrap().count(),
        0,
        "a refused restart wrote into it"
    );

    // a run killed before its first checkpoint: what it had written by then
    let out = tmp.path().join("killed");
    run_ok(&scene, &out, &["--set", "time.t_end=0.2"]);
    for f in ["checkpoint.bin", "summary.json"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let ckpt = out.join("checkpoint.bin").display().to_string();
    refused(
        &scene,
        &out,
        &["--restart"],
        &[
            &ckpt,
            "the run in",
            "wrote none yet",
            "start it again without --restart",
            "--overwrite",
        ],
    );
    run_ok(&scene, &out, &["--set", "time.t_end=0.2", "--overwrite"]);
    assert_eq!(summary(&out)["completed"], true);
}

/// The pid of a process that has ended.
fn dead_pid() -> u32 {
    let mut c = Command::new("true").spawn().unwrap();
    c.wait().unwrap();
    c.id()
}

/// A SIGKILL during an atomic write leaves its temporary (`.checkpoint.bin.tmpPID`,
/// `.snap_NNNNN.vtu.tmpPID`): a run that starts in the directory, restarted or fresh, removes
/// those whose process is gone, and leaves a live process's and every other file.
#[test]
fn a_run_removes_the_temporaries_a_killed_run_left() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path());
    let out = tmp.path().join("run");
    run_ok(&scene, &out, &["--set", "time.t_end=0.2"]);
    let dead = dead_pid();
    let stale = [
        format!(".checkpoint.bin.tmp{dead}"),
        format!(".diagnostics.csv.tmp{dead}"),
        format!("snapshots/.snap_00003.vtu.tmp{dead}"),
    ];
    let kept = [
        format!(".series.pvd.tmp{}", std::process::id()), // a live process's
        format!(".notes.txt.tmp{dead}"),                  // not a run's file
        format!("snapshots/.mine.vtu.tmp{dead}"),
    ];
    for f in stale.iter().chain(&kept) {
        std::fs::write(out.join(f), "half-written").unwrap();
    }
    run_ok(&scene, &out, &["--set", "time.t_end=0.3", "--restart"]);
    for f in &stale {
        assert!(!out.join(f).exists(), "{f} was left");
    }
    for f in &kept {
        assert!(out.join(f).exists(), "{f} was removed");
    }
    // a fresh run in a directory that holds only a stale temporary
    let fresh = tmp.path().join("fresh");
    std::fs::create_dir(&fresh).unwrap();
    let t = fresh.join(format!(".checkpoint.bin.tmp{dead}"));
    std::fs::write(&t, "half-written").unwrap();
    run_ok(&scene, &fresh, &["--set", "time.t_end=0.1"]);
    assert!(!t.exists());
    assert!(temporaries(&fresh).is_empty(), "{:?}", temporaries(&fresh));
}
