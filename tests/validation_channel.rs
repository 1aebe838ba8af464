//! Channel flows with exact solutions, each read from its scene file in validation/:
//! plane Poiseuille (uniform and stretched grids) and start-up Couette flow with an observed
//! second order, the Bingham plug flow converging as the regularisation shrinks, and the
//! Bagnold profile of steady mu(I) flow down an incline with its observed order.

mod common;
use common::{orders, run_scene, table};
use jackson2d::analytic;

/// Max velocity error against `exact(y)` over the column of x-faces.
fn column_error(r: &common::Run, exact: impl Fn(f64) -> f64) -> f64 {
    (0..r.grid.ny())
        .map(|j| (r.state.u.x.at(0, j) - exact(r.grid.y.c(j))).abs())
        .fold(0.0, f64::max)
}

fn body_force(r: &common::Run) -> f64 {
    let g = &r.scene.spec.gravity;
    r.scene.spec.fluid.rho * g.g * g.slope_deg.to_radians().sin()
}

#[test]
fn poiseuille_converges_at_second_order_on_uniform_and_stretched_grids() {
    for mesh in [
        "../../meshes/channel.toml",
        "../../meshes/channel_stretched.toml",
    ] {
        let ns = [1usize, 2, 4, 8];
        let mut cells = Vec::new();
        let mut errs = Vec::new();
        for &k in &ns {
            let r = run_scene(
                "validation/channel/poiseuille.toml",
                &[
                    &format!("mesh.file=\"{mesh}\""),
                    &format!("mesh.refine_y={k}"),
                ],
            );
            let f = body_force(&r);
            let eta = r.scene.spec.fluid.eta;
            cells.push(r.grid.ny());
            errs.push(column_error(&r, |y| analytic::poiseuille(y, 1.0, f, eta)));
        }
        let t = table(
            &format!("Poiseuille, {mesh}: max |u - u_exact|"),
            &cells,
            &errs,
        );
        println!("{t}");
        // the stretching adds a first-order error that fades as the cell ratio tends to 1 under
        // refinement (1.25^(1/refine) per cell): the order tends to 2
        let p = orders(&errs);
        assert!(p.iter().all(|&o| o > 1.8) && p[p.len() - 1] > 1.9, "{t}");
    }
}

#[test]
fn startup_couette_converges_at_second_order_in_space_and_time() {
    let ns = [1usize, 2, 4, 8];
    let mut cells = Vec::new();
    let mut errs = Vec::new();
    for &k in &ns {
        // dt proportional to the cell size: BDF2 and the MAC stencil are both second order
        let dt = 0.0025 / k as f64;
        let r = run_scene(
            "validation/channel/couette.toml",
            &[
                &format!("mesh.refine_y={k}"),
                &format!("time.dt_max={dt}"),
                &format!("time.dt_init={dt}"),
            ],
        );
        let sp = &r.scene.spec;
        let nu = sp.fluid.eta / sp.fluid.rho;
        let t = r.state.t;
        assert!((t - sp.time.t_end).abs() < 1e-12);
        cells.push(r.grid.ny());
        errs.push(column_error(&r, |y| {
            analytic::couette_startup(y, t, 1.0, 1.0, nu)
        }));
    }
    let t = table(
        "start-up Couette at t = 0.1: max |u - u_exact|",
        &cells,
        &errs,
    );
    println!("{t}");
    let p = orders(&errs);
    assert!(p[p.len() - 1] > 1.8 && p.iter().all(|&o| o > 1.5), "{t}");
}

#[test]
fn bingham_plug_flow_converges_as_the_regularisation_shrinks() {
    let regs = [1e-1, 1e-2, 1e-3, 1e-4];
    let mut errs = Vec::new();
    let mut plug = Vec::new();
    for reg in regs {
        let r = run_scene(
            "validation/bingham/bingham.toml",
            &[&format!("fluid.regularisation.gammadot_reg={reg}")],
        );
        assert!(
            r.summary.stop_reason.starts_with("steady"),
            "{}",
            r.summary.stop_reason
        );
        let sp = &r.scene.spec;
        let f = body_force(&r);
        let exact =
            |y: f64| analytic::bingham_poiseuille(y, 1.0, f, sp.fluid.eta, sp.fluid.yield_stress);
        errs.push(column_error(&r, exact));
        plug.push(r.state.u.x.at(0, r.grid.ny() / 2));
    }
    let mut t = String::from(
        "Bingham Poiseuille at 64 cells: gammadot_reg, max |u - u_exact|, plug velocity (exact 0.045)\n",
    );
    for k in 0..regs.len() {
        t.push_str(&format!(
            "  {:.0e}   {:.4e}   {:.6}\n",
            regs[k], errs[k], plug[k]
        ));
    }
    println!("{t}");
    // the error falls with the regularisation until the grid error (~1e-4 here) is reached
    assert!(errs[1] < 0.5 * errs[0] && errs[2] < 0.5 * errs[1], "{t}");
    assert!(errs[3] < 2e-4, "{t}");
}

#[test]
fn bagnold_profile_with_its_observed_order() {
    let ns = [1usize, 2, 4];
    let mut cells = Vec::new();
    let mut errs = Vec::new();
    for &k in &ns {
        let r = run_scene(
            "validation/bagnold/bagnold.toml",
            &[&format!("mesh.refine_y={}", 2 * k)],
        );
        assert!(
            r.summary.stop_reason.starts_with("steady"),
            "{}",
            r.summary.stop_reason
        );
        let sp = &r.scene.spec;
        let gr = sp.grains.as_ref().unwrap();
        let Some(jackson2d::scene::RheologySpec::MuI { mu_s, mu_2, i_0 }) = gr.rheology else {
            panic!("the Bagnold scene names a mu(I) rheology");
        };
        let a = sp.gravity.slope_deg.to_radians();
        let h = r.grid.y.range().1;
        cells.push(r.grid.ny());
        errs.push(column_error(&r, |y| {
            analytic::bagnold(y, h, a, sp.gravity.g, gr.d, mu_s, mu_2, i_0)
        }));
    }
    let t = table(
        "Bagnold incline: max |u - u_exact| (u(h) = 2.06631)",
        &cells,
        &errs,
    );
    println!("{t}");
    // the profile has a square-root singularity of du/dy at the free surface: order 1.5
    let p = orders(&errs);
    assert!(p.iter().all(|&o| o > 1.3), "{t}");
    assert!(errs[errs.len() - 1] < 1e-2, "{t}");
}
