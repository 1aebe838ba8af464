//! The output files of `analyse` (listed in [`crate::analysis`]), each written atomically.

use super::Analysis;
use super::deposit::{com_trapezoid, com_triangle};
use super::rheology::{NumberKind, model_curves};
use super::run_dir::RunKind;
use crate::error::{Error, Result};
use crate::physics::closures::GranularRheology;
use crate::writers::atomic_write;
use crate::writers::csv::push_value;
use serde_json::{Value, json};

/// A CSV text: one header, rows of numbers and words.
struct Csv {
    text: String,
}

#[derive(Clone, Copy)]
enum C<'a> {
    N(f64),
    S(&'a str),
}

impl Csv {
    fn new(header: &[&str]) -> Self {
        Self {
            text: format!("{}\n", header.join(",")),
        }
    }
    fn row(&mut self, cells: &[C<'_>]) {
        for (k, c) in cells.iter().enumerate() {
            if k > 0 {
                self.text.push(',');
            }
            match c {
                C::N(v) => push_value(&mut self.text, *v),
                C::S(s) => self.text.push_str(s),
            }
        }
        self.text.push('\n');
    }
    /// A row of `lead` cells, then the fields `cols` (comma-separated names) of `rec` as numbers
    /// (a null, how NaN serialises, as NaN).
    fn record<T: serde::Serialize>(&mut self, lead: &[C<'_>], cols: &str, rec: &T) {
        let v = serde_json::to_value(rec).unwrap_or(Value::Null);
        let mut cells: Vec<C<'_>> = lead.to_vec();
        cells.extend(
            cols.split(',')
                .map(|c| C::N(v.get(c).and_then(Value::as_f64).unwrap_or(f64::NAN))),
        );
        self.row(&cells);
    }
}

fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// 003 eq. 5.3 and 5.1 for this run's St and phi_i: `mu = mu_c + b (phi_i - phi_c) /
/// (1 + beta St sqrt(H_i/d))`, `tan alpha = mu`, `r = a / (2 mu)`, at both plateaus of mu_c.
fn model_5_3(a: &Analysis) -> Value {
    let st = a.time_scales.st;
    if !st.is_finite() {
        return Value::Null;
    }
    let r = GranularRheology::bougouin_2021_viscous();
    let b = r.dilatancy.map_or(0.0, |d| d.k_dil);
    let phi_c = r.phi_jam();
    let beta = 0.65;
    let hd = (a.column.h_i / a.run.constants.d).sqrt();
    let f = |mu_c: f64| {
        let mu = mu_c + b * (a.column.phi_i - phi_c) / (1.0 + beta * st * hd);
        json!({"mu_c": mu_c, "mu": num(mu), "tan_alpha": num(mu), "runout": num(a.column.a / (2.0 * mu))})
    };
    json!({
        "equation": "003 eq. 5.3 with 5.1: mu = mu_c + b (phi_i - phi_c) / (1 + beta St sqrt(H_i/d)), tan alpha = mu, r = a / (2 mu)",
        "b": b, "phi_c": phi_c, "beta": beta,
        "viscous_plateau": f(0.24),
        "free_fall_plateau": f(0.29),
    })
}

pub fn write(a: &Analysis) -> Result<()> {
    let out = &a.out_dir;
    std::fs::create_dir_all(out)
        .map_err(|e| Error::output(out, format!("cannot create the output directory: {e}")))?;
    let g = &a.run.grid;
    let (x0, _) = (g.x.node(0), g.y.node(0));
    let (l_i, h_i) = (a.column.l_i, a.column.h_i);
    let ts = a.time_scales;
    let put = |name: &str, text: &str| atomic_write(&out.join(name), text.as_bytes());

    let mut p = Csv::new(&["t", "x", "h", "h_static_t"]);
    for (t, h, hs) in &a.profiles {
        for i in 0..g.nx() {
            p.row(&[C::N(*t), C::N(g.x.c(i) - x0), C::N(h[i]), C::N(hs[i])]);
        }
    }
    put("profiles.csv", &p.text)?;

    let dep_h = a
        .profiles
        .iter()
        .find(|(t, _, _)| *t == a.deposit.0)
        .map(|(_, h, _)| h.clone())
        .unwrap_or_default();
    let mut s = Csv::new(&["x", "h_static", "h_deposit"]);
    for i in 0..g.nx() {
        s.row(&[
            C::N(g.x.c(i) - x0),
            C::N(a.h_static[i]),
            C::N(dep_h.get(i).copied().unwrap_or(f64::NAN)),
        ]);
    }
    put("static.csv", &s.text)?;

    let mut f = Csv::new(&["t,t_over_T_i,x_f,x_trace,h_wall,h_max,runout,x_f_diagnostics"]);
    let mut c = Csv::new(&["t,X_g,Y_g,xi,eta,eta_trapezoid,eta_triangle"]);
    for r in &a.rows {
        f.row(&[
            C::N(r.t),
            C::N(r.t / ts.t_i),
            C::N(r.x_f - x0),
            C::N(r.x_trace - x0),
            C::N(r.h_wall),
            C::N(r.h_max),
            C::N((r.x_f - x0 - l_i) / l_i),
            C::N(r.x_f_diagnostics - x0),
        ]);
        let xi = (2.0 * r.x_g - l_i) / l_i;
        c.row(&[
            C::N(r.t),
            C::N(r.x_g),
            C::N(r.y_g),
            C::N(xi),
            C::N((2.0 * r.y_g - h_i) / h_i),
            C::N(com_trapezoid(xi)),
            C::N(com_triangle(xi)),
        ]);
    }
    put("front.csv", &f.text)?;
    put("com.csv", &c.text)?;

    let mut m = Csv::new(&["t,t_over_T_i,t_over_T_v,area,cells,phi,mu,I,J,K,stage"]);
    for v in &a.moving {
        m.row(&[
            C::N(v.t),
            C::N(v.t / ts.t_i),
            C::N(v.t / ts.t_v),
            C::N(v.area),
            C::N(v.cells as f64),
            C::N(v.phi),
            C::N(v.mu),
            C::N(v.i),
            C::N(v.j),
            C::N(v.k),
            C::S(a.stages.label(v.t)),
        ]);
    }
    put("moving.csv", &m.text)?;

    let mut sc = Csv::new(&["t,stage,x,y,moving,phi,mu,tan_psi,mu_minus_tan_psi,I,J,K"]);
    for s in &a.samples {
        let l = &s.local;
        sc.row(&[
            C::N(s.t),
            C::S(a.stages.label(s.t)),
            C::N(s.x),
            C::N(s.y),
            C::N(s.moving as u8 as f64),
            C::N(l.phi),
            C::N(l.mu),
            C::N(l.tan_psi),
            C::N(l.mu - l.tan_psi),
            C::N(l.i),
            C::N(l.j),
            C::N(l.k),
        ]);
    }
    put("rheology_scatter.csv", &sc.text)?;

    let bin_cols = "lo,hi,x,count,phi,phi_std,mu,mu_std,tan_psi,tan_psi_std,mu_minus_tan_psi,mu_minus_tan_psi_std";
    let mut b = Csv::new(&["number", bin_cols]);
    for (n, bins) in &a.bins {
        for x in bins {
            b.record(&[C::S(n.name())], bin_cols, x);
        }
    }
    put("rheology_binned.csv", &b.text)?;

    let mut mc = Csv::new(&["curve", "number", "x", "phi", "mu", "tan_psi"]);
    for p in model_curves(a.column.phi_i) {
        mc.row(&[
            C::S(&p.curve),
            C::S(p.number),
            C::N(p.x),
            C::N(p.phi),
            C::N(p.mu),
            C::N(p.tan_psi),
        ]);
    }
    put("model_curves.csv", &mc.text)?;

    if let Some(d) = &a.dem {
        let cols = "x,count,phi,phi_dem,dphi,mu,mu_dem,dmu,weight,phi_sigma,mu_sigma";
        let mut dc = Csv::new(&[cols]);
        for v in &d.bins {
            dc.record(&[], cols, v);
        }
        put("dem_distance.csv", &dc.text)?;
        let text = serde_json::to_string_pretty(d)
            .map_err(|e| Error::output(out.join("report.json"), e))?;
        put("report.json", &text)?;
    }

    let json = to_json(a);
    let text = serde_json::to_string_pretty(&json)
        .map_err(|e| Error::output(out.join("analysis.json"), e))?;
    put("analysis.json", &text)?;
    put("report.md", &markdown(a, &json))?;
    Ok(())
}

/// The largest |a - b| over the rows where both are finite (NaN if none).
fn max_diff(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    pairs
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (a - b).abs())
        .fold(f64::NAN, |m, d| if m.is_nan() || d > m { d } else { m })
}

fn to_json(a: &Analysis) -> Value {
    let c = &a.run.constants;
    let (dt, dep) = (a.deposit.0, a.deposit.1);
    let l_i = a.column.l_i;
    let x0 = a.run.grid.x.node(0);
    let dep_row = a.rows.iter().find(|r| r.t == dt);
    let summary_check = a
        .run
        .summary
        .as_ref()
        .and_then(|s| s.collapse.as_ref())
        .map(|s| {
            json!({
                "runout_summary": num(s.runout), "t95_summary": num(s.t95), "t_stop_summary": num(s.t_stop),
                "runout_diff": num(a.arrest.runout - s.runout), "t95_diff": num(a.arrest.t95 - s.t95),
            })
        });
    let front_check = max_diff(a.rows.iter().map(|r| (r.x_f, r.x_f_diagnostics)));
    let n_stage = |lab: &str| {
        a.samples
            .iter()
            .filter(|s| a.stages.label(s.t) == lab)
            .count()
    };
    json!({
        "run_dir": a.run.dir.display().to_string(),
        "scene": a.run.scene.spec.scene.name,
        "kind": a.run.kind,
        "grid": {"nx": a.run.grid.nx(), "ny": a.run.grid.ny()},
        "snapshots": a.rows.len(),
        "t_first": num(a.rows.first().map_or(f64::NAN, |r| r.t)),
        "t_last": num(a.rows.last().map_or(f64::NAN, |r| r.t)),
        "completed": a.run.summary.as_ref().map(|s| s.completed),
        "constants": {
            "rho_s": c.rho_s, "rho_f": c.rho_f, "eta_f": c.eta_f, "d": c.d, "g": c.g,
            "phi_max": c.phi_max, "phi_deposit": c.phi_deposit, "alpha": c.alpha,
        },
        "column": {
            "l_i": l_i, "h_i": a.column.h_i, "source": a.column.source, "a": num(a.column.a),
            "phi_i": num(a.column.phi_i),
        },
        "time_scales": {
            "T_i": num(a.time_scales.t_i), "T_v": num(a.time_scales.t_v), "St": num(a.time_scales.st),
            "T_95_over_T_i": num(a.arrest.t95 / a.time_scales.t_i),
            "T_95_over_T_v": num(a.arrest.t95 / a.time_scales.t_v),
        },
        "arrest": {
            "source": "diagnostics.csv (per step), the definitions of summary.json",
            "t_e_kin_peak": num(a.arrest.t_e_kin_peak), "e_kin_peak": num(a.arrest.e_kin_peak),
            "t_stop": num(a.arrest.t_stop), "runout": num(a.arrest.runout),
            "H_f_over_L_i": num(a.arrest.h_f_over_l_i), "T_95": num(a.arrest.t95),
        },
        "summary_check": summary_check,
        "front_check_max_abs_diff": num(front_check),
        "deposit": {
            "t": num(dt), "shape": dep.shape, "L_f": num(dep.l_f), "H_f": num(dep.h_f), "L_b": num(dep.l_b),
            "H_f_over_L_i": num(dep.h_f / l_i), "runout": num((dep.l_f - l_i) / l_i),
            "tan_alpha": num(dep.tan_alpha), "tan_alpha_t": num(dep.tan_alpha_t),
            "h_wall": num(dep.h_wall),
            "runout_trace": num(dep_row.map_or(f64::NAN, |r| (r.x_trace - x0 - l_i) / l_i)),
        },
        "model_5_3": model_5_3(a),
        "moving_region": {
            "v_ref": num(a.v_ref), "fraction": num(if a.v_ref > 0.0 { a.v_thr / a.v_ref } else { f64::NAN }),
            "v_threshold": num(a.v_thr),
            "static_area_0_T95": a.h_static.iter().enumerate().map(|(i, h)| h * a.run.grid.x.w(i)).sum::<f64>(),
        },
        "stages": {
            "t_K_peak": num(a.stages.t_k_peak), "K_peak": num(a.stages.k_peak),
            "t_0": num(a.stages.t_0), "stage_0": a.stages.stage_0,
            "t_ii": num(a.stages.t_ii), "criterion": a.stages.criterion,
            "t_ii_over_T_v": num(a.stages.t_ii / a.time_scales.t_v),
            "t_ii_over_T_95": num(a.stages.t_ii / a.arrest.t95),
        },
        "rheology": {
            "sample_times": a.sample_times.iter().map(|&t| num(t)).collect::<Vec<_>>(),
            "samples": a.samples.len(),
            "samples_moving": a.samples.iter().filter(|s| s.moving).count(),
            "samples_per_stage": {"0": n_stage("0"), "i": n_stage("i"), "ii": n_stage("ii")},
            "bins_per_decade": super::rheology::BINS_PER_DECADE,
            "mu_definition": match a.run.kind {
                RunKind::Dry => "(viscosity - (1 - phi/phi_max) eta_f) shear_rate / granular_pressure (harmonic mixing: viscosity shear_rate / granular_pressure)",
                RunKind::TwoPhase => "solid_viscosity shear_rate / solid_pressure",
            },
        },
        "dem": a.dem.as_ref().map(|d| json!({
            "file": d.file, "number": d.number.name(), "dem_range": d.dem_range,
            "bins_compared": d.bins_compared, "bins_outside": d.bins_outside,
            "rms_phi": num(d.rms_phi), "rms_mu": num(d.rms_mu),
            "chi_phi": d.chi_phi.map(num), "chi_mu": d.chi_mu.map(num),
        })),
    })
}

fn fmt(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if n.is_f64() {
                format!("{x:.5}")
            } else {
                n.to_string()
            }
        }
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The tables of report.md: (title, [(label, JSON pointer into analysis.json)]); a table whose
/// values are all null is left out.
const TABLES: &[(&str, &[(&str, &str)])] = &[
    (
        "Column and time scales",
        &[
            ("L_i", "/column/l_i"),
            ("H_i", "/column/h_i"),
            ("L_i, H_i from", "/column/source"),
            ("a = H_i/L_i", "/column/a"),
            ("phi_i (003 eq. 2.10)", "/column/phi_i"),
            ("T_i", "/time_scales/T_i"),
            ("T_v", "/time_scales/T_v"),
            ("St (003 eq. 2.9)", "/time_scales/St"),
        ],
    ),
    (
        "Arrest (diagnostics.csv)",
        &[
            ("t_stop", "/arrest/t_stop"),
            ("run-out r", "/arrest/runout"),
            ("H_f/L_i at t_stop", "/arrest/H_f_over_L_i"),
            ("T_95", "/arrest/T_95"),
            ("T_95/T_i", "/time_scales/T_95_over_T_i"),
            ("T_95/T_v", "/time_scales/T_95_over_T_v"),
            ("r - summary.json r", "/summary_check/runout_diff"),
            ("T_95 - summary.json T_95", "/summary_check/t95_diff"),
            (
                "max |x_f(snapshot) - x_f(diagnostics)|",
                "/front_check_max_abs_diff",
            ),
        ],
    ),
    (
        "Deposit",
        &[
            ("snapshot time", "/deposit/t"),
            ("shape", "/deposit/shape"),
            ("L_f", "/deposit/L_f"),
            ("H_f", "/deposit/H_f"),
            ("L_b", "/deposit/L_b"),
            ("run-out r", "/deposit/runout"),
            ("H_f/L_i", "/deposit/H_f_over_L_i"),
            ("tan alpha", "/deposit/tan_alpha"),
            ("tan alpha_t", "/deposit/tan_alpha_t"),
            ("wall height", "/deposit/h_wall"),
        ],
    ),
    (
        "003 eq. 5.3 for this St and phi_i",
        &[
            ("mu (mu_c = 0.24)", "/model_5_3/viscous_plateau/mu"),
            ("r (mu_c = 0.24)", "/model_5_3/viscous_plateau/runout"),
            ("mu (mu_c = 0.29)", "/model_5_3/free_fall_plateau/mu"),
            ("r (mu_c = 0.29)", "/model_5_3/free_fall_plateau/runout"),
        ],
    ),
    (
        "Moving region and stages",
        &[
            (
                "v_ref (rms grain speed at the E_kin peak)",
                "/moving_region/v_ref",
            ),
            ("static threshold v_thr", "/moving_region/v_threshold"),
            (
                "static area over [0, T_95]",
                "/moving_region/static_area_0_T95",
            ),
            ("peak <K> at t", "/stages/t_K_peak"),
            ("end of (.0), t_0", "/stages/t_0"),
            ("(.0) a stage of its own", "/stages/stage_0"),
            ("start of (.ii), t_ii", "/stages/t_ii"),
            ("criterion of t_ii", "/stages/criterion"),
        ],
    ),
    (
        "Coarse-grained rheology",
        &[
            ("sampling snapshots", "/rheology/sample_times"),
            ("samples", "/rheology/samples"),
            ("of which moving", "/rheology/samples_moving"),
            ("mu", "/rheology/mu_definition"),
        ],
    ),
];

fn markdown(a: &Analysis, j: &Value) -> String {
    let mut s = format!(
        "# Analysis of {}\n\n{} run `{}`, {} x {} cells, {} snapshots from t = {} to {}{}.\n\
         Definitions: `jackson2d::analysis` (module documentation, `cargo doc --open`); every number\n\
         below is in analysis.json.\n\n",
        a.run.dir.display(),
        match a.run.kind {
            RunKind::Dry => "Dry (one-velocity mu(I))",
            RunKind::TwoPhase => "Two-phase",
        },
        a.run.scene.spec.scene.name,
        a.run.grid.nx(),
        a.run.grid.ny(),
        a.rows.len(),
        fmt(&j["t_first"]),
        fmt(&j["t_last"]),
        match &a.run.summary {
            None => " (no summary.json: a killed run)",
            Some(s) if !s.completed => " (the run did not complete)",
            _ => "",
        }
    );
    for (title, rows) in TABLES {
        let vals: Vec<&Value> = rows
            .iter()
            .map(|(_, p)| j.pointer(p).unwrap_or(&Value::Null))
            .collect();
        if vals.iter().all(|v| v.is_null()) {
            continue;
        }
        s.push_str(&format!("## {title}\n\n| quantity | value |\n|---|---|\n"));
        for ((label, _), v) in rows.iter().zip(vals) {
            s.push_str(&format!("| {label} | {} |\n", fmt(v)));
        }
        s.push('\n');
    }
    s.push_str("Binned in K (rheology_binned.csv has I, J and K):\n\n| K | count | phi | sd | mu | sd |\n|---|---|---|---|---|---|\n");
    for b in a.bins_in(NumberKind::K) {
        s.push_str(&format!(
            "| {:.3e} | {} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
            b.x, b.count, b.phi, b.phi_std, b.mu, b.mu_std
        ));
    }
    s.push('\n');
    if let Some(d) = &a.dem {
        s.push_str(&format!(
            "## DEM comparison\n\n`{}`, number {}, range [{:.3e}, {:.3e}]: {} bins compared, {} outside \
             the range. Weighted RMS distance: phi {:.5}, mu {:.5}; normalised by the uncertainty: phi {}, mu {}.\n\n\
             | {} | count | phi | phi DEM | dphi | mu | mu DEM | dmu |\n|---|---|---|---|---|---|---|---|\n",
            d.file,
            d.number.name(),
            d.dem_range[0],
            d.dem_range[1],
            d.bins_compared,
            d.bins_outside,
            d.rms_phi,
            d.rms_mu,
            d.chi_phi.map_or("— (no phi_err)".into(), |v| format!("{v:.4}")),
            d.chi_mu.map_or("— (no mu_err)".into(), |v| format!("{v:.4}")),
            d.number.name(),
        ));
        for b in &d.bins {
            s.push_str(&format!(
                "| {:.3e} | {} | {:.4} | {:.4} | {:+.4} | {:.4} | {:.4} | {:+.4} |\n",
                b.x, b.count, b.phi, b.phi_dem, b.dphi, b.mu, b.mu_dem, b.dmu
            ));
        }
        s.push('\n');
    }
    s
}
