//! Friction walls (src/wall_friction.rs), each against an exact solution:
//!
//! * Navier slip: plane Poiseuille with slip lengths 0.1 (bottom) and 0.25 (top),
//!   validation/wall_friction/poiseuille_navier.toml: the error against
//!   `analytic::poiseuille_slip` and its observed order on 8-64 cells;
//!   the same channel run by the two-phase solver without grains (the fluid's walls);
//! * Coulomb friction, dry: a granular layer on a slope below its own friction angle
//!   (validation/wall_friction/coulomb_plug.toml) slides as a plug at
//!   `g (sin - mu_w cos)` when the wall's friction is lower than the slope, and stays (creeping at
//!   the regularisation's rate) when it is higher;
//! * Coulomb friction, two-phase: an immersed packed layer on a Coulomb bed
//!   (validation/wall_friction/coulomb_layer.toml), the fluid's walls free of stress: the mixture's
//!   momentum grows at the rate the grains' buoyant weight and the wall friction give,
//!   `(rho_s - rho_f) g V_s (sin - mu_w cos)`, whatever the drag; above the slope it stays.

mod common;
use common::{Series, orders, run_scene, run_two_phase_state, table};
use jackson2d::analytic;

/// The Navier channel's error table over 8-64 cells: `run(k)` gives the cell-centre heights and
/// x-velocities of the column at refinement `k`; every order above 1.8, the last error below 1e-4.
fn navier_study(title: &str, run: impl Fn(usize) -> Vec<(f64, f64)>) {
    let (l0, l1) = (0.1, 0.25);
    // f = rho g sin(30 deg) = 1 and eta = 1 in both scenes
    let exact = |y: f64| analytic::poiseuille_slip(y, 1.0, 1.0, 1.0, l0, l1);
    let mut cells = Vec::new();
    let mut errs = Vec::new();
    for k in [1usize, 2, 4, 8] {
        let col = run(k);
        cells.push(col.len());
        errs.push(
            col.iter()
                .map(|&(y, u)| (u - exact(y)).abs())
                .fold(0.0, f64::max),
        );
    }
    let t = table(
        &format!("{title}, Navier slip (l = {l0}, {l1}): max |u - u_exact|"),
        &cells,
        &errs,
    );
    println!("{t}");
    let p = orders(&errs);
    assert!(
        p.iter().all(|&o| o > 1.8) && errs[errs.len() - 1] < 1e-4,
        "{t}"
    );
}

#[test]
fn navier_poiseuille_converges_at_second_order() {
    navier_study("Poiseuille", |k| {
        let r = run_scene(
            "validation/wall_friction/poiseuille_navier.toml",
            &[&format!("mesh.refine_y={k}")],
        );
        let sp = &r.scene.spec;
        let f = sp.fluid.rho * sp.gravity.g * sp.gravity.slope_deg.to_radians().sin();
        assert!((f - 1.0).abs() < 1e-12 && sp.fluid.eta == 1.0);
        (0..r.grid.ny())
            .map(|j| (r.grid.y.c(j), r.state.u.x.at(0, j)))
            .collect()
    });
}

/// The same channel run by the two-phase solver without grains: the fluid's Navier walls.
#[test]
fn two_phase_fluid_navier_poiseuille_converges_at_second_order() {
    navier_study("two-phase solver, fluid only", |k| {
        let (scene, model, st, ..) = run_two_phase_state(
            "validation/wall_friction/poiseuille_navier_twophase.toml",
            &[&format!("mesh.y.cells={}", 8 * k)],
        );
        let sp = &scene.spec;
        let f = sp.fluid.rho * sp.gravity.g * sp.gravity.slope_deg.to_radians().sin();
        assert!((f - 1.0).abs() < 1e-12 && sp.fluid.eta == 1.0);
        let g = &model.grid;
        (0..g.ny())
            .map(|j| (g.y.c(j), st.u.x[g.xface(0, j)]))
            .collect()
    });
}

/// The rows of walls.csv at the last output time: (slip, shear stress, normal stress) per node.
fn last_wall_rows(dir: &std::path::Path) -> Vec<(f64, f64, f64)> {
    let w = Series::read(&dir.join("walls.csv"));
    let t = w.col("t");
    let t_last = t[t.len() - 1];
    let (slip, tau, p) = (w.col("slip"), w.col("shear_stress"), w.col("normal_stress"));
    (0..t.len())
        .filter(|&k| t[k] == t_last)
        .map(|k| (slip[k], tau[k], p[k]))
        .collect()
}

/// The layer's mean downslope velocity over its column and the spread (max - min) of it.
fn plug_velocity(r: &common::Run) -> (f64, f64) {
    let u: Vec<f64> = (0..r.grid.ny()).map(|j| r.state.u.x.at(0, j)).collect();
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    let (lo, hi) = u
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    (mean, hi - lo)
}

#[test]
fn dry_layer_slides_as_a_plug_on_a_coulomb_bed_below_the_slope() {
    let mu_w = 0.2;
    let r = run_scene(
        "validation/wall_friction/coulomb_plug.toml",
        &[&format!(
            "boundary.bottom={{ kind = \"coulomb\", friction = {mu_w} }}"
        )],
    );
    let th = r.scene.spec.gravity.slope_deg.to_radians();
    let g = r.scene.spec.gravity.g;
    let a = g * (th.sin() - mu_w * th.cos());
    let t = r.state.t;
    let (v, spread) = plug_velocity(&r);
    let err = (v - a * t).abs() / (a * t);
    println!(
        "Coulomb plug, mu_w = {mu_w}: v = {v:.6} at t = {t}, exact a t = {:.6} (error {:.2e}); \
         shear across the layer {spread:.2e}; {} steps",
        a * t,
        err,
        r.summary.steps
    );
    assert!(err < 1e-4, "plug velocity {v} against {}", a * t);
    // walls.csv: the bed slides at the plug's velocity under tau = mu_w p, p the layer's weight
    let rows = last_wall_rows(r.dir.path());
    let weight = r.scene.spec.grains.as_ref().unwrap().rho_s * g * th.cos() * 1.0;
    for (slip, tau, p) in rows {
        assert!((slip - v).abs() < 1e-3 * v, "slip {slip} against {v}");
        assert!((tau / p - mu_w).abs() < 1e-6, "tau / p = {}", tau / p);
        assert!(
            (p - weight).abs() < 1e-3 * weight,
            "normal stress {p} against {weight}"
        );
    }
    // a plug: the layer does not shear (its creep under the regularisation only)
    assert!(spread < 1e-3 * v, "spread {spread} of {v}");
}

#[test]
fn dry_layer_stays_on_a_coulomb_bed_above_the_slope() {
    let mu_w = 0.4;
    let r = run_scene(
        "validation/wall_friction/coulomb_plug.toml",
        &[&format!(
            "boundary.bottom={{ kind = \"coulomb\", friction = {mu_w} }}"
        )],
    );
    let th = r.scene.spec.gravity.slope_deg.to_radians();
    let a = r.scene.spec.gravity.g * (th.sin() - 0.2 * th.cos());
    let (v, _) = plug_velocity(&r);
    let base = r.state.u.x.at(0, 0);
    // the regularised creep: the layer shears at gammadot_reg t / sqrt(1 - t^2), t = tan / mu_s,
    // over its height, its base slips at slip_reg t_w / sqrt(1 - t_w^2), t_w = tan / mu_w
    println!(
        "Coulomb bed mu_w = {mu_w} above the slope: mean velocity {v:.3e}, base {base:.3e} \
         (the sliding case reaches {:.3e})",
        a * r.state.t
    );
    assert!(v.abs() < 1e-3 * a * r.state.t, "mean velocity {v}");
    assert!(base.abs() < 1e-5, "base velocity {base}");
}

const LAYER: &str = "validation/wall_friction/coulomb_layer.toml";

/// The immersed layer on a Coulomb bed of friction `mu_w`: (the mixture's downslope momentum
/// per unit depth at the end, its exact value, the grains' mean velocity, the run's summary).
fn immersed_layer(
    mu_w: f64,
) -> (
    f64,
    f64,
    f64,
    jackson2d::simulation::Summary,
    tempfile::TempDir,
    f64,
) {
    let (scene, model, st, s, dir) = run_two_phase_state(
        LAYER,
        &[&format!(
            "boundary.bottom={{ kind = \"coulomb\", friction = {mu_w} }}"
        )],
    );
    let g = &model.grid;
    let ph = &model.phys;
    // a column periodic in x: every x-face of a row has the row's phi
    let (mut p, mut vs, mut grains) = (0.0, 0.0, 0.0);
    for j in 0..g.ny() {
        for i in 0..g.nx() {
            let phi = st.phi[g.cell(i, j)];
            let vol = g.area(i, j);
            let (v, u) = (st.v.x[g.xface(i, j)], st.u.x[g.xface(i, j)]);
            p += (ph.rho_s * phi * v + ph.rho_f * (1.0 - phi) * u) * vol;
            vs += phi * v * vol;
            grains += phi * vol;
        }
    }
    let th = scene.spec.gravity.slope_deg.to_radians();
    let rate = (ph.rho_s - ph.rho_f) * scene.spec.gravity.g * grains * (th.sin() - mu_w * th.cos());
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    let rise = diag
        .col("E_budget_work")
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0f64, f64::max);
    assert!(
        rise <= 1e-12,
        "the energy budget rose by {rise:.3e} J/m in a step"
    );
    // the buoyant weight of the layer per unit bed length, the normal stress on the bed
    let width = g.x.length();
    let weight = (ph.rho_s - ph.rho_f) * scene.spec.gravity.g * th.cos() * grains / width;
    (p, rate * st.t, vs / grains, s, dir, weight)
}

#[test]
fn immersed_layer_slides_on_a_coulomb_bed_at_the_rate_of_its_buoyant_weight() {
    let (p, exact, v, s, dir, weight) = immersed_layer(0.3);
    let err = (p - exact).abs() / exact;
    println!(
        "immersed layer, mu_w = 0.3 at 25 deg: momentum {p:.6e} against {exact:.6e} kg/s \
         (error {err:.2e}); grains at {v:.4e} m/s; {} steps",
        s.steps
    );
    assert!(err < 2e-3, "momentum {p:.6e} against {exact:.6e}");
    // walls.csv: the bed carries mu_w times the layer's buoyant weight
    for (slip, tau, pn) in last_wall_rows(dir.path()) {
        assert!((slip - v).abs() < 1e-2 * v, "slip {slip} against {v}");
        assert!((tau / pn - 0.3).abs() < 1e-4, "tau / p = {}", tau / pn);
        assert!(
            (pn - weight).abs() < 2e-3 * weight,
            "normal stress {pn} against {weight}"
        );
    }
    let (p, _, v, ..) = immersed_layer(0.6);
    println!("mu_w = 0.6: momentum {p:.3e} kg/s, grains at {v:.3e} m/s");
    assert!(v.abs() < 1e-6, "the layer should stay: {v:.3e} m/s");
}

/// A run with a Coulomb bed stopped and restarted goes on bit for bit as the uninterrupted one:
/// the wall's rate factors of the last iterate travel in the checkpoint (without them 15 of 70
/// rows of diagnostics.csv differed after the restart). Direct solves, as tests/restart_twophase.rs.
#[test]
fn a_restart_on_a_coulomb_bed_is_bitwise() {
    let bin = env!("CARGO_BIN_EXE_jackson2d");
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &std::path::Path, extra: &[&str]| {
        let o = std::process::Command::new(bin)
            .arg("run")
            .arg(common::repo(LAYER))
            .arg("--out")
            .arg(out)
            .args(["--progress", "quiet"])
            .args([
                "--set",
                "numerics.momentum_solver.precond=\"direct\"",
                "--set",
                "numerics.pressure_solver.precond=\"direct\"",
                "--set",
                "output.every=0.01",
                "--set",
                "output.vtk=false",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run(&a, &[]);
    run(&b, &["--set", "time.t_end=0.02"]);
    run(&b, &["--restart"]);
    for f in ["diagnostics.csv", "probes.csv", "walls.csv"] {
        let (x, y) = (
            common::csv_without_wall(&a.join(f)),
            common::csv_without_wall(&b.join(f)),
        );
        assert_eq!(x.len(), y.len(), "{f}");
        assert!(x == y, "{f} differs after the restart");
    }
}
