//! Benchmarks of the dry column collapse a = 0.5 (validation/dry_collapse/collapse_a0.5.toml) on
//! uniform grids of the same domain [0, 2.5] x [0, 0.75].
//!
//! Two parts, both run by `cargo bench --bench step` (README: validation/benchmarks/README.md):
//!
//! * criterion group `step`: one time step (`Stepper::advance`) of the flowing pile at 256 x 128
//!   and 512 x 256 cells, with the scene's numerics (the defaults: `precond = "auto"`, the
//!   factor reused over steps with the amortised refresh, `ordering = "auto"`). Every timed step starts from a clone
//!   of the same state (the first step at or past t = 0.25 of a run from rest with the run loop's
//!   dt rule) with the same dt (`propose_dt`), and with the solvers in a fixed condition so that
//!   every sample does the same work:
//!   - `reuse`: a fresh stepper that has just taken the previous step, so the step is
//!     preconditioned by the Cholesky factors of the previous step's operators;
//!   - `refactor`: the same, but the factors are invalidated first, so the step factorises both
//!     operators (numeric factorisation; the ordering and symbolic analysis are kept).
//!   Only `advance` is timed; the CPU time (getrusage, all threads) and the StepReport of the
//!   timed steps are printed after each benchmark.
//! * preconditioner tables (not a criterion group: a slow Jacobi solve takes seconds, which
//!   criterion's samples would multiply): for the momentum and the pressure system of the same
//!   kind of step at 128 x 64 and 256 x 128, one step solved with each preconditioner (Jacobi,
//!   IC(0), Cholesky reused from the previous step, Direct) and, for the factorisations, with
//!   AMD and with nested dissection (ND); at 512 x 256 the factorisations only. The system under
//!   test gets the preconditioner, the other one keeps the default. Each case is repeated
//!   `BENCH_REPS` times on fresh steppers and the minimum times are reported, with the CG
//!   iterations, the true relative residual, setup (factorisation) and CG seconds (SolveInfo, wall
//!   clock; also scaled by the step's CPU/wall ratio, an estimate of their CPU time when the
//!   machine is shared), the step's wall and CPU seconds and the fill nnz(L) of the factor.
//!
//! Arguments (after `--`): a criterion filter as usual (`step`, `step/reuse/512x256`, ...; any
//! filter skips the tables); `precond` runs only the tables. Environment: `BENCH_THREADS`
//! (default 1: faer and rayon sequential, so that CPU time = wall time on an idle core),
//! `BENCH_T` (warm-up end time, default 0.25) or `BENCH_WARM` (a number of warm-up steps
//! instead), `BENCH_MAX_ITERS` (CG budget of Jacobi and IC(0), default 20000), `BENCH_REPS`
//! (default 3). Results are also written as JSON to validation/benchmarks/step.json (by a run
//! without a filter) and validation/benchmarks/precond.json (the tables).

use criterion::{BenchmarkId, Criterion, SamplingMode};
use jackson2d::linsolve::{Precond, SolverParams, SolverStats};
use jackson2d::model::Numerics;
use jackson2d::scene::Scene;
use jackson2d::state::State;
use jackson2d::timestepper::{StepReport, Stepper};
use serde_json::json;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn env_usize(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// User + system CPU seconds of the process (all threads).
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut ru);
        ru
    };
    let tv = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// The commit and the modified source files (other work may be in progress in the tree).
fn source_state() -> serde_json::Value {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root())
            .output()
            .ok()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    };
    json!({
        "commit": git(&["rev-parse", "HEAD"]),
        "modified": git(&["status", "--short", "--", "src", "Cargo.toml", "validation/dry_collapse"]),
    })
}

fn set_threads() -> usize {
    jackson2d::set_threads(env_usize("BENCH_THREADS", 1).max(1))
}

/// The collapse scene on a uniform nx x ny grid of its domain: the scene file as it is, with the
/// mesh replaced by a temporary mesh file (an absolute `mesh.file`) and `mesh.refine = 1`.
fn scene(nx: usize, ny: usize, tmp: &Path) -> Scene {
    let mesh = tmp.join(format!("mesh_{nx}x{ny}.toml"));
    std::fs::write(
        &mesh,
        format!("[x]\nrange = [0.0, 2.5]\ncells = {nx}\n[y]\nrange = [0.0, 0.75]\ncells = {ny}\n"),
    )
    .unwrap();
    let s = Scene::load(
        &root().join("validation/dry_collapse/collapse_a0.5.toml"),
        &[
            format!("mesh.file={:?}", mesh.display().to_string()),
            "mesh.refine=1".into(),
        ],
    )
    .expect("scene");
    let g = s.grid().unwrap();
    assert_eq!((g.nx(), g.ny()), (nx, ny));
    s
}

/// The flowing state: the end of the warm-up from rest with the run loop's dt rule (dt_init,
/// growth, CFL, dt_max; no output times), the state one step before, and the dt of the next step
/// (propose_dt).
struct Case {
    nx: usize,
    ny: usize,
    scene: Scene,
    before: State,
    state: State,
    dt: f64,
    /// reports of the warm-up steps (the natural sequence of factorisations and reuses)
    warm: Vec<StepReport>,
    warm_seconds: f64,
    warm_cpu: f64,
    /// momentum and pressure unknowns
    n_mom: usize,
    n_p: usize,
    eta_range: (f64, f64),
}

/// How far the warm-up goes: `Steps(n)` steps from rest, or `Time(t)` the first step at or past t.
#[derive(Clone, Copy)]
enum Warm {
    Steps(usize),
    Time(f64),
}

fn case(nx: usize, ny: usize, warm: Warm, tmp: &Path) -> Case {
    let scene = scene(nx, ny, tmp);
    let model = scene.model().unwrap();
    let grid = model.grid.clone();
    let mut st = Stepper::new(model, scene.spec.numerics);
    let phi = scene.initial_phi(&grid);
    let p = st.model.hydrostatic_pressure(&phi);
    let mut state = State::new(&grid, phi, p);
    let time = &scene.spec.time;
    let dt_init = time
        .dt_init
        .unwrap_or(0.05 * scene.spec.numerics.cfl * grid.min_spacing() / st.model.velocity_scale());
    let t0 = Instant::now();
    let c0 = cpu_seconds();
    let mut before = state.clone();
    let mut reports = Vec::new();
    while match warm {
        Warm::Steps(n) => reports.len() < n,
        Warm::Time(t) => state.t < t,
    } {
        before = state.clone();
        let dt = st.propose_dt(&state, time.dt_max, dt_init);
        reports.push(st.advance(&mut state, dt).expect("warm-up step"));
    }
    let warm_seconds = t0.elapsed().as_secs_f64();
    let warm_cpu = cpu_seconds() - c0;
    let dt = st.propose_dt(&state, time.dt_max, dt_init);
    st.evaluate_fields(&state);
    let eta = &st.rheo.eta;
    Case {
        nx,
        ny,
        n_mom: st.dofs.n(),
        n_p: grid.ncells(),
        eta_range: (eta.min(), eta.max()),
        scene,
        before,
        state,
        dt,
        warm: reports,
        warm_seconds,
        warm_cpu,
    }
}

impl Case {
    fn label(&self) -> String {
        format!("{}x{}", self.nx, self.ny)
    }
    fn describe(&self) {
        let n = self.warm.len();
        let tail = &self.warm[n.saturating_sub(10)..];
        let fm = tail.iter().filter(|r| r.momentum.factorised).count();
        let fp = tail.iter().filter(|r| r.pressure.factorised).count();
        println!(
            "# {}: {} momentum / {} pressure unknowns; state after {} steps from rest ({:.1} s wall, \
             {:.1} s CPU): t = {:.4}, max|u| = {:.4}, next dt = {:.3e}, eta in [{:.2e}, {:.2e}] \
             (contrast {:.1e}); factorisations in the last {} warm-up steps: momentum {fm}, pressure {fp}",
            self.label(),
            self.n_mom,
            self.n_p,
            n,
            self.warm_seconds,
            self.warm_cpu,
            self.state.t,
            self.state.u.max_abs(),
            self.dt,
            self.eta_range.0,
            self.eta_range.1,
            self.eta_range.1 / self.eta_range.0,
            tail.len(),
        );
        // the run loop's own sequence of factorisations and reuses (amortised refresh), over the
        // warm-up steps after the first ten (the flow starting)
        let seq = &self.warm[n.min(10)..];
        for (name, info) in [
            (
                "momentum",
                seq.iter().map(|r| r.momentum).collect::<Vec<_>>(),
            ),
            (
                "pressure",
                seq.iter().map(|r| r.pressure).collect::<Vec<_>>(),
            ),
        ] {
            let fact: Vec<_> = info.iter().filter(|i| i.factorised).collect();
            let reuse: Vec<_> = info.iter().filter(|i| !i.factorised).collect();
            let sum = |v: &[&jackson2d::linsolve::SolveInfo],
                       f: fn(&jackson2d::linsolve::SolveInfo) -> f64| {
                v.iter().map(|i| f(i)).sum::<f64>()
            };
            println!(
                "#   {name}, warm-up steps 11-{n}: {} factorised (mean {:.1} CG it, {:.3} s factor + {:.3} s CG wall), \
                 {} reused (CG it {:?}, {:.3} s CG wall)",
                fact.len(),
                fact.iter().map(|i| i.iterations as f64).sum::<f64>() / fact.len().max(1) as f64,
                sum(&fact, |i| i.factor_seconds),
                sum(&fact, |i| i.solve_seconds),
                reuse.len(),
                reuse.iter().map(|i| i.iterations).collect::<Vec<_>>(),
                sum(&reuse, |i| i.solve_seconds),
            );
        }
    }
    /// A fresh stepper that has just taken the step before the measured one (factors of the
    /// previous step's operators).
    fn primed_stepper(&self, num: Numerics) -> Stepper {
        let mut st = Stepper::new(self.scene.model().unwrap(), num);
        let mut s = self.before.clone();
        st.advance(&mut s, self.state.dt).expect("priming step");
        assert_eq!(s.step, self.state.step);
        st
    }
}

/// The flowing states, built once per grid and shared by both parts.
struct Cases {
    tmp: tempfile::TempDir,
    warm: Warm,
    map: RefCell<HashMap<(usize, usize), Rc<Case>>>,
}

impl Cases {
    fn get(&self, nx: usize, ny: usize) -> Rc<Case> {
        if let Some(c) = self.map.borrow().get(&(nx, ny)) {
            return c.clone();
        }
        let c = Rc::new(case(nx, ny, self.warm, self.tmp.path()));
        c.describe();
        self.map.borrow_mut().insert((nx, ny), c.clone());
        c
    }
}

// ---------------------------------------------------------------- criterion group `step`

#[derive(Clone, Copy)]
struct Timed {
    wall: f64,
    cpu: f64,
    rep: StepReport,
    mom_nnz: usize,
    p_nnz: usize,
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn minimum(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn summarise(name: &str, runs: &[Timed]) -> serde_json::Value {
    let w: Vec<f64> = runs.iter().map(|r| r.wall).collect();
    let c: Vec<f64> = runs.iter().map(|r| r.cpu).collect();
    let mf: Vec<f64> = runs.iter().map(|r| r.rep.momentum.factor_seconds).collect();
    let ms: Vec<f64> = runs.iter().map(|r| r.rep.momentum.solve_seconds).collect();
    let pf: Vec<f64> = runs.iter().map(|r| r.rep.pressure.factor_seconds).collect();
    let ps: Vec<f64> = runs.iter().map(|r| r.rep.pressure.solve_seconds).collect();
    let r = runs.last().unwrap();
    let same = runs.iter().all(|x| {
        x.rep.momentum_iters == r.rep.momentum_iters
            && x.rep.pressure_iters == r.rep.pressure_iters
            && x.rep.momentum.factorised == r.rep.momentum.factorised
            && x.rep.pressure.factorised == r.rep.pressure.factorised
    });
    println!(
        "{name}: {} timed steps; wall median {:.3} s (min {:.3}), CPU median {:.3} s (min {:.3}); \
         momentum {} CG it, factorised {}, median {:.3} s factor + {:.3} s CG, res {:.1e}; \
         pressure {} CG it, factorised {}, median {:.3} s + {:.3} s, res {:.1e}; \
         nnz(L) momentum {} pressure {}; same iterations in every sample: {same}; load {}",
        runs.len(),
        median(&w),
        minimum(&w),
        median(&c),
        minimum(&c),
        r.rep.momentum_iters,
        r.rep.momentum.factorised,
        median(&mf),
        median(&ms),
        r.rep.momentum_residual,
        r.rep.pressure_iters,
        r.rep.pressure.factorised,
        median(&pf),
        median(&ps),
        r.rep.pressure_residual,
        r.mom_nnz,
        r.p_nnz,
        loadavg(),
    );
    json!({
        "id": name, "samples": runs.len(),
        "wall_median_s": median(&w), "wall_min_s": minimum(&w),
        "cpu_median_s": median(&c), "cpu_min_s": minimum(&c),
        "momentum_factor_median_s": median(&mf), "momentum_solve_median_s": median(&ms),
        "pressure_factor_median_s": median(&pf), "pressure_solve_median_s": median(&ps),
        "momentum": r.rep.momentum, "pressure": r.rep.pressure,
        "momentum_iters": r.rep.momentum_iters, "pressure_iters": r.rep.pressure_iters,
        "factor_nnz_momentum": r.mom_nnz, "factor_nnz_pressure": r.p_nnz,
        "identical_iterations": same, "loadavg": loadavg(),
    })
}

fn bench_step(c: &mut Criterion, cases: &Cases, out: &mut Vec<serde_json::Value>) {
    let mut group = c.benchmark_group("step");
    group
        .sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(3));
    for (nx, ny) in [(256, 128), (512, 256)] {
        let label = format!("{nx}x{ny}");
        for mode in ["reuse", "refactor"] {
            let runs: RefCell<Vec<Timed>> = RefCell::new(Vec::new());
            group.bench_function(BenchmarkId::new(mode, &label), |b| {
                // built on first use: only when a benchmark of this size is selected
                let cs = cases.get(nx, ny);
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        let mut st = cs.primed_stepper(cs.scene.spec.numerics);
                        if mode == "refactor" {
                            st.mom_solver.invalidate();
                            st.p_solver.invalidate();
                        }
                        let mut s = cs.state.clone();
                        let c0 = cpu_seconds();
                        let t0 = Instant::now();
                        let rep = st.advance(&mut s, cs.dt).expect("timed step");
                        let wall = t0.elapsed();
                        let cpu = cpu_seconds() - c0;
                        std::hint::black_box(&s);
                        total += wall;
                        runs.borrow_mut().push(Timed {
                            wall: wall.as_secs_f64(),
                            cpu,
                            rep,
                            mom_nnz: st.mom_solver.factor_nnz(),
                            p_nnz: st.p_solver.factor_nnz(),
                        });
                    }
                    total
                })
            });
            let runs = runs.into_inner();
            if !runs.is_empty() {
                out.push(summarise(&format!("step/{mode}/{label}"), &runs));
            }
        }
    }
    group.finish();
}

// ---------------------------------------------------------------- preconditioner table

#[derive(Clone, Copy, PartialEq)]
enum System {
    Momentum,
    Pressure,
}

impl System {
    fn name(self) -> &'static str {
        match self {
            System::Momentum => "momentum",
            System::Pressure => "pressure",
        }
    }
}

fn delta(a: &SolverStats, b: &SolverStats) -> SolverStats {
    SolverStats {
        solves: b.solves - a.solves,
        iterations: b.iterations - a.iterations,
        factorisations: b.factorisations - a.factorisations,
        factor_seconds: b.factor_seconds - a.factor_seconds,
        solve_seconds: b.solve_seconds - a.solve_seconds,
        max_rel_residual: b.max_rel_residual,
        roundoff: b.roundoff,
        multigrid_solves: b.multigrid_solves - a.multigrid_solves,
        precond_switches: b.precond_switches - a.precond_switches,
        eliminated_factorisations: b.eliminated_factorisations - a.eliminated_factorisations,
        core_factorisations: b.core_factorisations - a.core_factorisations,
        core_rebuilds: b.core_rebuilds - a.core_rebuilds,
        core_kept: b.core_kept - a.core_kept,
        core_unknowns: b.core_unknowns - a.core_unknowns,
        factor_mb_max: b.factor_mb_max,
        analyses: b.analyses - a.analyses,
        nested_analyses: b.nested_analyses - a.nested_analyses,
    }
}

/// One measured step with `pc` (and the ordering `nd` for the factorisations) on system `sys`.
struct Measured {
    converged: bool,
    iterations: u64,
    factorisations: u64,
    residual: f64,
    setup: f64,
    solve: f64,
    wall: f64,
    cpu: f64,
    nnz: usize,
    /// the factorisation of the priming step: ordering, symbolic analysis and numeric factor
    first_factor: f64,
    error: String,
}

/// One measured step in which the systems `targets` are solved with `pc` (and the ordering `nd`
/// for the factorisations); the other system keeps the scene's solver. One result per target.
fn measure(
    cs: &Case,
    targets: &[System],
    pc: Precond,
    nd: bool,
    max_iters: usize,
) -> Vec<Measured> {
    let mut num = cs.scene.spec.numerics;
    let ordering = if nd {
        jackson2d::linsolve::FillOrdering::NestedDissection
    } else {
        jackson2d::linsolve::FillOrdering::Amd
    };
    num.momentum_solver.ordering = ordering;
    num.pressure_solver.ordering = ordering;
    let mut st = cs.primed_stepper(num);
    let primes: Vec<SolverStats> = targets
        .iter()
        .map(|sys| match sys {
            System::Momentum => st.mom_solver.stats,
            System::Pressure => st.p_solver.stats,
        })
        .collect();
    for sys in targets {
        let solver = match sys {
            System::Momentum => &mut st.mom_solver,
            System::Pressure => &mut st.p_solver,
        };
        // the factorisations keep the default parameters (a reuse that needs more than
        // refactor_iters or fails within max_iters refactorises inside the solve); Jacobi and
        // IC(0) get a large iteration budget
        if matches!(pc, Precond::Jacobi | Precond::Ic0) {
            solver.params = SolverParams {
                precond: pc,
                max_iters,
                ..solver.params
            };
        } else {
            solver.params.precond = pc;
        }
        if pc != Precond::Cholesky {
            solver.invalidate();
        }
    }
    // a failed solve rejects the step: stop at the first rejection instead of retrying with
    // dt/2, dt/4, ...
    st.num.dt_min = 0.6 * cs.dt;
    let before = (st.mom_solver.stats, st.p_solver.stats);
    let mut s = cs.state.clone();
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    let res = st.advance(&mut s, cs.dt);
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    targets
        .iter()
        .zip(primes)
        .map(|(sys, prime)| {
            let (b, after, nnz) = match sys {
                System::Momentum => (before.0, st.mom_solver.stats, st.mom_solver.factor_nnz()),
                System::Pressure => (before.1, st.p_solver.stats, st.p_solver.factor_nnz()),
            };
            let d = delta(&b, &after);
            let (converged, residual, error) = match &res {
                Ok(r) => (
                    true,
                    match sys {
                        System::Momentum => r.momentum_residual,
                        System::Pressure => r.pressure_residual,
                    },
                    String::new(),
                ),
                // the step was rejected: this system failed if the error names it (its residual
                // is then the largest of the solver's history: the priming step converged)
                Err(e) => {
                    let e = e.to_string();
                    let failed = d.solves == 0 || e.contains(&format!("`{}`", sys.name()));
                    (!failed, d.max_rel_residual, e)
                }
            };
            Measured {
                converged,
                iterations: d.iterations,
                factorisations: d.factorisations,
                residual,
                setup: d.factor_seconds,
                solve: d.solve_seconds,
                wall,
                cpu,
                nnz,
                first_factor: prime.factor_seconds,
                error,
            }
        })
        .collect()
}

/// `together`: both systems get the preconditioner in the same step (one step per case instead
/// of two; used where the steps are slow), else one system at a time.
fn precond_table(
    cases: &Cases,
    sizes: &[(usize, usize)],
    configs: &[(Precond, Option<bool>)],
    together: bool,
    max_iters: usize,
    reps: usize,
) -> Vec<serde_json::Value> {
    let mut rows = Vec::new();
    println!(
        "\n| system | grid | unknowns | preconditioner | ordering | converged | CG it | true rel. residual | setup s | CG s | setup+CG s | setup+CG, CPU-scaled s | step wall s | step CPU s | nnz(L) | 1st factorisation s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &(nx, ny) in sizes {
        let cs = cases.get(nx, ny);
        let both = [System::Momentum, System::Pressure];
        let mut results: Vec<(System, Precond, Option<bool>, Vec<Measured>)> = Vec::new();
        let run = |targets: &[System], pc: Precond, nd: Option<bool>| -> Vec<Vec<Measured>> {
            // repetitions on fresh steppers; per target, the list of repetitions
            let reps: Vec<Vec<Measured>> = (0..reps)
                .map(|_| measure(&cs, targets, pc, nd.unwrap_or(true), max_iters))
                .collect();
            let mut per: Vec<Vec<Measured>> = targets.iter().map(|_| Vec::new()).collect();
            for r in reps {
                for (k, m) in r.into_iter().enumerate() {
                    per[k].push(m);
                }
            }
            per
        };
        if together {
            for &(pc, nd) in configs {
                for (k, ms) in run(&both, pc, nd).into_iter().enumerate() {
                    results.push((both[k], pc, nd, ms));
                }
            }
            results.sort_by_key(|r| r.0 == System::Pressure);
        } else {
            for sys in both {
                for &(pc, nd) in configs {
                    let ms = run(&[sys], pc, nd).pop().unwrap();
                    results.push((sys, pc, nd, ms));
                }
            }
        }
        for (sys, pc, nd, ms) in results {
            {
                let m = &ms[0];
                let same = ms
                    .iter()
                    .all(|x| x.iterations == m.iterations && x.converged == m.converged);
                let min = |f: fn(&Measured) -> f64| minimum(&ms.iter().map(f).collect::<Vec<_>>());
                let (setup, solve, total, scaled, wall, cpu, first) = (
                    min(|x| x.setup),
                    min(|x| x.solve),
                    min(|x| x.setup + x.solve),
                    // the solver's times are wall clock: scaled by the step's CPU share they
                    // estimate the CPU time on a shared machine
                    min(|x| (x.setup + x.solve) * (x.cpu / x.wall).min(1.0)),
                    min(|x| x.wall),
                    min(|x| x.cpu),
                    min(|x| x.first_factor),
                );
                let pname = match pc {
                    Precond::Jacobi => "Jacobi".to_string(),
                    Precond::Ic0 => "IC(0)".to_string(),
                    Precond::Cholesky => "Cholesky reused".to_string(),
                    Precond::Direct => "Direct".to_string(),
                    #[allow(unreachable_patterns)]
                    other => format!("{other:?}"),
                };
                let ord = match nd {
                    None => "-",
                    Some(false) => "AMD",
                    Some(true) => "ND",
                };
                let n = match sys {
                    System::Momentum => cs.n_mom,
                    System::Pressure => cs.n_p,
                };
                let rel_tol = match sys {
                    System::Momentum => cs.scene.spec.numerics.momentum_solver.rel_tol,
                    System::Pressure => cs.scene.spec.numerics.pressure_solver.rel_tol,
                };
                println!(
                    "| {} | {} | {n} | {pname} | {ord} | {} | {}{} | {:.2e} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} |",
                    sys.name(),
                    cs.label(),
                    if m.converged { "yes" } else { "**no**" },
                    m.iterations,
                    if same { "" } else { " (varies)" },
                    m.residual,
                    setup,
                    solve,
                    total,
                    scaled,
                    wall,
                    cpu,
                    if m.nnz > 0 {
                        m.nnz.to_string()
                    } else {
                        "-".into()
                    },
                    if nd.is_some() {
                        format!("{first:.4}")
                    } else {
                        "-".into()
                    },
                );
                if !m.converged {
                    println!("  (rel_tol {rel_tol:.0e}: {})", m.error);
                }
                rows.push(json!({
                    "system": sys.name(), "grid": cs.label(), "unknowns": n,
                    "precond": pname, "ordering": ord, "converged": m.converged,
                    "iterations": m.iterations, "factorisations": m.factorisations,
                    "true_rel_residual": m.residual, "rel_tol": rel_tol, "repetitions": reps,
                    "setup_min_s": setup, "solve_min_s": solve, "setup_plus_solve_min_s": total, "setup_plus_solve_cpu_scaled_min_s": scaled,
                    "step_wall_min_s": wall, "step_cpu_min_s": cpu, "factor_nnz": m.nnz,
                    "first_factorisation_min_s": if nd.is_some() { Some(first) } else { None },
                    "error": m.error, "loadavg": loadavg(),
                }));
            }
        }
    }
    rows
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench_mode = args.iter().any(|a| a == "--bench");
    let filter = args.iter().find(|a| !a.starts_with('-')).cloned();
    let threads = set_threads();
    let warm = match std::env::var("BENCH_WARM")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(n) => Warm::Steps(n),
        None => Warm::Time(
            std::env::var("BENCH_T")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.25),
        ),
    };
    let warm_text = match warm {
        Warm::Steps(n) => format!("{n} steps from rest"),
        Warm::Time(t) => format!("from rest to t >= {t}"),
    };
    let max_iters = env_usize("BENCH_MAX_ITERS", 20000);
    let reps = env_usize("BENCH_REPS", 3).max(1);
    let cases = Cases {
        tmp: tempfile::tempdir().unwrap(),
        warm,
        map: RefCell::new(HashMap::new()),
    };
    let out_dir = root().join("validation/benchmarks");
    let t_all = Instant::now();
    let c_all = cpu_seconds();
    println!(
        "# jackson2d step benchmark: {threads} thread(s), warm-up {warm_text}, load average {} ({} cores)",
        loadavg(),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );

    let only_precond = filter.as_deref() == Some("precond");
    if !only_precond {
        let mut c = Criterion::default().configure_from_args();
        let mut out = Vec::new();
        bench_step(&mut c, &cases, &mut out);
        c.final_summary();
        // only a full run replaces the recorded results
        if bench_mode && filter.is_none() && !out.is_empty() {
            let _ = std::fs::create_dir_all(&out_dir);
            let doc = json!({"threads": threads, "warm_up": warm_text, "runs": out,
                "source": source_state()});
            std::fs::write(
                out_dir.join("step.json"),
                serde_json::to_string_pretty(&doc).unwrap(),
            )
            .unwrap();
        }
    }
    // the tables take a minute or more: only with `cargo bench` (not `cargo test --benches`) and
    // when no other filter was given
    if bench_mode && (filter.is_none() || only_precond) {
        println!(
            "\n# preconditioners on one step of the flowing state ({reps} repetitions, minimum times; load {})",
            loadavg()
        );
        let t0 = Instant::now();
        let mut rows = precond_table(
            &cases,
            &[(128, 64), (256, 128)],
            &[
                (Precond::Jacobi, None),
                (Precond::Ic0, None),
                (Precond::Cholesky, Some(false)),
                (Precond::Cholesky, Some(true)),
                (Precond::Direct, Some(false)),
                (Precond::Direct, Some(true)),
            ],
            false,
            max_iters,
            reps,
        );
        println!(
            "\n# orderings at 512 x 256, both systems factorised in the same step (load {})",
            loadavg()
        );
        rows.extend(precond_table(
            &cases,
            &[(512, 256)],
            &[
                (Precond::Direct, Some(false)),
                (Precond::Direct, Some(true)),
            ],
            true,
            max_iters,
            reps,
        ));
        println!(
            "# tables: {:.1} s wall, load {}",
            t0.elapsed().as_secs_f64(),
            loadavg()
        );
        let _ = std::fs::create_dir_all(&out_dir);
        let doc = json!({"threads": threads, "warm_up": warm_text, "max_iters": max_iters,
            "repetitions": reps, "rows": rows, "source": source_state()});
        std::fs::write(
            out_dir.join("precond.json"),
            serde_json::to_string_pretty(&doc).unwrap(),
        )
        .unwrap();
    }
    println!(
        "# total: {:.1} s wall, {:.1} s CPU, load {}",
        t_all.elapsed().as_secs_f64(),
        cpu_seconds() - c_all,
        loadavg()
    );
}
