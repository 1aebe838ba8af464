//! Lid-driven cavity against Ghia, Ghia & Shin (1982): validation/cavity/README.md.
//!
//! Every test loads the scene file of the validation case itself (validation/cavity/re*.toml,
//! with `mesh.refine` and possibly numerics overridden), runs it to steady state with
//! `jackson2d::simulation::run` into a temporary directory, reads the final face velocities from
//! `checkpoint.bin` and compares them with Ghia's tabulated centreline velocities
//! (validation/cavity/ghia1982_centrelines.csv):
//!
//! * u(y) on x = 0.5: an x-face column when nx is even (interpolated between the two nearest face
//!   columns otherwise), linear in y between the cell-centre values and the wall values
//!   (u = 0 at y = 0, u = lid velocity at y = 1);
//! * v(x) on y = 0.5: a y-face row when ny is even, linear in x between the cell-centre values and
//!   v = 0 at the side walls.
//!
//! The fast test (Re 100, 32^2, about a second) runs by default; the 64^2 and 128^2 runs are
//! `#[ignore]`d: `cargo test --release --test validation_cavity -- --ignored --nocapture`.
//! Runs are serialised by a lock so that the wall times in the printed table are not those of
//! runs competing for the cores.
//!
//! With `CAVITY_PROFILE_DIR=dir` every test writes its centreline profiles to
//! `dir/profile_re{Re}_{n}.csv` (for validation/cavity/plot_centrelines.py).

use jackson2d::scene::Scene;
use jackson2d::simulation::{Progress, RunOptions, Summary, run};
use jackson2d::state::State;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

static RUN_LOCK: Mutex<()> = Mutex::new(());

/// CPU seconds of this process (all threads) so far. `summary.cpu_time_s` is the same clock read
/// at the end of a run, so with several runs in one process it also counts the earlier ones: the
/// table reports the difference over each run instead.
fn process_cpu_s() -> f64 {
    // SAFETY: getrusage writes into the struct we pass.
    unsafe {
        let mut r: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut r) != 0 {
            return f64::NAN;
        }
        let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
        t(r.ru_utime) + t(r.ru_stime)
    }
}

fn case_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/cavity")
}

/// Ghia's tables: (coordinate, u or v) for Re 100 and Re 1000, per centreline.
struct Ghia {
    /// (y, u_100, u_1000) on x = 0.5
    u: Vec<(f64, f64, f64)>,
    /// (x, v_100, v_1000) on y = 0.5
    v: Vec<(f64, f64, f64)>,
}

fn read_ghia() -> Ghia {
    let p = case_dir().join("ghia1982_centrelines.csv");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut g = Ghia {
        u: Vec::new(),
        v: Vec::new(),
    };
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("line,") {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 4, "{}: bad row `{line}`", p.display());
        let num = |s: &str| -> f64 { s.trim().parse().unwrap_or_else(|e| panic!("`{s}`: {e}")) };
        let row = (num(f[1]), num(f[2]), num(f[3]));
        match f[0] {
            "u" => g.u.push(row),
            "v" => g.v.push(row),
            other => panic!("{}: unknown line `{other}`", p.display()),
        }
    }
    assert_eq!(
        (g.u.len(), g.v.len()),
        (17, 17),
        "Ghia's tables have 17 points each"
    );
    g
}

/// Linear interpolation in a table of increasing abscissae.
fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    assert!(
        x >= xs[0] - 1e-12 && x <= xs[xs.len() - 1] + 1e-12,
        "{x} outside the table"
    );
    let k = xs.partition_point(|&a| a < x).clamp(1, xs.len() - 1);
    let (x0, x1) = (xs[k - 1], xs[k]);
    let s = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
    ys[k - 1] + s * (ys[k] - ys[k - 1])
}

/// The centreline profiles of the final state: (y, u(0.5, y)) and (x, v(x, 0.5)), wall values
/// included.
struct Profiles {
    y: Vec<f64>,
    u: Vec<f64>,
    x: Vec<f64>,
    v: Vec<f64>,
}

fn centrelines(scene: &Scene, dir: &Path, lid: f64) -> Profiles {
    let grid = scene.grid().unwrap();
    let state = State::read_checkpoint(&grid, &dir.join("checkpoint.bin")).unwrap();
    assert!(
        state.all_finite(),
        "the final state holds a non-finite value"
    );
    let (nx, ny) = (grid.nx(), grid.ny());
    let xn: Vec<f64> = (0..=nx).map(|i| grid.x.node(i)).collect();
    let yn: Vec<f64> = (0..=ny).map(|j| grid.y.node(j)).collect();
    // the two face columns (rows) around the centreline and the weight of the second
    let bracket = |nodes: &[f64], c: f64| -> (usize, usize, f64) {
        let k = nodes.partition_point(|&a| a < c - 1e-12);
        if (nodes[k] - c).abs() <= 1e-12 * (1.0 + c.abs()) {
            (k, k, 0.0)
        } else {
            (k - 1, k, (c - nodes[k - 1]) / (nodes[k] - nodes[k - 1]))
        }
    };
    let (i0, i1, wx) = bracket(&xn, 0.5);
    let (j0, j1, wy) = bracket(&yn, 0.5);
    let mut p = Profiles {
        y: vec![yn[0]],
        u: vec![0.0],
        x: vec![xn[0]],
        v: vec![0.0],
    };
    for j in 0..ny {
        p.y.push(grid.y.c(j));
        p.u.push((1.0 - wx) * state.u.x.at(i0, j) + wx * state.u.x.at(i1, j));
    }
    p.y.push(yn[ny]);
    p.u.push(lid);
    for i in 0..nx {
        p.x.push(grid.x.c(i));
        p.v.push((1.0 - wy) * state.u.y.at(i, j0) + wy * state.u.y.at(i, j1));
    }
    p.x.push(xn[nx]);
    p.v.push(0.0);
    p
}

struct Outcome {
    n: usize,
    re: u32,
    label: String,
    du: f64,
    dv: f64,
    /// where the largest deviations are (y of du, x of dv)
    at_du: f64,
    at_dv: f64,
    summary: Summary,
    /// CPU seconds of the run itself (see [`process_cpu_s`])
    run_cpu_s: f64,
    test_wall_s: f64,
}

fn header() -> String {
    format!(
        "{:>5} {:>5} {:<22} {:>10} {:>8} {:>10} {:>8} {:>7} {:>9} {:>8} {:>8}  {}",
        "n",
        "Re",
        "numerics",
        "max|du|",
        "at y",
        "max|dv|",
        "at x",
        "steps",
        "t_steady",
        "wall s",
        "cpu s",
        "stop"
    )
}

fn row(o: &Outcome) -> String {
    let s = &o.summary;
    format!(
        "{:>5} {:>5} {:<22} {:>10.3e} {:>8.4} {:>10.3e} {:>8.4} {:>7} {:>9.3} {:>8.1} {:>8.1}  {}",
        format!("{}^2", o.n),
        o.re,
        o.label,
        o.du,
        o.at_du,
        o.dv,
        o.at_dv,
        s.steps,
        s.t_end,
        s.wall_time_s,
        o.run_cpu_s,
        s.stop_reason
    )
}

/// Run `re{re}.toml` at `refine` with extra overrides and compare with Ghia.
fn run_case(re: u32, refine: u32, extra: &[&str], label: &str) -> Outcome {
    let _guard = RUN_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    let path = case_dir().join(format!("re{re}.toml"));
    let mut overrides = vec![format!("mesh.refine={refine}")];
    overrides.extend(extra.iter().map(|s| s.to_string()));
    let scene = Scene::load(&path, &overrides).unwrap_or_else(|e| panic!("{e}"));
    let spec = &scene.spec;
    assert!(
        spec.grains.is_none(),
        "the cavity is a Newtonian fluid only"
    );
    let eta = spec.fluid.eta;
    assert!(
        (spec.fluid.rho / eta - re as f64).abs() < 1e-9 * re as f64,
        "rho / eta = {} is not Re = {re}",
        spec.fluid.rho / eta
    );
    let lid = match scene.boundaries().unwrap().top {
        jackson2d::boundary::Wall::NoSlip { velocity } => velocity,
        w => panic!("the top must be a moving no-slip lid, not {w:?}"),
    };
    assert_eq!(lid, 1.0, "Ghia's lid velocity is 1");
    assert!(
        spec.time.steady_tol.is_some(),
        "the case must run to steady state"
    );

    let tmp = tempfile::tempdir().unwrap();
    let cpu0 = process_cpu_s();
    let summary = run(
        &scene,
        &RunOptions {
            out_dir: tmp.path().to_path_buf(),
            restart: false,
            overwrite: false,
            progress: Progress::Quiet,
        },
    )
    .unwrap_or_else(|e| panic!("re{re} refine {refine}: the run failed: {e}"));
    let run_cpu_s = process_cpu_s() - cpu0;
    // the summary as written to disk is the one checked (NaN reads back as NaN)
    let on_disk = jackson2d::simulation::read_summary(tmp.path()).unwrap();
    assert_eq!(on_disk.steps, summary.steps);

    let prof = centrelines(&scene, tmp.path(), lid);
    let ghia = read_ghia();
    let pick = |r: &(f64, f64, f64)| (r.0, if re == 100 { r.1 } else { r.2 });
    assert!(
        re == 100 || re == 1000,
        "Ghia's tables here are for Re 100 and 1000"
    );
    let (mut du, mut at_du, mut dv, mut at_dv) = (0.0f64, f64::NAN, 0.0f64, f64::NAN);
    for r in &ghia.u {
        let (y, ug) = pick(r);
        let d = (interp(&prof.y, &prof.u, y) - ug).abs();
        if d > du {
            (du, at_du) = (d, y);
        }
    }
    for r in &ghia.v {
        let (x, vg) = pick(r);
        let d = (interp(&prof.x, &prof.v, x) - vg).abs();
        if d > dv {
            (dv, at_dv) = (d, x);
        }
    }
    if let Ok(dir) = std::env::var("CAVITY_PROFILE_DIR") {
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        let n = scene.grid().unwrap().nx();
        let mut csv = format!(
            "# jackson2d lid-driven cavity, Re = {re}, {n} x {n} cells, {label}: centreline velocities \
             of the final state (t = {:.4}, {} steps); wall values included\nline,coord,value\n",
            summary.t_end, summary.steps
        );
        for (y, u) in prof.y.iter().zip(&prof.u) {
            csv.push_str(&format!("u,{y:.8},{u:.8}\n"));
        }
        for (x, v) in prof.x.iter().zip(&prof.v) {
            csv.push_str(&format!("v,{x:.8},{v:.8}\n"));
        }
        std::fs::write(dir.join(format!("profile_re{re}_{n}.csv")), csv).unwrap();
    }
    Outcome {
        n: summary.nx,
        re,
        label: label.to_string(),
        du,
        dv,
        at_du,
        at_dv,
        summary,
        run_cpu_s,
        test_wall_s: t0.elapsed().as_secs_f64(),
    }
}

/// The invariants of a run, as a list of failures.
fn invariants(scene_re: u32, o: &Outcome) -> Vec<String> {
    let s = &o.summary;
    let scene = Scene::load(&case_dir().join(format!("re{scene_re}.toml")), &[]).unwrap();
    let num = &scene.spec.numerics;
    let mut bad = Vec::new();
    if !s.completed {
        bad.push(format!("not completed: {}", s.stop_reason));
    }
    if !s.stop_reason.starts_with("steady") {
        bad.push(format!(
            "stopped by `{}`, not by the steady criterion: raise time.t_end",
            s.stop_reason
        ));
    }
    if !(s.max_momentum_residual <= num.momentum_solver.rel_tol) {
        bad.push(format!(
            "momentum residual {:.3e} above rel_tol {:.1e}",
            s.max_momentum_residual, num.momentum_solver.rel_tol
        ));
    }
    if !(s.max_pressure_residual <= num.pressure_solver.rel_tol) {
        bad.push(format!(
            "pressure residual {:.3e} above rel_tol {:.1e}",
            s.max_pressure_residual, num.pressure_solver.rel_tol
        ));
    }
    for (name, v) in [
        ("t_end", s.t_end),
        ("wall_time_s", s.wall_time_s),
        ("cpu_time_s", s.cpu_time_s),
        ("momentum_iters_per_solve", s.momentum_iters_per_solve),
        ("pressure_iters_per_solve", s.pressure_iters_per_solve),
        ("max_momentum_residual", s.max_momentum_residual),
        ("max_pressure_residual", s.max_pressure_residual),
    ] {
        if !v.is_finite() {
            bad.push(format!("summary.{name} is not finite ({v})"));
        }
    }
    if s.phi_max != 0.0 || s.phi_min != 0.0 {
        bad.push(format!(
            "phi in [{}, {}] in a fluid-only scene",
            s.phi_min, s.phi_max
        ));
    }
    if !(o.du.is_finite() && o.dv.is_finite()) {
        bad.push("a deviation is not finite".into());
    }
    bad
}

/// Run, print the table row and check the tolerance and the invariants.
fn check(re: u32, refine: u32, tol_u: f64, tol_v: f64) {
    let o = run_case(re, refine, &[], "scene");
    let mut bad = invariants(re, &o);
    if !(o.du < tol_u && o.dv < tol_v) {
        bad.push(format!(
            "max deviation from Ghia: |du| = {:.3e}, |dv| = {:.3e}, tolerances {tol_u:.1e}, {tol_v:.1e}",
            o.du, o.dv
        ));
    }
    let s = &o.summary;
    println!("{}\n{}", header(), row(&o));
    println!(
        "  solver: momentum {:.2} CG iterations/solve, {} factorisations ({:.1} s factor, {:.1} s solve); \
         pressure {:.2} iterations/solve, {} factorisations ({:.1} s, {:.1} s); residuals {:.1e}, {:.1e}; \
         {} rejected steps; {:.2} us/cell-step; summary.cpu_time_s {:.1} s; test wall {:.1} s",
        s.momentum_iters_per_solve,
        s.momentum_factorisations,
        s.momentum_factor_s,
        s.momentum_solve_s,
        s.pressure_iters_per_solve,
        s.pressure_factorisations,
        s.pressure_factor_s,
        s.pressure_solve_s,
        s.max_momentum_residual,
        s.max_pressure_residual,
        s.rejected_steps,
        o.run_cpu_s * 1e6 / (s.steps as f64 * s.cells as f64),
        s.cpu_time_s,
        o.test_wall_s
    );
    assert!(
        bad.is_empty(),
        "cavity Re {re} at {}^2:\n  {}\n{}\n{}",
        o.n,
        bad.join("\n  "),
        header(),
        row(&o)
    );
}

// Tolerances on u and v: the deviations measured with the scenes' numerics (bdf2, lax_wendroff;
// validation/cavity/README.md) with a margin of 1.5-2.5x, so that first-order upwind advection
// fails at Re 100 (at 32^2 it gives |du| = 2.3e-2, |dv| = 2.2e-2; at 64^2 1.1e-2 and 7.2e-3,
// which the u bound catches) as well as at Re 1000.

/// Re 100 at 32^2, about 2 s: the fast default check.
#[test]
fn cavity_re100_32() {
    check(100, 1, 5e-3, 1.3e-2);
}

/// Re 100 at 64^2: measured max |du| = 3.8e-3, |dv| = 8.6e-3.
#[test]
#[ignore = "slow: run with --ignored"]
fn cavity_re100_64() {
    check(100, 2, 6e-3, 1.3e-2);
}

/// Re 100 at 128^2: measured 4.9e-3, 9.1e-3 (no closer to Ghia than 64^2: README.md).
#[test]
#[ignore = "slow: run with --ignored"]
fn cavity_re100_128() {
    check(100, 4, 7.5e-3, 1.4e-2);
}

/// Re 1000 at 64^2: measured 1.8e-2, 2.0e-2.
#[test]
#[ignore = "slow: run with --ignored"]
fn cavity_re1000_64() {
    check(1000, 2, 0.03, 0.03);
}

/// Re 1000 at 128^2: 3.0e-3, 1.25e-2 at t = 150 (the checkpoint of a run whose steady criterion
/// stalled at 1.3e-6 > 1e-6: README.md, "Known problem").
#[test]
#[ignore = "slow (about 30 min): run with --ignored"]
fn cavity_re1000_128() {
    check(1000, 4, 6e-3, 0.02);
}

/// The choice of the numerics in the scene files: every limiter with BDF2 and Euler at 64^2
/// (24 runs, about 25 minutes). Prints a table, checks nothing but that the runs reach steady
/// state. Runs only with CAVITY_SWEEP=1, so that `--ignored` alone runs the validation tests:
/// `CAVITY_SWEEP=1 cargo test --release --test validation_cavity -- --ignored --nocapture numerics_sweep`
#[test]
#[ignore = "slow: CAVITY_SWEEP=1 ... -- --ignored numerics_sweep"]
fn numerics_sweep() {
    if std::env::var("CAVITY_SWEEP").map_or(true, |v| v != "1") {
        println!("numerics_sweep: skipped (set CAVITY_SWEEP=1 to run it)");
        return;
    }
    let mut rows = Vec::new();
    for re in [100, 1000] {
        for scheme in ["bdf2", "euler"] {
            for limiter in [
                "van_leer",
                "mc",
                "lax_wendroff",
                "minmod",
                "superbee",
                "upwind",
            ] {
                let o = run_case(
                    re,
                    2,
                    &[
                        &format!("numerics.limiter=\"{limiter}\""),
                        &format!("numerics.time_scheme=\"{scheme}\""),
                    ],
                    &format!("{scheme} {limiter}"),
                );
                println!("{}", row(&o));
                rows.push(o);
            }
        }
    }
    println!("\n{}", header());
    for o in &rows {
        println!("{}", row(o));
    }
    for o in &rows {
        assert!(
            o.summary.completed && o.summary.stop_reason.starts_with("steady"),
            "{}",
            row(o)
        );
    }
}
