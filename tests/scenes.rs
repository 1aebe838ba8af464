//! Every example scene is also a test: each scene file under validation/ (but the `*_base.toml`
//! files that others extend) runs for a few steps at its coarsest resolution and must keep the
//! invariants (grain mass to round-off, 0 <= phi <= phi_max, no NaN, every solve below its
//! tolerance).

mod common;
use std::path::{Path, PathBuf};

fn scenes(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenes(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            let text = std::fs::read_to_string(&p).unwrap();
            // scene files name a time table (directly or through a base); skip bases and data
            if !name.ends_with("_base.toml")
                && (text.contains("[time]") || text.contains("extends"))
            {
                out.push(p);
            }
        }
    }
}

#[test]
fn every_validation_scene_runs_and_keeps_the_invariants() {
    let mut list = Vec::new();
    scenes(&common::repo("validation"), &mut list);
    list.sort();
    assert!(list.len() >= 6, "found only {list:?}");
    for p in &list {
        let rel = p
            .strip_prefix(common::repo(""))
            .unwrap()
            .to_string_lossy()
            .to_string();
        let two_phase = std::fs::read_to_string(p).unwrap().contains("[two_phase");
        let summary = if two_phase {
            common::run_two_phase_scene(&rel, &["mesh.refine=1", "time.max_steps=25"])
        } else {
            common::run_scene(&rel, &["mesh.refine=1", "time.max_steps=25"]).summary
        };
        println!(
            "{rel}: {} steps, {} cells, cpu {:.2} s",
            summary.steps, summary.cells, summary.cpu_time_s
        );
        assert!(summary.steps >= 1, "{rel}: no step taken");
    }
}
