//! `jackson2d sweep`: expansion, bad input, a whole small sweep, failed runs, interruption and
//! resume (SIGKILL of the process group, SIGTERM of the sweep), the cluster job lists and the
//! manifest that refuses to mix two expansions in one directory.
//!
//! The runs are the Poiseuille channel (8 cells, a few hundredths of a second each) where only
//! the bookkeeping matters, and a 40 x 12 dry collapse held to dt <= 0.002 (1000 steps, about a
//! second each) where a sweep must be caught while a run is half done.

mod common;

use jackson2d::sweep::{Row, Status, Sweep, plan, status, summaries_csv};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_jackson2d");

fn poiseuille() -> String {
    common::repo("validation/channel/poiseuille.toml")
        .display()
        .to_string()
}

/// A sweep file `name` in `dir` over the Poiseuille channel with these axis tables.
fn poiseuille_sweep(dir: &Path, name: &str, set: &[&str], axes: &str) -> PathBuf {
    let set: Vec<String> = set.iter().map(|s| format!("{s:?}")).collect();
    let text = format!(
        "scene = {:?}\nout = \"out\"\nset = [\"output.vtk=false\", {}]\n{axes}",
        poiseuille(),
        set.join(", ")
    );
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const AXES_2X2: &str = r#"
[[axis]]
key = "fluid.eta"
values = [1.0, 2.0]

[[axis]]
key = "gravity.g"
values = [2.0, 4.0]
"#;

fn sweep(file: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("sweep")
        .arg(file)
        .args(args)
        .output()
        .unwrap()
}

#[track_caller]
fn sweep_ok(file: &Path, args: &[&str]) -> String {
    let o = sweep(file, args);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "sweep {} {args:?}: {:?}\nstdout:\n{out}\nstderr:\n{}",
        file.display(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// The starts of starts.log: (index, mode, pid).
fn starts(sweep_dir: &Path) -> Vec<(usize, String, u32)> {
    let text = std::fs::read_to_string(sweep_dir.join("starts.log")).unwrap_or_default();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(f.len(), 4, "starts.log line `{l}`");
            (
                f[0].parse().unwrap(),
                f[2].to_string(),
                f[3].parse().unwrap(),
            )
        })
        .collect()
}

/// summaries.csv as a header and rows of cells (no quoted cells in these tests).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row {r:?} of {}", path.display());
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

#[test]
fn expansion_is_the_row_major_product_with_exact_spaces() {
    let dir = tempfile::tempdir().unwrap();
    let file = poiseuille_sweep(
        dir.path(),
        "sweep.toml",
        &[],
        r#"
[[axis]]
key = "fluid.eta"
values = [1.0, 2.0]

[[axis]]
key = "gravity.g"
logspace = { from = 0.01, to = 100.0, n = 5 }

[[axis]]
keys = ["fluid.rho", "gravity.slope_deg"]
values = [[1.0, 30.0], [2, 15.0]]
"#,
    );
    let sw = Sweep::load(&file, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sw.runs.len(), 2 * 5 * 2);
    assert_eq!(sw.out, dir.path().join("out"));
    let g: Vec<f64> = sw.axes[1]
        .points
        .iter()
        .map(|p| p[0].as_float().unwrap())
        .collect();
    assert_eq!(g, [0.01, 0.1, 1.0, 10.0, 100.0], "logspace");
    for (k, r) in sw.runs.iter().enumerate() {
        assert_eq!(r.index, k);
        assert_eq!(r.dir, format!("run_{k:04}"));
        assert!(r.restartable);
        // the first axis slowest
        let (a, b, c) = (k / 10, (k / 2) % 5, k % 2);
        assert_eq!(r.values[0].1.as_float(), Some([1.0, 2.0][a]), "run {k}");
        assert_eq!(r.values[1].1.as_float(), Some(g[b]), "run {k}");
        assert_eq!(r.values[3].1.as_float(), Some([30.0, 15.0][c]), "run {k}");
    }
    assert_eq!(
        sw.runs[13].overrides,
        [
            "output.vtk=false",
            "fluid.eta=2.0",
            "gravity.g=0.1",
            "fluid.rho=2",
            "gravity.slope_deg=15.0"
        ]
    );
    assert_eq!(
        sw.axis_keys(),
        ["fluid.eta", "gravity.g", "fluid.rho", "gravity.slope_deg"]
    );
    // --out replaces `out`; linspace: the ends exact, the points between the nearest decimals
    std::fs::write(
        &file,
        format!(
            "scene = {:?}\nout = \"o\"\n[[axis]]\nkey = \"fluid.eta\"\nlinspace = {{ from = 0.1, to = 1.0, n = 11 }}\n",
            poiseuille()
        ),
    )
    .unwrap();
    let sw = Sweep::load(&file, Some(Path::new("/elsewhere"))).unwrap();
    assert_eq!(sw.out, Path::new("/elsewhere"));
    let x: Vec<f64> = sw.axes[0]
        .points
        .iter()
        .map(|p| p[0].as_float().unwrap())
        .collect();
    assert_eq!(x.len(), 11);
    assert_eq!((x[0], x[10]), (0.1, 1.0));
    assert_eq!(x[1], 0.19);
    assert_eq!(x[7], 0.73);
    // ends written as integers with integral points give integers: an integer key takes them (it
    // refused the floats 10.0, 20.0, ... before), and so does a float key; a point between two
    // integers makes the axis floats, which the integer key refuses, naming the run and the key
    let span = |key: &str, span: &str| {
        std::fs::write(
            &file,
            format!(
                "scene = {:?}\nout = \"o\"\n[[axis]]\nkey = {key:?}\nlinspace = {span}\n",
                poiseuille()
            ),
        )
        .unwrap();
        Sweep::load(&file, None)
    };
    let sw =
        span("time.max_steps", "{ from = 10, to = 40, n = 4 }").unwrap_or_else(|e| panic!("{e}"));
    let p: Vec<i64> = (sw.axes[0].points.iter())
        .map(|p| p[0].as_integer().unwrap())
        .collect();
    assert_eq!(p, [10, 20, 30, 40]);
    assert_eq!(sw.runs[1].overrides.last().unwrap(), "time.max_steps=20");
    let sw = span("fluid.eta", "{ from = 1, to = 3, n = 3 }").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sw.axes[0].points[1][0].as_integer(), Some(2));
    let sw = span("fluid.eta", "{ from = 1, to = 2, n = 3 }").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sw.axes[0].points[1][0].as_float(), Some(1.5));
    let e = span("time.max_steps", "{ from = 1, to = 2, n = 3 }")
        .err()
        .expect("1.5 steps refused")
        .to_string();
    assert!(
        e.contains("time.max_steps") && e.contains("1.5"),
        "the error names the key and the value: {e}"
    );
    let e = span("fluid.eta", "{ from = \"a\", to = 2, n = 3 }")
        .err()
        .expect("a string end refused")
        .to_string();
    assert!(
        e.contains("axis[0].linspace.from") && e.contains("a number"),
        "the error names the key and what it takes: {e}"
    );
}

#[test]
fn an_interrupted_run_of_either_kind_is_restarted() {
    let dir = tempfile::tempdir().unwrap();
    for (scene, restartable) in [
        (common::repo("validation/twophase/settling.toml"), true),
        (common::repo("validation/channel/poiseuille.toml"), true),
    ] {
        let file = dir.path().join("s.toml");
        std::fs::write(
            &file,
            format!(
                "scene = {:?}\nout = \"out\"\n[[axis]]\nkey = \"time.t_end\"\nvalues = [0.1]\n",
                scene.display().to_string()
            ),
        )
        .unwrap();
        let sw = Sweep::load(&file, None).unwrap_or_else(|e| panic!("{e}"));
        let run = &sw.runs[0];
        assert_eq!(run.restartable, restartable);
        let rd = sw.run_dir(run);
        let _ = std::fs::remove_dir_all(&rd);
        assert_eq!(status(&rd), Status::Pending);
        std::fs::create_dir_all(&rd).unwrap();
        std::fs::write(rd.join("checkpoint.bin"), b"x").unwrap();
        assert_eq!(status(&rd), Status::Incomplete { checkpoint: true });
        let start = plan(&status(&rd), run.restartable, false).unwrap();
        assert_eq!(start.label(), if restartable { "restart" } else { "fresh" });
        let out = sweep_ok(&file, &["--dry-run"]);
        assert!(
            out.contains(&format!("run_0000  {}", start.label())),
            "{out}"
        );
        std::fs::write(rd.join("exit.json"), b"{\"reason\": \"exit 1\"}").unwrap();
        assert_eq!(status(&rd), Status::Failed("exit 1".into()));
        std::fs::write(rd.join("summary.json"), b"{\"completed\": true}").unwrap();
        assert_eq!(status(&rd), Status::Done);
    }
}

#[test]
fn bad_sweep_files_exit_2_and_name_the_file_the_axis_and_the_key() {
    let p = poiseuille();
    let cases: &[(&str, String, &[&str])] = &[
        (
            "unknown key",
            format!("scene = {p:?}\nout = \"out\"\ncolour = 1\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [1.0]\n"),
            &["unknown field `colour`", "`scene`, `out`"],
        ),
        (
            "unknown axis key",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [1.0]\n[[axis]]\nkey = \"gravity.g\"\nrange = [1, 2]\n"),
            &["axis[1].range", "unknown field `range`"],
        ),
        (
            "values and logspace",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [1.0]\nlogspace = {{ from = 1.0, to = 2.0, n = 3 }}\n"),
            &["axis[0]", "fluid.eta", "exactly one of `values"],
        ),
        (
            "a value the scene rejects",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkey = \"gravity.g\"\nvalues = [1.0, 2.0]\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [1.0, -3.5]\n"),
            &[
                "2 of 4 runs rejected",
                "run_0001",
                "axis[1] `fluid.eta` = -3.5",
                "poiseuille.toml: --set `fluid.eta=-3.5`: key `fluid.eta` = -3.5: must be a finite number > 0",
            ],
        ),
        (
            "a key the scene does not have",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkey = \"fluid.colour\"\nvalues = [\"red\"]\n"),
            &["axis[0] `fluid.colour` = \"red\"", "unknown field `colour`"],
        ),
        (
            "keys with a short point",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkeys = [\"fluid.eta\", \"fluid.rho\"]\nvalues = [[1.0, 1.0], [2.0]]\n"),
            &["axis[0].values[1]", "an array of 2 values"],
        ),
        (
            "logspace through zero",
            format!("scene = {p:?}\nout = \"out\"\n[[axis]]\nkey = \"fluid.eta\"\nlogspace = {{ from = 0.0, to = 1.0, n = 3 }}\n"),
            &["axis[0].logspace", "> 0"],
        ),
        (
            "a key set twice",
            format!("scene = {p:?}\nout = \"out\"\nset = [\"fluid.eta=1\"]\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [2.0]\n"),
            &["axis[0]", "fluid.eta", "set[0]"],
        ),
        (
            "no scene",
            "scene = \"missing.toml\"\nout = \"out\"\n[[axis]]\nkey = \"fluid.eta\"\nvalues = [1.0]\n".to_string(),
            &["key `scene`", "missing.toml"],
        ),
    ];
    for (what, text, needles) in cases {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("bad_sweep.toml");
        std::fs::write(&file, text).unwrap();
        let o = sweep(&file, &["--jobs", "1"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{what}: status {:?}, stderr:\n{err}",
            o.status
        );
        assert!(
            err.contains("bad_sweep.toml"),
            "{what}: the file is not named:\n{err}"
        );
        for n in *needles {
            assert!(err.contains(n), "{what}: `{n}` missing from:\n{err}");
        }
        assert!(
            !dir.path().join("out").exists(),
            "{what}: bad input, yet the sweep directory was created"
        );
    }
    // --only outside the product
    let dir = tempfile::tempdir().unwrap();
    let file = poiseuille_sweep(dir.path(), "sweep.toml", &[], AXES_2X2);
    let o = sweep(&file, &["--only", "4"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--only") && err.contains("0..=3"), "{err}");
}

#[test]
fn a_small_sweep_runs_every_run_once_and_gathers_one_table() {
    let dir = tempfile::tempdir().unwrap();
    let file = poiseuille_sweep(dir.path(), "sweep.toml", &[], AXES_2X2);
    let out_dir = dir.path().join("out");
    let t0 = Instant::now();
    let out = sweep_ok(&file, &["--jobs", "2"]);
    println!("4 Poiseuille runs: {:.2} s", t0.elapsed().as_secs_f64());
    assert!(out.contains("4 done, 0 failed, 0 pending"), "{out}");
    let (h, rows) = read_csv(&out_dir.join("summaries.csv"));
    assert_eq!(
        &h[..5],
        ["index", "dir", "status", "fluid.eta", "gravity.g"]
    );
    // the summary fields follow, sorted
    assert!(h[5..].windows(2).all(|w| w[0] < w[1]), "{h:?}");
    assert_eq!(rows.len(), 4);
    let (steps, completed) = (col(&h, "steps"), col(&h, "completed"));
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], k.to_string());
        assert_eq!(r[1], format!("run_{k:04}"));
        assert_eq!(r[2], "done");
        assert_eq!(r[3], ["1.0", "2.0"][k / 2]);
        assert_eq!(r[4], ["2.0", "4.0"][k % 2]);
        assert_eq!(r[completed], "true");
        assert!(r[steps].parse::<u64>().unwrap() > 0);
        // the run was made with the overrides of its row
        let text =
            std::fs::read_to_string(out_dir.join(&r[1]).join("scene.resolved.toml")).unwrap();
        let scene: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(scene["fluid"]["eta"].as_float(), Some([1.0, 2.0][k / 2]));
        assert_eq!(scene["gravity"]["g"].as_float(), Some([2.0, 4.0][k % 2]));
        assert_eq!(scene["output"]["vtk"].as_bool(), Some(false));
        let log = std::fs::read_to_string(out_dir.join(&r[1]).join("log.txt")).unwrap();
        assert!(log.contains("done:"), "{log}");
    }
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summaries.json")).unwrap())
            .unwrap();
    assert_eq!(js.as_array().unwrap().len(), 4);
    assert_eq!(js[3]["values"]["fluid.eta"], 2.0);
    assert_eq!(js[3]["summary"]["completed"], true);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["runs"].as_array().unwrap().len(), 4);
    assert_eq!(manifest["runs"][2]["dir"], "run_0002");
    assert_eq!(
        manifest["runs"][2]["overrides"],
        serde_json::json!(["output.vtk=false", "fluid.eta=2.0", "gravity.g=2.0"])
    );
    let s = starts(&out_dir);
    let mut idx: Vec<usize> = s.iter().map(|x| x.0).collect();
    idx.sort();
    assert_eq!(idx, [0, 1, 2, 3]);
    assert!(s.iter().all(|x| x.1 == "fresh"));
    // a second sweep finds everything done and starts nothing
    let out = sweep_ok(&file, &[]);
    assert!(out.contains("0 to run"), "{out}");
    assert_eq!(starts(&out_dir).len(), 4);
}

#[test]
fn failed_runs_stay_failed_and_run_again_only_on_request() {
    let dir = tempfile::tempdir().unwrap();
    // one CG iteration of Jacobi cannot solve the momentum system, and dt may not shrink far:
    // the second run fails on its first step
    let file = poiseuille_sweep(
        dir.path(),
        "sweep.toml",
        &[
            "numerics.momentum_solver.precond=\"jacobi\"",
            "numerics.momentum_solver.max_iters=1",
        ],
        "[[axis]]\nkey = \"numerics.dt_min\"\nvalues = [1e-12, 0.1]\n",
    );
    let out_dir = dir.path().join("out");
    let o = sweep(&file, &[]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "a failed run: status 1\n{out}");
    assert!(out.contains("failed   run_0001"), "{out}");
    let (h, rows) = read_csv(&out_dir.join("summaries.csv"));
    assert_eq!(rows[0][2], "done");
    assert_eq!(rows[1][2], "failed");
    assert_eq!(rows[1][col(&h, "completed")], "false");
    assert_eq!(starts(&out_dir).len(), 2);
    // not started again without --retry-failed
    assert_eq!(sweep(&file, &[]).status.code(), Some(1));
    assert_eq!(starts(&out_dir).len(), 2);
    // started again, from scratch, with it
    assert_eq!(sweep(&file, &["--retry-failed"]).status.code(), Some(1));
    let s = starts(&out_dir);
    assert_eq!(s.len(), 3);
    assert_eq!((s[2].0, s[2].1.as_str()), (1, "fresh"));
    // gather-only reports, and is not an error
    sweep_ok(&file, &["--gather-only"]);
}

/// A dry collapse of about a second per run (1000 steps), in `dir`, with `n` runs.
fn slow_sweep(dir: &Path, n: usize) -> PathBuf {
    std::fs::write(
        dir.join("scene.toml"),
        common::small_collapse_scene("sweep collapse", 2.0, 0.1),
    )
    .unwrap();
    std::fs::write(dir.join("mesh.toml"), common::small_collapse_mesh(40, 12)).unwrap();
    let values: Vec<String> = (0..n)
        .map(|k| format!("{:?}", 0.30 + 0.02 * k as f64))
        .collect();
    let text = format!(
        "scene = \"scene.toml\"\nout = \"out\"\nset = [\"output.vtk=false\", \"time.dt_max=0.002\"]\n[[axis]]\nkey = \"grains.rheology.mu_s\"\nvalues = [{}]\n",
        values.join(", ")
    );
    let file = dir.join("sweep.toml");
    std::fs::write(&file, text).unwrap();
    file
}

/// Start the sweep as the leader of its own process group.
fn spawn_sweep(file: &Path) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    Command::new(BIN)
        .arg("sweep")
        .arg(file)
        .args(["--jobs", "1", "--threads", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap()
}

/// Wait until run 0 is finished and run 1 has a checkpoint but no summary (panics after 60 s
/// or when the sweep ends first: the runs would be too fast to catch).
fn wait_half_way(child: &mut std::process::Child, out_dir: &Path) {
    let t0 = Instant::now();
    loop {
        let r1 = out_dir.join("run_0001");
        if out_dir.join("run_0000/summary.json").exists()
            && r1.join("checkpoint.bin").exists()
            && !r1.join("summary.json").exists()
        {
            return;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the sweep ended ({st}) before it could be caught half-way");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no progress in 60 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A slow sweep of `n` runs in a new directory, started and caught half-way: the directory, the
/// sweep file, the sweep directory and the sweep's process.
fn sweep_caught_half_way(n: usize) -> (tempfile::TempDir, PathBuf, PathBuf, std::process::Child) {
    let dir = tempfile::tempdir().unwrap();
    let file = slow_sweep(dir.path(), n);
    let out_dir = dir.path().join("out");
    let mut child = spawn_sweep(&file);
    wait_half_way(&mut child, &out_dir);
    (dir, file, out_dir, child)
}

fn finished(out_dir: &Path, n: usize) -> Vec<usize> {
    (0..n)
        .filter(|k| out_dir.join(format!("run_{k:04}/summary.json")).exists())
        .collect()
}

#[test]
fn a_killed_sweep_resumes_without_starting_a_finished_run_twice() {
    let n = 3;
    let (_dir, file, out_dir, mut child) = sweep_caught_half_way(n);
    // SIGKILL to the whole group: the sweep and its run, no clean-up of any kind
    // SAFETY: kill(2) on the process group we created.
    assert_eq!(
        unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) },
        0
    );
    child.wait().unwrap();
    let done_before = finished(&out_dir, n);
    assert!(
        done_before.contains(&0) && done_before.len() < n,
        "{done_before:?}"
    );
    let had_checkpoint: Vec<usize> = (0..n)
        .filter(|k| {
            !done_before.contains(k) && out_dir.join(format!("run_{k:04}/checkpoint.bin")).exists()
        })
        .collect();
    assert!(had_checkpoint.contains(&1));
    let before = starts(&out_dir);
    let t0 = Instant::now();
    let out = sweep_ok(&file, &["--jobs", "1"]);
    println!("resume: {:.1} s\n{out}", t0.elapsed().as_secs_f64());
    assert_eq!(finished(&out_dir, n).len(), n, "{out}");
    let all = starts(&out_dir);
    for k in 0..n {
        let s: Vec<&(usize, String, u32)> = all.iter().filter(|s| s.0 == k).collect();
        if done_before.contains(&k) {
            assert_eq!(s.len(), 1, "finished run {k} started again: {all:?}");
        }
        assert!(!s.is_empty(), "run {k} never started");
        let last = s.last().unwrap();
        if had_checkpoint.contains(&k) {
            assert_eq!(last.1, "restart", "run {k} had a checkpoint: {all:?}");
        }
    }
    // every start after the kill is of a run that was not finished
    for s in &all[before.len()..] {
        assert!(!done_before.contains(&s.0), "{all:?}");
    }
    let (_, rows) = read_csv(&out_dir.join("summaries.csv"));
    assert!(rows.iter().all(|r| r[2] == "done"), "{rows:?}");
    let log = std::fs::read_to_string(out_dir.join("run_0001/log.txt")).unwrap();
    assert!(
        log.contains("(fresh)") && log.contains("(restart)"),
        "{log}"
    );
}

#[test]
fn sigterm_stops_the_runs_and_leaves_them_to_resume() {
    let n = 3;
    let (_dir, file, out_dir, mut child) = sweep_caught_half_way(n);
    // SAFETY: kill(2) on the sweep we started, not its group
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the sweep ignored SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(st.code(), Some(128 + libc::SIGTERM), "{st}");
    // the run that was going is gone, and is neither finished nor failed
    let s = starts(&out_dir);
    let (k, _, pid) = *s.last().unwrap();
    // SAFETY: signal 0 only checks for the process
    assert_eq!(
        unsafe { libc::kill(pid as i32, 0) },
        -1,
        "run {k} (pid {pid}) still alive"
    );
    let rd = out_dir.join(format!("run_{k:04}"));
    assert!(
        matches!(status(&rd), Status::Incomplete { .. }),
        "{:?}",
        status(&rd)
    );
    let (_, rows) = read_csv(&out_dir.join("summaries.csv"));
    assert_eq!(rows[0][2], "done");
    assert_eq!(rows[k][2], "pending");
    let mode = if rd.join("checkpoint.bin").exists() {
        "restart"
    } else {
        "fresh"
    };
    let out = sweep_ok(&file, &["--dry-run"]);
    assert!(out.contains(&format!("run_{k:04}  {mode}")), "{out}");
    assert!(out.contains("run_0000  done"), "{out}");
}

#[test]
fn emitted_job_lists_cover_the_pending_runs_and_run_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let file = poiseuille_sweep(dir.path(), "sweep.toml", &[], AXES_2X2);
    let out_dir = dir.path().join("out");
    sweep_ok(&file, &["--only", "0,2"]);
    assert_eq!(finished(&out_dir, 4), [0, 2]);
    sweep_ok(&file, &["--emit", "parallel"]);
    let jobs = std::fs::read_to_string(out_dir.join("jobs.txt")).unwrap();
    let lines: Vec<&str> = jobs.lines().collect();
    assert_eq!(lines.len(), 2, "{jobs}");
    assert!(
        lines[0].contains("--only 1 ") && lines[1].contains("--only 3 "),
        "{jobs}"
    );
    assert!(
        lines[0].contains(BIN) && lines[0].contains(" sweep "),
        "{jobs}"
    );
    sweep_ok(&file, &["--emit", "slurm", "--threads", "2"]);
    let slurm = std::fs::read_to_string(out_dir.join("sweep.slurm")).unwrap();
    for needle in [
        "#!/bin/bash",
        "#SBATCH --array=0-3\n",
        "#SBATCH --cpus-per-task=2\n",
        "--only \"$SLURM_ARRAY_TASK_ID\" --threads 2",
    ] {
        assert!(slurm.contains(needle), "`{needle}` missing:\n{slurm}");
    }
    sweep_ok(&file, &["--emit", "slurm", "--only", "3,1"]);
    let part = std::fs::read_to_string(out_dir.join("sweep.slurm")).unwrap();
    assert!(part.contains("#SBATCH --array=1,3\n"), "{part}");
    sweep_ok(&file, &["--emit", "slurm", "--threads", "2"]);
    // emitting ran nothing
    assert_eq!(starts(&out_dir).len(), 2);
    assert!(!out_dir.join("run_0001").exists());
    // one task of each list, as the scheduler would start it
    let o = Command::new("sh").args(["-c", lines[1]]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new("bash")
        .arg(out_dir.join("sweep.slurm"))
        .env("SLURM_ARRAY_TASK_ID", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(finished(&out_dir, 4), [0, 1, 2, 3]);
    sweep_ok(&file, &["--gather-only"]);
    let (_, rows) = read_csv(&out_dir.join("summaries.csv"));
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r[2] == "done"), "{rows:?}");
    // and nothing left for a new list
    sweep_ok(&file, &["--emit", "parallel"]);
    assert_eq!(
        std::fs::read_to_string(out_dir.join("jobs.txt")).unwrap(),
        ""
    );
}

#[test]
fn the_manifest_refuses_another_expansion_in_the_same_directory() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("scene.toml"),
        common::small_collapse_scene("manifest", 0.05, 0.05),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("mesh.toml"),
        common::small_collapse_mesh(20, 6),
    )
    .unwrap();
    let write = |values: &str| {
        std::fs::write(
            dir.path().join("sweep.toml"),
            format!("scene = \"scene.toml\"\nout = \"out\"\nset = [\"output.vtk=false\"]\n[[axis]]\nkey = \"grains.rheology.mu_s\"\nvalues = [{values}]\n"),
        )
        .unwrap();
        dir.path().join("sweep.toml")
    };
    let file = write("0.3, 0.32");
    sweep_ok(&file, &[]);
    let n0 = starts(&dir.path().join("out")).len();
    // another value at an index that exists: refused
    write("0.3, 0.34");
    let o = sweep(&file, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sweep.json") && err.contains("run 1 (run_0001)"),
        "{err}"
    );
    // a value appended to the (first and only) axis keeps the indices: accepted
    write("0.3, 0.32, 0.34");
    sweep_ok(&file, &[]);
    assert_eq!(starts(&dir.path().join("out")).len(), n0 + 1);
    // an edited scene: refused
    let scene = std::fs::read_to_string(dir.path().join("scene.toml")).unwrap();
    std::fs::write(
        dir.path().join("scene.toml"),
        scene.replace("mu_2 = 0.60", "mu_2 = 0.62"),
    )
    .unwrap();
    let o = sweep(&file, &["--gather-only"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("resolves differently"), "{err}");
}

#[test]
fn the_table_is_the_union_of_the_summary_fields() {
    let dry = serde_json::json!({"steps": 10, "completed": true, "collapse": {"runout": 1.5, "t95": null}});
    let two = serde_json::json!({"steps": 20, "completed": false, "stop_reason": "dt below dt_min, at t = 1"});
    let row = |index: usize, status: &'static str, summary: Option<serde_json::Value>| Row {
        index,
        dir: format!("run_{index:04}"),
        status,
        values: vec![("fluid.eta".into(), toml::Value::Float(0.5 * index as f64))],
        summary,
    };
    let text = summaries_csv(
        &["fluid.eta".into()],
        &[
            row(0, "done", Some(dry)),
            row(1, "failed", Some(two)),
            row(2, "pending", None),
        ],
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "index,dir,status,fluid.eta,collapse.runout,collapse.t95,completed,steps,stop_reason"
    );
    assert_eq!(lines[1], "0,run_0000,done,0.0,1.5,,true,10,");
    assert_eq!(
        lines[2],
        "1,run_0001,failed,0.5,,,false,20,\"dt below dt_min, at t = 1\""
    );
    assert_eq!(lines[3], "2,run_0002,pending,1.0,,,,,");
}
