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
    if let Some(k) = (0..a.len().min(b.len())).find(|&k| a[k] != b[k]) {
        panic!(
            "{scene}: the runs differ from row {k} of diagnostics.csv ({} and {} steps):\n{}\n{}",
            s1.steps, s2.steps, a[k], b[k]
        );
    }
    assert_eq!(
        a.len(),
        b.len(),
        "{scene}: {} and {} rows",
        a.len(),
        b.len()
    );
    eprintln!("{scene}: two runs of {} steps, identical", s1.steps);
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
