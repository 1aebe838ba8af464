//! The multigrid preconditioner (`precond = "amg"` for both systems) against the default reused
//! Cholesky factor on real runs: the same physics to far below the discretisation error (both
//! solve to the scenes' tolerances), no rejected step, bounded iterations. The dry collapse
//! a = 0.5 (one-velocity operator, eight decades of viscosity) and the Rondon loose column
//! (the two-phase operators: four velocity fields coupled by the drag, and the two-field
//! projection); and the nested-dissection ordering of the two-phase factors against AMD.

mod common;

const AMG: [&str; 2] = [
    "numerics.momentum_solver.precond=\"amg\"",
    "numerics.pressure_solver.precond=\"amg\"",
];

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

/// Steps, the multigrid's iterations and both runs' cost, for the printed line.
/// The largest change of the grains' velocity from `s0` to `s1`, relative to its largest value
/// in `s0`, and the same of the pore pressure.
fn grains_velocity_and_pore_pressure_change(
    s0: &jackson2d::twophase::stepper::TwoPhaseState,
    s1: &jackson2d::twophase::stepper::TwoPhaseState,
) -> (f64, f64) {
    let vmax = max_abs(s0.v.x.as_slice()).max(max_abs(s0.v.y.as_slice()));
    let dv = max_diff(s1.v.x.as_slice(), s0.v.x.as_slice())
        .max(max_diff(s1.v.y.as_slice(), s0.v.y.as_slice()))
        / vmax;
    let dp = max_diff(s1.p_f.as_slice(), s0.p_f.as_slice()) / max_abs(s0.p_f.as_slice());
    (dv, dp)
}

fn cost(sc: &jackson2d::simulation::Summary, sa: &jackson2d::simulation::Summary) -> String {
    format!(
        "steps {} / {}, amg iterations {:.1} / {:.1} per solve, cpu {:.2} / {:.2} s, peak RSS {:.0} / {:.0} MB",
        sc.steps,
        sa.steps,
        sa.momentum_iters_per_solve,
        sa.pressure_iters_per_solve,
        sc.cpu_time_s,
        sa.cpu_time_s,
        sc.peak_rss_mb,
        sa.peak_rss_mb
    )
}

#[test]
fn dry_collapse_with_multigrid_matches_cholesky() {
    let base = ["mesh.refine=2", "time.t_end=0.4"];
    let chol = common::run_scene("validation/dry_collapse/collapse_a0.5.toml", &base);
    let ov: Vec<&str> = base.iter().chain(AMG.iter()).copied().collect();
    let amg = common::run_scene("validation/dry_collapse/collapse_a0.5.toml", &ov);
    let (sc, sa) = (&chol.summary, &amg.summary);
    let (cc, ca) = (sc.collapse.as_ref().unwrap(), sa.collapse.as_ref().unwrap());
    let du = max_diff(amg.state.u.x.as_slice(), chol.state.u.x.as_slice()).max(max_diff(
        amg.state.u.y.as_slice(),
        chol.state.u.y.as_slice(),
    )) / max_abs(chol.state.u.x.as_slice()).max(max_abs(chol.state.u.y.as_slice()));
    let dphi = max_diff(amg.state.phi.as_slice(), chol.state.phi.as_slice());
    println!(
        "dry a = 0.5, refine 2, 0.4 s: E_kin peak {:.6e} / {:.6e}, run-out {:.6} / {:.6}, \
         velocity difference {du:.2e} (relative), phi difference {dphi:.2e}; {}",
        cc.e_kin_peak,
        ca.e_kin_peak,
        cc.runout_end,
        ca.runout_end,
        cost(sc, sa)
    );
    assert_eq!(sa.rejected_steps, 0, "a step rejected with the multigrid");
    assert_eq!(sa.steps, sc.steps, "the time steps differ");
    assert!(
        (ca.e_kin_peak / cc.e_kin_peak - 1.0).abs() < 1e-4,
        "E_kin peak {} against {}",
        ca.e_kin_peak,
        cc.e_kin_peak
    );
    assert!(du < 1e-3, "velocity difference {du:e}");
    assert!(dphi < 1e-4, "phi difference {dphi:e}");
    // measured 11.6 and 8.7
    assert!(sa.momentum_iters_per_solve < 40.0 && sa.pressure_iters_per_solve < 40.0);
}

#[test]
fn two_phase_column_with_multigrid_matches_cholesky() {
    let base = ["time.t_end=0.05"];
    let (_, _, sc_state, sc, _d1) =
        common::run_two_phase_state("validation/rondon/loose.toml", &base);
    let ov: Vec<&str> = base.iter().chain(AMG.iter()).copied().collect();
    let (_, _, sa_state, sa, _d2) =
        common::run_two_phase_state("validation/rondon/loose.toml", &ov);
    let vmax = max_abs(sc_state.v.x.as_slice()).max(max_abs(sc_state.v.y.as_slice()));
    let dv = max_diff(sa_state.v.x.as_slice(), sc_state.v.x.as_slice())
        .max(max_diff(sa_state.v.y.as_slice(), sc_state.v.y.as_slice()))
        / vmax;
    let pmax = max_abs(sc_state.p_f.as_slice());
    let dp = max_diff(sa_state.p_f.as_slice(), sc_state.p_f.as_slice()) / pmax;
    let dphi = max_diff(sa_state.phi.as_slice(), sc_state.phi.as_slice());
    println!(
        "Rondon loose 75 x 24, 0.05 s: grains' velocity difference {dv:.2e} of {vmax:.3e} m/s, \
         pore pressure {dp:.2e} of {pmax:.1} Pa, phi {dphi:.2e}; {}",
        cost(&sc, &sa)
    );
    assert_eq!(sa.rejected_steps, 0, "a step rejected with the multigrid");
    assert!(dv < 1e-3, "grains' velocity difference {dv:e}");
    assert!(dp < 1e-4, "pore pressure difference {dp:e}");
    assert!(dphi < 1e-4, "phi difference {dphi:e}");
    // measured 57.5 and 17.2 (the drag-coupled momentum is the multigrid's hardest system here)
    assert!(sa.momentum_iters_per_solve < 100.0 && sa.pressure_iters_per_solve < 40.0);
}

/// The two-phase solvers honour `ordering = "nested_dissection"` (the geometric ordering of
/// the factors: both phases' unknowns of a face at its position, the two pressures of a cell at
/// its centre): the same run as with `"amd"` to the solvers' tolerances (the velocity to 1e-3 of its
/// maximum as in the multigrid test above, the pore pressure to 1e-6). The momentum solves at
/// 1e-12: with the fluid eliminated (`elimination`, the default) CG iterates to its tolerance
/// instead of solving with one exact factor, and at the default 1e-9 the near-rigid column's
/// ill-conditioned velocity differs by 1.7e-3 of its maximum after 45 steps (2.7e-4 for two
/// runs that differ only in elimination; L2 1.5e-4 and 2.7e-5); at 1e-12 the two orderings
/// agree to 2.9e-4 (L2 3.5e-5), as the whole factor's do (2.7e-4 and 3.7e-5, measured
/// 2026-12-22), so that this compares the orderings, not the tolerance.
#[test]
fn two_phase_column_with_nested_dissection_matches_amd() {
    let base = ["time.t_end=0.05", "numerics.momentum_solver.rel_tol=1e-12"];
    let with = |ordering: &'static str| -> Vec<String> {
        base.iter()
            .map(|s| s.to_string())
            .chain(
                ["momentum_solver", "pressure_solver"]
                    .map(|sys| format!("numerics.{sys}.ordering=\"{ordering}\"")),
            )
            .collect()
    };
    let run = |ov: Vec<String>| {
        let ov: Vec<&str> = ov.iter().map(|s| s.as_str()).collect();
        common::run_two_phase_state("validation/rondon/loose.toml", &ov)
    };
    let (_, _, s0, sum0, _d1) = run(with("amd"));
    let (_, _, s1, sum1, _d2) = run(with("nested_dissection"));
    // every analysis took the ordering asked for
    assert!(sum0.momentum_analyses > 0 && sum0.pressure_analyses > 0);
    assert_eq!(
        sum0.momentum_nested_analyses + sum0.pressure_nested_analyses,
        0
    );
    assert!(sum1.momentum_analyses > 0 && sum1.pressure_analyses > 0);
    assert_eq!(sum1.momentum_nested_analyses, sum1.momentum_analyses);
    assert_eq!(sum1.pressure_nested_analyses, sum1.pressure_analyses);
    let (dv, dp) = grains_velocity_and_pore_pressure_change(&s0, &s1);
    println!(
        "Rondon loose 75 x 24, 0.05 s, nested dissection against AMD: velocity {dv:.2e}, \
         pore pressure {dp:.2e}; steps {} / {}, cpu {:.2} / {:.2} s",
        sum0.steps, sum1.steps, sum0.cpu_time_s, sum1.cpu_time_s
    );
    assert_eq!(sum1.steps, sum0.steps);
    assert_eq!(sum1.rejected_steps, 0);
    assert!(
        dv < 1e-3 && dp < 1e-6,
        "velocity {dv:e}, pore pressure {dp:e}"
    );
}

/// The two-phase momentum through its eliminated fluid block (`numerics.momentum_solver.
/// elimination`, the default `auto`: the grains' Schur complement factorised with the fluid
/// block's diagonal, CG on the fluid's viscous coupling; src/linsolve.rs `Elimination`) gives
/// the run of the whole coupled factor to the solvers' tolerances (velocity 1e-3 of its maximum
/// as above: measured 2.9e-4; pore pressure 1e-6: 4.5e-10), with every momentum factorisation
/// eliminated at this scene's dilute viscosity, and for less CPU (printed, not asserted: a
/// timed test is not a benchmark; measured 1.3 against 2.2 s).
#[test]
fn two_phase_column_with_the_fluid_eliminated_matches_the_whole_factor() {
    let run = |e: &str| {
        let ov = [
            "time.t_end=0.05".to_string(),
            format!("numerics.momentum_solver.elimination=\"{e}\""),
        ];
        let ov: Vec<&str> = ov.iter().map(|s| s.as_str()).collect();
        let (_, _, s, sum, _d) = common::run_two_phase_state("validation/rondon/loose.toml", &ov);
        (s, sum)
    };
    let (s0, sum0) = run("off");
    let (s1, sum1) = run("auto");
    let (dv, dp) = grains_velocity_and_pore_pressure_change(&s0, &s1);
    println!(
        "Rondon loose 75 x 24, 0.05 s, fluid eliminated against the whole factor: velocity \
         {dv:.2e}, pore pressure {dp:.2e}; steps {} / {}, momentum factorisations {} ({} \
         eliminated) / {}, CG iterations per solve {:.2} / {:.2}, cpu {:.2} / {:.2} s",
        sum1.steps,
        sum0.steps,
        sum1.momentum_factorisations,
        sum1.momentum_eliminated,
        sum0.momentum_factorisations,
        sum1.momentum_iters_per_solve,
        sum0.momentum_iters_per_solve,
        sum1.cpu_time_s,
        sum0.cpu_time_s
    );
    assert_eq!(sum1.steps, sum0.steps);
    assert_eq!(sum1.rejected_steps, 0);
    assert_eq!(sum0.momentum_eliminated, 0);
    assert_eq!(sum1.momentum_eliminated, sum1.momentum_factorisations);
    assert!(sum1.max_momentum_residual <= 1e-9);
    assert!(
        dv < 1e-3 && dp < 1e-6,
        "velocity {dv:e}, pore pressure {dp:e}"
    );
}
