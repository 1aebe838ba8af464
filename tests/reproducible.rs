//! A run is bit-reproducible: the same scene run twice on the same machine with the same number
//! of threads writes the same diagnostics.csv, to the last digit, apart from the wall-clock
//! column. The solvers' choices (when to refresh a reused Cholesky factor, when to cut a solve
//! off) are made from operation counts, not from measured seconds; with measured seconds the
//! near-jammed hard case took 121 to 135 steps from one run to the next
//! (validation/twophase/README.md, finding 16).

mod common;

use common::{csv_without_wall, load_and_run};

fn same_twice(scene: &str, overrides: &[&str]) {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (_, s1, d1) = load_and_run(scene, ov.clone());
    let (_, s2, d2) = load_and_run(scene, ov);
    assert!(
        s1.completed && s2.completed,
        "{} / {}",
        s1.stop_reason,
        s2.stop_reason
    );
    let (a, b) = (
        csv_without_wall(&d1.path().join("diagnostics.csv")),
        csv_without_wall(&d2.path().join("diagnostics.csv")),
    );
    assert!(a.len() > 10, "{scene}: only {} rows", a.len());
    assert_same_rows(&a, &b, scene);
    eprintln!("{scene}: two runs of {} steps, identical", s1.steps);
}

/// The two runs' diagnostics.csv rows are the same, to the last digit.
fn assert_same_rows(a: &[String], b: &[String], what: &str) {
    if let Some(k) = (0..a.len().min(b.len())).find(|&k| a[k] != b[k]) {
        panic!(
            "{what}: the runs differ from row {k} of diagnostics.csv:\n{}\n{}",
            a[k], b[k]
        );
    }
    assert_eq!(a.len(), b.len(), "{what}: {} and {} rows", a.len(), b.len());
}

#[test]
fn a_two_phase_run_is_bit_reproducible() {
    // the near-jammed hard case, where the contact set is most sensitive
    same_twice(
        "validation/collapse003/collapse003.toml",
        &[
            "time.t_end=0.2",
            "initial.phi=[{x=[0.0,0.064],y=[0.0,0.032],value=0.6392}]",
            "mesh.x.cells=48",
            "mesh.y.cells=13",
            "output.vtk=false",
        ],
    );
}

#[test]
fn a_dry_run_is_bit_reproducible() {
    same_twice(
        "validation/dry_collapse/collapse_a0.5.toml",
        &["mesh.refine=1", "time.t_end=0.5", "output.vtk=false"],
    );
}

/// The diagnostics rows (one a step) of `scene` run with the output spacing `every`.
fn rows_with_outputs(scene: &str, overrides: &[&str], every: &str, land: bool) -> Vec<String> {
    let mut ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ov.push(format!("output.every={every}"));
    ov.push(format!("output.land={land}"));
    let (_, s, d) = load_and_run(scene, ov);
    assert!(s.completed, "{scene}: {}", s.stop_reason);
    let rows = csv_without_wall(&d.path().join("diagnostics.csv"));
    assert!(rows.len() > 10, "{scene}: only {} rows", rows.len());
    rows
}

/// With `output.land = false` the steps do not depend on the output times: two runs with
/// snapshots every 0.01 s and every 0.05 s write the same diagnostics.csv to the last digit. With
/// the default landing they do not (the steps are cut to the output times), which shows that
/// the comparison can fail.
fn independent_of_output_times(scene: &str, overrides: &[&str]) {
    let fine = rows_with_outputs(scene, overrides, "0.01", false);
    let coarse = rows_with_outputs(scene, overrides, "0.05", false);
    assert_same_rows(&fine, &coarse, &format!("{scene} without landing"));
    let fine_l = rows_with_outputs(scene, overrides, "0.01", true);
    let coarse_l = rows_with_outputs(scene, overrides, "0.05", true);
    assert!(
        fine_l != coarse_l,
        "{scene}: with landing the two spacings gave the same steps"
    );
    eprintln!(
        "{scene}: {} steps without landing whatever the output times; with landing {} and {}",
        fine.len(),
        fine_l.len(),
        coarse_l.len()
    );
}

#[test]
fn a_two_phase_run_without_landing_does_not_depend_on_its_output_times() {
    independent_of_output_times(
        "validation/collapse003/collapse003.toml",
        &[
            "time.t_end=0.2",
            "mesh.x.cells=48",
            "mesh.y.cells=13",
            "output.vtk=false",
        ],
    );
}

#[test]
fn a_dry_run_without_landing_does_not_depend_on_its_output_times() {
    independent_of_output_times(
        "validation/dry_collapse/collapse_a0.5.toml",
        &["mesh.refine=1", "time.t_end=0.3", "output.vtk=false"],
    );
}
