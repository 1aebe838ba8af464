//! Shared helpers of the integration tests: run a scene file into a temporary directory, read
//! the final state back from its checkpoint, and check the invariants every run must keep.
#![allow(dead_code)]

use jackson2d::grid::Grid;
use jackson2d::scene::Scene;
use jackson2d::simulation::{Progress, RunOptions, Summary, run};
use jackson2d::state::State;
use std::path::{Path, PathBuf};

pub struct Run {
    pub scene: Scene,
    pub grid: Grid,
    pub state: State,
    pub summary: Summary,
    pub dir: tempfile::TempDir,
}

/// The repository root (tests run with the package directory as working directory).
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Load `scene` (a path relative to the repository) with overrides and run it into a temporary
/// directory.
pub fn load_and_run(scene: &str, ov: Vec<String>) -> (Scene, Summary, tempfile::TempDir) {
    // one worker thread, as `jackson2d run` by default: the fastest on this project's grids
    // (validation/benchmarks/README.md), and the tests run side by side anyway
    jackson2d::set_threads(1);
    let scene = Scene::load(&repo(scene), &ov).unwrap_or_else(|e| panic!("{e}"));
    let dir = tempfile::tempdir().unwrap();
    let summary = run(
        &scene,
        &RunOptions {
            out_dir: dir.path().to_path_buf(),
            restart: false,
            overwrite: false,
            progress: Progress::Quiet,
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()));
    (scene, summary, dir)
}

/// Run `scene` (a path relative to the repository) with overrides, without VTK output.
pub fn run_scene(scene: &str, overrides: &[&str]) -> Run {
    let mut ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    if !ov.iter().any(|o| o.starts_with("output.vtk=")) {
        ov.push("output.vtk=false".into());
    }
    let (scene, summary, dir) = load_and_run(scene, ov);
    let grid = scene.grid().unwrap();
    let state = State::read_checkpoint(&grid, &dir.path().join("checkpoint.bin")).unwrap();
    let r = Run {
        scene,
        grid,
        state,
        summary,
        dir,
    };
    assert_invariants(&r);
    r
}

/// Run a two-phase scene and check its invariants: grain mass, phi bounds and solves from its
/// summary (which the run loop accumulates over every step), no NaN in the final state (read
/// from its checkpoint).
pub fn run_two_phase_scene(scene: &str, overrides: &[&str]) -> Summary {
    run_two_phase_scene_in(scene, overrides).1
}

/// [`run_two_phase_scene`], keeping the scene and the run directory (diagnostics.csv,
/// probes.csv) for the caller's own checks.
pub fn run_two_phase_scene_in(
    scene: &str,
    overrides: &[&str],
) -> (Scene, Summary, tempfile::TempDir) {
    let (scene, _, _, s, dir) = run_two_phase_state(scene, overrides);
    (scene, s, dir)
}

/// [`run_two_phase_scene_in`] with the final state read back from the run's checkpoint: (the
/// scene, its model, the state, the summary, the run directory).
pub fn run_two_phase_state(
    scene: &str,
    overrides: &[&str],
) -> (
    Scene,
    jackson2d::twophase::TwoPhaseModel,
    jackson2d::twophase::stepper::TwoPhaseState,
    Summary,
    tempfile::TempDir,
) {
    let mut ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ov.push("output.vtk=false".into());
    let (scene, s, dir) = load_and_run(scene, ov);
    let name = scene.file.display();
    assert!(s.completed, "{name}: {}", s.stop_reason);
    assert!(
        s.max_mass_error < 1e-12,
        "{name}: grain mass error {:.3e}",
        s.max_mass_error
    );
    let phi_max = scene.spec.grains.as_ref().map_or(1.0, |g| g.phi_max);
    assert!(
        s.phi_min >= -1e-12 && s.phi_max <= phi_max + 1e-12,
        "{name}: phi in [{}, {}]",
        s.phi_min,
        s.phi_max
    );
    assert_solves(&scene, &s);
    // (the summary's extrema are folded by `f64::max`, which drops a NaN: the state is read)
    let model = scene.two_phase_model().unwrap().unwrap();
    let (state, _) = jackson2d::twophase::stepper::TwoPhaseState::read_checkpoint(
        &model.grid,
        &dir.path().join("checkpoint.bin"),
    )
    .unwrap();
    assert!(state.all_finite(), "{name}: non-finite values");
    (scene, model, state, s, dir)
}

/// Every solve below its tolerance, or accepted at the round-off floor
/// ([`jackson2d::linsolve::BACKWARD_ERROR_FLOOR`]: a componentwise backward error of at most
/// 64 eps), whose solves are printed with their largest relative residual (reported apart from
/// the others': the Pailha dense layer's reach 5e-10 against 1e-10, the Coulomb layer's 7e-7
/// against 1e-9, a rigid plug at `eta_max = 1e9` whose `|A| |x|` is 10^10 times `|b|`
/// (validation/wall_friction/README.md finding 5); a bound of 100 times the tolerance failed there).
pub fn assert_solves(scene: &Scene, s: &Summary) {
    let name = scene.file.display();
    let n = &scene.spec.numerics;
    let (tol_m, tol_p) = (n.momentum_solver.rel_tol, n.pressure_solver.rel_tol);
    assert!(
        s.max_momentum_residual <= tol_m,
        "{name}: momentum residual {:.3e}",
        s.max_momentum_residual
    );
    assert!(
        s.max_pressure_residual <= tol_p,
        "{name}: pressure residual {:.3e}",
        s.max_pressure_residual
    );
    let r = &s.roundoff;
    assert!(
        r.max_backward_error <= jackson2d::linsolve::BACKWARD_ERROR_FLOOR,
        "{name}: backward error {:.3e} of a solve at the round-off floor",
        r.max_backward_error
    );
    if r.solves > 0 {
        eprintln!(
            "{name}: {} solves at the round-off floor, relative residual up to {:.3e}, backward \
             error up to {:.2e}",
            r.solves, r.max_residual, r.max_backward_error
        );
    }
}

/// Grain mass to round-off, 0 <= phi <= phi_max, no NaN, every solve below its tolerance.
pub fn assert_invariants(r: &Run) {
    let s = &r.summary;
    let name = r.scene.file.display();
    assert!(
        s.completed,
        "{name}: run did not complete: {}",
        s.stop_reason
    );
    assert!(r.state.all_finite(), "{name}: non-finite values");
    assert!(
        s.max_mass_error < 1e-12,
        "{name}: grain mass error {:.3e}",
        s.max_mass_error
    );
    let phi_max = r.scene.spec.grains.as_ref().map_or(1.0, |g| g.phi_max);
    assert!(
        s.phi_min >= -1e-12 && s.phi_max <= phi_max + 1e-12,
        "{name}: phi in [{}, {}]",
        s.phi_min,
        s.phi_max
    );
    assert_solves(&r.scene, s);
}

/// The largest rise of a series over any stretch of it, `max_t (e(t) - min_{t' <= t} e(t'))`
/// (an energy budget that may fall, by dissipation the budget does not hold, but not rise: a
/// rise measured from the first value alone hides a later source behind an early fall).
pub fn largest_rise(e: &[f64]) -> f64 {
    e.iter()
        .fold((0.0f64, f64::INFINITY), |(r, lo), &x| {
            let lo = lo.min(x);
            (r.max(x - lo), lo)
        })
        .0
}

/// Observed orders between successive errors of a refinement by 2.
pub fn orders(e: &[f64]) -> Vec<f64> {
    e.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// A printable convergence table.
pub fn table(title: &str, n: &[usize], e: &[f64]) -> String {
    let p = orders(e);
    let mut s = format!("{title}\n  cells   error        order\n");
    for k in 0..n.len() {
        let o = if k > 0 {
            format!("{:.2}", p[k - 1])
        } else {
            "-".into()
        };
        s.push_str(&format!("  {:5}   {:.4e}   {o}\n", n[k], e[k]));
    }
    s
}

/// A small valid dry-collapse scene (the physics of validation/dry_collapse/collapse_base.toml,
/// column 1 x 0.5 in a 2.5 x 0.75 box) that reads its mesh from `mesh.toml` beside it: the
/// starting point of the tests that write their own scene files (bad input, restart).
pub fn small_collapse_scene(name: &str, t_end: f64, every: f64) -> String {
    format!(
        r#"[scene]
name = "{name}"

[mesh]
file = "mesh.toml"

[gravity]
g = 1.0

[fluid]
rho = 1e-3
eta = 1e-4

[grains]
rho_s = 1.0
d = 0.04623
phi_max = 1.0

[grains.rheology]
law = "mu_i"
mu_s = 0.32
mu_2 = 0.60
i_0 = 0.4

[grains.regularisation]
gammadot_reg = 0.0
eta_max = 10.0
eta_min = 0.00994

[boundary]
left = "free_slip"
right = "no_slip"
bottom = "no_slip"
top = "outlet"

[[initial.phi]]
x = [0.0, 1.0]
y = [0.0, 0.5]
value = 1.0

[time]
t_end = {t_end:?}

[output]
every = {every:?}

[collapse]
l_i = 1.0
h_i = 0.5
"#
    )
}

/// The mesh file of [`small_collapse_scene`]: `nx` x `ny` cells on [0, 2.5] x [0, 0.75].
pub fn small_collapse_mesh(nx: usize, ny: usize) -> String {
    format!("[x]\nrange = [0.0, 2.5]\ncells = {nx}\n[y]\nrange = [0.0, 0.75]\ncells = {ny}\n")
}

/// A CSV series of a run (diagnostics.csv, probes.csv): named columns over time.
pub struct Series {
    pub t: Vec<f64>,
    pub cols: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    pub fn read(path: &std::path::Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let cols: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|s| s.to_string())
            .collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        let t = rows.iter().map(|r| r[0]).collect();
        Self { t, cols, rows }
    }
    pub fn col(&self, name: &str) -> Vec<f64> {
        let k = self.cols.iter().position(|c| c == name).unwrap();
        self.rows.iter().map(|r| r[k]).collect()
    }
    /// mean of a column over t in [a, b]
    pub fn mean(&self, name: &str, a: f64, b: f64) -> f64 {
        let v = self.col(name);
        let sel: Vec<f64> = self
            .t
            .iter()
            .zip(&v)
            .filter(|(t, _)| **t >= a && **t <= b)
            .map(|(_, x)| *x)
            .collect();
        sel.iter().sum::<f64>() / sel.len() as f64
    }
    pub fn last(&self, name: &str) -> f64 {
        *self.col(name).last().unwrap()
    }
    pub fn max(&self, name: &str) -> f64 {
        self.col(name).into_iter().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The lines of a CSV file of a run (diagnostics.csv, probes.csv) without its `wall_s` column,
/// the one column that differs between two runs of the same scene.
pub fn csv_without_wall(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.ends_with('\n'),
        "{} ends in a torn row",
        path.display()
    );
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_s");
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| Some(*i) != wall)
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        }))
        .collect()
}

/// Wait until the run of `child` into `out` has listed `n` snapshots in series.pvd, then kill it
/// with SIGKILL; panics if the run ends first or takes longer than `timeout_s`.
pub fn kill_after_snapshots(child: &mut std::process::Child, out: &Path, n: usize, timeout_s: u64) {
    let t0 = std::time::Instant::now();
    loop {
        let k = std::fs::read_to_string(out.join("series.pvd"))
            .map(|t| t.matches("<DataSet").count())
            .unwrap_or(0);
        if k >= n {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before it could be killed");
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(timeout_s),
            "fewer than {n} snapshots after {timeout_s} s"
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
}
