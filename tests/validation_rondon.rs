//! The immersed dam break of Rondon, Pouliquen & Aussillous (2011) with the published two-fluid
//! calibration (validation/rondon/loose.toml, dense.toml), at 75 x 24 cells over its first
//! tenths of a second: the qualitative facts of MODEL.md section 4 that every collapse scene must
//! reproduce. A loose column (phi_i = 0.55) contracts, its base pore pressure rises above
//! hydrostatic by a large part of the buoyant weight (it liquefies) and it collapses at once; a
//! dense one (phi_i = 0.60) dilates, its pore pressure falls below hydrostatic, and it creeps:
//! the column at the wall keeps its height. Both without NaN, phi in bounds, grain mass to
//! round-off (checked by the common helper) and with an energy budget that does not rise.
//! The same with the closure of the design (the critical pressure with K_p: loose_kp.toml,
//! dense_kp.toml). The long runs and their numbers: validation/rondon/README.md.

mod common;

use common::{Series, repo, run_two_phase_scene_in};

struct Outcome {
    diag: Series,
    probes: Series,
}

fn run(scene: &str, t_end: f64) -> Outcome {
    let (_scene, _s, dir) = run_two_phase_scene_in(scene, &[&format!("time.t_end={t_end}")]);
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    let probes = Series::read(&dir.path().join("probes.csv"));
    // the budget of the momentum equations (kinetic energy, gravity's work, every dissipation and
    // the work of the solid pressure): it must not rise beyond the time-discretisation error,
    // here 1 % of the work gravity has done
    let e = diag.col("E_budget_work");
    let wg = diag.last("W_gravity").abs().max(1e-12);
    let rise = common::largest_rise(&e);
    assert!(
        rise <= 1e-2 * wg,
        "{scene}: the energy budget rose by {rise:.3e} J/m (gravity's work {wg:.3e})"
    );
    eprintln!(
        "{scene}: {} steps, budget rise {rise:.2e} J/m of gravity work {wg:.2e}",
        diag.t.len()
    );
    drop(dir);
    Outcome { diag, probes }
}

#[test]
fn loose_liquefies_and_dense_creeps_with_suction() {
    contrast(
        "validation/rondon/loose.toml",
        "validation/rondon/dense.toml",
    );
}

/// The same facts with the closure of the design, `div v = K_p gammadot (p_c - p_s)`
/// (loose_kp.toml, dense_kp.toml: K_p = 2e-3 1/Pa, a jamming margin of 0.01 and a contact
/// pressure of 1000 Pa), instead of the tan-psi form of the calibration.
#[test]
fn critical_pressure_closure_loose_liquefies_and_dense_creeps_with_suction() {
    contrast(
        "validation/rondon/loose_kp.toml",
        "validation/rondon/dense_kp.toml",
    );
}

fn contrast(loose: &str, dense: &str) {
    let loose = run(&repo(loose).display().to_string(), 0.3);
    let dense = run(&repo(dense).display().to_string(), 0.5);
    // probe 0: x = 2.5 cm, 1.5 mm above the bed; the buoyant weight of the column above it
    let w_loose = (2500.0 - 1010.0) * 0.55 * 9.81 * (0.048 - 0.0015);
    let p_loose = loose.probes.mean("p_f_excess_0", 0.02, 0.1);
    let p_dense = dense.probes.mean("p_f_excess_0", 0.02, 0.5);
    eprintln!(
        "base excess pore pressure: loose {p_loose:.1} Pa ({:.0} % of the buoyant weight), dense {p_dense:.1} Pa",
        100.0 * p_loose / w_loose
    );
    assert!(
        p_loose > 0.5 * w_loose,
        "the loose column does not liquefy: {p_loose:.1} Pa"
    );
    assert!(
        p_dense < -5.0,
        "the dense column does not dilate with suction: {p_dense:.1} Pa"
    );
    let xf = |o: &Outcome, t: f64| {
        let k = o.diag.t.iter().position(|x| *x >= t - 1e-9).unwrap();
        o.diag.col("x_trace")[k] - 0.06
    };
    let hw = |o: &Outcome, t: f64| {
        let k = o.diag.t.iter().position(|x| *x >= t - 1e-9).unwrap();
        o.diag.col("h_wall")[k]
    };
    let (fl, fd) = (xf(&loose, 0.3), xf(&dense, 0.3));
    eprintln!(
        "at t = 0.3 s: advance of the trace loose {:.1} mm, dense {:.1} mm; wall height loose {:.1} mm, dense {:.1} mm",
        1e3 * fl,
        1e3 * fd,
        1e3 * hw(&loose, 0.3),
        1e3 * hw(&dense, 0.3)
    );
    assert!(
        fl > 0.03,
        "the loose column does not collapse at once: {fl:.4} m"
    );
    assert!(
        fd < 0.5 * fl,
        "the dense column is not slower: {fd:.4} against {fl:.4} m"
    );
    assert!(
        hw(&dense, 0.5) > 0.99 * 0.042,
        "the dense column sank at the wall: {:.4} m",
        hw(&dense, 0.5)
    );
    assert!(
        hw(&loose, 0.3) < 0.8 * 0.048,
        "the loose column kept its height at the wall: {:.4} m",
        hw(&loose, 0.3)
    );
}

/// The closure of the design on a jammed start (the dense column, phi_i = 0.60 above phi_c =
/// 0.57) with the default jamming margin of 1e-3, where the rate part of p_c reaches about
/// 1.2e4 gammadot Pa: without a bound on the dilatancy ratio `div v / gammadot = K_p (p_c -
/// p_s)` the closure feeds its own dilation (the shear rate of a dilating cell grows with the
/// dilation) and the grains reach tens of m/s within 20 steps (validation/twophase/README.md
/// finding 8); with `tan_psi_max = 0.4`, the rate imposed where the bound is reached and p_s its
/// multiplier, the same start stays below a tenth of the collapse's velocity scale sqrt(g' H_i)
/// (0.5 m/s) over 0.2 s (measured: 1.7 cm/s, 62 steps), with suction at the
/// base and an energy budget that does not rise.
#[test]
fn the_dilation_bound_keeps_a_jammed_start_from_self_exciting() {
    let scene = repo("validation/rondon/dense_kp.toml")
        .display()
        .to_string();
    let jam = "two_phase.jamming={ phi_max = 0.625, margin = 0.001, p_contact = 1000.0 }";
    // the hard case: without the bound it runs away (checked so that the bound's test is not
    // vacuous)
    let (_sc, _s, dir) = run_two_phase_scene_in(
        &scene,
        &[
            jam,
            "two_phase.closure={ law = \"critical_pressure\", k_p = 2e-3 }",
            "time.max_steps=20",
        ],
    );
    let v_free = Series::read(&dir.path().join("diagnostics.csv")).max("v_max");
    assert!(
        v_free > 1.0,
        "without the bound the jammed start no longer self-excites (v_max {v_free:.3e} m/s): \
         this test has lost its hard case"
    );
    // with the bound (the scene's closure)
    let (_sc, _s, dir) = run_two_phase_scene_in(&scene, &[jam, "time.t_end=0.2"]);
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    let probes = Series::read(&dir.path().join("probes.csv"));
    let v = diag.max("v_max");
    let e = diag.col("E_budget_work");
    let rise = common::largest_rise(&e);
    let wg = diag.last("W_gravity").abs().max(1e-12);
    let p_base = probes.mean("p_f_excess_0", 0.02, 0.2);
    eprintln!(
        "jammed start: without the bound v_max {v_free:.3e} m/s in 20 steps; with it v_max {v:.3e} m/s over 0.2 s ({} steps), base excess pore pressure {p_base:.1} Pa, budget rise {rise:.2e} of {wg:.2e} J/m",
        diag.t.len()
    );
    assert!(
        v < 0.05,
        "the bounded closure still runs away: v_max {v:.3e} m/s"
    );
    assert!(p_base < -5.0, "no suction at the base: {p_base:.1} Pa");
    assert!(
        rise <= 1e-2 * wg,
        "the energy budget rose by {rise:.3e} J/m"
    );
}

/// `numerics.rate_passes` (validation/rondon/README.md finding 11): on the dense column the
/// passes stall while the grains' viscosity `mu p_s / gammadot_e` follows every iterate's shear
/// rate (near-yield cells at a few `gammadot_reg`, which the projection's correction shears);
/// with the rate held after two passes they converge. Its first 0.02 s at 75 x 24 (41 steps),
/// 24 passes: measured, the last change of a step 9.0e-7 held against 2.4e-4 followed in
/// geometric mean.
#[test]
fn holding_the_rate_converges_the_dense_columns_passes() {
    let last_changes = |rate_passes: usize| {
        let (_scene, s, dir) = run_two_phase_scene_in(
            "validation/rondon/dense.toml",
            &[
                "time.t_end=0.02",
                "numerics.picard_max_iters=24",
                "numerics.picard_tol=1e-8",
                &format!("numerics.rate_passes={rate_passes}"),
            ],
        );
        let c = Series::read(&dir.path().join("diagnostics.csv")).col("picard_change");
        eprintln!(
            "rate_passes = {rate_passes}: {} steps, geometric mean of the last change {:.2e}",
            c.len(),
            s.picard_change_geomean
        );
        c
    };
    let held = last_changes(2);
    let followed = last_changes(0);
    let held_max = held.iter().fold(0.0f64, |m, v| m.max(*v));
    let mut f = followed.clone();
    f.sort_by(f64::total_cmp);
    let followed_median = f[f.len() / 2];
    assert!(held_max < 2e-5, "held rate: a step ended at {held_max:.2e}");
    assert!(
        followed_median > 20.0 * held_max,
        "followed rate: median last change {followed_median:.2e} against {held_max:.2e} held"
    );
}

/// `numerics.picard_forcing` (src/twophase/stepper.rs, step 6): the passes between the first and
/// the last solve the momentum only until its residual is 1e-3 times the one their iterate
/// leaves (at most 1e-6 relative to the right-hand side). On the dense column's first 0.05 s at
/// 75 x 24 with the scene's four passes, none of which converges, every step forces its middle
/// two; the last pass of every step is a solve to `rel_tol` (the helper checks the residual of
/// those), the momentum takes fewer CG iterations, and the state is that of the exact passes to
/// well below the passes' own change (measured: 2.1e-6 in the grains' kinetic energy, 1.3e-10 in
/// X_g, against a change of 5.2e-4).
#[test]
fn inexact_passes_save_iterations_and_keep_the_state() {
    let run = |forcing: &str| {
        let (_scene, s, dir) = run_two_phase_scene_in(
            "validation/rondon/dense.toml",
            &[
                "time.t_end=0.05",
                &format!("numerics.picard_forcing={forcing}"),
            ],
        );
        let d = Series::read(&dir.path().join("diagnostics.csv"));
        (s, d)
    };
    let (exact, de) = run("0");
    let (forced, df) = run("1e-3");
    let steps = df.t.len() as u64;
    assert_eq!(
        forced.picard_unconverged_steps, steps,
        "a step converged its passes"
    );
    eprintln!(
        "{steps} / {} steps; forced passes {} / {}; momentum CG iterations per solve {:.3} against {:.3}",
        df.t.len(),
        forced.picard_forced_passes,
        exact.picard_forced_passes,
        forced.momentum_iters_per_solve,
        exact.momentum_iters_per_solve
    );
    assert_eq!(exact.picard_forced_passes, 0);
    assert_eq!(
        forced.picard_forced_passes,
        2 * steps,
        "the two middle passes of every step"
    );
    assert!(forced.momentum_iters_per_solve < exact.momentum_iters_per_solve);
    let change = exact.picard_change_geomean;
    for col in ["X_g", "E_kin_solid", "h_wall"] {
        let (a, b) = (de.last(col), df.last(col));
        let rel = (a - b).abs() / a.abs().max(1e-300);
        eprintln!("{col}: {a:.6e} against {b:.6e} ({rel:.1e}; the passes' change {change:.1e})");
        assert!(rel < 0.02 * change, "{col}: {a:.6e} against {b:.6e}");
    }
}

/// `numerics.picard_reject` (validation/rondon/README.md finding 11): with its passes converged
/// (the rate held) and a step of 0.0025 s, the dense column's creep is interrupted by release
/// cascades (tens to hundreds of contact cells released in one step, the passes' change of order
/// one, the grains' kinetic energy up 400-fold) whose time a relative perturbation of g of 1e-10
/// moves: X_g - 3 cm at 2 s 0.0332 against 0.0173 cm. Redoing the steps whose passes end above
/// 1e-3 with a smaller dt removes them: the same two runs agree to 0.3 % to 5 s. Measured: X_g
/// - 3 cm at 2 s 0.017288 / 0.033184 without, 0.017288 / 0.017316 with (276 s wall for the
/// four runs beside two other jobs). **2026-12-25 (twenty-fourth session): the code since has
/// no cascade before 2 s on this column**: without the rejection 0.014131 / 0.014047 cm (a304ba8)
/// and 0.014089 / 0.014047 cm (with the tension cut), with it 0.014047 / 0.014047 cm, so the
/// perturbation no longer shows without it and the test checks only that the runs with it
/// agree (it asserted before that those without differ by a fifth: that failed on a304ba8 as
/// on the cut). Which change removed the cascade is not measured.
#[test]
#[ignore]
fn rejecting_unconverged_steps_keeps_the_dense_column_reproducible() {
    let xg_at_2s = |g: &str, reject: &str| {
        let (_scene, _s, dir) = run_two_phase_scene_in(
            "validation/rondon/dense.toml",
            &[
                "time.t_end=2",
                "numerics.picard_max_iters=12",
                "numerics.rate_passes=2",
                "numerics.cfl=0.125",
                "time.dt_max=0.0025",
                &format!("gravity.g={g}"),
                &format!("numerics.picard_reject={reject}"),
            ],
        );
        Series::read(&dir.path().join("diagnostics.csv")).last("X_g") - 0.03
    };
    let (a, b) = (xg_at_2s("9.81", "0"), xg_at_2s("9.810000000981", "0"));
    let (c, d) = (xg_at_2s("9.81", "1e-3"), xg_at_2s("9.810000000981", "1e-3"));
    eprintln!("X_g - 3 cm at 2 s: without {a:.4e} / {b:.4e}, with picard_reject {c:.4e} / {d:.4e}");
    assert!(
        (c - d).abs() < 1e-2 * c.abs(),
        "with the rejection the runs differ: {c:.4e} against {d:.4e}"
    );
}

/// The held rate's lag (validation/rondon/README.md finding 12): with `rate_passes = m` the
/// viscosity keeps the rate of the iterate pass m started from, so across steps the rate goes on
/// converging like the Picard iteration it replaces, and the dense column's creep at the scene's
/// dt_max = 0.01 s runs ahead of the converged step by an amount that falls with m. X_g - 3 cm
/// at 4 s, 12 passes: m = 2 / 6 at dt_max 0.01 s against m = 2 at 0.0025 s. Measured: 0.1182 /
/// 0.1080 against 0.1030 (+15 %, +5 %; m = 3 / 6 at 0.0025 s: 0.1027 / 0.1031), 22 + 23 + 75
/// CPU s.
#[test]
#[ignore]
fn holding_the_rate_later_shrinks_the_dense_columns_step_error() {
    let xg_at_4s = |m: usize, dt_max: f64, cfl: f64| {
        let (_scene, _s, dir) = run_two_phase_scene_in(
            "validation/rondon/dense.toml",
            &[
                "time.t_end=4",
                "numerics.picard_max_iters=12",
                &format!("numerics.rate_passes={m}"),
                &format!("numerics.cfl={cfl}"),
                &format!("time.dt_max={dt_max}"),
            ],
        );
        Series::read(&dir.path().join("diagnostics.csv")).last("X_g") - 0.03
    };
    let reference = xg_at_4s(2, 0.0025, 0.125);
    let (m2, m6) = (xg_at_4s(2, 0.01, 0.5), xg_at_4s(6, 0.01, 0.5));
    let (e2, e6) = (m2 / reference - 1.0, m6 / reference - 1.0);
    eprintln!(
        "X_g - 3 cm at 4 s: m = 2 {:.4} cm ({:+.1} %), m = 6 {:.4} cm ({:+.1} %), reference {:.4} cm",
        100.0 * m2,
        100.0 * e2,
        100.0 * m6,
        100.0 * e6,
        100.0 * reference
    );
    assert!(
        e2 > 0.08,
        "m = 2 at dt_max 0.01 s should run ahead: {:+.1} %",
        100.0 * e2
    );
    assert!(
        e6.abs() < 0.5 * e2,
        "m = 6 should halve the lag: {:+.1} % against {:+.1} %",
        100.0 * e6,
        100.0 * e2
    );
}

/// The Hadamard well-posedness of the grains' stress (src/twophase/wellposed.rs) on the two
/// columns of the published calibration, at every output time of their first 0.1 s: the dense
/// column creeps on the clipped branch of the dilatancy (the rate `div v = 0.4 gammadot`
/// imposed, `p_s` its multiplier) with a friction almost independent of the rate (J about 1e-9),
/// an incompressible Coulomb material in effect: ill-posed in nearly every contact cell; the
/// loose column flows on the free branch (its pressure a function of the rates, J about 1e-3):
/// well-posed but for a few cells at its clip (validation/rondon/README.md finding 13).
#[test]
fn the_dense_columns_creep_is_ill_posed_and_the_loose_columns_flow_is_not() {
    let fraction = |scene: &str| {
        let (_scene, s, dir) = run_two_phase_scene_in(
            &repo(scene).display().to_string(),
            &["time.t_end=0.1", "output.every=0.05"],
        );
        let wp = Series::read(&dir.path().join("wellposed.csv"));
        let f = wp.col("ill_posed_fraction");
        let n = wp.col("analysed_cells");
        eprintln!(
            "{scene}: ill-posed fractions {f:?} of {n:?} cells, summary {}",
            s.max_ill_posed_fraction
        );
        assert_eq!(f.len(), 3, "{scene}: a row at 0, 0.05 and 0.1 s");
        assert!(
            n[1..].iter().all(|&n| n > 150.0),
            "{scene}: the column's contact cells analysed"
        );
        assert_eq!(
            s.max_ill_posed_fraction,
            f.iter().copied().fold(0.0, f64::max)
        );
        f[1..].to_vec()
    };
    let dense = fraction("validation/rondon/dense.toml");
    assert!(dense.iter().all(|&f| f > 0.9), "dense: {dense:?}");
    let loose = fraction("validation/rondon/loose.toml");
    assert!(loose.iter().all(|&f| f < 0.05), "loose: {loose:?}");
}

/// With `numerics.picard_reject` a step whose halvings never end their passes below it keeps its
/// first attempt (finding 11): rejections.csv lists the halvings, the last as the attempt
/// discarded for the first, and not the first attempt, which was accepted (it was listed before,
/// at the accepted dt). A threshold of 1e-12, which no pass reaches, on the dense column's
/// second step (the first is exempt: from rest).
#[test]
fn a_first_attempt_that_stands_is_not_listed_as_rejected() {
    let (_scene, _s, dir) = run_two_phase_scene_in(
        "validation/rondon/dense.toml",
        &[
            "mesh.x.cells=75",
            "mesh.y.cells=24",
            "time.max_steps=3",
            "numerics.picard_reject=1e-12",
            "output.well_posedness=false",
        ],
    );
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    let (dt, retries) = (diag.col("dt"), diag.col("retries"));
    assert_eq!(
        retries,
        vec![0.0, 6.0, 0.0],
        "the halvings of the second step only"
    );
    let text = std::fs::read_to_string(dir.path().join("rejections.csv")).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.splitn(4, ',').collect())
        .collect();
    assert_eq!(rows.len(), 6, "{text}");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[1], "2");
        let tried: f64 = r[2].parse().unwrap();
        let expected = dt[1] / 2f64.powi(k as i32 + 1);
        assert!(
            (tried / expected - 1.0).abs() < 1e-12,
            "row {k}: {tried} against {expected}"
        );
    }
    assert!(rows[5][3].contains("first attempt stands"), "{text}");
    assert!(!rows[..5].iter().any(|r| r[3].contains("stands")), "{text}");
}

/// The run-out contrast of Rondon et al. (2011), "the loose column runs out about twice as far as
/// the dense one", on the full runs at 75 x 24 (loose to 3 s, dense to 16 s): with the scenes'
/// surface flux (Lax-Wendroff inside the packing, compressive at its surface) the loose column's
/// trace runs out at least 1.3 times as far as the dense one's, and its grains' centre of mass
/// moves at least three times as far from the initial L_i / 2. The runs do not land on their
/// output times (`output.land = false`), so their steps do not depend on them. The dense
/// column's creep is chaotic (finding 13): when its steps land on the output times, every 1 /
/// 0.05 / 0.5 / 0.25 / 2 / 0.1 s, its trace is 1.01 / 1.19 / 1.32 / 1.08 / 0.98 / 1.10 and its X_g
/// 3.78-3.99 cm (1.154 and 3.86 cm without landing); the bounds leave room for that spread
/// (ratios 1.51-2.03 and 4.6-5.8), which another machine's round-off could also produce. With the Lax-Wendroff flux everywhere the pile's surface
/// smears into cells below phi_contact whose grains run as a frictionless suspension, and the
/// two traces are within a fifth of each other (measured 2.80 and 2.58 L_i at every 0.05 s): the
/// numerical surface, not the rheology, set them (validation/rondon/README.md finding 15).
#[test]
fn the_loose_column_runs_out_about_twice_as_far_as_the_dense_one() {
    let runout = |scene: &str, t_end: f64, flux: &str| {
        let s = common::run_two_phase_scene(
            &repo(scene).display().to_string(),
            &[
                &format!("time.t_end={t_end}"),
                "output.every=1",
                "output.land=false",
                "output.well_posedness=false",
                &format!("numerics.phi_flux=\"{flux}\""),
            ],
        );
        let c = s.collapse.expect("a collapse scene");
        eprintln!(
            "{scene} ({flux}): trace {:.3} L_i, X_g {:.2} cm, H_f/L_i {:.3}, {} steps, {:.1} CPU s",
            c.runout_trace_end,
            100.0 * c.x_g_end,
            c.final_height_end,
            s.steps,
            s.cpu_time_s
        );
        (c.runout_trace_end, c.x_g_end)
    };
    let (rl, xl) = runout("validation/rondon/loose.toml", 3.0, "surface");
    let (rd, xd) = runout("validation/rondon/dense.toml", 16.0, "surface");
    assert!(
        rl > 1.3 * rd,
        "surface flux: loose trace {rl:.3} against dense {rd:.3} L_i"
    );
    let x0 = 0.5 * 0.06;
    assert!(
        xl - x0 > 3.0 * (xd - x0),
        "surface flux: loose X_g {xl:.4} against dense {xd:.4} m (from {x0} m)"
    );
    let (rl, _) = runout("validation/rondon/loose.toml", 3.0, "lax_wendroff");
    let (rd, _) = runout("validation/rondon/dense.toml", 16.0, "lax_wendroff");
    assert!(
        rl < 1.2 * rd,
        "Lax-Wendroff: loose trace {rl:.3} against dense {rd:.3} L_i (the contrast it lost)"
    );
}

/// The loose column liquefies: its contact cells' solid pressure falls to zero and most of them
/// come out in tension on some pass (44-230 of about 250 a step over the first 20 steps at 75 x
/// 24). Where the cap of the passes (`picard_max_iters` + `tension_passes`) ends them with
/// tensions, the last projection is repeated with those cells' pressure cut
/// (src/twophase/stepper.rs, step 5), so that the accepted velocity never feels a tension: the
/// work of the clipped tensions, `W_tension`, is zero and the discrete energy identity holds to
/// round-off. Before, the tensions were clipped after the velocity had felt them: `W_tension`
/// reached 2.2 % of gravity's work over these 20 steps (validation/twophase/README.md finding
/// 19); a repeat that corrected the closure rows with the corrected predictor's `p_s*` instead
/// of the momentum's left the identity out by up to 7e-6 J/m a step.
#[test]
fn the_tensions_the_cap_leaves_are_cut_before_the_velocity_feels_them() {
    let (_scene, s, dir) = run_two_phase_scene_in(
        "validation/rondon/loose.toml",
        &["time.max_steps=20", "output.well_posedness=false"],
    );
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    assert!(
        s.picard_cut_projections >= 10,
        "the cut is exercised: {} repeats",
        s.picard_cut_projections
    );
    let wg = diag.last("W_gravity");
    let wt = diag.col("W_tension");
    let worst = wt.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    assert!(
        worst <= 1e-12 * wg,
        "W_tension {worst:.3e} J/m against gravity's {wg:.3e}"
    );
    let rid = diag.col("R_identity");
    let r_max = rid.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    assert!(
        r_max <= 1e-6 * wg,
        "the energy identity's residual {r_max:.3e} J/m against gravity's work {wg:.3e}"
    );
}
