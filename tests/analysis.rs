//! `jackson2d analyse`: the definitions on synthetic fields with known answers (deposit slopes of
//! a triangle and a trapezoid, the centre of mass of known columns and the models of 003 eq. 3.1,
//! log binning of a power law, the DEM distance, the stage split, the DEM CSV reader), and end to
//! end on a small dry collapse and two small two-phase runs, checked against the run's own
//! summary.json and diagnostics.csv.

mod common;

use jackson2d::analysis::dem::{DemCurve, distance, fit_003_csv, parse_dem};
use jackson2d::analysis::deposit::{Shape, com_trapezoid, com_triangle, deposit, top_slope};
use jackson2d::analysis::regions::{slope_break, stages};
use jackson2d::analysis::rheology::{Bin, LocalRheology, NumberKind, log_bins};
use jackson2d::analysis::{Options, analyse, centre_of_mass};
use jackson2d::diagnostics::layer_thickness;
use jackson2d::field::CellField;
use jackson2d::grid::Grid;
use std::path::{Path, PathBuf};

/// phi = 1 under the profile `top(x)` with exact area fractions in the cut cells (sampled finely
/// in y), on `nx` x `ny` cells of [0, lx] x [0, ly].
fn pile(lx: f64, ly: f64, nx: usize, ny: usize, top: impl Fn(f64) -> f64) -> (Grid, CellField) {
    let g = Grid::uniform(lx, ly, nx, ny, false).unwrap();
    let mut phi = CellField::zeros(&g);
    for j in 0..ny {
        for i in 0..nx {
            // the column's mean of top(x) over the cell is top at the centre for a linear top;
            // the cell fraction is then exact
            let h = top(g.x.c(i));
            let (y0, y1) = (g.y.node(j), g.y.node(j + 1));
            phi.set(i, j, ((h - y0) / (y1 - y0)).clamp(0.0, 1.0));
        }
    }
    (g, phi)
}

#[test]
fn triangular_deposit_has_its_slope() {
    // h = 0.5 (1 - x / L), the toe L = 1.5025 on a column centre (the front is found between
    // centres): tan alpha = 0.5 / L, highest point at the wall
    let l = 1.5025;
    let (g, phi) = pile(3.0, 1.0, 600, 200, |x| (0.5 * (1.0 - x / l)).max(0.0));
    let h = layer_thickness(&g, &phi, 1.0);
    let d = 1e-9;
    let dep = deposit(&g, &h, d);
    assert_eq!(dep.shape, Shape::Triangular, "{dep:?}");
    assert!((dep.tan_alpha - 0.5 / l).abs() < 1e-9, "{dep:?}");
    assert!((dep.tan_alpha_t - 0.5 / l).abs() < 1e-9, "{dep:?}");
    assert!((dep.l_f - l).abs() < 1e-6, "{dep:?}");
}

#[test]
fn trapezoidal_deposit_has_its_slopes() {
    // flat top 0.4 high to L_b = 0.7025, then a slope 0.5 to L_f = 1.5025 (a column centre)
    let top = |x: f64| {
        if x < 0.7025 {
            0.4
        } else {
            (0.4 - 0.5 * (x - 0.7025)).max(0.0)
        }
    };
    let (g, phi) = pile(3.0, 1.0, 600, 200, top);
    let h = layer_thickness(&g, &phi, 1.0);
    let dep = deposit(&g, &h, 1e-9);
    assert_eq!(dep.shape, Shape::Trapezoidal, "{dep:?}");
    assert!((dep.l_b - 0.7025).abs() < 1e-9, "L_b {dep:?}");
    // (the front sits at h = d = 1e-9, 2e-9 short of the toe)
    assert!((dep.tan_alpha - 0.5).abs() < 1e-8, "{dep:?}");
    assert!((dep.tan_alpha_t - 0.5).abs() < 1e-9, "{dep:?}");
    // a concave profile: steeper near the top than on average
    let concave = |x: f64| {
        if x < 0.5 {
            0.4
        } else if x < 0.7 {
            0.4 - 0.8 * (x - 0.5)
        } else {
            (0.24 - 0.2 * (x - 0.7)).max(0.0)
        }
    };
    let (g, phi) = pile(3.0, 1.0, 600, 200, concave);
    let h = layer_thickness(&g, &phi, 1.0);
    let s = top_slope(&g, &h, 1e-9);
    assert!((s - 0.8).abs() < 1e-9, "top slope {s}");
    let dep = deposit(&g, &h, 1e-9);
    assert!((dep.l_b - 0.5).abs() < 1e-9, "{dep:?}");
    assert!(dep.tan_alpha < dep.tan_alpha_t);
}

#[test]
fn centre_of_mass_of_known_columns_and_the_models() {
    // the initial column: xi = eta = 0
    let (g, phi) = pile(2.0, 1.0, 200, 100, |x| if x < 1.0 { 0.5 } else { 0.0 });
    let (xg, yg) = centre_of_mass(&g, phi.as_slice());
    assert!(
        (xg - 0.5).abs() < 1e-12 && (yg - 0.25).abs() < 1e-12,
        "{xg} {yg}"
    );
    // a trapezoid of height H_i = 0.5 and the column's area (L_b + L = 2 L_i) lies on eq. 3.1a
    for s in [0.2, 0.6, 1.0, 1.6] {
        let lb = 1.0 - s / 2.0;
        let (g, phi) = pile(3.0, 1.0, 1200, 400, |x| {
            if x < lb {
                0.5
            } else {
                (0.5 * (1.0 - (x - lb) / s)).max(0.0)
            }
        });
        let (xg, yg) = centre_of_mass(&g, phi.as_slice());
        let (xi, eta) = (2.0 * xg - 1.0, (2.0 * yg - 0.5) / 0.5);
        assert!((xi - s * s / 12.0).abs() < 1e-4, "s {s}: xi {xi}");
        assert!(
            (eta - com_trapezoid(xi)).abs() < 1e-3,
            "s {s}: {eta} vs {}",
            com_trapezoid(xi)
        );
    }
    // a triangle of the column's area (H L = 2 H_i L_i) lies on eq. 3.1b
    for hh in [0.5, 0.4, 0.25] {
        let l = 1.0 / hh;
        let (g, phi) = pile(5.0, 1.0, 2000, 400, |x| (hh * (1.0 - x / l)).max(0.0));
        let (xg, yg) = centre_of_mass(&g, phi.as_slice());
        let (xi, eta) = (2.0 * xg - 1.0, (2.0 * yg - 0.5) / 0.5);
        assert!(
            (eta - com_triangle(xi)).abs() < 2e-3,
            "H {hh}: {eta} vs {}",
            com_triangle(xi)
        );
    }
    // the two models meet where the flat top vanishes
    assert!((com_trapezoid(1.0 / 3.0) - com_triangle(1.0 / 3.0)).abs() < 1e-15);
    assert!(com_trapezoid(0.5).is_nan());
}

fn locals(xs: &[f64], f: impl Fn(f64) -> f64) -> Vec<LocalRheology> {
    xs.iter()
        .map(|&x| LocalRheology {
            phi: f(x),
            mu: 2.0 * f(x),
            tan_psi: 0.0,
            i: x,
            j: x,
            k: x,
        })
        .collect()
}

#[test]
fn log_bins_of_a_power_law() {
    // X uniform in log over [1e-4, 1e-1], 4 bins per decade, 500 samples per bin at the
    // midpoints of equal log slices: the bin mean of X^p is the analytic log-average
    let per = 500;
    let xs: Vec<f64> = (0..12 * per)
        .map(|k| 10f64.powf(-4.0 + (k as f64 + 0.5) / (4.0 * per as f64)))
        .collect();
    let p = 0.5;
    let ls = locals(&xs, |x| x.powf(p));
    let bins = log_bins(&xs, &ls, 4);
    assert_eq!(bins.len(), 12);
    for b in &bins {
        assert_eq!(b.count, per);
        let exact = (b.hi.powf(p) - b.lo.powf(p)) / (p * (b.hi / b.lo).ln());
        assert!((b.phi - exact).abs() < 1e-6 * exact, "{b:?} vs {exact}");
        assert!((b.mu - 2.0 * exact).abs() < 2e-6 * exact);
        assert!((b.x.log10() - 0.5 * (b.lo.log10() + b.hi.log10())).abs() < 1e-9);
        // the standard deviation of X^p over a log-uniform bin
        let m2 = (b.hi.powf(2.0 * p) - b.lo.powf(2.0 * p)) / (2.0 * p * (b.hi / b.lo).ln());
        let sd = (m2 - exact * exact).sqrt();
        assert!((b.phi_std - sd).abs() < 1e-3 * sd, "{} vs {sd}", b.phi_std);
    }
    // non-positive numbers are left out
    let bins = log_bins(&[0.0, -1.0, 1e-3], &locals(&[0.0, -1.0, 1e-3], |x| x), 4);
    assert_eq!(bins.len(), 1);
    assert_eq!(bins[0].count, 1);
}

fn curve(x: &[f64], phi: &[f64], mu: &[f64]) -> DemCurve {
    DemCurve {
        file: PathBuf::from("test.csv"),
        number: NumberKind::K,
        x: x.to_vec(),
        phi: phi.to_vec(),
        mu: mu.to_vec(),
        weight: None,
        phi_err: None,
        mu_err: None,
        comments: Vec::new(),
    }
}

fn bins_of(c: &DemCurve, dphi: f64, dmu: f64, count: usize) -> Vec<Bin> {
    (0..c.x.len())
        .map(|k| Bin {
            lo: c.x[k] / 1.1,
            hi: c.x[k] * 1.1,
            x: c.x[k],
            count,
            phi: c.phi[k] + dphi,
            phi_std: 0.0,
            mu: c.mu[k] + dmu,
            mu_std: 0.0,
            tan_psi: 0.0,
            tan_psi_std: 0.0,
            mu_minus_tan_psi: c.mu[k] + dmu,
            mu_minus_tan_psi_std: 0.0,
        })
        .collect()
}

#[test]
fn dem_distance_is_zero_against_itself_and_the_shift_for_a_shifted_curve() {
    let x = [1e-4, 1e-3, 1e-2, 1e-1];
    let phi = [0.59, 0.585, 0.57, 0.53];
    let mu = [0.25, 0.28, 0.35, 0.5];
    let c = curve(&x, &phi, &mu);
    let d = distance(&bins_of(&c, 0.0, 0.0, 7), &c);
    assert_eq!(d.bins_compared, 4);
    assert_eq!(d.rms_phi, 0.0);
    assert_eq!(d.rms_mu, 0.0);
    let d = distance(&bins_of(&c, 0.01, -0.03, 7), &c);
    assert!(
        (d.rms_phi - 0.01).abs() < 1e-12 && (d.rms_mu - 0.03).abs() < 1e-12,
        "{d:?}"
    );
    // interpolation in log X: a bin half way (in log) between two DEM points
    let mut b = bins_of(&c, 0.0, 0.0, 1);
    b.truncate(1);
    b[0].x = 10f64.powf(-3.5);
    b[0].phi = 0.5875 + 0.002;
    let d = distance(&b, &c);
    assert!((d.bins[0].phi_dem - 0.5875).abs() < 1e-12 && (d.rms_phi - 0.002).abs() < 1e-12);
    // weights: count times the DEM weight; uncertainty: the normalised distance
    let mut cw = c.clone();
    cw.weight = Some(vec![1.0, 1.0, 0.0, 0.0]);
    cw.phi_err = Some(vec![0.005; 4]);
    let mut b = bins_of(&cw, 0.01, 0.0, 3);
    b[2].phi += 0.5; // weight 0: does not count
    let d = distance(&b, &cw);
    assert!((d.rms_phi - 0.01).abs() < 1e-12, "{d:?}");
    assert!((d.chi_phi.unwrap() - 2.0).abs() < 1e-12, "{d:?}");
    assert!(d.chi_mu.is_none());
    // bins outside the DEM range are counted, not compared
    let mut b = bins_of(&c, 0.0, 0.0, 1);
    b[0].x = 1e-6;
    assert_eq!(distance(&b, &c).bins_outside, 1);
}

#[test]
fn dem_csv_errors_name_the_line_and_the_column() {
    let f = Path::new("dem.csv");
    let ok = "#number=K\nnumber,phi,mu\n1e-3,0.58,0.3\n1e-2,0.57,0.35\n";
    let c = parse_dem(ok, f, None).unwrap();
    assert_eq!(c.number, NumberKind::K);
    assert_eq!(c.x, vec![1e-3, 1e-2]);
    let e = |text: &str, n: Option<NumberKind>| parse_dem(text, f, n).unwrap_err().to_string();
    let m = e(
        "#number=K\nnumber,phi,mu\n1e-3,0.58,0.3\n1e-2,abc,0.35\n",
        None,
    );
    assert!(
        m.contains("dem.csv") && m.contains("line 4, column 2 (`phi`)") && m.contains("abc"),
        "{m}"
    );
    let m = e("#number=K\nnumber,phi,mu,colour\n", None);
    assert!(
        m.contains("line 2, column 4: unknown column `colour`"),
        "{m}"
    );
    let m = e("#number=K\nnumber,mu\n1,0.3\n2,0.4\n", None);
    assert!(m.contains("no column `phi`"), "{m}");
    let m = e("number,phi,mu\n1e-3,0.58,0.3\n1e-2,0.57,0.35\n", None);
    assert!(m.contains("#number=K"), "{m}");
    let m = e(ok, Some(NumberKind::J));
    assert!(m.contains("disagrees"), "{m}");
    let m = e(
        "#number=K\nnumber,phi,mu\n-1,0.58,0.3\n1e-2,0.57,0.35\n",
        None,
    );
    assert!(
        m.contains("line 3, column 1 (`number`)") && m.contains("> 0"),
        "{m}"
    );
    let m = e(
        "#number=K\nnumber,phi,mu\n1e-2,0.58,0.3\n1e-2,0.57,0.35\n",
        None,
    );
    assert!(m.contains("lines 3 and 4"), "{m}");
    let m = e("#number=K\nnumber,phi,mu\n1e-2,0.58\n", None);
    assert!(m.contains("line 3: 2 values"), "{m}");
    let m = e("#number=X\n", None);
    assert!(m.contains("line 1"), "{m}");
    // unsorted rows are sorted; --dem-number names the number when the file does not
    let c = parse_dem(
        "number,phi,mu\n1e-2,0.57,0.35\n1e-3,0.58,0.3\n",
        f,
        Some(NumberKind::J),
    )
    .unwrap();
    assert_eq!(c.number, NumberKind::J);
    assert_eq!(c.phi, vec![0.58, 0.57]);
}

/// validation/collapse003/dem_fit_003.csv is what `fit_003_csv` writes (regenerate with
/// JACKSON2D_WRITE_DEM_FIT=1), and it reads back as a K curve on 003's eq. 4.3.
#[test]
fn dem_fit_file_is_up_to_date() {
    let path = common::repo("validation/collapse003/dem_fit_003.csv");
    let text = fit_003_csv();
    if std::env::var("JACKSON2D_WRITE_DEM_FIT").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &text).unwrap();
    }
    let on_disk = std::fs::read_to_string(&path).unwrap();
    assert_eq!(on_disk, text, "{} is stale: regenerate it", path.display());
    let c = parse_dem(&on_disk, &path, None).unwrap();
    assert_eq!(c.number, NumberKind::K);
    assert!(c.comments[0].contains("NOT DEM DATA"));
    let k = c.x.iter().position(|&x| (x - 1e-2).abs() < 1e-12).unwrap();
    assert!((c.phi[k] - (0.592 - 0.18 * 0.1)).abs() < 1e-6);
    assert!((c.mu[k] - (0.24 + 0.6 / (0.2 / 0.1 + 1.0))).abs() < 1e-6);
}

#[test]
fn stage_split_by_each_criterion() {
    let t: Vec<f64> = (1..=30).map(|k| k as f64).collect();
    // dense: a delay, a sudden rise of <K>, <phi> falls then rises: (.0), minimum of <phi>
    let k: Vec<f64> = t
        .iter()
        .map(|&t| {
            if t < 10.0 {
                1e-6
            } else {
                (-(t - 12.0f64).powi(2) / 20.0).exp()
            }
        })
        .collect();
    let phi: Vec<f64> = t
        .iter()
        .map(|&t| 0.6 + 1e-3 * (t - 18.0).powi(2) / 10.0)
        .collect();
    let s = stages(&t, &k, &phi, true);
    assert!(s.stage_0 && s.t_0 > 9.0 && s.t_0 < 11.0, "{s:?}");
    assert_eq!(s.t_ii, 18.0, "{s:?}");
    assert_eq!(s.label(5.0), "0");
    assert_eq!(s.label(15.0), "i");
    assert_eq!(s.label(20.0), "ii");
    // loose: <K> at once, <phi> rising with a break of slope in ln t at t = 8
    let k: Vec<f64> = t.iter().map(|&t| 1.0 / t).collect();
    let phi: Vec<f64> = t
        .iter()
        .map(|&t| {
            0.57 + if t < 8.0 {
                0.01 * t.ln()
            } else {
                0.01 * 8f64.ln() + 0.001 * (t / 8.0).ln()
            }
        })
        .collect();
    let s = stages(&t, &k, &phi, true);
    assert!(!s.stage_0, "{s:?}");
    assert!((s.t_ii - 8.0).abs() < 1e-9, "{s:?}");
    // dry: the peak of <K>
    let k: Vec<f64> = t.iter().map(|&t| t * (-t / 5.0).exp()).collect();
    let s = stages(&t, &k, &vec![1.0; 30], false);
    assert_eq!(s.t_ii, 5.0);
    assert!(s.criterion.contains("peak"));
    // the two-segment fit finds an exact break
    let x: Vec<f64> = (0..10).map(|k| k as f64).collect();
    let y: Vec<f64> = x
        .iter()
        .map(|&x| if x < 6.0 { x } else { 6.0 + 0.1 * (x - 6.0) })
        .collect();
    assert_eq!(slope_break(&x, &y), Some(6.0));
}

/// Run `scene` (relative to the repository) with overrides into a temporary directory (with
/// its snapshots).
fn run_into(
    scene: &str,
    overrides: &[&str],
) -> (jackson2d::simulation::Summary, tempfile::TempDir) {
    let (_, s, dir) =
        common::load_and_run(scene, overrides.iter().map(|s| s.to_string()).collect());
    (s, dir)
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "{}", path.display());
    }
    (header, rows)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

const OUTPUTS: [&str; 10] = [
    "analysis.json",
    "report.md",
    "profiles.csv",
    "static.csv",
    "front.csv",
    "com.csv",
    "moving.csv",
    "rheology_scatter.csv",
    "rheology_binned.csv",
    "model_curves.csv",
];

#[test]
fn dry_collapse_end_to_end() {
    let (summary, dir) = run_into(
        "validation/dry_collapse/collapse_a0.5.toml",
        &["mesh.refine=1"],
    );
    let c = summary.collapse.clone().unwrap();
    let opts = Options {
        dem: Some(common::repo("validation/collapse003/dem_fit_003.csv")),
        ..Options::default()
    };
    let a = analyse(dir.path(), &opts).unwrap();
    let out = dir.path().join("analysis");
    for f in OUTPUTS.iter().chain(&["dem_distance.csv", "report.json"]) {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // r and T_95 are the run's own: the same definitions on the same rows of diagnostics.csv
    assert!(
        (a.arrest.runout - c.runout).abs() < 1e-12,
        "{} vs {}",
        a.arrest.runout,
        c.runout
    );
    assert!(
        (a.arrest.t95 - c.t95).abs() < 1e-12,
        "{} vs {}",
        a.arrest.t95,
        c.t95
    );
    assert_eq!(a.arrest.t_stop, c.t_stop);
    let j = json(&out.join("analysis.json"));
    assert_eq!(j["arrest"]["runout"].as_f64().unwrap(), c.runout);
    assert!(j["summary_check"]["runout_diff"].as_f64().unwrap().abs() < 1e-12);
    // the front from the snapshots (read back through vtkio) is the run's, at every snapshot
    assert!(
        j["front_check_max_abs_diff"].as_f64().unwrap() < 1e-12,
        "{}",
        j["front_check_max_abs_diff"]
    );
    // the deposit of the snapshot at t_stop: the same front and height as summary.json
    let dep = &j["deposit"];
    assert!((dep["runout"].as_f64().unwrap() - c.runout).abs() < 1e-12);
    assert!((dep["H_f_over_L_i"].as_f64().unwrap() - c.final_height).abs() < 1e-12);
    // summary's slope takes L_b at the plateau end: within a few per cent of ours
    let ta = dep["tan_alpha"].as_f64().unwrap();
    assert!(
        (ta - c.deposit_slope).abs() < 0.05 * c.deposit_slope,
        "{ta} vs {}",
        c.deposit_slope
    );
    let tt = dep["tan_alpha_t"].as_f64().unwrap();
    assert!(tt > 0.2 && tt < 0.7, "tan alpha_t {tt}");
    assert!(j["time_scales"]["T_v"].is_null(), "a dry run has no T_v");
    let t_i = (2.0f64 * 1.0 * 0.5 / (0.999 * 1.0)).sqrt();
    assert!((j["time_scales"]["T_i"].as_f64().unwrap() - t_i).abs() < 1e-12);
    // ten sampling snapshots in (0, T_95]
    let st = j["rheology"]["sample_times"].as_array().unwrap();
    assert_eq!(st.len(), 10);
    assert!(st.iter().all(|t| t.as_f64().unwrap() <= c.t95 + 0.05));
    // the column: xi = eta = 0 at t = 0, and the centre of mass moves out and down
    let (h, rows) = read_csv(&out.join("com.csv"));
    let ix = h.iter().position(|s| s == "xi").unwrap();
    let ie = h.iter().position(|s| s == "eta").unwrap();
    let v = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
    assert!(v(&rows[0], ix).abs() < 1e-12 && v(&rows[0], ie).abs() < 1e-12);
    let last = rows.last().unwrap();
    assert!(v(last, ix) > 0.05 && v(last, ie) < -0.02);
    // the profiles: every snapshot, every column; the grain volume is conserved in them
    let (_, prof) = read_csv(&out.join("profiles.csv"));
    assert_eq!(prof.len(), a.rows.len() * a.run.grid.nx());
    // the coarse-grained friction of the mu(I) law: between mu_s and mu_2 where the grains flow
    let binned = a.bins_in(NumberKind::I);
    assert!(!binned.is_empty());
    for b in binned.iter().filter(|b| b.count >= 20 && b.x > 1e-3) {
        assert!(b.mu > 0.3 && b.mu < 0.6, "{b:?}");
    }
    // the static core at the left wall survives to T_95, and the moving region is not empty
    assert!(a.h_static[1] > 0.1, "h_s near the wall {}", a.h_static[1]);
    assert!(a.moving.iter().any(|m| m.area > 0.0));
    assert!(a.stages.t_ii.is_finite() && a.stages.criterion.contains("peak"));
    // the DEM comparison ran on the bins in K and is written to the report
    let d = a.dem.as_ref().unwrap();
    assert_eq!(d.number, NumberKind::K);
    assert!(d.bins_compared > 0 && d.rms_mu.is_finite() && d.rms_phi > 0.3);
    let rj = json(&out.join("report.json"));
    assert_eq!(rj["rms_mu"].as_f64().unwrap(), d.rms_mu);
    assert_eq!(rj["bins"].as_array().unwrap().len(), d.bins_compared);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("DEM comparison") && md.contains("dem_fit_003.csv"));
    // --out elsewhere; a second analysis gives the same numbers
    let other = dir.path().join("elsewhere");
    let b = analyse(
        dir.path(),
        &Options {
            out: Some(other.clone()),
            ..Options::default()
        },
    )
    .unwrap();
    assert!(other.join("analysis.json").is_file());
    assert_eq!(b.arrest.t95, a.arrest.t95);
    assert_eq!(b.samples.len(), a.samples.len());
}

#[test]
fn killed_run_and_bad_input() {
    // a run stopped early (max_steps) without its summary.json: still analysed
    let (_s, dir) = run_into(
        "validation/dry_collapse/collapse_a0.5.toml",
        &["mesh.refine=1", "time.max_steps=40", "output.every=0.05"],
    );
    std::fs::remove_file(dir.path().join("summary.json")).unwrap();
    // a torn last line of diagnostics.csv, as a kill leaves it
    let p = dir.path().join("diagnostics.csv");
    let mut text = std::fs::read_to_string(&p).unwrap();
    text.push_str("1.5,0.01");
    std::fs::write(&p, text).unwrap();
    let a = analyse(dir.path(), &Options::default()).unwrap();
    assert!(a.run.summary.is_none());
    assert!(a.arrest.t_stop.is_nan() && a.arrest.t95.is_nan());
    assert!(dir.path().join("analysis/report.md").is_file());
    // errors name the file
    let e = analyse(&dir.path().join("nowhere"), &Options::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("nowhere"), "{e}");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "#number=K\nnumber,phi,mu\n1,2,3\n").unwrap();
    let e = analyse(
        dir.path(),
        &Options {
            dem: Some(bad),
            ..Options::default()
        },
    )
    .err()
    .unwrap();
    assert!(
        e.to_string().contains("bad.csv") && e.to_string().contains("line 3"),
        "{e}"
    );
    std::fs::write(dir.path().join("snapshots/snap_00001.vtu"), "not xml").unwrap();
    let e = analyse(dir.path(), &Options::default()).err().unwrap();
    assert!(e.to_string().contains("snap_00001.vtu"), "{e}");
    // the binary: exit status 2 with the file in the message
    let bin = env!("CARGO_BIN_EXE_jackson2d");
    let o = std::process::Command::new(bin)
        .args(["analyse", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("snap_00001.vtu"));
}

/// The tiny two-phase column of validation/collapse003 (a Rondon-like loose column at 25 x 8
/// cells) and the settling box: the two-phase fields read back, T_v and St, the front against
/// diagnostics.csv, the stages and the tan psi of the samples.
#[test]
fn two_phase_runs_end_to_end() {
    let (_s, dir) = run_into("validation/collapse003/loose_column_tiny.toml", &[]);
    let opts = Options {
        dem: Some(common::repo("validation/collapse003/dem_fit_003.csv")),
        ..Options::default()
    };
    let a = analyse(dir.path(), &opts).unwrap();
    let out = dir.path().join("analysis");
    for f in OUTPUTS {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let j = json(&out.join("analysis.json"));
    assert_eq!(j["kind"], "two_phase");
    let (eta, h_i, d, drho, g) = (0.01212, 0.048, 225e-6, 1490.0, 9.81);
    let t_v = 18.0 * eta * h_i / (drho * g * d * d);
    assert!((j["time_scales"]["T_v"].as_f64().unwrap() - t_v).abs() < 1e-9 * t_v);
    let st = (2500.0 * drho * g * d * d * d).sqrt() / (18.0 * 2f64.sqrt() * eta);
    assert!((j["time_scales"]["St"].as_f64().unwrap() - st).abs() < 1e-9 * st);
    assert!(j["front_check_max_abs_diff"].as_f64().unwrap() < 1e-12);
    assert!((a.column.phi_i - 0.55).abs() < 1e-12);
    assert!(!j["model_5_3"].is_null());
    assert!(
        a.samples.iter().any(|s| s.local.tan_psi != 0.0),
        "tan psi read from the snapshots"
    );
    assert!(a.stages.t_ii.is_finite(), "{:?}", a.stages);
    assert!(a.dem.as_ref().unwrap().bins_compared > 0);

    // the settling box: no [collapse] (the column from the first snapshot), nothing flows out
    let (_s, dir) = run_into("validation/twophase/settling.toml", &["time.t_end=0.5"]);
    let a = analyse(dir.path(), &Options::default()).unwrap();
    assert_eq!(a.column.source, "first snapshot");
    assert!(
        (a.column.h_i - 0.02 * 0.1 / 0.1).abs() < 1e-9,
        "H_i {}",
        a.column.h_i
    );
    assert!((a.column.phi_i - 0.1).abs() < 1e-12);
    let (_, rows) = read_csv(&dir.path().join("analysis/front.csv"));
    assert_eq!(rows.len(), a.rows.len());
}
