//! The dry column collapses at three resolutions against the Gerris peer
//! (validation/dry_collapse/README.md): a = 0.5 and 1 at 16, 32, 64 cells over H_i, a = 2 at 32,
//! 64, 128. Slow (about 6 CPU minutes):
//! `cargo test --release --test validation_collapse -- --ignored --nocapture`.
//!
//! Reference: Gerris (Lagrée, Staron & Popinet 2011, the same set-up and post-processing
//! definitions) at its finest usable level, validation/dry_collapse/gerris/results.jsonl:
//! a = 0.5 at 64 cells over H_i (its 128 run re-mobilised after t_stop), a = 1 and 2 at 128.
//! Checked at the finest of the three: the run-out within 3 % and the final height within 1 % of
//! Gerris (the two codes' converged run-outs differ by 0.6-3 %, see the README), t_stop within
//! 5 %; the run-out's change over the last refinement smaller than 3 % of r (a resolved run);
//! every run keeps the invariants (grain mass, phi bounds, residuals).

mod common;

/// (r, H_f/L_i, t_stop) of Gerris at its finest usable level.
fn gerris(a: &str) -> (f64, f64, f64) {
    let text =
        std::fs::read_to_string(common::repo("validation/dry_collapse/gerris/results.jsonl"))
            .expect("gerris results");
    let (a_val, level) = match a {
        "0.5" => (0.5, 9),
        "1" => (1.0, 9),
        "2" => (2.0, 9),
        _ => unreachable!(),
    };
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["a"].as_f64() == Some(a_val) && v["level"].as_u64() == Some(level) {
            return (
                v["runout_r_one_grain_interp"].as_f64().unwrap(),
                v["H_f"].as_f64().unwrap(),
                v["t_stop"].as_f64().unwrap(),
            );
        }
    }
    panic!("no Gerris result for a = {a}, level {level}");
}

/// Run `a` at the three refinements (with extra overrides) and check the finest against Gerris.
fn check(a: &str, refines: [u32; 3], extra: &[&str]) {
    let (r_g, h_g, t_g) = gerris(a);
    let mut rows = Vec::new();
    for refine in refines {
        let mut ov = vec![
            format!("mesh.refine={refine}"),
            "output.every=1.0".to_string(),
        ];
        ov.extend(extra.iter().map(|s| s.to_string()));
        let ov: Vec<&str> = ov.iter().map(|s| s.as_str()).collect();
        let run = common::run_scene(&format!("validation/dry_collapse/collapse_a{a}.toml"), &ov);
        let c = run.summary.collapse.clone().expect("collapse summary");
        println!(
            "a = {a}, {} cells/H_i: r = {:.4} H_f = {:.4} t_stop = {:.3} t95 = {:.3} steps {} CPU {:.1} s",
            16 * refine,
            c.runout,
            c.final_height,
            c.t_stop,
            c.t95,
            run.summary.steps,
            run.summary.cpu_time_s
        );
        rows.push(c);
    }
    let fine = &rows[2];
    println!("Gerris: r = {r_g:.4} H_f = {h_g:.4} t_stop = {t_g:.3}");
    let dr = (fine.runout - r_g).abs() / r_g;
    assert!(
        dr < 0.03,
        "a = {a}: r = {} vs Gerris {r_g}: {dr:.3}",
        fine.runout
    );
    let dh = (fine.final_height - h_g).abs() / h_g;
    assert!(
        dh < 0.01,
        "a = {a}: H_f = {} vs Gerris {h_g}",
        fine.final_height
    );
    let dt = (fine.t_stop - t_g).abs() / t_g;
    assert!(
        dt < 0.05,
        "a = {a}: t_stop = {} vs Gerris {t_g}",
        fine.t_stop
    );
    let change = (rows[2].runout - rows[1].runout).abs() / rows[2].runout;
    assert!(
        change < 0.03,
        "a = {a}: r changed by {change:.3} between the two finest grids"
    );
}

#[test]
#[ignore = "slow: run with --ignored"]
fn dry_collapse_a05_against_gerris() {
    check("0.5", [1, 2, 4], &[]);
}

#[test]
#[ignore = "slow: run with --ignored"]
fn dry_collapse_a1_against_gerris() {
    check("1", [1, 2, 4], &[]);
}

#[test]
#[ignore = "slow: run with --ignored"]
fn dry_collapse_a2_against_gerris() {
    // the tall column's thin front needs 128 cells over H_i to be resolved to 3 % (r changes by
    // 3.1 % from 32 to 64: validation/dry_collapse/README.md). This test fails: r at 128/H_i is
    // 3.2-3.3 % above Gerris's (validation/README.md, the a = 2 row: the open item of the gap
    // between the two codes); its 3 % tolerance stays that of the other aspect ratios
    check("2", [2, 4, 8], &[]);
}
