//! Scene files (TOML) and mesh files, read with serde: unknown keys are rejected, every value is
//! checked, and an error names the file, the key and what is allowed. SCENES.md documents every
//! key with its unit and default; the structs below are that documentation's source.
//!
//! A scene names only the physics it needs: without `[grains]` there is no granular phase;
//! without `[collapse]` no collapse diagnostics. Overrides `--set key=value` edit the parsed TOML
//! before it is checked (`--set mesh.refine=4`, `--set grains.regularisation.eta_max=100`).
//! The resolved scene (defaults filled, the mesh inlined) is written into every run directory and
//! can be run again as it is.

use crate::boundary::{Boundaries, Wall};
use crate::error::{Error, Result};
use crate::field::CellField;
use crate::grid::{Axis, Grid};
use crate::linsolve::SolverParams;
use crate::model::{Model, Numerics};
use crate::physics::mixture::{Fluid, FrictionLaw, Grains, Mixing};
use crate::physics::rheology::{Bingham, JopMuI, Regularisation};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The whole scene file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub scene: Meta,
    pub mesh: MeshRef,
    #[serde(default)]
    pub gravity: GravitySpec,
    pub fluid: FluidSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grains: Option<GrainsSpec>,
    pub boundary: BoundarySpec,
    #[serde(default)]
    pub initial: InitialSpec,
    pub time: TimeSpec,
    #[serde(default)]
    pub numerics: Numerics,
    #[serde(default)]
    pub output: OutputSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collapse: Option<CollapseSpec>,
    /// the two-phase (Jackson) model: grains and fluid with their own velocities
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub two_phase: Option<TwoPhaseSpec>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Meta {
    /// a short name, written into the outputs
    pub name: String,
    pub description: String,
}

/// The grid: a mesh file (path relative to the scene file) or the axes inline, and a refinement.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshRef {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<AxisSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<AxisSpec>,
    /// integer factor multiplying the cell count of every axis segment
    #[serde(default = "one")]
    pub refine: u32,
    /// per-axis factors replacing `refine` on that axis (e.g. `refine_x = 1` keeps a periodic
    /// channel one column wide while `refine` refines it across)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine_x: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine_y: Option<u32>,
}

impl MeshRef {
    /// The refinement factors of the x and y axes.
    pub fn refine_xy(&self) -> (u32, u32) {
        (
            self.refine_x.unwrap_or(self.refine),
            self.refine_y.unwrap_or(self.refine),
        )
    }
}

fn one() -> u32 {
    1
}

/// A mesh file: the two axes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshFile {
    #[serde(default)]
    pub description: String,
    pub x: AxisSpec,
    pub y: AxisSpec,
}

/// One axis: `range` and `cells` (with an optional geometric `ratio` between neighbouring cells),
/// or a `start` and `segments`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratio: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<Segment>>,
}

/// A piece of an axis: `length` long, `cells` cells, each `ratio` times its predecessor.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub length: f64,
    pub cells: u64,
    #[serde(default = "unit_ratio")]
    pub ratio: f64,
}

fn unit_ratio() -> f64 {
    1.0
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GravitySpec {
    /// magnitude (m/s2)
    pub g: f64,
    /// slope of the bed (degrees): gravity is g (sin a, -cos a), flow down the slope along +x
    pub slope_deg: f64,
}

impl Default for GravitySpec {
    fn default() -> Self {
        Self {
            g: 9.81,
            slope_deg: 0.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// density (kg/m3)
    pub rho: f64,
    /// dynamic viscosity (Pa s); the plastic viscosity when `yield_stress > 0`
    pub eta: f64,
    /// Bingham yield stress (Pa); 0 for a Newtonian fluid
    #[serde(default)]
    pub yield_stress: f64,
    /// regularisation of the Bingham law (used when `yield_stress > 0`)
    #[serde(default)]
    pub regularisation: Regularisation,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrainsSpec {
    /// grain material density (kg/m3)
    pub rho_s: f64,
    /// grain diameter (m)
    pub d: f64,
    /// maximum (random close) packing fraction
    #[serde(default = "default_phi_max")]
    pub phi_max: f64,
    /// the friction law of the one-velocity model (a two-phase scene gives its rheology in
    /// `[two_phase.rheology]` instead)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rheology: Option<RheologySpec>,
    #[serde(default)]
    pub regularisation: Regularisation,
    /// how granular and fluid viscosities combine in a cell holding both: "stress" (the
    /// default), "arithmetic" or "harmonic"
    #[serde(default)]
    pub mixing: Mixing,
}

fn default_phi_max() -> f64 {
    0.64
}

/// The friction law, `law = "..."`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum RheologySpec {
    /// mu(I) of Jop, Forterre & Pouliquen (2006)
    MuI { mu_s: f64, mu_2: f64, i_0: f64 },
}

/// The two-phase model of a scene (`[two_phase]`): closures, constants and the walls of the fluid
/// where they differ from `[boundary]` (which then holds for the grains). The grains' density,
/// diameter and largest fraction come from `[grains]`, the fluid's from `[fluid]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoPhaseSpec {
    /// drag law, e.g. `{ law = "richardson_zaki", xi = 1.0 }` (default), `{ law = "kozeny_carman" }`,
    /// `{ law = "ergun" }`
    #[serde(default)]
    pub drag: crate::physics::closures::DragLaw,
    /// fluid stress: `{ law = "jackson" }` (default)
    #[serde(default)]
    pub fluid_stress: crate::physics::closures::FluidStress,
    /// the granular rheology (number, friction, packing, dilatancy, out_of_equilibrium)
    pub rheology: crate::physics::closures::GranularRheology,
    /// the solid-pressure closure: `{ law = "critical_pressure", k_p = ... }` or `{ law = "tan_psi" }`
    pub closure: crate::twophase::Closure,
    /// contact pressure and the continuation of p_c past jamming
    #[serde(default)]
    pub jamming: crate::physics::closures::Jamming,
    /// regularisation shear rate of the solid (1/s)
    #[serde(default = "default_tp_gammadot_reg")]
    pub gammadot_reg: f64,
    /// cap of the solid shear and bulk viscosities (Pa s)
    #[serde(default = "default_tp_eta_max")]
    pub eta_max: f64,
    /// below this fraction the grains are not in enduring contact
    #[serde(default = "default_tp_phi_contact")]
    pub phi_contact: f64,
    /// below this fraction a cell holds no grains
    #[serde(default = "default_tp_phi_empty")]
    pub phi_empty: f64,
    /// the Coulomb friction at the base of a cell below `phi_contact` resting on a no-slip wall
    /// or on a cell in contact (a deposit thinner than a cell), with its grains' buoyant weight
    /// as the normal stress, and the solid pressure that holds its grains above its centre
    #[serde(default = "default_true")]
    pub layer_friction: bool,
    /// the grains of a surface cell resting at its base in the face fractions of the vertical
    /// faces (the face above a partly filled surface cell holds none of its grains)
    #[serde(default = "default_true")]
    pub layer_faces: bool,
    /// a domain periodic in x inside a tilted tank (an infinite layer on an incline under a
    /// fluid at rest): the fluid's hydrostatic pressure gradient along x, `rho_f g_x`, acts on
    /// both phases; needs periodic left and right walls
    #[serde(default)]
    pub tilted_tank: bool,
    /// walls of the fluid (default: those of `[boundary]`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fluid_boundary: Option<BoundarySpec>,
    /// points `[x, y]` (m) where p_f, p_s and phi are written to probes.csv every step
    #[serde(default)]
    pub probes: Vec<[f64; 2]>,
}

fn default_tp_gammadot_reg() -> f64 {
    1e-4
}
fn default_tp_eta_max() -> f64 {
    1e9
}
fn default_tp_phi_contact() -> f64 {
    0.5
}
fn default_tp_phi_empty() -> f64 {
    1e-6
}
fn default_true() -> bool {
    true
}

/// Walls by side: a name (`"no_slip"`, `"free_slip"`, `"outlet"`, `"periodic"`) or a table
/// `{ kind = "no_slip", velocity = 1.0 }` / `{ kind = "outlet", pressure = 0.0 }`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    pub left: toml::Value,
    pub right: toml::Value,
    pub bottom: toml::Value,
    pub top: toml::Value,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSpec {
    /// regions of grains, applied in order (a later one overrides an earlier one where they overlap)
    pub phi: Vec<Region>,
    /// the initial pressure: "hydrostatic" (default) or "zero"
    pub pressure: InitialPressure,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialPressure {
    #[default]
    Hydrostatic,
    Zero,
}

/// A rectangle `x0 <= x <= x1`, `y0 <= y <= y1` (a missing range is the whole axis) filled at
/// `value`; cells it cuts get the covered fraction.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<[f64; 2]>,
    pub value: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// end time (s)
    pub t_end: f64,
    /// largest time step (s)
    #[serde(default = "infinity")]
    pub dt_max: f64,
    /// first time step (s); default 0.05 cfl h_min / U with U the fastest wall or sqrt(|g| L)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_init: Option<f64>,
    /// stop early when max|u^{n+1} - u^n| / (dt max|u|) falls below this (1/s)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_tol: Option<f64>,
    /// stop after this many steps
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
}

fn infinity() -> f64 {
    f64::INFINITY
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// simulated time between snapshots (s); default t_end / 40
    #[serde(skip_serializing_if = "Option::is_none")]
    pub every: Option<f64>,
    /// ratio of successive intervals between snapshots (1: uniform): the k-th interval is
    /// `every growth^(k-1)`, so that a run with time scales decades apart (a collapse at small
    /// St: T_i = 0.1 s, T_v = 50 s) is sampled densely early and sparsely late
    pub growth: f64,
    /// write VTK snapshots
    pub vtk: bool,
    /// shorten the steps to land exactly on the output times (the default); with `false` a
    /// snapshot is the state after the first step that reaches or passes each output time, and
    /// the steps are those of a run without output: the results do not depend on the output
    /// times (to the bit), the snapshots' times are the steps' own
    pub land: bool,
    /// wall-clock seconds between checkpoints (also written at every snapshot)
    pub checkpoint_every_s: f64,
    /// two-phase runs: the Hadamard well-posedness of the grains' stress in every contact cell
    /// at each output time (`wp_index`, `wp_growth` in the snapshots, `wellposed.csv`)
    pub well_posedness: bool,
    /// encoding of the VTK snapshots
    #[serde(rename = "vtk_encoding")]
    pub vtk_options: crate::writers::vtk::VtkOptions,
}

impl OutputSpec {
    /// Whether `t` is one of the output times (within `1e-12 t_end`): the last step landed on it.
    pub fn is_output_time(&self, t_end: f64, t: f64) -> bool {
        let eps = 1e-12 * t_end;
        t > 0.0 && (self.next_output_after(t_end, t - eps) - t).abs() <= eps
    }

    /// The time the next step may not pass: the next output time `next_out` when the steps land
    /// on the output times ([`Self::land`]), else only `t_end`.
    pub fn landing_target(&self, t_end: f64, next_out: f64) -> f64 {
        if self.land {
            next_out.min(t_end)
        } else {
            t_end
        }
    }

    /// The first output time after `t` (strictly), for a run to `t_end`: the times are
    /// `t_k = sum_{j<k} every growth^j` (`every` defaulting to `t_end / 40`) and `t_end` itself,
    /// so that the final state is always a snapshot; a `t_k` within 1 % of its interval below
    /// `t_end` is taken as `t_end` (no sliver of a step at the end). `t_k` is formed in closed
    /// form from k ([`Self::output_time`]), so the cost does not grow with k (the sum walked
    /// from t = 0 on every call hung a run at `every = 1e-300`), and a restart finds the same
    /// times bit for bit.
    pub fn next_output_after(&self, t_end: f64, t: f64) -> f64 {
        let every = self.every.unwrap_or(t_end / 40.0);
        let g = self.growth;
        // k from the inverse of t_k, then corrected for its rounding (a step or two)
        let guess = if t < every {
            1.0
        } else if g == 1.0 {
            (t / every).floor() + 1.0
        } else {
            ((t * (g - 1.0) / every).ln_1p() / (g - 1.0).ln_1p()).floor() + 1.0
        };
        let mut k = guess.max(1.0);
        for _ in 0..4 {
            if k > 1.0 && self.output_time(every, k - 1.0) > t {
                k -= 1.0;
            }
        }
        for _ in 0..4 {
            if self.output_time(every, k) <= t {
                k += 1.0;
            }
        }
        // beyond 2^53 times k + 1 is k: the next float, still after t (a scene has at most
        // MAX_OUTPUT_TIMES; this only keeps the function total)
        let n = self.output_time(every, k).max(t.next_up());
        let interval = every * g.powf(k - 1.0);
        if t < t_end && n > t_end - 0.01 * interval {
            t_end
        } else {
            n
        }
    }

    /// The k-th output time (k >= 1) of the series `every (1 + growth + ... + growth^(k-1))`:
    /// `k every`, or `every (growth^k - 1) / (growth - 1)` (as `expm1(k ln1p(growth - 1))`,
    /// exact to a few ulps for a growth near 1).
    fn output_time(&self, every: f64, k: f64) -> f64 {
        let g = self.growth;
        if g == 1.0 {
            k * every
        } else {
            every * (k * (g - 1.0).ln_1p()).exp_m1() / (g - 1.0)
        }
    }

    /// The number of output times of a run to `t_end` (`t_end / every` with a uniform
    /// spacing; fewer with `growth` > 1), as a float: huge for a tiny `every`. It counts a last
    /// time that the 1 % rule of [`Self::next_output_after`] merges with `t_end`, so it may
    /// exceed the times a run writes by one.
    pub fn output_count(&self, t_end: f64) -> f64 {
        let every = self.every.unwrap_or(t_end / 40.0);
        let g = self.growth;
        if g == 1.0 {
            (t_end / every).ceil()
        } else {
            ((t_end * (g - 1.0) / every).ln_1p() / (g - 1.0).ln_1p()).ceil()
        }
    }
}

/// The most output times a run may have ([`OutputSpec::output_count`]): each writes a snapshot
/// and a checkpoint and ends a step, and `output.every = 1e-7` over 4 s (4e7 of them) had written
/// 598 MB in its first 15 s. A scene above it is rejected at load.
pub const MAX_OUTPUT_TIMES: f64 = 100_000.0;

/// The smallest `numerics.cfl`: a step then moves the flow by a millionth of a cell, and a
/// cell's crossing takes 10^6 steps ([`MAX_STEPS`] of them cross 1000 cells). The
/// time error is below the spatial one long before that (the shipped scenes take 0.2-0.5, and
/// the transport is bounded up to 1): a smaller value is a slip, and `1e-300` was a run that
/// never ended.
pub const MIN_CFL: f64 = 1e-6;

/// The most steps a scene may need to reach `time.t_end` at its largest step, `t_end / dt_max`
/// (with `numerics.dt_growth = 1` the step never grows past `dt_init`: `t_end / dt_init` if that
/// is smaller), unless `time.max_steps` (at most this) stops it sooner. A step of the 20 x 6
/// collapse of tests/bad_input.rs takes 0.34 ms (19 steps in 6.4 ms of CPU), so 10^9 steps take
/// 4 days; a grid of 10^4 cells at about 3 us a cell and step, a year: a scene that needs more
/// is a slip (`dt_max = 1e-300` was accepted, and its `t + dt` stops moving once t passes
/// 1e-284). A scene above it is rejected at load.
pub const MAX_STEPS: f64 = 1e9;

/// The run's first step where the scene gives no `time.dt_init`, dry: a twentieth of the Courant
/// step of the smallest cell at the model's velocity scale (the fastest wall or `sqrt(g L)`),
/// `0.05 cfl h_min / U`.
pub fn dry_default_dt_init(cfl: f64, model: &Model) -> f64 {
    0.05 * cfl * model.grid.min_spacing() / model.velocity_scale()
}

/// The run's first step where the scene gives no `time.dt_init`, two-phase: a thousandth of the
/// grains' relaxation time `rho_s d^2 / (18 eta_f)` (at least 1e-9 s).
pub fn two_phase_default_dt_init(phys: &crate::twophase::TwoPhase) -> f64 {
    1e-3 * phys.relaxation_time().max(1e-6)
}

/// The error of a step `dt` that needs more than [`MAX_STEPS`] steps to `time.t_end`, unless
/// `time.max_steps` stops the run sooner: named by `key` (its `value`); `why` says how the count
/// is made, `remedy` what to give instead.
fn steps_to_end(
    file: &Path,
    t: &TimeSpec,
    (key, value): (&str, f64),
    dt: f64,
    why: &str,
    remedy: &str,
) -> Result<()> {
    let steps = t.t_end / dt;
    if steps > MAX_STEPS && t.max_steps.is_none_or(|m| m as f64 > MAX_STEPS) {
        return Err(value_err(
            file,
            key,
            value,
            &format!(
                "gives at least {steps:.3e} steps up to time.t_end = {} ({why}); at most {MAX_STEPS:e} are allowed (10^9 steps of the smallest grid take days, of a grid of 10^4 cells a year): {remedy}, or time.max_steps <= {MAX_STEPS:e} to stop the run sooner",
                t.t_end.shown()
            ),
        ));
    }
    Ok(())
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            every: None,
            growth: 1.0,
            vtk: true,
            land: true,
            checkpoint_every_s: 300.0,
            well_posedness: true,
            vtk_options: Default::default(),
        }
    }
}

/// Collapse diagnostics: the initial column and the packing of the deposit.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollapseSpec {
    /// initial column width L_i (m)
    pub l_i: f64,
    /// initial column height H_i (m)
    pub h_i: f64,
    /// packing fraction of the deposit for the layer thickness h = int phi dy / phi_deposit;
    /// default: the largest initial phi
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi_deposit: Option<f64>,
    /// stop the run, as at rest, once the grains' kinetic energy has stayed below 1 % of its
    /// peak (the arrest rule of t_stop) for this long without a break (s); default: run to t_end
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_after_rest: Option<f64>,
}

/// A scene read from disk, with where it came from.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: PathBuf,
    pub spec: SceneFile,
    pub mesh: MeshFile,
    /// where each value was given (the scene file, a base through `extends`, a `--set`)
    origins: Origins,
}

/// The input error "key `a.b`: message" of a serde error (a missing field marked as required).
pub(crate) fn keyed_serde_error(file: &Path, key: &str, mut msg: String) -> Error {
    if msg.starts_with("missing field") {
        msg.push_str(" (required)");
    }
    if key.is_empty() {
        input_err(file, msg)
    } else {
        input_err(file, format!("key `{key}`: {msg}"))
    }
}

/// The full key path and the message of a serde error of a TOML file: serde names an unknown or
/// missing field apart from the table holding it, and the path of that table is in the error's
/// last "in `...`" line. `prefix`: the path of the deserialised value in the file ("" for the
/// whole file). Shared by the scene and the sweep files.
pub(crate) fn toml_error_key(e: &toml::de::Error, prefix: &str) -> (String, String) {
    let text = e.to_string();
    let inner = text
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("in `").and_then(|r| r.strip_suffix('`')))
        .unwrap_or("");
    let path = match (prefix, inner) {
        (p, "") => p.to_string(),
        ("", i) => i.to_string(),
        (p, i) => format!("{p}.{i}"),
    };
    let msg = e.message().trim();
    let field = ["unknown field `", "missing field `"].iter().find_map(|p| {
        msg.strip_prefix(p)
            .and_then(|r| r.split_once('`'))
            .map(|(f, _)| f)
    });
    let key = match (path.as_str(), field) {
        ("", Some(f)) => f.to_string(),
        (p, Some(f)) => format!("{p}.{f}"),
        (p, None) => p.to_string(),
    };
    (key, msg.to_string())
}

/// The key `key` of the deserialisation error `e` of `doc` (as a `T`) with the indices of the
/// arrays on its way: `initial.phi[1].x[0]` for `initial.phi.x`, `two_phase.probes[0][1]` for
/// `two_phase.probes`. A value deserialised from a TOML value loses them; the text of `doc`,
/// read as a `T`, gives the same error with the span of the offending value, and the deepest
/// value of the parsed text whose span holds it is the one. `key` stands where that does not
/// give the same error or lies off `key`'s path.
fn indexed_key<T: serde::de::DeserializeOwned>(
    doc: &toml::Table,
    e: &toml::de::Error,
    key: &str,
) -> String {
    use toml::de::{DeTable, DeValue};
    type Node<'a> = toml::Spanned<DeValue<'a>>;
    type Best = Option<(usize, String)>;
    /// `path`, `depth` keys and indices deep, as the deepest yet if its span `s` holds `span`.
    fn hit(
        s: std::ops::Range<usize>,
        span: &std::ops::Range<usize>,
        path: &str,
        d: usize,
        best: &mut Best,
    ) {
        if s.start <= span.start && span.end <= s.end && best.as_ref().is_none_or(|b| d > b.0) {
            *best = Some((d, path.to_string()));
        }
    }
    /// The deepest node at or below `v` (at `path`, `depth` deep) whose span, or whose key's (an
    /// unknown field's error is at the key), holds `span`.
    fn deepest(
        path: String,
        depth: usize,
        v: &Node,
        span: &std::ops::Range<usize>,
        best: &mut Best,
    ) {
        hit(v.span(), span, &path, depth, best);
        match v.get_ref() {
            DeValue::Table(t) => {
                for (k, x) in t.iter() {
                    let p = format!("{path}.{}", k.get_ref());
                    hit(k.span(), span, &p, depth + 1, best);
                    deepest(p, depth + 1, x, span, best);
                }
            }
            DeValue::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    deepest(format!("{path}[{i}]"), depth + 1, x, span, best);
                }
            }
            _ => {}
        }
    }
    let found = (|| {
        let text = toml::to_string(doc).ok()?;
        let again = toml::from_str::<T>(&text).err()?;
        let span = again.span().filter(|_| again.message() == e.message())?;
        let tree = DeTable::parse(&text).ok()?;
        let mut best = None;
        for (k, x) in tree.get_ref().iter() {
            hit(k.span(), &span, k.get_ref(), 1, &mut best);
            deepest(k.get_ref().to_string(), 1, x, &span, &mut best);
        }
        best.map(|(_, p)| p)
    })();
    let Some(found) = found else {
        return key.to_string();
    };
    // the found path without its indices, to lie on `key`'s
    let mut bare = String::new();
    let mut depth = 0;
    for c in found.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            c if depth == 0 => bare.push(c),
            _ => {}
        }
    }
    if key == bare {
        found
    } else if let Some(rest) = key.strip_prefix(&bare).filter(|r| r.starts_with('.')) {
        format!("{found}{rest}")
    } else {
        key.to_string()
    }
}

/// The values an unsigned integer key of a scene or mesh file allows (`key` as an error names
/// it, indices and all): what a type error of the key says it expects, and what the checks
/// ([`Scene::check`], [`check_solver`], [`build_axis`]) refuse outside. A key of none of these
/// is any integer its type holds.
fn integer_range(key: &str) -> Option<&'static str> {
    let bare: String = key
        .split('.')
        .map(|p| p.split('[').next().unwrap_or(p))
        .collect::<Vec<_>>()
        .join(".");
    let solver = |k: &str| {
        ["numerics.momentum_solver.", "numerics.pressure_solver."]
            .iter()
            .any(|s| bare.strip_prefix(s) == Some(k))
    };
    let axis = ["x.", "y.", "mesh.x.", "mesh.y."].iter().any(|a| {
        bare.strip_prefix(a)
            .is_some_and(|r| r == "cells" || r == "segments.cells")
    });
    Some(match bare.as_str() {
        "mesh.refine" | "mesh.refine_x" | "mesh.refine_y" | "numerics.picard_max_iters" => {
            "an integer >= 1"
        }
        "numerics.tension_passes" => "an integer in [0, 16]",
        "numerics.picard_anderson" => "an integer in [0, 8]",
        "numerics.rate_passes" => "0 or an integer in [2, 64]",
        _ if axis || solver("max_iters") => "an integer >= 1",
        _ if solver("amg.sweeps") => "an integer in [1, 16]",
        _ if solver("amg.max_coarse") => "an integer in [1, 5000]",
        _ => return None,
    })
}

/// [`integer_range`] of a key that has one.
fn int_allowed(key: &str) -> &'static str {
    integer_range(key).unwrap_or("an integer >= 0")
}

fn input_err(file: &Path, message: impl Into<String>) -> Error {
    Error::Input {
        file: file.to_path_buf(),
        message: message.into(),
    }
}

fn value_err(file: &Path, key: &str, value: impl Shown, allowed: &str) -> Error {
    Error::Value {
        file: file.to_path_buf(),
        key: key.to_string(),
        value: value.shown(),
        allowed: allowed.to_string(),
    }
}

/// A value as an error shows it: a float as a scene would write it (`1e-300`, not 300 zeros
/// after the point: with an exponent below 1e-3 and from 1e6 on), anything else as it prints.
trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        let a = self.abs();
        if a != 0.0 && a.is_finite() && !(1e-3..1e6).contains(&a) {
            format!("{self:e}")
        } else {
            format!("{self}")
        }
    }
}

macro_rules! shown_as_printed {
    ($($t:ty),*) => {
        $(impl Shown for $t {
            fn shown(&self) -> String {
                self.to_string()
            }
        })*
    };
}
shown_as_printed!(
    u32,
    u64,
    usize,
    i32,
    &str,
    String,
    toml::Value,
    &toml::Value
);

/// A validation message `"part: key = value: allowed"` as an error naming `prefix.part.key`.
fn keyed_err(file: &Path, prefix: &str, message: &str) -> Error {
    let parts: Vec<&str> = message.split(": ").collect();
    if let Some(k) = parts.iter().position(|p| p.contains(" = ")) {
        let (key, value) = parts[k].split_once(" = ").unwrap();
        let mut path = vec![prefix];
        path.extend(parts[..k].iter().copied());
        path.push(key.trim());
        return value_err(file, &path.join("."), value, &parts[k + 1..].join(": "));
    }
    value_err(file, prefix, "(table)", message)
}

/// Where a value of a loaded scene was given: in a scene file (the scene's own, or a base it
/// extends) or by an override `--set KEY=VALUE` (the text of the override).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Origin {
    File(PathBuf),
    Set(String),
}

impl Origin {
    fn describe(&self) -> String {
        match self {
            Origin::File(p) => p.display().to_string(),
            Origin::Set(o) => format!("--set `{o}`"),
        }
    }
}

/// The origin of every value of a scene as it is checked (its bases merged, the overrides
/// applied), by dotted key. A value is anything but a table; an array is one value (a base's
/// array and an override's are replaced whole). A key that the scene leaves to its default has
/// none. An error found in a value names the file the value was written in, or the override
/// that gave it ([`Origins::attribute`]), not the scene file that was loaded.
#[derive(Clone, Debug, Default)]
struct Origins(std::collections::BTreeMap<String, Origin>);

impl Origins {
    /// Every value of `doc` (a parsed scene file) given by `origin`.
    fn of(doc: &toml::Table, origin: &Origin) -> Self {
        let mut keys = Vec::new();
        leaf_keys("", doc, &mut keys);
        Self(keys.into_iter().map(|k| (k, origin.clone())).collect())
    }

    /// The override `o` sets `key` to `value`: it replaces every value at or under `key`.
    fn set(&mut self, key: &str, value: &toml::Value, o: &str) {
        let under = format!("{key}.");
        self.0.retain(|k, _| k != key && !k.starts_with(&under));
        let mut keys = Vec::new();
        match value {
            toml::Value::Table(t) => leaf_keys(key, t, &mut keys),
            _ => keys.push(key.to_string()),
        }
        for k in keys {
            self.0.insert(k, Origin::Set(o.to_string()));
        }
    }

    /// The origins of the value at `key`, a key as an error names it (`initial.phi[0].value` lies
    /// in the array `initial.phi`): the origin of the value holding it, else (a table's key)
    /// those of every value under it, each once, in order; none for a default.
    fn of_key(&self, key: &str) -> Vec<&Origin> {
        let key = key.split('[').next().unwrap_or(key);
        let mut prefix = key;
        loop {
            if let Some(o) = self.0.get(prefix) {
                return vec![o];
            }
            match prefix.rsplit_once('.') {
                Some((p, _)) => prefix = p,
                None => break,
            }
        }
        let under = format!("{key}.");
        let mut v: Vec<&Origin> = (self.0.range(under.clone()..))
            .take_while(|(k, _)| k.starts_with(&under))
            .map(|(_, o)| o)
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// An error of the scene file `scene` about `key` (an [`Error::Value`] names its own key;
    /// an [`Error::Input`] is a deserialisation error "key `a.b`: ..." and `key` is given), told
    /// where the value was given: a value from a base names the base file, one from an override
    /// is an error of that `--set` (on the scene file), and a table whose values come from
    /// several places names them all. An error of another file (a mesh file, a base's own
    /// `extends`), or about a key the scene leaves to its default, is as it was.
    fn attribute(&self, scene: &Path, key: Option<&str>, e: Error) -> Error {
        let origins = match &e {
            Error::Value { file, key, .. } if file == scene => self.of_key(key),
            Error::Input { file, .. } if file == scene => key.map_or(vec![], |k| self.of_key(k)),
            _ => return e,
        };
        let own = Origin::File(scene.to_path_buf());
        let base_note = format!(
            " (a value of this file, a base of {} through `extends`)",
            scene.display()
        );
        match (origins.as_slice(), e) {
            ([], e) => e,
            ([o], e) if **o == own => e,
            (
                [Origin::File(b)],
                Error::Value {
                    key,
                    value,
                    allowed,
                    ..
                },
            ) => Error::Value {
                file: b.clone(),
                key,
                value,
                allowed: format!("{allowed}{base_note}"),
            },
            ([Origin::File(b)], Error::Input { message, .. }) => Error::Input {
                file: b.clone(),
                message: format!("{message}{base_note}"),
            },
            (
                [Origin::Set(o)],
                Error::Value {
                    file,
                    key,
                    value,
                    allowed,
                },
            ) => Error::Input {
                file,
                message: format!("--set `{o}`: key `{key}` = {value}: {allowed}"),
            },
            ([Origin::Set(o)], Error::Input { file, message }) => Error::Input {
                file,
                message: format!("--set `{o}`: {message}"),
            },
            (many, e) => {
                let from: Vec<String> = many.iter().map(|o| o.describe()).collect();
                let note = |key: &str| {
                    format!(" (the values under `{key}` come from {})", from.join(", "))
                };
                match e {
                    Error::Value {
                        file,
                        key,
                        value,
                        allowed,
                    } => Error::Value {
                        allowed: format!("{allowed}{}", note(&key)),
                        file,
                        key,
                        value,
                    },
                    Error::Input { file, message } => Error::Input {
                        message: format!("{message}{}", note(key.unwrap_or(""))),
                        file,
                    },
                    other => other,
                }
            }
        }
    }
}

/// The dotted keys of every value of `table` that is not a table, below `prefix`.
fn leaf_keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaf_keys(&key, t, out),
            _ => out.push(key),
        }
    }
}

/// `extends = "base.toml"` (a path relative to the scene): the scene is the base with the scene's
/// own keys merged over it, table by table (a value or an array replaces the base's). Bases may
/// extend further bases. Returns the merged scene and the file that gave each of its values.
fn resolve_extends(
    mut doc: toml::Table,
    path: &Path,
    depth: usize,
) -> Result<(toml::Table, Origins)> {
    let Some(ext) = doc.remove("extends") else {
        let origins = Origins::of(&doc, &Origin::File(path.to_path_buf()));
        return Ok((doc, origins));
    };
    let toml::Value::String(rel) = ext else {
        return Err(value_err(
            path,
            "extends",
            ext,
            "must be a path (string) to a base scene file",
        ));
    };
    if depth > 8 {
        return Err(value_err(
            path,
            "extends",
            format!("\"{rel}\""),
            "bases nest more than 8 deep (a cycle?)",
        ));
    }
    let base_path = path.parent().unwrap_or_else(|| Path::new(".")).join(&rel);
    let text = std::fs::read_to_string(&base_path).map_err(|e| {
        value_err(
            path,
            "extends",
            format!("\"{rel}\""),
            &format!("a readable base scene ({}: {e})", base_path.display()),
        )
    })?;
    let base: toml::Table = toml::from_str(&text).map_err(|e| {
        input_err(
            &base_path,
            format!("malformed TOML: {}", e.to_string().trim()),
        )
    })?;
    let (mut base, base_origins) = resolve_extends(base, &base_path, depth + 1)?;
    fn merge(into: &mut toml::Table, from: toml::Table) {
        for (k, v) in from {
            match (into.get_mut(&k), v) {
                (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                (_, v) => {
                    into.insert(k, v);
                }
            }
        }
    }
    // a relative mesh file named by the base is relative to the base
    if let (Some(toml::Value::Table(m)), None) = (
        base.get_mut("mesh"),
        doc.get("mesh").and_then(|m| m.get("file")),
    ) {
        if let Some(toml::Value::String(f)) = m.get("file").cloned() {
            let from_scene = pathdiff(
                &base_path
                    .parent()
                    .unwrap_or_else(|| Path::new("."))
                    .join(&f),
                path.parent().unwrap_or_else(|| Path::new(".")),
            );
            m.insert("file".into(), toml::Value::String(from_scene));
        }
    }
    // a value of the merged scene is the scene's own where the scene has it, else the base's
    let own = Origins::of(&doc, &Origin::File(path.to_path_buf()));
    merge(&mut base, doc);
    let mut keys = Vec::new();
    leaf_keys("", &base, &mut keys);
    let origins = keys
        .into_iter()
        .map(|k| {
            let o = (own.0.get(&k).or_else(|| base_origins.0.get(&k)))
                .cloned()
                .unwrap_or_else(|| Origin::File(base_path.clone()));
            (k, o)
        })
        .collect();
    Ok((base, Origins(origins)))
}

/// `target` relative to `dir` when both are relative paths sharing a prefix (else `target`).
fn pathdiff(target: &Path, dir: &Path) -> String {
    let t: Vec<_> = target.components().collect();
    let d: Vec<_> = dir.components().collect();
    let common = t.iter().zip(&d).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..d.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c.as_os_str());
    }
    out.to_string_lossy().into_owned()
}

/// The largest grid a scene may have, in cells after refinement (each axis is bounded by 10^8
/// alone): a run of 10^5 cells takes 150-340 MB (validation/README.md), so 5 10^7 cells take
/// 75-170 GB.
pub const MAX_CELLS: u64 = 50_000_000;

/// `factor_limit_mb` of a two-phase scene's pressure system ([`fill_solver_defaults`]).
pub const TWO_FIELD_FACTOR_LIMIT_MB: f64 = crate::linsolve::DEFAULT_FACTOR_LIMIT_MB;

/// The keys a scene's `[numerics.pressure_solver]` table leaves out take the pressure solver's
/// defaults (`rel_tol` 1e-10, `factor_limit_mb` 16), not those of a solver table in general (the
/// momentum's): serde's field defaults are the type's, so a table with `precond` alone (or a
/// `--set numerics.pressure_solver.precond=...`) silently solved the pressure to 1e-9 before.
///
/// A two-phase scene's pressure system is the two-field projection, whose multigrid is weak
/// (70.8 CG iterations a solve against 2.4 with its factor on the Rondon column): its `auto`
/// keeps the factor up to the momentum's limit, 64 MB (the 003 collapse at 89,856 cells: 10.8
/// against 20.4 CPU s for 5 steps, 332 against 295 MB; validation/benchmarks/README.md).
///
/// A two-phase scene's two systems make their factors at every solve (`reuse_factor = false`):
/// their operators change at every pass, so a kept factor was refreshed at the next solve all
/// but always (the Rondon loose column at 600 x 192 to t = 0.4 s: 1064 factorisations in 1064
/// solves; the 003 loose column at 192 x 52, 300 steps: 1208 in 1209, the same CPU either way)
/// and was storage held through the other system's solve; now one buffer holds each system's
/// factor in turn ([`crate::linsolve::SpdSolver::lend_storage`]).
fn fill_solver_defaults(doc: &mut toml::Table) {
    if doc.contains_key("two_phase") {
        let num = doc
            .entry("numerics")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(num) = num {
            for system in ["momentum_solver", "pressure_solver"] {
                let t = num
                    .entry(system)
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(t) = t {
                    if system == "pressure_solver" {
                        t.entry("factor_limit_mb")
                            .or_insert(toml::Value::Float(TWO_FIELD_FACTOR_LIMIT_MB));
                    }
                    t.entry("reuse_factor")
                        .or_insert(toml::Value::Boolean(false));
                }
            }
        }
    }
    let Some(toml::Value::Table(num)) = doc.get_mut("numerics") else {
        return;
    };
    let defaults = crate::model::Numerics::default();
    for (key, params) in [
        ("momentum_solver", defaults.momentum_solver),
        ("pressure_solver", defaults.pressure_solver),
    ] {
        let Some(toml::Value::Table(t)) = num.get_mut(key) else {
            continue;
        };
        let Ok(toml::Value::Table(d)) = toml::Value::try_from(params) else {
            continue;
        };
        for (k, v) in d {
            // a nested table (`amg`) keeps serde's defaults for the keys it leaves out
            if !v.is_table() {
                t.entry(k).or_insert(v);
            }
        }
    }
}

/// `numerics.nested_dissection` (a bool, before 2026-12-24) is read as the solvers' `ordering`
/// (`true`: `"nested_dissection"`, `false`: `"amd"`) where a solver table does not set one, so
/// that the resolved scene of an older run loads and runs as it ran.
fn migrate_nested_dissection(doc: &mut toml::Table) -> std::result::Result<(), String> {
    let Some(toml::Value::Table(num)) = doc.get_mut("numerics") else {
        return Ok(());
    };
    let Some(old) = num.remove("nested_dissection") else {
        return Ok(());
    };
    let Some(nd) = old.as_bool() else {
        return Err(format!(
            "key `numerics.nested_dissection`: expected true or false (it is replaced by \
             `numerics.momentum_solver.ordering` and `numerics.pressure_solver.ordering`: \
             \"auto\", \"amd\" or \"nested_dissection\"), got {old}"
        ));
    };
    let ordering = if nd { "nested_dissection" } else { "amd" };
    for key in ["momentum_solver", "pressure_solver"] {
        let t = num
            .entry(key)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = t {
            t.entry("ordering")
                .or_insert_with(|| toml::Value::String(ordering.into()));
        }
    }
    Ok(())
}

/// Whether `raw` is a decimal integer as TOML writes one (a sign, digits and `_`, no leading
/// zero) that is beyond its 64 bits.
fn is_integer_beyond_toml(raw: &str) -> bool {
    let t = raw.replace('_', "");
    let digits = t.strip_prefix(['+', '-']).unwrap_or(&t);
    !digits.is_empty()
        && !digits.starts_with('0')
        && digits.bytes().all(|b| b.is_ascii_digit())
        && t.parse::<i64>().is_err()
}

/// Apply `key=value` overrides to a parsed TOML document (of the scene file `file`). `extends`
/// is refused: it belongs in the file (the bases are merged before the overrides).
pub fn apply_overrides(doc: &mut toml::Table, overrides: &[String], file: &Path) -> Result<()> {
    apply_overrides_with(doc, overrides, file, &mut Origins::default())
}

/// [`apply_overrides`], recording in `origins` the values each override gives.
fn apply_overrides_with(
    doc: &mut toml::Table,
    overrides: &[String],
    file: &Path,
    origins: &mut Origins,
) -> Result<()> {
    for o in overrides {
        let Some((key, raw)) = o.split_once('=') else {
            return Err(input_err(file, format!("--set `{o}`: expected key=value")));
        };
        let key = key.trim();
        let raw = raw.trim();
        let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            Ok(t) => t["v"].clone(),
            // (an integer beyond 64 bits is no TOML value: not to be read as a string)
            Err(_) if is_integer_beyond_toml(raw) => {
                return Err(input_err(
                    file,
                    format!(
                        "--set `{o}`: {raw} is beyond TOML's integers, [-9223372036854775808, 9223372036854775807]"
                    ),
                ));
            }
            Err(_) => toml::Value::String(raw.to_string()),
        };
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(input_err(file, format!("--set `{o}`: malformed key")));
        }
        if parts[0] == "extends" {
            return Err(input_err(
                file,
                format!(
                    "--set `{o}`: `extends` is a key of the scene file, not an override: the bases are merged before the overrides, which edit the merged scene; give `extends` in the file, or --set the keys of the base themselves"
                ),
            ));
        }
        let mut table = &mut *doc;
        for p in &parts[..parts.len() - 1] {
            let entry = table
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                _ => {
                    return Err(input_err(
                        file,
                        format!("--set `{o}`: `{p}` is not a table"),
                    ));
                }
            };
        }
        origins.set(key, &value, o);
        table.insert(parts[parts.len() - 1].to_string(), value);
    }
    Ok(())
}

impl Scene {
    /// Read a scene file (and its mesh file), apply overrides and check every value.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| input_err(path, format!("cannot read scene: {e}")))?;
        let doc: toml::Table = toml::from_str(&text)
            .map_err(|e| input_err(path, format!("malformed TOML: {}", e.to_string().trim())))?;
        let (mut doc, mut origins) = resolve_extends(doc, path, 0)?;
        apply_overrides_with(&mut doc, overrides, path, &mut origins).map_err(|e| match e {
            Error::Input { file, message } => Error::Input {
                file,
                message: format!(
                    "{message}; allowed: --set KEY=VALUE, KEY a dotted path of scene keys (e.g. numerics.cfl=0.4, grains.regularisation.eta_max=100), VALUE a TOML value (a bare word is read as a string)"
                ),
            },
            other => other,
        })?;
        Self::from_doc(path, doc, &origins).map_err(|e| origins.attribute(path, None, e))
    }

    /// The scene of the resolved document `doc` of the scene file `path` (its bases merged, the
    /// overrides applied), checked; a deserialisation error names where its value was given.
    fn from_doc(path: &Path, mut doc: toml::Table, origins: &Origins) -> Result<Self> {
        /// A serde error as "key `a.b.c`: message": the full path of the key (serde names an
        /// unknown or missing field apart from the table holding it) and, for a type error, what
        /// the Rust type name means; named where its value was given ([`Origins::attribute`]).
        fn serde_err<T: serde::de::DeserializeOwned>(
            file: &Path,
            doc: &toml::Table,
            e: &toml::de::Error,
            origins: &Origins,
        ) -> Error {
            let text = e.to_string();
            if text.contains("TOML parse error") {
                return input_err(file, format!("malformed TOML: {}", text.trim()));
            }
            let (key, msg) = toml_error_key(e, "");
            let key = indexed_key::<T>(doc, e, &key);
            let mut msg = msg;
            // (a TOML integer is an i64: every one >= 0 fits a u64 or a usize)
            for (t, meaning) in [
                ("expected u64", "an integer >= 0"),
                ("expected u32", "an integer in [0, 4294967295]"),
                ("expected usize", "an integer >= 0"),
                ("expected f64", "a number"),
            ] {
                if msg.ends_with(t) {
                    let meaning = match integer_range(&key).filter(|_| t != "expected f64") {
                        // (a u32 key's range stops where its type does)
                        Some(r) if t == "expected u32" && !r.contains('[') => {
                            format!("{r}, at most 4294967295")
                        }
                        Some(r) => r.to_string(),
                        None => meaning.to_string(),
                    };
                    msg.push_str(&format!(" ({meaning})"));
                }
            }
            if msg.contains("expected struct ") {
                msg.push_str(" (a table)");
            } else if msg.ends_with("expected a sequence") {
                msg.push_str(" (an array)");
            }
            origins.attribute(file, Some(&key), keyed_serde_error(file, &key, msg))
        }
        migrate_nested_dissection(&mut doc).map_err(|m| {
            origins.attribute(path, Some("numerics.nested_dissection"), input_err(path, m))
        })?;
        fill_solver_defaults(&mut doc);
        let spec: SceneFile = SceneFile::deserialize(toml::Value::Table(doc.clone()))
            .map_err(|e| serde_err::<SceneFile>(path, &doc, &e, origins))?;
        let mesh = match (&spec.mesh.file, &spec.mesh.x, &spec.mesh.y) {
            (Some(f), None, None) => {
                let mp = path.parent().unwrap_or_else(|| Path::new(".")).join(f);
                let mt = std::fs::read_to_string(&mp).map_err(|e| {
                    value_err(
                        path,
                        "mesh.file",
                        format!("\"{f}\""),
                        &format!("a readable mesh file ({}: {e})", mp.display()),
                    )
                })?;
                // parse, then deserialise from the table, so that a bad value names its key
                let mdoc: toml::Table = toml::from_str(&mt).map_err(|e| {
                    input_err(
                        &mp,
                        format!("malformed mesh file: {}", e.to_string().trim()),
                    )
                })?;
                let m = MeshFile::deserialize(toml::Value::Table(mdoc.clone())).map_err(|e| {
                    match serde_err::<MeshFile>(&mp, &mdoc, &e, &Origins::default()) {
                        Error::Input { file, message } => Error::Input {
                            file,
                            message: format!("malformed mesh file: {message}"),
                        },
                        other => other,
                    }
                })?;
                // check the mesh in its own file's name
                build_axis(&m.x, 1, false, &mp, "x")?;
                build_axis(&m.y, 1, false, &mp, "y")?;
                m
            }
            (None, Some(x), Some(y)) => MeshFile {
                description: String::new(),
                x: x.clone(),
                y: y.clone(),
            },
            _ => {
                return Err(value_err(
                    path,
                    "mesh",
                    "(table)",
                    "either `file` (a mesh file) or both `x` and `y` (axes inline)",
                ));
            }
        };
        let scene = Self {
            file: path.to_path_buf(),
            spec,
            mesh,
            origins: origins.clone(),
        };
        scene.check()?;
        Ok(scene)
    }

    fn check(&self) -> Result<()> {
        let f = self.file.as_path();
        let s = &self.spec;
        let pos = |key: &str, v: f64, unit: &str| -> Result<()> {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(value_err(
                    f,
                    key,
                    v,
                    &format!("must be a finite number > 0 ({unit})"),
                ))
            }
        };
        for (key, r) in [
            ("mesh.refine", Some(s.mesh.refine)),
            ("mesh.refine_x", s.mesh.refine_x),
            ("mesh.refine_y", s.mesh.refine_y),
        ] {
            if r == Some(0) {
                return Err(value_err(
                    f,
                    key,
                    0,
                    &format!("must be {}", int_allowed(key)),
                ));
            }
        }
        pos("fluid.rho", s.fluid.rho, "kg/m3")?;
        pos("fluid.eta", s.fluid.eta, "Pa s")?;
        if !(s.fluid.yield_stress >= 0.0) || !s.fluid.yield_stress.is_finite() {
            return Err(value_err(
                f,
                "fluid.yield_stress",
                s.fluid.yield_stress,
                "must be >= 0 (Pa)",
            ));
        }
        if s.fluid.yield_stress > 0.0 {
            s.fluid
                .regularisation
                .validate()
                .map_err(|m| keyed_err(f, "fluid.regularisation", &m))?;
        }
        if !(s.gravity.g >= 0.0) || !s.gravity.g.is_finite() {
            return Err(value_err(
                f,
                "gravity.g",
                s.gravity.g,
                "must be >= 0 (m/s2)",
            ));
        }
        if !(s.gravity.slope_deg.abs() < 90.0) {
            return Err(value_err(
                f,
                "gravity.slope_deg",
                s.gravity.slope_deg,
                "must be in (-90, 90) degrees",
            ));
        }
        if let Some(g) = &s.grains {
            pos("grains.rho_s", g.rho_s, "kg/m3")?;
            pos("grains.d", g.d, "m")?;
            if !(g.phi_max > 0.0 && g.phi_max <= 1.0) {
                return Err(value_err(
                    f,
                    "grains.phi_max",
                    g.phi_max,
                    "must be in (0, 1]",
                ));
            }
            match &g.rheology {
                Some(RheologySpec::MuI { mu_s, mu_2, i_0 }) => JopMuI {
                    mu_s: *mu_s,
                    mu_2: *mu_2,
                    i_0: *i_0,
                }
                .validate()
                .map_err(|m| keyed_err(f, "grains.rheology", &m))?,
                None if s.two_phase.is_none() => {
                    return Err(value_err(
                        f,
                        "grains.rheology",
                        "(missing)",
                        "required for the one-velocity model: e.g. { law = \"mu_i\", mu_s = 0.32, mu_2 = 0.6, i_0 = 0.4 } (a two-phase scene gives [two_phase.rheology] instead)",
                    ));
                }
                None => {}
            }
            g.regularisation
                .validate()
                .map_err(|m| keyed_err(f, "grains.regularisation", &m))?;
        }
        let phi_max = s.grains.as_ref().map_or(0.0, |g| g.phi_max);
        for (k, r) in s.initial.phi.iter().enumerate() {
            let key = format!("initial.phi[{k}].value");
            if !(r.value >= 0.0 && r.value <= 1.0) {
                return Err(value_err(f, &key, r.value, "must be in [0, 1]"));
            }
            if s.grains.is_none() && r.value > 0.0 {
                return Err(value_err(f, &key, r.value, "grains need a [grains] table"));
            }
            if r.value > phi_max {
                return Err(value_err(
                    f,
                    &key,
                    r.value,
                    &format!("must not exceed grains.phi_max = {phi_max}"),
                ));
            }
            for (axis, range) in [("x", r.x), ("y", r.y)] {
                if let Some([a, b]) = range {
                    if !(a < b) || !a.is_finite() || !b.is_finite() {
                        return Err(value_err(
                            f,
                            &format!("initial.phi[{k}].{axis}"),
                            format!("[{a}, {b}]"),
                            "must be an increasing pair of finite numbers",
                        ));
                    }
                }
            }
        }
        let t = &s.time;
        pos("time.t_end", t.t_end, "s")?;
        if !(t.dt_max > 0.0) {
            return Err(value_err(f, "time.dt_max", t.dt_max, "must be > 0 (s)"));
        }
        if let Some(d) = t.dt_init {
            pos("time.dt_init", d, "s")?;
        }
        let n = &s.numerics;
        pos("numerics.dt_min", n.dt_min, "s")?;
        if t.dt_max < n.dt_min {
            return Err(value_err(
                f,
                "time.dt_max",
                t.dt_max,
                &format!(
                    "must be >= numerics.dt_min = {} (s; every step would be below the step at which a failing step stops the run)",
                    n.dt_min.shown()
                ),
            ));
        }
        // the steps to t_end at the largest step (with dt_growth = 1 the step never grows past
        // dt_init), unless max_steps stops the run before
        match t.dt_init {
            Some(d) if n.dt_growth == 1.0 && d < t.dt_max => steps_to_end(
                f,
                t,
                ("time.dt_init", d),
                d,
                "t_end / dt_init: with numerics.dt_growth = 1 the step does not grow",
                "give a larger value",
            )?,
            _ => steps_to_end(
                f,
                t,
                ("time.dt_max", t.dt_max),
                t.dt_max,
                "t_end / dt_max",
                "give a larger value",
            )?,
        }
        if let Some(tol) = t.steady_tol {
            pos("time.steady_tol", tol, "1/s")?;
        }
        if !(n.cfl >= MIN_CFL && n.cfl <= 1.0) {
            return Err(value_err(
                f,
                "numerics.cfl",
                n.cfl,
                "must be in [1e-6, 1] (the FCT transport is bounded for a sum of outgoing Courant numbers <= 1; below 1e-6 a step moves the flow by less than a millionth of a cell)",
            ));
        }
        if !(n.cfl_reject >= n.cfl && n.cfl_reject <= 2.0) {
            return Err(value_err(
                f,
                "numerics.cfl_reject",
                n.cfl_reject,
                "must be in [cfl, 2]",
            ));
        }
        if !(n.dt_growth >= 1.0 && n.dt_growth <= 10.0) {
            return Err(value_err(
                f,
                "numerics.dt_growth",
                n.dt_growth,
                "must be in [1, 10]",
            ));
        }
        if !(n.theta >= 0.5 && n.theta <= 1.0) {
            return Err(value_err(
                f,
                "numerics.theta",
                n.theta,
                "must be in [0.5, 1] (unconditionally stable theta-scheme)",
            ));
        }
        if n.picard_max_iters == 0 {
            let key = "numerics.picard_max_iters";
            return Err(value_err(
                f,
                key,
                0,
                &format!("must be {}", int_allowed(key)),
            ));
        }
        pos("numerics.picard_tol", n.picard_tol, "-")?;
        if n.tension_passes > 16 {
            return Err(value_err(
                f,
                "numerics.tension_passes",
                n.tension_passes,
                &format!("must be {}", int_allowed("numerics.tension_passes")),
            ));
        }
        if n.picard_anderson > 8 {
            return Err(value_err(
                f,
                "numerics.picard_anderson",
                n.picard_anderson,
                &format!(
                    "must be {} (0: plain Picard passes)",
                    int_allowed("numerics.picard_anderson")
                ),
            ));
        }
        if n.rate_passes == 1 || n.rate_passes > 64 {
            return Err(value_err(
                f,
                "numerics.rate_passes",
                n.rate_passes,
                "must be 0 (the rate never held) or an integer in [2, 64] (1 would hold the \
                 extrapolated iterate's rate, an explicit viscosity that lets a dense column \
                 collapse)",
            ));
        }
        if !(n.picard_reject >= 0.0 && n.picard_reject.is_finite()) {
            return Err(value_err(
                f,
                "numerics.picard_reject",
                n.picard_reject,
                "must be a finite number >= 0 (0: never reject a step for its passes)",
            ));
        }
        if !(0.0..=0.1).contains(&n.picard_forcing) {
            return Err(value_err(
                f,
                "numerics.picard_forcing",
                n.picard_forcing,
                "must be in [0, 0.1] (0: every pass solves the momentum to its rel_tol)",
            ));
        }
        for (key, p) in [
            ("numerics.momentum_solver", &n.momentum_solver),
            ("numerics.pressure_solver", &n.pressure_solver),
        ] {
            check_solver(f, key, p)?;
        }
        if let Some(e) = s.output.every {
            pos("output.every", e, "s")?;
        }
        if !(s.output.growth >= 1.0 && s.output.growth <= 10.0) {
            return Err(value_err(
                f,
                "output.growth",
                s.output.growth,
                "must be in [1, 10] (the ratio of successive snapshot intervals; 1: uniform)",
            ));
        }
        let outputs = s.output.output_count(s.time.t_end);
        if outputs > MAX_OUTPUT_TIMES {
            let growth = if s.output.growth == 1.0 {
                "t_end / every".to_string()
            } else {
                format!("with output.growth = {}", s.output.growth)
            };
            let every = s.output.every.unwrap_or(s.time.t_end / 40.0);
            return Err(value_err(
                f,
                "output.every",
                // as written (1e-7, not 0.0000001)
                if every < 1e-3 {
                    format!("{every:e}")
                } else {
                    format!("{every}")
                },
                &format!(
                    "gives {outputs:.3e} output times up to time.t_end = {} ({growth}); at most {MAX_OUTPUT_TIMES} are allowed (each writes a snapshot and a checkpoint): give a larger every",
                    s.time.t_end
                ),
            ));
        }
        if !(s.output.checkpoint_every_s >= 0.0) {
            return Err(value_err(
                f,
                "output.checkpoint_every_s",
                s.output.checkpoint_every_s,
                "must be >= 0 (wall-clock s; inf for checkpoints at the snapshots only)",
            ));
        }
        if let Some(c) = &s.collapse {
            pos("collapse.l_i", c.l_i, "m")?;
            pos("collapse.h_i", c.h_i, "m")?;
            if let Some(h) = c.stop_after_rest {
                pos("collapse.stop_after_rest", h, "s")?;
            }
            if let Some(p) = c.phi_deposit {
                if !(p > 0.0 && p <= 1.0) {
                    return Err(value_err(f, "collapse.phi_deposit", p, "must be in (0, 1]"));
                }
            } else if !s.initial.phi.iter().any(|r| r.value > 0.0) {
                // the default is the largest initial phi: 0 would divide the layer thickness by 0
                return Err(value_err(
                    f,
                    "collapse.phi_deposit",
                    "(default: the largest initial phi = 0)",
                    "give phi_deposit in (0, 1], or an [[initial.phi]] region with value > 0",
                ));
            }
            if s.grains.is_none() {
                return Err(value_err(
                    f,
                    "collapse",
                    "(table)",
                    "collapse diagnostics need a [grains] table",
                ));
            }
        }
        let dry = if s.two_phase.is_none() {
            // the dry model's own checks (a load on the grains' walls)
            Some(self.model()?)
        } else {
            None
        };
        let grid = self.grid()?;
        let _ = grid;
        // the two-phase constants, walls and probes
        let two_phase = self.two_phase_model()?;
        // with dt_growth = 1 and no dt_init the step stays at the default first step, a small
        // fraction of the Courant step (known once the model is): count the steps at it too
        if t.dt_init.is_none() && n.dt_growth == 1.0 {
            let (d, how) = match (&dry, &two_phase) {
                (Some(m), _) => (dry_default_dt_init(n.cfl, m), "0.05 cfl h_min / U"),
                (_, Some(m)) => (
                    two_phase_default_dt_init(&m.phys),
                    "a thousandth of the grains' relaxation time",
                ),
                _ => (t.dt_max, ""),
            };
            if d < t.dt_max {
                steps_to_end(
                    f,
                    t,
                    ("numerics.dt_growth", 1.0),
                    d,
                    &format!(
                        "t_end / the default time.dt_init = {d:.3e} s, {how}: with dt_growth = 1 the step does not grow past it"
                    ),
                    "give time.dt_init (a step of the scene's accuracy), or numerics.dt_growth > 1 to let the Courant number set the step",
                )?;
            }
        }
        Ok(())
    }

    /// The walls.
    pub fn boundaries(&self) -> Result<Boundaries> {
        self.boundaries_of(&self.spec.boundary, "boundary")
    }

    /// The walls of a boundary table whose keys are named `{table}.left` etc. in errors.
    pub fn boundaries_of(&self, b: &BoundarySpec, tname: &str) -> Result<Boundaries> {
        let f = self.file.as_path();
        let wall = |key: &str, v: &toml::Value| -> Result<Wall> {
            let allowed = "one of \"no_slip\", \"free_slip\", \"outlet\", \"periodic\", or a table { kind = \"no_slip\", velocity = U } / { kind = \"outlet\", pressure = p, load = q } / { kind = \"navier\", slip_length = l } / { kind = \"coulomb\", friction = mu_w, slip_reg = u_r }";
            let (kind, table) = match v {
                toml::Value::String(s) => (s.as_str(), None),
                toml::Value::Table(t) => match t.get("kind") {
                    Some(toml::Value::String(s)) => (s.as_str(), Some(t)),
                    other => {
                        return Err(value_err(
                            f,
                            &format!("{tname}.{key}.kind"),
                            other.map_or("(missing)".to_string(), |v| v.to_string()),
                            allowed,
                        ));
                    }
                },
                other => return Err(value_err(f, &format!("{tname}.{key}"), other, allowed)),
            };
            let num = |name: &str| -> Result<f64> {
                match table.and_then(|t| t.get(name)) {
                    None => Ok(0.0),
                    Some(toml::Value::Float(x)) if x.is_finite() => Ok(*x),
                    Some(toml::Value::Integer(i)) => Ok(*i as f64),
                    Some(other) => Err(value_err(
                        f,
                        &format!("{tname}.{key}.{name}"),
                        other,
                        &format!(
                            "must be a finite number ({})",
                            match name {
                                "velocity" | "slip_reg" => "m/s",
                                "slip_length" => "m",
                                "friction" => "a friction coefficient",
                                _ => "Pa",
                            }
                        ),
                    )),
                }
            };
            if let Some(t) = table {
                let ok: &[&str] = match kind {
                    "no_slip" => &["kind", "velocity"],
                    "outlet" => &["kind", "pressure", "load"],
                    "navier" => &["kind", "slip_length"],
                    "coulomb" => &["kind", "friction", "slip_reg"],
                    _ => &["kind"],
                };
                if let Some(k) = t.keys().find(|k| !ok.contains(&k.as_str())) {
                    return Err(value_err(
                        f,
                        &format!("{tname}.{key}.{k}"),
                        "(key)",
                        &format!(
                            "unknown key for a `{kind}` wall; allowed: {}",
                            ok.join(", ")
                        ),
                    ));
                }
            }
            match kind {
                "no_slip" => Ok(Wall::NoSlip {
                    velocity: num("velocity")?,
                }),
                "free_slip" => Ok(Wall::FreeSlip),
                "navier" | "coulomb" => {
                    let need = if kind == "navier" {
                        "slip_length"
                    } else {
                        "friction"
                    };
                    let what = if kind == "navier" {
                        "a finite number >= 0 (m): the slip length, shear stress eta u_w / slip_length"
                    } else {
                        "a finite number >= 0: the wall friction coefficient tan(delta), shear stress friction p_s at sliding"
                    };
                    let nonneg = |name: &str, what: &str| -> Result<Option<f64>> {
                        match table.and_then(|t| t.get(name)) {
                            None => Ok(None),
                            Some(toml::Value::Float(x)) if x.is_finite() && *x >= 0.0 => {
                                Ok(Some(*x))
                            }
                            Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as f64)),
                            Some(other) => Err(value_err(
                                f,
                                &format!("{tname}.{key}.{name}"),
                                other,
                                &format!("must be {what}"),
                            )),
                        }
                    };
                    let Some(x) = nonneg(need, what)? else {
                        return Err(value_err(
                            f,
                            &format!("{tname}.{key}.{need}"),
                            "(missing)",
                            &format!("a `{kind}` wall needs `{need}`: {what}"),
                        ));
                    };
                    if kind == "navier" {
                        Ok(Wall::Navier { slip_length: x })
                    } else {
                        let slip_reg = nonneg(
                            "slip_reg",
                            "a finite number > 0 (m/s): the slip velocity that regularises v/|v|",
                        )?;
                        if slip_reg == Some(0.0) {
                            return Err(value_err(
                                f,
                                &format!("{tname}.{key}.slip_reg"),
                                0.0,
                                "must be a finite number > 0 (m/s): the slip velocity that regularises v/|v| (omit it for gammadot_reg times the half cell)",
                            ));
                        }
                        Ok(Wall::Coulomb {
                            friction: x,
                            slip_reg,
                        })
                    }
                }
                "outlet" => {
                    let load = match table.and_then(|t| t.get("load")) {
                        None => None,
                        Some(toml::Value::Float(x)) if x.is_finite() && *x >= 0.0 => Some(*x),
                        Some(toml::Value::Integer(i)) if *i >= 0 => Some(*i as f64),
                        Some(other) => {
                            return Err(value_err(
                                f,
                                &format!("{tname}.{key}.load"),
                                other,
                                "must be a finite number >= 0 (Pa): the normal stress on the grains beyond the outlet",
                            ));
                        }
                    };
                    Ok(Wall::Outlet {
                        pressure: num("pressure")?,
                        load,
                    })
                }
                "periodic" => Ok(Wall::Periodic),
                other => Err(value_err(
                    f,
                    &format!("{tname}.{key}"),
                    format!("\"{other}\""),
                    allowed,
                )),
            }
        };
        let bc = Boundaries {
            left: wall("left", &b.left)?,
            right: wall("right", &b.right)?,
            bottom: wall("bottom", &b.bottom)?,
            top: wall("top", &b.top)?,
        };
        // name the offending side (Boundaries::validate below is the general check)
        match (bc.left == Wall::Periodic, bc.right == Wall::Periodic) {
            (true, false) => {
                return Err(value_err(
                    f,
                    &format!("{tname}.right"),
                    format!("\"{}\"", bc.right.name()),
                    &format!(
                        "must be \"periodic\" because {tname}.left is \"periodic\" (periodic pairs left with right)"
                    ),
                ));
            }
            (false, true) => {
                return Err(value_err(
                    f,
                    &format!("{tname}.left"),
                    format!("\"{}\"", bc.left.name()),
                    &format!(
                        "must be \"periodic\" because {tname}.right is \"periodic\" (periodic pairs left with right)"
                    ),
                ));
            }
            _ => {}
        }
        for (key, w) in [("bottom", bc.bottom), ("top", bc.top)] {
            if w == Wall::Periodic {
                return Err(value_err(
                    f,
                    &format!("{tname}.{key}"),
                    "\"periodic\"",
                    "one of \"no_slip\", \"free_slip\", \"outlet\" (periodic is allowed on left and right only)",
                ));
            }
        }
        bc.validate()
            .map_err(|e| value_err(f, tname, "(table)", &e.to_string()))?;
        Ok(bc)
    }

    /// The grid of the mesh at the scene's refinement.
    pub fn grid(&self) -> Result<Grid> {
        let f = self.file.as_path();
        let periodic = self.boundaries()?.periodic_x();
        let (rx, ry) = self.spec.mesh.refine_xy();
        let x = build_axis(&self.mesh.x, rx, periodic, f, "mesh.x")?;
        let y = build_axis(&self.mesh.y, ry, false, f, "mesh.y")?;
        // (each axis is bounded, their product too: a run allocates its fields at once)
        let cells = x.n() as u64 * y.n() as u64;
        if cells > MAX_CELLS {
            return Err(value_err(
                f,
                "mesh",
                format!("{} x {} cells", x.n(), y.n()),
                &format!(
                    "{cells} cells after refinement: at most {MAX_CELLS} (a run holds about \
                     1.5 kB a cell dry and 3 kB with a fluid: {:.0} GB)",
                    cells as f64 * 3e3 / 1e9
                ),
            ));
        }
        Grid::new(x, y).map_err(|e| value_err(f, "mesh", "(table)", &e.to_string()))
    }

    /// What the scene allows but probably does not mean, one sentence each (printed by `jackson2d
    /// run` and `check`, kept in summary.json): a packing in contact whose friction the dilatancy
    /// clip makes vanish at the start, a Coulomb wall whose lagged friction one Picard pass leaves
    /// behind. An invalid scene gives none (its errors come from the loaders).
    /// Where the value at `key` was given, as a warning names it: the scene file, a base of it
    /// through `extends`, or the `--set` that gave it (the scene file for a default).
    fn place(&self, key: &str) -> String {
        let scene = self.file.display();
        match self.origins.of_key(key).as_slice() {
            [Origin::File(b)] if *b != self.file => {
                format!("{} (a base of {scene} through `extends`)", b.display())
            }
            [Origin::Set(o)] => format!("{scene}: --set `{o}`"),
            _ => scene.to_string(),
        }
    }

    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let Ok(bc) = self.boundaries() {
            if let Some((side, _)) = bc
                .iter()
                .find(|(_, x)| matches!(x, Wall::Coulomb { .. }))
                .filter(|_| self.spec.numerics.picard_max_iters < 4)
            {
                let f = self.place("numerics.picard_max_iters");
                w.push(format!(
                    "{f}: boundary.{} is a Coulomb wall and numerics.picard_max_iters = {}: the \
                     wall's friction is lagged by a pass, so a plug released from rest lags (0.4 % \
                     with one pass, validation/wall_friction); take 10 or more",
                    side.key(),
                    self.spec.numerics.picard_max_iters
                ));
            }
        }
        if let Ok(Some(m)) = self.two_phase_model() {
            let ph = &m.phys;
            // the packings the scene specifies (its `initial.phi` values in contact), not the
            // cells they cut at their edges: a region whose top falls inside a cell row gives
            // that row a partial fraction (the 003 column at 96 x 26: 0.52 for 0.59)
            let in_contact: Vec<f64> = (self.spec.initial.phi.iter())
                .map(|r| r.value)
                .filter(|&p| p >= ph.phi_contact)
                .collect();
            // the critical-pressure closure without its dilation bound on a packing whose
            // dilatancy ratio K_p p_c at rest (the contact part of p_c, at the regularised rate)
            // passes one: the closure can feed its own dilation (twophase finding 8)
            if let crate::twophase::Closure::CriticalPressure {
                k_p,
                tan_psi_max: None,
            } = ph.closure
            {
                let densest = in_contact.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if densest.is_finite() {
                    let (p_c, _) = crate::physics::closures::critical_pressure_with_slope(
                        &ph.rheology,
                        &ph.jamming,
                        densest,
                        ph.gammadot_reg,
                        ph.d,
                        ph.rho_s,
                        ph.eta_f,
                    );
                    if k_p * p_c > 1.0 {
                        let f = self.place("two_phase.closure");
                        w.push(format!(
                            "{f}: two_phase.closure: the initial packing at phi = {densest} has \
                             K_p p_c = {:.3} > 1 at rest (p_c = {p_c:.4e} Pa) and no tan_psi_max: \
                             the closure's dilatancy ratio K_p (p_c - p_s) is unbounded, and a \
                             jammed start can feed its own dilation (validation/twophase finding \
                             8); set closure.tan_psi_max (0.4 is the Rondon calibration's clip)",
                            k_p * p_c
                        ));
                    }
                }
            }
            if let Some(dl) = ph.rheology.dilatancy {
                let loosest = in_contact.iter().copied().fold(f64::INFINITY, f64::min);
                // the law at rest (X = 0: no shear under a positive pressure), with the
                // out-of-equilibrium law where the scene has one
                let rest = ph
                    .rheology
                    .local(loosest, 0.0, 1.0, ph.d, ph.rho_s, ph.eta_f);
                let (mu_0, tan_psi) = (rest.mu_eq, rest.tan_psi);
                if loosest.is_finite() && mu_0 + tan_psi <= 0.0 {
                    let f = self.place("two_phase.rheology.dilatancy");
                    w.push(format!(
                        "{f}: the initial packing at phi = {loosest} is frictionless at rest: \
                         tan psi = k_dil (phi - phi_eq(0)) = {tan_psi:.3} (two_phase.rheology.\
                         dilatancy: k_dil = {}, tan_psi_max = {}) against mu_eq(0) = {mu_0}, and \
                         the friction mu_eq + tan psi is clamped at 0 until the packing compacts; \
                         a tan_psi_max below mu_eq(0) keeps a loose packing some friction",
                        dl.k_dil,
                        dl.tan_psi_max.map_or("none".into(), |x| x.to_string()),
                    ));
                }
            }
        }
        w
    }

    /// The two-phase model of a scene with `[two_phase]` (None without). Every constant is
    /// checked; an error names the key as it is written in the scene (`two_phase.closure.k_p`).
    pub fn two_phase_model(&self) -> Result<Option<crate::twophase::TwoPhaseModel>> {
        let Some(tp) = &self.spec.two_phase else {
            return Ok(None);
        };
        let f = self.file.as_path();
        let Some(g) = &self.spec.grains else {
            return Err(value_err(
                f,
                "grains",
                "(missing)",
                "a two-phase scene needs [grains] with rho_s, d and phi_max",
            ));
        };
        let s = &self.spec;
        if s.fluid.yield_stress > 0.0 {
            return Err(value_err(
                f,
                "fluid.yield_stress",
                s.fluid.yield_stress,
                "must be 0 in a two-phase scene (the interstitial fluid is Newtonian)",
            ));
        }
        if s.numerics.phi_flux == crate::advection::PhiFlux::Plic {
            return Err(value_err(
                f,
                "numerics.phi_flux",
                "\"plic\"",
                "\"plic\" reconstructs phi as a sharp marker (0 or phi_max), which the two-phase phi is not (it varies inside a packing); allowed here: \"lax_wendroff\", \"compressive\", \"surface\"",
            ));
        }
        let grid = self.grid()?;
        let solid_bc = self.boundaries()?;
        let fluid_bc = match &tp.fluid_boundary {
            Some(b) => {
                let fb = self.boundaries_of(b, "two_phase.fluid_boundary")?;
                if let Some((side, _)) = fb.iter().find(|(_, w)| w.load().is_some()) {
                    return Err(value_err(
                        f,
                        &format!("two_phase.fluid_boundary.{}", side.key()),
                        "(load)",
                        "a load acts on the grains: give it in [boundary], not on the fluid's walls",
                    ));
                }
                if let Some((side, _)) = fb.iter().find(|(_, w)| matches!(w, Wall::Coulomb { .. }))
                {
                    return Err(value_err(
                        f,
                        &format!("two_phase.fluid_boundary.{}", side.key()),
                        "\"coulomb\"",
                        "Coulomb friction is a law of the grains' walls ([boundary]); the fluid's walls are \"no_slip\", \"free_slip\", \"navier\" or \"outlet\"",
                    ));
                }
                fb
            }
            // the fluid sees the outlet, not the load on the grains, and a no-slip wall where the
            // grains have a Coulomb one (a rough wall for the fluid)
            None => Boundaries {
                left: without_load(solid_bc.left),
                right: without_load(solid_bc.right),
                bottom: without_load(solid_bc.bottom),
                top: without_load(solid_bc.top),
            },
        };
        let a = s.gravity.slope_deg.to_radians();
        let gravity = [s.gravity.g * a.sin(), -s.gravity.g * a.cos()];
        let phys = crate::twophase::TwoPhase {
            rho_s: g.rho_s,
            d: g.d,
            phi_max: g.phi_max,
            rho_f: s.fluid.rho,
            eta_f: s.fluid.eta,
            drag: tp.drag,
            fluid_stress: tp.fluid_stress,
            rheology: tp.rheology,
            closure: tp.closure,
            jamming: tp.jamming,
            gammadot_reg: tp.gammadot_reg,
            eta_max: tp.eta_max,
            phi_contact: tp.phi_contact,
            phi_empty: tp.phi_empty,
            layer_friction: tp.layer_friction,
            layer_faces: tp.layer_faces,
            tilted_tank: tp.tilted_tank,
        };
        phys.validate().map_err(|m| keyed_err(f, "two_phase", &m))?;
        let (x0, x1) = grid.x.range();
        let (y0, y1) = grid.y.range();
        for (k, p) in tp.probes.iter().enumerate() {
            if !(p[0] >= x0 && p[0] <= x1 && p[1] >= y0 && p[1] <= y1) {
                return Err(value_err(
                    f,
                    &format!("two_phase.probes[{k}]"),
                    format!("[{}, {}]", p[0], p[1]),
                    &format!("must lie in the domain x in [{x0}, {x1}], y in [{y0}, {y1}] (m)"),
                ));
            }
        }
        if tp.tilted_tank && !matches!(solid_bc.left, crate::boundary::Wall::Periodic) {
            return Err(value_err(
                f,
                "two_phase.tilted_tank",
                "true",
                "needs boundary.left = boundary.right = \"periodic\" (the tank's hydrostatic \
                 gradient along x replaces the end walls of an infinite layer)",
            ));
        }
        crate::twophase::TwoPhaseModel::new(grid, solid_bc, fluid_bc, gravity, phys)
            .map(Some)
            .map_err(|e| value_err(f, "two_phase.fluid_boundary", "(table)", &e.to_string()))
    }

    /// The physics and numerics of the scene.
    pub fn model(&self) -> Result<Model> {
        let s = &self.spec;
        let bc = self.boundaries()?;
        if let Some((side, _)) = bc.iter().find(|(_, w)| w.load().is_some()) {
            return Err(value_err(
                self.file.as_path(),
                &format!("boundary.{}.load", side.key()),
                "(load)",
                "a load on the grains needs a two-phase scene ([two_phase]); the dry model has one pressure",
            ));
        }
        let a = s.gravity.slope_deg.to_radians();
        let gravity = [s.gravity.g * a.sin(), -s.gravity.g * a.cos()];
        let fluid = Fluid {
            rho: s.fluid.rho,
            eta: s.fluid.eta,
            bingham: (s.fluid.yield_stress > 0.0).then_some(Bingham {
                tau_y: s.fluid.yield_stress,
                eta_p: s.fluid.eta,
                reg: s.fluid.regularisation,
            }),
        };
        let grains = s
            .grains
            .as_ref()
            .and_then(|g| g.rheology.as_ref().map(|r| (g, r)))
            .map(|(g, r)| Grains {
                rho_s: g.rho_s,
                d: g.d,
                phi_max: g.phi_max,
                law: match *r {
                    RheologySpec::MuI { mu_s, mu_2, i_0 } => {
                        FrictionLaw::MuI(JopMuI { mu_s, mu_2, i_0 })
                    }
                },
                reg: g.regularisation,
                mixing: g.mixing,
            });
        Ok(Model {
            grid: self.grid()?,
            bc,
            gravity,
            fluid,
            grains,
        })
    }

    /// The initial volume fraction (exact area fractions of the regions).
    pub fn initial_phi(&self, grid: &Grid) -> CellField {
        let mut phi = CellField::zeros(grid);
        let (x0, x1) = grid.x.range();
        let (y0, y1) = grid.y.range();
        for r in &self.spec.initial.phi {
            let [ax, bx] = r.x.unwrap_or([x0, x1]);
            let [ay, by] = r.y.unwrap_or([y0, y1]);
            for j in 0..grid.ny() {
                let (c0, c1) = (grid.y.node(j), grid.y.node(j + 1));
                let fy = ((c1.min(by) - c0.max(ay)) / (c1 - c0)).clamp(0.0, 1.0);
                if fy == 0.0 {
                    continue;
                }
                for i in 0..grid.nx() {
                    let (d0, d1) = (grid.x.node(i), grid.x.node(i + 1));
                    let fx = ((d1.min(bx) - d0.max(ax)) / (d1 - d0)).clamp(0.0, 1.0);
                    let frac = fx * fy;
                    if frac > 0.0 {
                        let k = grid.cell(i, j);
                        phi[k] = phi[k] * (1.0 - frac) + r.value * frac;
                    }
                }
            }
        }
        phi
    }

    /// The scene with its defaults filled in and the mesh inlined.
    fn resolved_spec(&self) -> SceneFile {
        let mut s = self.spec.clone();
        s.mesh = MeshRef {
            file: None,
            x: Some(self.mesh.x.clone()),
            y: Some(self.mesh.y.clone()),
            refine: s.mesh.refine,
            refine_x: s.mesh.refine_x,
            refine_y: s.mesh.refine_y,
        };
        s
    }

    /// The scene with its defaults filled in and the mesh inlined, as TOML.
    pub fn resolved_toml(&self) -> String {
        let mut out = format!(
            "# resolved scene written by jackson2d {} from {}\n",
            env!("CARGO_PKG_VERSION"),
            self.file.display()
        );
        out.push_str(
            &toml::to_string(&self.resolved_spec())
                .unwrap_or_else(|e| format!("# could not serialise: {e}\n")),
        );
        out
    }

    /// The resolved scene ([`Self::resolved_toml`]) as a TOML value: what a restart compares
    /// with the scene its checkpoint records ([`crate::run_dir`]).
    pub fn resolved_value(&self) -> std::result::Result<toml::Value, String> {
        toml::Value::try_from(self.resolved_spec()).map_err(|e| e.to_string())
    }

    /// A resolved scene's text (a run's scene.resolved.toml, or the scene a checkpoint records)
    /// read back as [`Self::resolved_value`] gives it: with this version's defaults for the keys
    /// it does not hold, so that the scene of an older run compares with the same scene now.
    pub fn resolved_value_of(text: &str) -> std::result::Result<toml::Value, String> {
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        migrate_nested_dissection(&mut doc)?;
        fill_solver_defaults(&mut doc);
        let spec = SceneFile::deserialize(toml::Value::Table(doc)).map_err(|e| {
            let (key, msg) = toml_error_key(&e, "");
            format!("key `{key}`: {msg}")
        })?;
        toml::Value::try_from(spec).map_err(|e| e.to_string())
    }
}

fn check_solver(f: &Path, key: &str, p: &SolverParams) -> Result<()> {
    if !(p.rel_tol > 0.0 && p.rel_tol < 1.0) {
        return Err(value_err(
            f,
            &format!("{key}.rel_tol"),
            p.rel_tol,
            "must be in (0, 1)",
        ));
    }
    if p.max_iters == 0 {
        let key = format!("{key}.max_iters");
        return Err(value_err(
            f,
            &key,
            0,
            &format!("must be {}", int_allowed(&key)),
        ));
    }
    if !(p.factor_limit_mb >= 0.0 && p.factor_limit_mb.is_finite()) {
        return Err(value_err(
            f,
            &format!("{key}.factor_limit_mb"),
            p.factor_limit_mb,
            "must be a finite number >= 0 (MB)",
        ));
    }
    if let Some((k, allowed)) = p.amg.invalid() {
        let v = match k {
            "strength" => p.amg.strength.to_string(),
            "sweeps" => p.amg.sweeps.to_string(),
            _ => p.amg.max_coarse.to_string(),
        };
        return Err(value_err(
            f,
            &format!("{key}.amg.{k}"),
            v,
            &format!("must be {allowed}"),
        ));
    }
    Ok(())
}

/// Build an axis from its spec, multiplying every segment's cell count by `refine`.
pub fn build_axis(
    spec: &AxisSpec,
    refine: u32,
    periodic: bool,
    file: &Path,
    key: &str,
) -> Result<Axis> {
    let segments: Vec<Segment>;
    let start;
    match (&spec.range, &spec.segments) {
        (Some([a, b]), None) => {
            let Some(cells) = spec.cells else {
                return Err(value_err(
                    file,
                    &format!("{key}.cells"),
                    "(missing)",
                    "an integer >= 1 (number of cells) is needed with `range`",
                ));
            };
            if !(a < b) || !a.is_finite() || !b.is_finite() {
                return Err(value_err(
                    file,
                    &format!("{key}.range"),
                    format!("[{a}, {b}]"),
                    "must be an increasing pair of finite numbers (m)",
                ));
            }
            start = *a;
            segments = vec![Segment {
                length: b - a,
                cells,
                ratio: spec.ratio.unwrap_or(1.0),
            }];
            if spec.start.is_some() {
                return Err(value_err(
                    file,
                    &format!("{key}.start"),
                    "(set)",
                    "use either `range` or `start` with `segments`",
                ));
            }
        }
        (None, Some(segs)) => {
            start = spec.start.unwrap_or(0.0);
            segments = segs.clone();
            if spec.cells.is_some() || spec.ratio.is_some() {
                return Err(value_err(
                    file,
                    &format!("{key}.cells"),
                    "(set)",
                    "with `segments`, give cells and ratio per segment",
                ));
            }
            if segments.is_empty() {
                return Err(value_err(
                    file,
                    &format!("{key}.segments"),
                    "[]",
                    "needs at least one segment",
                ));
            }
        }
        _ => {
            return Err(value_err(
                file,
                key,
                "(table)",
                "needs either `range` and `cells`, or `segments`",
            ));
        }
    }
    // the key of a segment's own values: `x.cells` for a range, `x.segments[k].cells` otherwise
    let seg_key = |k: usize, name: &str| {
        if spec.segments.is_some() {
            format!("{key}.segments[{k}].{name}")
        } else {
            format!("{key}.{name}")
        }
    };
    let mut nodes = vec![start];
    let mut x = start;
    let mut total: u64 = 0;
    for (k, s) in segments.iter().enumerate() {
        if s.cells == 0 {
            return Err(value_err(
                file,
                &seg_key(k, "cells"),
                0,
                "must be an integer >= 1",
            ));
        }
        if !(s.length > 0.0) || !s.length.is_finite() {
            return Err(value_err(
                file,
                &format!("{key}.segments[{k}].length"),
                s.length,
                "must be > 0 (m)",
            ));
        }
        if !(s.ratio > 0.0) || !s.ratio.is_finite() {
            return Err(value_err(
                file,
                &seg_key(k, "ratio"),
                s.ratio,
                "must be a finite number > 0",
            ));
        }
        // checked: a wrapped product would silently give a small axis
        let n = s.cells.checked_mul(refine as u64).unwrap_or(u64::MAX);
        total = total.saturating_add(n);
        if n > 100_000_000 || total > 100_000_000 {
            return Err(value_err(
                file,
                &seg_key(k, "cells"),
                s.cells,
                &format!(
                    "too many cells: at most 100000000 on an axis after refinement (refine = {refine})"
                ),
            ));
        }
        // geometric growth: refining keeps the same stretching, ratio^(1/refine) per cell
        let r = s.ratio.powf(1.0 / refine as f64);
        let n = n as usize;
        let sum: f64 = if (r - 1.0).abs() < 1e-14 {
            n as f64
        } else {
            (r.powi(n as i32) - 1.0) / (r - 1.0)
        };
        let h0 = s.length / sum;
        let mut h = h0;
        let x_end = x + s.length;
        for c in 0..n {
            x += h;
            h *= r;
            nodes.push(if c + 1 == n { x_end } else { x });
        }
        x = x_end;
    }
    Axis::from_nodes(nodes, periodic).map_err(|e| value_err(file, key, "(axis)", &e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_edit_nested_keys() {
        let mut doc: toml::Table = toml::from_str("[a]\nb = 1\n").unwrap();
        apply_overrides(
            &mut doc,
            &["a.b=2.5".into(), "c.d=\"x\"".into(), "e=word".into()],
            Path::new("s.toml"),
        )
        .unwrap();
        assert_eq!(doc["a"]["b"].as_float(), Some(2.5));
        assert_eq!(doc["c"]["d"].as_str(), Some("x"));
        assert_eq!(doc["e"].as_str(), Some("word"));
        assert!(apply_overrides(&mut doc, &["a.b.c=1".into()], Path::new("s.toml")).is_err());
    }

    /// The origin of a value: the scene's own over its base's, an override over both, an array
    /// as one value, a table's key with every origin under it, a default with none.
    #[test]
    fn origins_of_merged_and_overridden_values() {
        let (scene, base) = (Path::new("s.toml"), Path::new("b.toml"));
        let doc: toml::Table = toml::from_str("[a]\nx = 1\ny = [1, 2]\n[b]\nz = 1\n").unwrap();
        let mut o = Origins::of(&doc, &Origin::File(base.into()));
        let own: toml::Table = toml::from_str("[a]\nx = 2\n").unwrap();
        for (k, v) in Origins::of(&own, &Origin::File(scene.into())).0 {
            o.0.insert(k, v);
        }
        let file = |p: &Path| Origin::File(p.into());
        assert_eq!(o.of_key("a.x"), [&file(scene)]);
        assert_eq!(o.of_key("a.y[1]"), [&file(base)]);
        assert_eq!(o.of_key("a"), [&file(base), &file(scene)]);
        assert!(o.of_key("c.w").is_empty());
        o.set(
            "a",
            &toml::Value::Table(toml::from_str("w = 3").unwrap()),
            "a={w=3}",
        );
        assert_eq!(o.of_key("a"), [&Origin::Set("a={w=3}".into())]);
        assert!(!o.0.contains_key("a.x"));
        assert_eq!(o.of_key("b.z"), [&file(base)]);
    }

    /// The replaced `numerics.nested_dissection` of an older resolved scene is read as both
    /// solvers' `ordering` where they set none; anything but a bool is an error naming the key
    /// and its replacement.
    #[test]
    fn the_old_nested_dissection_key_is_read_as_the_ordering() {
        use crate::linsolve::FillOrdering;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation/dry_collapse/collapse_a0.5.toml");
        let orderings = |set: &[&str]| {
            let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
            let n = Scene::load(&path, &set).unwrap().spec.numerics;
            (n.momentum_solver.ordering, n.pressure_solver.ordering)
        };
        assert_eq!(orderings(&[]), (FillOrdering::Auto, FillOrdering::Auto));
        assert_eq!(
            orderings(&["numerics.nested_dissection=false"]),
            (FillOrdering::Amd, FillOrdering::Amd)
        );
        assert_eq!(
            orderings(&[
                "numerics.nested_dissection=true",
                "numerics.pressure_solver.ordering=\"auto\""
            ]),
            (FillOrdering::NestedDissection, FillOrdering::Auto)
        );
        let e = Scene::load(&path, &["numerics.nested_dissection=2".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("numerics.nested_dissection") && e.contains("ordering"),
            "{e}"
        );
    }

    /// A pressure-solver table (or a `--set` into one) that names only the preconditioner keeps
    /// the pressure's own defaults for the rest, and a key it gives stays.
    #[test]
    fn a_partial_solver_table_keeps_its_systems_defaults() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation/dry_collapse/collapse_a0.5.toml");
        let defaults = crate::model::Numerics::default();
        let s = Scene::load(
            &path,
            &[
                "numerics.pressure_solver.precond=\"amg\"".into(),
                "numerics.momentum_solver.precond=\"auto\"".into(),
                "numerics.momentum_solver.rel_tol=1e-7".into(),
            ],
        )
        .unwrap();
        let (p, m) = (
            &s.spec.numerics.pressure_solver,
            &s.spec.numerics.momentum_solver,
        );
        assert_eq!(p.precond, crate::linsolve::Precond::Amg);
        assert_eq!(p.rel_tol, defaults.pressure_solver.rel_tol);
        assert_eq!(p.factor_limit_mb, defaults.pressure_solver.factor_limit_mb);
        assert_eq!(p.rel_tol, 1e-10);
        assert_eq!(m.precond, crate::linsolve::Precond::Auto);
        assert_eq!(m.rel_tol, 1e-7);
        assert_eq!(m.factor_limit_mb, defaults.momentum_solver.factor_limit_mb);
        assert!(p.factor_limit_mb < m.factor_limit_mb);
        // a two-phase scene's pressure (the two-field projection): the momentum's limit, with
        // the other keys its system's defaults, with or without a table of its own
        let two =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/rondon/loose.toml");
        for set in [
            vec![],
            vec!["numerics.pressure_solver.rel_tol=1e-11".to_string()],
        ] {
            let s = Scene::load(&two, &set).unwrap();
            let p = &s.spec.numerics.pressure_solver;
            assert_eq!(p.factor_limit_mb, TWO_FIELD_FACTOR_LIMIT_MB);
            assert_eq!(p.precond, defaults.pressure_solver.precond);
            assert_eq!(p.rel_tol, if set.is_empty() { 1e-10 } else { 1e-11 });
            // (its two systems make their factors at every solve)
            assert!(!p.reuse_factor && !s.spec.numerics.momentum_solver.reuse_factor);
        }
        let s = Scene::load(&two, &["numerics.pressure_solver.factor_limit_mb=8".into()]).unwrap();
        assert_eq!(s.spec.numerics.pressure_solver.factor_limit_mb, 8.0);
        let s = Scene::load(&two, &["numerics.momentum_solver.reuse_factor=true".into()]).unwrap();
        assert!(s.spec.numerics.momentum_solver.reuse_factor);
        assert!(!s.spec.numerics.pressure_solver.reuse_factor);
        // a dry scene keeps its factors for reuse
        assert!(m.reuse_factor && p.reuse_factor);
    }

    /// The output times in closed form: those of the series summed step by step (to a few
    /// ulps), the same whatever `t` a call starts from, t_end last (and a time within 1 % of its
    /// interval below t_end taken as t_end), and no walk from t = 0: a tiny `every` answers at
    /// once.
    #[test]
    fn output_times_in_closed_form() {
        for (every, growth, t_end) in [(0.1, 1.0, 4.0), (0.01, 1.5, 0.3), (0.02, 1.15, 600.0)] {
            let o = OutputSpec {
                every: Some(every),
                growth,
                ..Default::default()
            };
            let (mut sum, mut interval, mut t) = (every, every, 0.0);
            let mut n = 0;
            while t < t_end {
                let next = o.next_output_after(t_end, t);
                let expect = if sum > t_end - 0.01 * interval {
                    t_end
                } else {
                    sum
                };
                assert!(
                    (next - expect).abs() <= 1e-14 * expect,
                    "every {every} growth {growth}: {next} against {expect}"
                );
                // from just before it, and from half-way to it, the same time
                assert_eq!(o.next_output_after(t_end, next * (1.0 - 1e-13)), next);
                assert_eq!(o.next_output_after(t_end, 0.5 * (t + next)), next);
                assert!(o.is_output_time(t_end, next));
                t = next;
                interval *= growth;
                sum += interval;
                n += 1;
            }
            // the count may hold a time that the 1 % rule merges with t_end
            let count = o.output_count(t_end);
            assert!(
                count == n as f64 || count == n as f64 + 1.0,
                "every {every} growth {growth}: {n} times, counted {count}"
            );
        }
        let tiny = OutputSpec {
            every: Some(1e-300),
            ..Default::default()
        };
        assert_eq!(tiny.next_output_after(4.0, 0.0), 1e-300);
        let t = tiny.next_output_after(4.0, 1.0);
        assert!(t > 1.0 && t < 1.0 + 1e-15, "{t}");
        assert!(tiny.output_count(4.0) > 1e300);
        assert_eq!(OutputSpec::default().output_count(3.0), 40.0);
    }

    #[test]
    fn stretched_axis_keeps_its_ratio_under_refinement() {
        let spec = AxisSpec {
            range: None,
            cells: None,
            ratio: None,
            start: Some(0.0),
            segments: Some(vec![
                Segment {
                    length: 1.0,
                    cells: 4,
                    ratio: 1.0,
                },
                Segment {
                    length: 1.0,
                    cells: 4,
                    ratio: 1.2,
                },
            ]),
        };
        let a = build_axis(&spec, 1, false, Path::new("m"), "x").unwrap();
        assert_eq!(a.n(), 8);
        assert!((a.node(4) - 1.0).abs() < 1e-14 && (a.node(8) - 2.0).abs() < 1e-14);
        assert!((a.w(5) / a.w(4) - 1.2).abs() < 1e-12);
        let b = build_axis(&spec, 2, false, Path::new("m"), "x").unwrap();
        assert_eq!(b.n(), 16);
        assert!((b.w(9) / b.w(8) - 1.2f64.sqrt()).abs() < 1e-12);
    }
}

/// The same wall without a load on the grains (the fluid's view of it).
/// The fluid's wall where the scene gives only the grains' one: an outlet without the grains'
/// load, no-slip where the grains have Coulomb friction.
fn without_load(w: Wall) -> Wall {
    match w {
        Wall::Outlet { pressure, .. } => Wall::Outlet {
            pressure,
            load: None,
        },
        Wall::Coulomb { .. } => Wall::NoSlip { velocity: 0.0 },
        other => other,
    }
}
