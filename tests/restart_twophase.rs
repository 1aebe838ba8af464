//! Restarts of a two-phase run (the 003 collapse at St = 60 on 48 x 13 cells, a second of CPU).
//!
//! * A run stopped at t = 0.1 s and continued with `--restart` to 0.2 s ends as the
//!   uninterrupted run to 0.2 s: the same diagnostics.csv, probes.csv and wellposed.csv to the last digit (the
//!   wall-clock column aside), the same summary numbers and the same final fields, with the
//!   scene's defaults: a two-phase scene's systems make their factors at every solve
//!   (`reuse_factor = false`, since 2026-12-25; before, these runs set `precond = "direct"`,
//!   since a reused factor is not checkpointed and with reuse a restart agrees only within the
//!   solvers' tolerance).
//! * A run killed by SIGKILL leaves a readable directory and `--restart` takes it to the end.

mod common;

use common::csv_without_wall;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use vtkio::model::{Attribute, DataSet};

const BIN: &str = env!("CARGO_BIN_EXE_jackson2d");

fn scene() -> PathBuf {
    common::repo("validation/collapse003/collapse003.toml")
}

const BASE: &[&str] = &[
    "--set",
    "fluid.eta=1.29592e-4",
    "--set",
    "mesh.x.cells=48",
    "--set",
    "mesh.y.cells=13",
    "--set",
    "output.every=0.05",
];

fn run_ok(out: &Path, extra: &[&str]) {
    let o = Command::new(BIN)
        .arg("run")
        .arg(scene())
        .arg("--out")
        .arg(out)
        .args(["--progress", "quiet"])
        .args(BASE)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "run into {} failed ({:?}):\n{}",
        out.display(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The snapshot files that series.pvd lists, in order.
fn snapshots(dir: &Path) -> Vec<(f64, PathBuf)> {
    let text = std::fs::read_to_string(dir.join("series.pvd")).unwrap();
    assert!(
        text.trim_end().ends_with("</VTKFile>"),
        "series.pvd:\n{text}"
    );
    let attr = |line: &str, key: &str| -> String {
        let p = line.find(&format!("{key}=\"")).unwrap();
        let rest = &line[p + key.len() + 2..];
        rest[..rest.find('"').unwrap()].to_string()
    };
    text.lines()
        .filter(|l| l.contains("<DataSet"))
        .map(|l| {
            (
                attr(l, "timestep").parse().unwrap(),
                dir.join(attr(l, "file")),
            )
        })
        .collect()
}

/// The cell arrays of a snapshot.
fn arrays(path: &Path) -> Vec<(String, Vec<f64>)> {
    let vtk = vtkio::Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("{} is not an unstructured grid", path.display())
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    piece
        .data
        .cell
        .into_iter()
        .filter_map(|a| match a {
            Attribute::DataArray(d) => Some((d.name, d.data.cast_into::<f64>().unwrap())),
            Attribute::Field { .. } => None,
        })
        .collect()
}

#[test]
fn a_restarted_two_phase_run_continues_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("whole"), tmp.path().join("parts"));
    run_ok(&a, &["--set", "time.t_end=0.2"]);
    run_ok(&b, &["--set", "time.t_end=0.1"]);
    let half = summary(&b);
    assert_eq!(half["completed"], true, "{half}");
    run_ok(&b, &["--set", "time.t_end=0.2", "--restart"]);
    let (sa, sb) = (summary(&a), summary(&b));
    for key in [
        "steps",
        "completed",
        "t_end",
        "max_mass_error",
        "phi_min",
        "phi_max",
        "max_momentum_residual",
        "max_pressure_residual",
        "momentum_factorisations",
        "pressure_factorisations",
        "picard_iters_per_step",
        "picard_unconverged_steps",
        "picard_change_max",
        "picard_change_geomean",
        "picard_forced_passes",
        "rejected_steps",
        "collapse",
        "max_ill_posed_fraction",
    ] {
        assert_eq!(
            sa[key], sb[key],
            "summary.json {key}: {} vs {}",
            sa[key], sb[key]
        );
    }
    // the passes' statistics are carried, not recounted (and not vacuous here)
    assert!(sa["picard_change_max"].as_f64().unwrap() > 0.0, "{sa}");
    // so is the largest ill-posed fraction (0.21 at 0.05-0.1 s, before the restart; 0.18 after)
    assert!(sa["max_ill_posed_fraction"].as_f64().unwrap() > 0.0, "{sa}");
    assert!(
        sb["steps"].as_u64().unwrap() > half["steps"].as_u64().unwrap() + 5,
        "the restart took too few steps: {} after {}",
        sb["steps"],
        half["steps"]
    );
    for file in ["diagnostics.csv", "probes.csv", "wellposed.csv"] {
        let (x, y) = (
            csv_without_wall(&a.join(file)),
            csv_without_wall(&b.join(file)),
        );
        if let Some(k) = (0..x.len().min(y.len())).find(|&k| x[k] != y[k]) {
            panic!("{file} differs from line {k}:\n{}\n{}", x[k], y[k]);
        }
        assert_eq!(
            x.len(),
            y.len(),
            "{file}: {} and {} lines",
            x.len(),
            y.len()
        );
    }
    let (ea, eb) = (snapshots(&a), snapshots(&b));
    let ta: Vec<f64> = ea.iter().map(|e| e.0).collect();
    let tb: Vec<f64> = eb.iter().map(|e| e.0).collect();
    assert_eq!(ta, tb, "snapshot times");
    for ((_, fa), (_, fb)) in ea.iter().zip(&eb) {
        let (xa, xb) = (arrays(fa), arrays(fb));
        assert_eq!(xa.len(), xb.len());
        for ((name, u), (_, v)) in xa.iter().zip(&xb) {
            assert!(
                u.iter().zip(v).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{}: {name} differs",
                fb.display()
            );
        }
    }
    eprintln!(
        "two-phase restart at t = 0.1 s: {} steps, {} snapshots, bit for bit",
        sb["steps"],
        eb.len()
    );
}

#[test]
fn a_killed_two_phase_run_restarts() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("killed");
    let mut child = Command::new(BIN)
        .arg("run")
        .arg(scene())
        .arg("--out")
        .arg(&out)
        .args(["--progress", "quiet"])
        .args(BASE)
        .args(["--set", "time.t_end=0.4", "--set", "output.every=0.01"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    common::kill_after_snapshots(&mut child, &out, 4, 60);
    child.wait().unwrap();
    assert!(
        !out.join("summary.json").exists(),
        "the run finished before the kill"
    );
    for (t, f) in snapshots(&out) {
        let a = arrays(&f);
        assert!(
            a.iter().any(|(n, _)| n == "phi"),
            "{} (t = {t})",
            f.display()
        );
    }
    let rows = csv_without_wall(&out.join("diagnostics.csv"));
    assert!(rows.len() > 2);
    assert!(out.join("checkpoint.bin").is_file());
    run_ok(
        &out,
        &[
            "--set",
            "time.t_end=0.4",
            "--set",
            "output.every=0.01",
            "--restart",
        ],
    );
    let s = summary(&out);
    assert_eq!(s["completed"], true, "{s}");
    assert!((s["t_end"].as_f64().unwrap() - 0.4).abs() < 1e-12, "{s}");
    let text = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let steps: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    for (k, st) in steps.iter().enumerate() {
        assert_eq!(*st, (k + 1) as f64, "row {} is step {st}", k + 1);
    }
    assert_eq!(steps.len() as u64, s["steps"].as_u64().unwrap());
    let snaps = snapshots(&out);
    assert!((snaps.last().unwrap().0 - 0.4).abs() < 1e-9);
    assert!(snaps.windows(2).all(|w| w[1].0 > w[0].0), "snapshot times");
}

/// `output.growth`: snapshots at `t_k = sum_{j<k} every growth^j` and at t_end; a run stopped
/// part-way (by `max_steps`, between two snapshots) and restarted writes the same times and the
/// same diagnostics, bit for bit.
#[test]
fn geometric_snapshot_times_survive_a_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let sched = ["--set", "output.every=0.01", "--set", "output.growth=1.5"];
    run_ok(&a, &[&sched[..], &["--set", "time.t_end=0.3"]].concat());
    run_ok(
        &b,
        &[
            &sched[..],
            &["--set", "time.t_end=0.3", "--set", "time.max_steps=25"],
        ]
        .concat(),
    );
    assert_eq!(summary(&b)["steps"], 25);
    run_ok(
        &b,
        &[&sched[..], &["--set", "time.t_end=0.3", "--restart"]].concat(),
    );
    let mut expect = vec![0.0];
    let (mut t, mut dt) = (0.0, 0.01);
    while t + dt < 0.3 {
        t += dt;
        expect.push(t);
        dt *= 1.5;
    }
    expect.push(0.3);
    for dir in [&a, &b] {
        let got: Vec<f64> = snapshots(dir).iter().map(|e| e.0).collect();
        assert_eq!(
            got.len(),
            expect.len(),
            "{}: {got:?} against {expect:?}",
            dir.display()
        );
        for (g, e) in got.iter().zip(&expect) {
            assert!(
                (g - e).abs() < 1e-9,
                "{}: {got:?} against {expect:?}",
                dir.display()
            );
        }
    }
    assert_eq!(
        csv_without_wall(&a.join("diagnostics.csv")),
        csv_without_wall(&b.join("diagnostics.csv"))
    );
}

/// `collapse.stop_after_rest`: the run stops once the grains have been at rest (below 1 % of the
/// kinetic-energy peak) for the hold time, writes its last state as a snapshot, and a
/// `--restart` of it stops again at once.
#[test]
fn a_collapse_stops_after_its_rest_and_a_restart_takes_no_step() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rest");
    let args = [
        "--set",
        "time.t_end=5",
        "--set",
        "output.every=0.25",
        "--set",
        "collapse.stop_after_rest=0.2",
    ];
    run_ok(&out, &args);
    let s = summary(&out);
    let reason = s["stop_reason"].as_str().unwrap();
    assert!(reason.starts_with("at rest"), "{reason}");
    let t_end = s["t_end"].as_f64().unwrap();
    let t_stop = s["collapse"]["t_stop"].as_f64().unwrap();
    assert!(
        t_stop + 0.2 <= t_end + 1e-12 && t_end < 2.0,
        "t_stop {t_stop}, t_end {t_end}"
    );
    let snaps = snapshots(&out);
    assert!((snaps.last().unwrap().0 - t_end).abs() < 1e-8, "{snaps:?}"); // series.pvd: 10 digits
    let steps = s["steps"].as_u64().unwrap();
    run_ok(&out, &[&args[..], &["--restart"]].concat());
    let r = summary(&out);
    assert_eq!(r["steps"].as_u64().unwrap(), steps, "{r}");
    assert_eq!(snapshots(&out).len(), snaps.len());
    eprintln!("at rest: t_stop {t_stop:.4} s, stopped at {t_end:.4} s after {steps} steps");
}

/// A two-phase restart of another scene is refused (exit status 2, the checkpoint and the
/// first differing keys with both values named, nothing written): the dense Rondon column on
/// the loose one's checkpoint (the same grid; before, it went on with the dense physics), and
/// the loose one with another drag exponent or grain density.
#[test]
fn a_two_phase_restart_of_another_scene_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("loose");
    let run = |scene: &str, extra: &[&str]| {
        Command::new(BIN)
            .arg("run")
            .arg(common::repo(scene))
            .arg("--out")
            .arg(&out)
            .args(["--progress", "quiet"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(
        "validation/rondon/loose.toml",
        &["--set", "time.max_steps=3"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let ckpt = out.join("checkpoint.bin").display().to_string();
    for (scene, set, key) in [
        (
            "validation/rondon/dense.toml",
            "time.max_steps=6",
            "`initial.phi[0].value` = 0.6, the run's 0.55",
        ),
        (
            "validation/rondon/loose.toml",
            "two_phase.drag.xi=2.0",
            "`two_phase.drag.xi` = 2.0, the run's",
        ),
        (
            "validation/rondon/loose.toml",
            "grains.rho_s=2600",
            "`grains.rho_s` = 2600.0, the run's 2500.0",
        ),
    ] {
        let o = run(scene, &["--set", set, "--restart"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{scene} {set}:\n{err}");
        for n in [
            ckpt.as_str(),
            "the scene is not the run's",
            key,
            "may change only time.t_end",
        ] {
            assert!(err.contains(n), "{scene} {set}: no {n:?} in\n{err}");
        }
        assert_eq!(
            std::fs::read_to_string(out.join("diagnostics.csv")).unwrap(),
            diag
        );
    }
    let o = run(
        "validation/rondon/loose.toml",
        &["--set", "time.max_steps=5", "--restart"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&out)["steps"], 5);
}
