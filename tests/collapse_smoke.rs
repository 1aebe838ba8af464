//! The dry column collapses at their coarsest resolution (16 cells over H_i), run to the end:
//! the invariants, the collapse diagnostics being defined and ordered, and the run-out within
//! a broad band around what the resolution study measured (validation/dry_collapse/README.md) —
//! a guard against a broken solver, not a stored number.

mod common;

fn check(a: &str, band: (f64, f64)) {
    let r = common::run_scene(
        &format!("validation/dry_collapse/collapse_a{a}.toml"),
        &["mesh.refine=1"],
    );
    let c = r.summary.collapse.as_ref().expect("collapse summary");
    println!(
        "a = {a}: r = {:.4}, H_f = {:.4}, t_stop = {:.3}, t95 = {:.3}, steps {}, cpu {:.2} s",
        c.runout, c.final_height, c.t_stop, c.t95, r.summary.steps, r.summary.cpu_time_s
    );
    assert!(
        c.t_stop.is_finite(),
        "a = {a}: the pile did not stop by t_end"
    );
    assert!(
        c.t95 > 0.0 && c.t95 < c.t_stop,
        "a = {a}: t95 = {} t_stop = {}",
        c.t95,
        c.t_stop
    );
    assert!(
        c.runout > band.0 && c.runout < band.1,
        "a = {a}: runout {} outside {band:?}",
        c.runout
    );
    assert!(c.final_height > 0.0 && c.final_height <= c.h_i / c.l_i + 1e-9);
    assert!(
        c.runout_end >= c.runout - 0.02,
        "the front went back after t_stop"
    );
    // the largest fraction of flowing cells where mu(I) is ill posed (Barker et al. 2015): a
    // fraction, and not zero, since the slow flow at the edge of the static zone is at the
    // small I where this mu(I) is ill posed
    let ill = r.summary.max_ill_posed_fraction;
    println!("a = {a}: largest ill-posed fraction {ill:.4}");
    assert!(ill > 0.0 && ill <= 1.0, "a = {a}: ill-posed fraction {ill}");
}

#[test]
fn collapse_a05() {
    check("0.5", (0.6, 0.8));
}

#[test]
fn collapse_a1() {
    check("1", (1.5, 1.9));
}

#[test]
fn collapse_a2() {
    check("2", (3.3, 4.3));
}

/// Every rejected attempt is in rejections.csv with its reason: with `cfl_reject = cfl` an
/// accelerating collapse redoes the steps whose end velocity exceeds the Courant limit of the
/// start velocity.
#[test]
fn rejected_steps_are_written_to_rejections_csv() {
    let r = common::run_scene(
        "validation/dry_collapse/collapse_a0.5.toml",
        &[
            "mesh.refine=1",
            "numerics.cfl=0.5",
            "numerics.cfl_reject=0.5",
            "time.max_steps=60",
        ],
    );
    let text = std::fs::read_to_string(r.dir.path().join("rejections.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,step,dt,reason"));
    let rows: Vec<&str> = lines.collect();
    println!("{} rejected attempts, e.g. {:?}", rows.len(), rows.first());
    assert!(r.summary.rejected_steps > 0);
    assert_eq!(rows.len() as u64, r.summary.rejected_steps);
    for row in &rows {
        let f: Vec<&str> = row.splitn(4, ',').collect();
        let (t, step, dt): (f64, f64, f64) = (
            f[0].parse().unwrap(),
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
        );
        assert!(t >= 0.0 && step >= 1.0 && step <= 60.0 && dt > 0.0, "{row}");
        assert!(
            f[3].starts_with("\"Courant number") && f[3].ends_with('"'),
            "{row}"
        );
    }
}

/// A closed box fixes the pressure only up to a constant; the grains' friction is measured from
/// the ambient's hydrostatic pressure, so the level must come from the ambient, not from the
/// projection's pinned cell (the bottom corner of the column). The dry collapse a = 0.5 at 16
/// cells over H_i with its top closed (free-slip) runs out as with the open top (measured: r =
/// 0.6673 closed against 0.6728 open; before the gauge the closed box gave 0.4921: 27 % short).
#[test]
fn a_closed_box_collapses_as_an_open_one() {
    let run = |top: &str| {
        let r = common::run_scene(
            "validation/dry_collapse/collapse_a0.5.toml",
            &["mesh.refine=1", &format!("boundary.top={top}")],
        );
        r.summary.collapse.expect("collapse summary").runout
    };
    let open = run("\"outlet\"");
    let closed = run("\"free_slip\"");
    println!("r open {open:.4}, closed {closed:.4}");
    assert!(
        (closed / open - 1.0).abs() < 0.02,
        "closed box r = {closed}, open r = {open}"
    );
}
