//! Bad scenes and mesh files: the binary must exit with status 2 and say, on stderr, which file,
//! which key and what is allowed -- never panic (status 101) or report a failed run (status 1).
//!
//! Every case starts from a small valid scene (a 20 x 6 dry collapse, `base_scene()`) and its mesh
//! file (`base_mesh()`) written into a fresh temporary directory, changes one thing and runs
//! `jackson2d run SCENE --out DIR`. Input errors are found before the run starts, so a case also
//! checks that no output directory was created.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_jackson2d");

fn base_scene() -> String {
    common::small_collapse_scene("bad input base", 0.02, 0.01)
}

fn base_mesh() -> String {
    common::small_collapse_mesh(20, 6)
}

/// One case's directory: the scene, the mesh file and the (not to be created) output directory.
struct Case {
    dir: tempfile::TempDir,
}

struct Outcome {
    code: Option<i32>,
    stderr: String,
}

impl Case {
    fn new(scene: &str, mesh: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("scene.toml"), scene).unwrap();
        std::fs::write(dir.path().join("mesh.toml"), mesh).unwrap();
        Self { dir }
    }
    fn scene(&self) -> PathBuf {
        self.dir.path().join("scene.toml")
    }
    fn mesh(&self) -> PathBuf {
        self.dir.path().join("mesh.toml")
    }
    fn run_into(&self, out: &Path, args: &[&str]) -> Outcome {
        let o = Command::new(BIN)
            .arg("run")
            .arg(self.scene())
            .arg("--out")
            .arg(out)
            .args(["--threads", "1", "--progress", "quiet"])
            .args(args)
            .output()
            .unwrap();
        Outcome {
            code: o.status.code(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
    /// Run with `--out DIR/out` and check that the directory was not created.
    fn run(&self, args: &[&str]) -> Outcome {
        let out = self.dir.path().join("out");
        let r = self.run_into(&out, args);
        assert!(
            !out.exists(),
            "bad input, yet the output directory was created; stderr:\n{}",
            r.stderr
        );
        r
    }
}

/// Exit status 2 and every `needle` on stderr (the file, the key, what is allowed).
#[track_caller]
fn expect(r: &Outcome, file: &Path, needles: &[&str]) {
    assert_eq!(
        r.code,
        Some(2),
        "expected exit status 2 (bad input); stderr:\n{}",
        r.stderr
    );
    assert!(
        r.stderr.starts_with("error: "),
        "stderr does not start with `error: `:\n{}",
        r.stderr
    );
    assert!(
        !r.stderr.contains("panicked"),
        "the binary panicked:\n{}",
        r.stderr
    );
    let f = file.display().to_string();
    assert!(
        r.stderr.contains(&f),
        "stderr does not name the file {f}:\n{}",
        r.stderr
    );
    for n in needles {
        assert!(
            r.stderr.contains(n),
            "stderr does not contain {n:?}:\n{}",
            r.stderr
        );
    }
}

/// Replace one exact (unique) piece of the base scene.
fn scene_with(from: &str, to: &str) -> String {
    assert_eq!(
        base_scene().matches(from).count(),
        1,
        "{from:?} is not unique"
    );
    base_scene().replace(from, to)
}

/// A scene-file case: `(scene text, --set arguments, expected pieces of the message)`.
#[track_caller]
fn scene_case(scene: &str, set: &[&str], needles: &[&str]) {
    let c = Case::new(scene, &base_mesh());
    let mut args = Vec::new();
    for s in set {
        args.extend(["--set", s]);
    }
    let r = c.run(&args);
    expect(&r, &c.scene(), needles);
}

/// A mesh-file case: the message must name the mesh file.
#[track_caller]
fn mesh_case(mesh: &str, needles: &[&str]) {
    let c = Case::new(&base_scene(), mesh);
    let r = c.run(&[]);
    expect(&r, &c.mesh(), needles);
}

#[test]
fn the_base_scene_is_valid() {
    let c = Case::new(&base_scene(), &base_mesh());
    let out = c.dir.path().join("out");
    let r = c.run_into(&out, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(out.join("summary.json").exists());
    let o = Command::new(BIN)
        .arg("check")
        .arg(c.scene())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let resolved = String::from_utf8(o.stdout).unwrap();
    assert!(resolved.contains("cfl = 0.5"), "{resolved}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("grid: 20 x 6 = 120 cells"));
}

// ---- unknown keys -------------------------------------------------------------------------

#[test]
fn unknown_top_level_key() {
    scene_case(
        &format!("colour = 1\n{}", base_scene()),
        &[],
        &[
            "key `colour`",
            "unknown field `colour`",
            "expected one of `scene`, `mesh`, `gravity`, `fluid`, `grains`",
        ],
    );
}

#[test]
fn unknown_nested_key() {
    scene_case(
        &scene_with("phi_max = 1.0\n", "phi_max = 1.0\ncolour = 1\n"),
        &[],
        &[
            "key `grains.colour`",
            "unknown field `colour`",
            "expected one of `rho_s`, `d`, `phi_max`, `rheology`, `regularisation`, `mixing`",
        ],
    );
    // two tables deep, inside the internally tagged rheology
    scene_case(
        &scene_with("i_0 = 0.4\n", "i_0 = 0.4\nmu_3 = 1.0\n"),
        &[],
        &[
            "key `grains.rheology.mu_3`",
            "expected one of `mu_s`, `mu_2`, `i_0`",
        ],
    );
}

#[test]
fn unknown_key_through_set() {
    scene_case(
        &base_scene(),
        &["numerics.cfll=0.3"],
        &[
            "key `numerics.cfll`",
            "unknown field `cfll`",
            "expected one of `cfl`, `cfl_reject`",
        ],
    );
}

#[test]
fn unknown_enum_values() {
    scene_case(
        &scene_with("law = \"mu_i\"", "law = \"mu_j\""),
        &[],
        &[
            "key `grains.rheology.law`",
            "unknown variant `mu_j`",
            "expected `mu_i`",
        ],
    );
    scene_case(
        &base_scene(),
        &["numerics.limiter=\"vanleer\""],
        &[
            "key `numerics.limiter`",
            "unknown variant `vanleer`",
            "`van_leer`",
            "`superbee`",
        ],
    );
}

#[test]
fn missing_required_key() {
    scene_case(
        &scene_with("eta = 1e-4\n", ""),
        &[],
        &["key `fluid.eta`", "missing field `eta`", "(required)"],
    );
}

// ---- wrong types --------------------------------------------------------------------------

#[test]
fn wrong_type() {
    scene_case(
        &scene_with("rho = 1e-3", "rho = \"heavy\""),
        &[],
        &[
            "key `fluid.rho`",
            "invalid type: string \"heavy\", expected f64 (a number)",
        ],
    );
    // a bare word after --set is read as a string
    scene_case(
        &base_scene(),
        &["numerics.cfl=fast"],
        &[
            "key `numerics.cfl`",
            "invalid type: string \"fast\", expected f64 (a number)",
        ],
    );
    scene_case(
        &base_scene(),
        &["mesh.refine=1.5"],
        &[
            "key `mesh.refine`",
            "invalid type: floating point `1.5`, expected u32 (an integer >= 1, at most 4294967295)",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary=3"],
        &["key `boundary`", "expected struct BoundarySpec (a table)"],
    );
}

/// An error inside an array names the element (`initial.phi[1].value`): the key without its
/// indices (`initial.phi.value`) named none.
#[test]
fn wrong_type_inside_an_array_names_the_element() {
    scene_case(
        &scene_with(
            "value = 1.0\n",
            "value = 1.0\n\n[[initial.phi]]\nvalue = \"x\"\n",
        ),
        &[],
        &[
            "key `initial.phi[1].value`",
            "invalid type: string \"x\", expected f64 (a number)",
        ],
    );
    scene_case(
        &base_scene(),
        &["initial.phi=[{value=1.0},{x=[0.0,\"a\"],value=0.5}]"],
        &["key `initial.phi[1].x[1]`", "invalid type: string \"a\""],
    );
    scene_case(
        &base_scene(),
        &["initial.phi=[{value=1.0},{value=0.5,colour=1}]"],
        &["key `initial.phi[1].colour`", "unknown field `colour`"],
    );
    scene_case(
        &base_scene(),
        &["initial.phi=[{value=1.0},{x=[0.0,1.0]}]"],
        &[
            "key `initial.phi[1].value`",
            "missing field `value` (required)",
        ],
    );
    mesh_case(
        "[x]\nstart = 0.0\nsegments = [{ length = 1.0, cells = 4 }, { length = 1.5, cells = \"6\" }]\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &["key `x.segments[1].cells`", "invalid type: string \"6\""],
    );
}

/// A type error of an unsigned integer key says the key's own range (not `>= 0` for a key that
/// must be >= 1, nor a u32's `>= 0` for a value above its 32 bits), as its range check does.
#[test]
fn wrong_type_of_an_integer_key_says_its_range() {
    for (set, key, range) in [
        (
            "mesh.refine=5000000000",
            "mesh.refine",
            "expected u32 (an integer >= 1, at most 4294967295)",
        ),
        (
            "numerics.picard_max_iters=1.5",
            "numerics.picard_max_iters",
            "expected usize (an integer >= 1)",
        ),
        (
            "numerics.tension_passes=-1",
            "numerics.tension_passes",
            "expected usize (an integer in [0, 16])",
        ),
        (
            "numerics.rate_passes=-1",
            "numerics.rate_passes",
            "expected usize (0 or an integer in [2, 64])",
        ),
        (
            "numerics.momentum_solver.max_iters=-3",
            "numerics.momentum_solver.max_iters",
            "expected usize (an integer >= 1)",
        ),
        (
            "numerics.pressure_solver.amg.max_coarse=-1",
            "numerics.pressure_solver.amg.max_coarse",
            "expected usize (an integer in [1, 5000])",
        ),
        (
            "time.max_steps=-1",
            "time.max_steps",
            "expected u64 (an integer >= 0)",
        ),
    ] {
        scene_case(&base_scene(), &[set], &[&format!("key `{key}`"), range]);
    }
    // the range check says the same
    scene_case(
        &base_scene(),
        &["numerics.picard_max_iters=0"],
        &["key `numerics.picard_max_iters` = 0: must be an integer >= 1"],
    );
    scene_case(
        &base_scene(),
        &["numerics.momentum_solver.max_iters=0"],
        &["key `numerics.momentum_solver.max_iters` = 0: must be an integer >= 1"],
    );
    // an integer beyond TOML's 64 bits is not read as a string
    scene_case(
        &base_scene(),
        &["numerics.picard_max_iters=99999999999999999999"],
        &[
            "--set `numerics.picard_max_iters=99999999999999999999`",
            "beyond TOML's integers, [-9223372036854775808, 9223372036854775807]",
        ],
    );
}

#[test]
fn malformed_scene_toml() {
    scene_case(
        &scene_with("eta = 1e-4", "eta = "),
        &[],
        &["malformed TOML", "TOML parse error at line 12", "eta = "],
    );
}

#[test]
fn missing_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("nowhere.toml");
    let o = Command::new(BIN).arg("check").arg(&scene).output().unwrap();
    let r = Outcome {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    };
    expect(&r, &scene, &["cannot read scene", "No such file"]);
}

// ---- values out of range ------------------------------------------------------------------

#[test]
fn negative_density_and_viscosity() {
    scene_case(
        &scene_with("rho = 1e-3", "rho = -1000.0"),
        &[],
        &[
            "key `fluid.rho` = -1000",
            "must be a finite number > 0 (kg/m3)",
        ],
    );
    scene_case(
        &scene_with("rho = 1e-3", "rho = 0"),
        &[],
        &["key `fluid.rho` = 0", "must be a finite number > 0 (kg/m3)"],
    );
    scene_case(
        &scene_with("rho_s = 1.0", "rho_s = -2500"),
        &[],
        &[
            "key `grains.rho_s` = -2500",
            "must be a finite number > 0 (kg/m3)",
        ],
    );
    scene_case(
        &scene_with("eta = 1e-4", "eta = -1e-3"),
        &[],
        &[
            "key `fluid.eta` = -0.001",
            "must be a finite number > 0 (Pa s)",
        ],
    );
    // an override is checked like the file
    scene_case(
        &base_scene(),
        &["fluid.eta=nan"],
        &[
            "key `fluid.eta` = NaN",
            "must be a finite number > 0 (Pa s)",
        ],
    );
}

#[test]
fn phi_outside_its_bounds() {
    scene_case(
        &scene_with("value = 1.0", "value = 1.5"),
        &[],
        &["key `initial.phi[0].value` = 1.5", "must be in [0, 1]"],
    );
    scene_case(
        &scene_with("value = 1.0", "value = -0.1"),
        &[],
        &["key `initial.phi[0].value` = -0.1", "must be in [0, 1]"],
    );
    // inside [0, 1] but above the packing limit
    scene_case(
        &scene_with("phi_max = 1.0", "phi_max = 0.6"),
        &["initial.phi=[{x=[0.0,1.0],y=[0.0,0.5],value=0.64}]"],
        &[
            "key `initial.phi[0].value` = 0.64",
            "must not exceed grains.phi_max = 0.6",
        ],
    );
    // collapse diagnostics without grains in the initial state (used to give NaN diagnostics)
    scene_case(
        &base_scene(),
        &["initial.phi=[]"],
        &[
            "key `collapse.phi_deposit`",
            "give phi_deposit in (0, 1], or an [[initial.phi]] region with value > 0",
        ],
    );
    scene_case(
        &scene_with("phi_max = 1.0", "phi_max = 1.2"),
        &[],
        &["key `grains.phi_max` = 1.2", "must be in (0, 1]"],
    );
}

#[test]
fn impossible_cfl() {
    for v in ["0", "1.5", "-0.5"] {
        let set = format!("numerics.cfl={v}");
        scene_case(
            &base_scene(),
            &[&set],
            &[&format!("key `numerics.cfl` = {v}"), "must be in [1e-6, 1]"],
        );
    }
}

/// A step count no run reaches: a Courant number below 1e-6, a `dt_max` (or, with
/// `dt_growth = 1`, a `dt_init`) that needs more than 10^9 steps to t_end (0.02 s here), a
/// `dt_max` below `dt_min`. Each of these was accepted, and the run never ended.
#[test]
fn steps_too_small_to_end() {
    scene_case(
        &base_scene(),
        &["numerics.cfl=1e-300"],
        &[
            "key `numerics.cfl` = 1e-300",
            "must be in [1e-6, 1]",
            "less than a millionth of a cell",
        ],
    );
    scene_case(
        &base_scene(),
        &["time.dt_max=1e-300"],
        &[
            "key `time.dt_max` = 1e-300",
            "must be >= numerics.dt_min = 1e-12 (s",
        ],
    );
    scene_case(
        &base_scene(),
        &["time.dt_max=1e-300", "numerics.dt_min=1e-310"],
        &[
            "key `time.dt_max` = 1e-300",
            "gives at least 2.000e298 steps up to time.t_end = 0.02 (t_end / dt_max)",
            "at most 1e9 are allowed",
        ],
    );
    scene_case(
        &base_scene(),
        &["time.dt_max=1e-12"],
        &["key `time.dt_max` = 1e-12", "gives at least 2.000e10 steps"],
    );
    scene_case(
        &base_scene(),
        &["time.dt_init=1e-12", "numerics.dt_growth=1"],
        &[
            "key `time.dt_init` = 1e-12",
            "(t_end / dt_init: with numerics.dt_growth = 1 the step does not grow)",
        ],
    );
    // dt_growth = 1 without a dt_init: the default first step (0.05 cfl h_min / U, 2.0e-3 s
    // here) is every step's
    scene_case(
        &base_scene(),
        &[
            "numerics.dt_growth=1",
            "time.t_end=1e8",
            "time.dt_max=1",
            "output.every=1e5",
        ],
        &[
            "key `numerics.dt_growth` = 1",
            "steps up to time.t_end = 1e8 (t_end / the default time.dt_init = ",
            "0.05 cfl h_min / U: with dt_growth = 1 the step does not grow past it",
            "give time.dt_init",
        ],
    );
    // at the bounds, with max_steps to stop sooner, and a small first step that grows: accepted
    let c = Case::new(&base_scene(), &base_mesh());
    for set in [
        &["numerics.cfl=1e-6"][..],
        &["time.dt_max=2.5e-11"],
        &["time.dt_max=1e-12", "time.max_steps=1000"],
        &["time.dt_init=1e-12"],
        &["numerics.dt_growth=1"],
        &[
            "numerics.dt_growth=1",
            "time.t_end=1e8",
            "time.dt_max=1",
            "output.every=1e5",
            "time.max_steps=1000",
        ],
    ] {
        let mut cmd = Command::new(BIN);
        cmd.arg("check").arg(c.scene());
        for s in set {
            cmd.args(["--set", s]);
        }
        let o = cmd.output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{set:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn too_many_tension_passes() {
    scene_case(
        &base_scene(),
        &["numerics.tension_passes=17"],
        &[
            "key `numerics.tension_passes` = 17",
            "must be an integer in [0, 16]",
        ],
    );
}

#[test]
fn holding_the_extrapolated_rate_is_rejected() {
    for v in ["1", "65"] {
        let set = format!("numerics.rate_passes={v}");
        scene_case(
            &base_scene(),
            &[&set],
            &[
                &format!("key `numerics.rate_passes` = {v}"),
                "must be 0 (the rate never held) or an integer in [2, 64]",
            ],
        );
    }
}

#[test]
fn negative_picard_reject() {
    scene_case(
        &base_scene(),
        &["numerics.picard_reject=-1e-3"],
        &[
            "key `numerics.picard_reject` = -0.001",
            "must be a finite number >= 0",
        ],
    );
}

#[test]
fn picard_forcing_out_of_range() {
    for v in ["-1e-3", "0.5"] {
        let set = format!("numerics.picard_forcing={v}");
        scene_case(
            &base_scene(),
            &[&set],
            &[
                "numerics.picard_forcing",
                "must be in [0, 0.1] (0: every pass solves the momentum to its rel_tol)",
            ],
        );
    }
}

/// A grid whose axes are each within their bound but whose product is not (a run would die
/// allocating its fields, 1.4 TB here).
#[test]
fn too_many_cells_in_all() {
    scene_case(
        &base_scene(),
        &["mesh.refine=2000"],
        &[
            "key `mesh` = 40000 x 12000 cells",
            "480000000 cells after refinement: at most 50000000",
        ],
    );
}

#[test]
fn zero_or_negative_resolution() {
    scene_case(
        &scene_with(
            "file = \"mesh.toml\"\n",
            "file = \"mesh.toml\"\nrefine = 0\n",
        ),
        &[],
        &["key `mesh.refine` = 0", "must be an integer >= 1"],
    );
    scene_case(
        &base_scene(),
        &["mesh.refine=-2"],
        &[
            "key `mesh.refine`",
            "invalid value: integer `-2`, expected u32 (an integer >= 1, at most 4294967295)",
        ],
    );
    // axes inline in the scene: the key is under `mesh`
    let scene = scene_with(
        "file = \"mesh.toml\"\n",
        "x = { range = [0.0, 2.5], cells = 0 }\ny = { range = [0.0, 0.75], cells = 6 }\n",
    );
    scene_case(
        &scene,
        &[],
        &["key `mesh.x.cells` = 0", "must be an integer >= 1"],
    );
    // a refined count that would wrap around u64 (it used to give a silent 4-cell axis)
    let scene = scene_with(
        "file = \"mesh.toml\"\n",
        "refine = 4\nx = { range = [0.0, 2.5], cells = 4611686018427387905 }\ny = { range = [0.0, 0.75], cells = 6 }\n",
    );
    scene_case(
        &scene,
        &[],
        &["key `mesh.x.cells` = 4611686018427387905", "too many cells"],
    );
}

#[test]
fn other_numerics_and_times() {
    scene_case(
        &base_scene(),
        &["time.t_end=0"],
        &["key `time.t_end` = 0", "must be a finite number > 0 (s)"],
    );
    scene_case(
        &base_scene(),
        &["numerics.dt_min=0"],
        &[
            "key `numerics.dt_min` = 0",
            "must be a finite number > 0 (s)",
        ],
    );
    scene_case(
        &base_scene(),
        &["numerics.momentum_solver.amg.sweeps=0"],
        &[
            "key `numerics.momentum_solver.amg.sweeps` = 0",
            "must be an integer in [1, 16]",
        ],
    );
    scene_case(
        &base_scene(),
        &["numerics.pressure_solver.amg.strength=1.5"],
        &[
            "key `numerics.pressure_solver.amg.strength` = 1.5",
            "must be a number in [0, 1)",
        ],
    );
    scene_case(
        &base_scene(),
        &["numerics.pressure_solver.rel_tol=2"],
        &[
            "key `numerics.pressure_solver.rel_tol` = 2",
            "must be in (0, 1)",
        ],
    );
    scene_case(
        &base_scene(),
        &["output.every=-0.1"],
        &[
            "key `output.every` = -0.1",
            "must be a finite number > 0 (s)",
        ],
    );
    scene_case(
        &base_scene(),
        &["output.growth=0.5"],
        &["key `output.growth` = 0.5", "must be in [1, 10]"],
    );
    scene_case(
        &base_scene(),
        &["collapse.stop_after_rest=0"],
        &[
            "key `collapse.stop_after_rest` = 0",
            "must be a finite number > 0 (s)",
        ],
    );
}

/// More output times than `MAX_OUTPUT_TIMES` (100 000): `output.every = 1e-300` hung the run
/// (the output times were walked from t = 0 on every call), 1e-7 wrote 598 MB of snapshots in
/// 15 s. The base scene runs to 0.02 s: 1e-7 gives 2e5 times, 2e-7 exactly 1e5 (accepted).
#[test]
fn too_many_output_times() {
    for (every, count) in [("1e-300", "2.000e298"), ("1e-7", "2.000e5")] {
        scene_case(
            &base_scene(),
            &[&format!("output.every={every}")],
            &[
                &format!("key `output.every` = {every}"),
                &format!("gives {count} output times up to time.t_end = 0.02 (t_end / every)"),
                "at most 100000 are allowed",
            ],
        );
    }
    // with a growth, the count of the geometric series
    scene_case(
        &base_scene(),
        &["output.every=1e-12", "output.growth=1.0001"],
        &[
            "key `output.every` = 1e-12",
            "with output.growth = 1.0001",
            "at most 100000",
        ],
    );
    let c = Case::new(&base_scene(), &base_mesh());
    let o = Command::new(BIN)
        .arg("check")
        .arg(c.scene())
        .args(["--set", "output.every=2e-7"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a tiny first interval that grows fast is few times, and runs
    let out = c.dir.path().join("growing");
    let r = c.run_into(
        &out,
        &["--set", "output.every=1e-300", "--set", "output.growth=10"],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

// ---- mesh files ---------------------------------------------------------------------------

#[test]
fn missing_mesh_file() {
    let c = Case::new(
        &scene_with("\"mesh.toml\"", "\"no_such_mesh.toml\""),
        &base_mesh(),
    );
    let r = c.run(&[]);
    let missing = c.dir.path().join("no_such_mesh.toml");
    expect(
        &r,
        &c.scene(),
        &[
            "key `mesh.file` = \"no_such_mesh.toml\"",
            "a readable mesh file",
            &missing.display().to_string(),
            "No such file",
        ],
    );
}

#[test]
fn malformed_mesh_toml() {
    // the parse error shows the line, which holds the key
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = 2 0\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &[
            "malformed mesh file",
            "TOML parse error at line 3",
            "cells = 2 0",
        ],
    );
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = 20\ncolour = 1\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &[
            "key `x.colour`",
            "unknown field `colour`",
            "expected one of `range`, `cells`, `ratio`, `start`, `segments`",
        ],
    );
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = 20\n",
        &["key `y`", "missing field `y`", "(required)"],
    );
}

#[test]
fn mesh_with_no_or_negative_cells() {
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = 0\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &["key `x.cells` = 0", "must be an integer >= 1"],
    );
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = -4\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &[
            "key `x.cells`",
            "invalid value: integer `-4`, expected u64 (an integer >= 1)",
        ],
    );
    mesh_case(
        "[x]\nstart = 0.0\nsegments = [{ length = 1.0, cells = 4 }, { length = 1.5, cells = 0 }]\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &["key `x.segments[1].cells` = 0", "must be an integer >= 1"],
    );
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &["key `x.cells` = (missing)", "an integer >= 1"],
    );
}

#[test]
fn mesh_with_a_decreasing_range() {
    mesh_case(
        "[x]\nrange = [0.0, 2.5]\ncells = 20\n[y]\nrange = [0.75, 0.0]\ncells = 6\n",
        &[
            "key `y.range` = [0.75, 0]",
            "must be an increasing pair of finite numbers (m)",
        ],
    );
    mesh_case(
        "[x]\nstart = 0.0\nsegments = [{ length = -1.0, cells = 4 }]\n[y]\nrange = [0.0, 0.75]\ncells = 6\n",
        &["key `x.segments[0].length` = -1", "must be > 0 (m)"],
    );
}

// ---- walls --------------------------------------------------------------------------------

#[test]
fn unknown_boundary_kind() {
    scene_case(
        &scene_with("left = \"free_slip\"", "left = \"sticky\""),
        &[],
        &[
            "key `boundary.left` = \"sticky\"",
            "one of \"no_slip\", \"free_slip\", \"outlet\", \"periodic\"",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.top={kind=\"open\"}"],
        &["key `boundary.top` = \"open\"", "one of \"no_slip\""],
    );
    scene_case(
        &base_scene(),
        &["boundary.top={pressure=0.0}"],
        &["key `boundary.top.kind` = (missing)", "one of \"no_slip\""],
    );
    // a key the wall kind does not take
    scene_case(
        &scene_with(
            "left = \"free_slip\"",
            "left = { kind = \"free_slip\", velocity = 1.0 }",
        ),
        &[],
        &[
            "key `boundary.left.velocity`",
            "unknown key for a `free_slip` wall; allowed: kind",
        ],
    );
}

#[test]
fn periodic_on_one_side_only() {
    scene_case(
        &scene_with("left = \"free_slip\"", "left = \"periodic\""),
        &[],
        &[
            "key `boundary.right` = \"no_slip\"",
            "must be \"periodic\" because boundary.left is \"periodic\"",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.right=periodic"],
        &[
            "key `boundary.left` = \"free_slip\"",
            "must be \"periodic\" because boundary.right is \"periodic\"",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom=periodic"],
        &[
            "key `boundary.bottom` = \"periodic\"",
            "periodic is allowed on left and right only",
        ],
    );
}

#[test]
fn non_numeric_wall_velocity() {
    scene_case(
        &scene_with(
            "right = \"no_slip\"",
            "right = { kind = \"no_slip\", velocity = \"fast\" }",
        ),
        &[],
        &[
            "key `boundary.right.velocity` = \"fast\"",
            "must be a finite number (m/s)",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"no_slip\",velocity=inf}"],
        &[
            "key `boundary.bottom.velocity` = inf",
            "must be a finite number (m/s)",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.top={kind=\"outlet\",pressure=[1]}"],
        &[
            "key `boundary.top.pressure` = [1]",
            "must be a finite number (Pa)",
        ],
    );
}

// ---- --set --------------------------------------------------------------------------------

#[test]
fn set_with_a_malformed_key() {
    let allowed = "allowed: --set KEY=VALUE";
    scene_case(
        &base_scene(),
        &["numerics..cfl=0.3"],
        &["--set `numerics..cfl=0.3`", "malformed key", allowed],
    );
    scene_case(
        &base_scene(),
        &["=0.3"],
        &["--set `=0.3`", "malformed key", allowed],
    );
    scene_case(
        &base_scene(),
        &["numerics.cfl"],
        &["--set `numerics.cfl`", "expected key=value", allowed],
    );
    scene_case(
        &base_scene(),
        &["fluid.rho.value=1"],
        &["--set `fluid.rho.value=1`", "`rho` is not a table", allowed],
    );
}

// ---- where a value came from: a base scene, an override ------------------------------------

/// A scene `extends = "base.toml"` over the base scene with `base_extra` appended, and `child`
/// after the `extends` line: the case's directory holds scene.toml (the child), base.toml and
/// mesh.toml.
fn extends_case(base_extra: &str, child: &str) -> (Case, PathBuf) {
    let c = Case::new(&format!("extends = \"base.toml\"\n{child}"), &base_mesh());
    let base = c.dir.path().join("base.toml");
    std::fs::write(&base, format!("{}{base_extra}", base_scene())).unwrap();
    (c, base)
}

/// A bad value that a base scene gives is an error of the base file (not of the scene that
/// extends it, which does not hold the value), saying that it is a base of the scene; one that
/// the scene gives over a good base value is the scene's.
#[test]
fn a_bad_value_from_a_base_names_the_base() {
    let (c, base) = extends_case("\n[numerics]\ncfl = 2.0\n", "[scene]\nname = \"child\"\n");
    let r = c.run(&[]);
    let scene = c.scene().display().to_string();
    expect(
        &r,
        &base,
        &[
            "key `numerics.cfl` = 2: must be in [1e-6, 1]",
            &format!("a base of {scene} through `extends`"),
        ],
    );
    assert!(
        r.stderr
            .starts_with(&format!("error: {}: ", base.display())),
        "{}",
        r.stderr
    );
    // a type error in the base, through the deserialisation
    let (c, base) = extends_case("", "");
    std::fs::write(&base, base_scene().replace("rho = 1e-3", "rho = \"heavy\"")).unwrap();
    let r = c.run(&[]);
    expect(
        &r,
        &base,
        &[
            "key `fluid.rho`",
            "invalid type: string \"heavy\"",
            "a base of",
        ],
    );
    // the scene's own value over the base's
    let (c, _) = extends_case("", "[numerics]\ncfl = 3.0\n");
    let r = c.run(&[]);
    expect(
        &r,
        &c.scene(),
        &["key `numerics.cfl` = 3: must be in [1e-6, 1]"],
    );
    assert!(!r.stderr.contains("base.toml"), "{}", r.stderr);
    // a table whose values come from both files names both
    let (c, base) = extends_case("", "[mesh]\nx = { range = [0.0, 2.5], cells = 20 }\n");
    let r = c.run(&[]);
    expect(
        &r,
        &c.scene(),
        &[
            "key `mesh` = (table): either `file` (a mesh file) or both `x` and `y`",
            &format!(
                "the values under `mesh` come from {}, {}",
                base.display(),
                c.scene().display()
            ),
        ],
    );
}

/// A bad value that an override gives is an error of that `--set` (over a base's value too),
/// the deserialisation's errors as the checks'.
#[test]
fn a_bad_value_from_an_override_names_the_override() {
    scene_case(
        &base_scene(),
        &["numerics.cfl=3"],
        &["--set `numerics.cfl=3`: key `numerics.cfl` = 3: must be in [1e-6, 1]"],
    );
    scene_case(
        &base_scene(),
        &["fluid.rho=heavy"],
        &["--set `fluid.rho=heavy`: key `fluid.rho`: invalid type: string \"heavy\""],
    );
    // the last override of a key is the one named, and the base's value it replaces is not
    let (c, base) = extends_case("\n[numerics]\ncfl = 2.0\n", "");
    let r = c.run(&["--set", "numerics.cfl=0.5", "--set", "numerics.cfl=-1"]);
    expect(
        &r,
        &c.scene(),
        &["--set `numerics.cfl=-1`: key `numerics.cfl` = -1: must be in [1e-6, 1]"],
    );
    assert!(
        !r.stderr.contains(&base.display().to_string()),
        "{}",
        r.stderr
    );
    // an override of a whole table: its values are the override's
    scene_case(
        &base_scene(),
        &["grains.regularisation={ eta_max = -1.0 }"],
        &[
            "--set `grains.regularisation={ eta_max = -1.0 }`: key `grains.regularisation.eta_max` = -1",
        ],
    );
}

/// `extends` belongs in the scene file: an override of it (which was an unknown field) is
/// refused, saying why and what to do instead.
#[test]
fn set_of_extends_is_refused() {
    for set in ["extends=base.toml", "extends.x=1"] {
        scene_case(
            &base_scene(),
            &[set],
            &[
                &format!("--set `{set}`"),
                "`extends` is a key of the scene file, not an override",
                "give `extends` in the file",
            ],
        );
    }
}

// ---- output -------------------------------------------------------------------------------

#[test]
fn output_directory_that_cannot_be_written() {
    // tests may run as root, where permission bits do not stop writes: use a path whose parent
    // is a regular file, and a regular file as the directory itself
    let c = Case::new(&base_scene(), &base_mesh());
    let file = c.dir.path().join("a_file");
    std::fs::write(&file, "not a directory").unwrap();
    for out in [file.join("run"), file.clone()] {
        let r = c.run_into(&out, &[]);
        expect(
            &r,
            &out,
            &[
                "output",
                "cannot create the output directory",
                "Not a directory",
            ],
        );
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a directory");
}

// ---- two-phase scenes -----------------------------------------------------------------------

/// A small valid two-phase scene: the settling case on 2 x 20 cells, 0.05 s.
fn two_phase_scene() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/validation/twophase/settling.toml"
    ))
    .unwrap()
    .replace("cells = 100", "cells = 20")
    .replace("t_end = 3.0", "t_end = 0.05")
    .replace("every = 0.1", "every = 0.05")
}

#[track_caller]
fn two_phase_case(from: &str, to: &str, needles: &[&str]) {
    let base = two_phase_scene();
    assert_eq!(base.matches(from).count(), 1, "{from:?} is not unique");
    let c = Case::new(&base.replace(from, to), &base_mesh());
    let r = c.run(&[]);
    expect(&r, &c.scene(), needles);
}

#[test]
fn the_two_phase_base_scene_is_valid() {
    let c = Case::new(&two_phase_scene(), &base_mesh());
    let out = c.dir.path().join("out");
    let r = c.run_into(&out, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    for f in [
        "summary.json",
        "diagnostics.csv",
        "probes.csv",
        "series.pvd",
    ] {
        assert!(out.join(f).exists(), "no {f}");
    }
}

/// The geometric flux reconstructs phi as a sharp marker, which the two-phase phi is not.
#[test]
fn two_phase_geometric_flux_is_refused() {
    scene_case(
        &two_phase_scene(),
        &["numerics.phi_flux=\"plic\""],
        &["numerics.phi_flux", "plic", "sharp marker", "\"surface\""],
    );
}

#[test]
fn two_phase_drag_exponent_outside_its_range() {
    two_phase_case(
        "xi = 1.0 }",
        "xi = 3.5 }",
        &["two_phase.drag.xi", "3.5", "[1, 3]"],
    );
}

#[test]
fn two_phase_negative_k_p() {
    two_phase_case(
        "k_p = 1e-3 }",
        "k_p = -1e-3 }",
        &["two_phase.closure.k_p", "-0.001", "> 0"],
    );
}

#[test]
fn two_phase_dilation_bound_not_positive() {
    two_phase_case(
        "k_p = 1e-3 }",
        "k_p = 1e-3, tan_psi_max = 0.0 }",
        &["two_phase.closure.tan_psi_max", "0", "> 0"],
    );
}

#[test]
fn two_phase_out_of_equilibrium_reference_below_phi_c() {
    // (below phi_c the law's curve is not monotone in the pressure: the closures cannot invert it)
    two_phase_case(
        "dilatancy = { k_dil = 5.5 }",
        "dilatancy = { k_dil = 5.5 }\nout_of_equilibrium = { phi_ref = 0.57 }",
        &["out_of_equilibrium", "phi_ref", "0.57", "phi_c = 0.592"],
    );
}

#[test]
fn two_phase_out_of_equilibrium_reference_not_below_phi_max() {
    // (the law's packing jams at phi_ref, below the grains' largest fraction)
    two_phase_case(
        "dilatancy = { k_dil = 5.5 }",
        "dilatancy = { k_dil = 5.5 }\nout_of_equilibrium = { phi_ref = 0.7 }",
        &[
            "two_phase.rheology.out_of_equilibrium.phi_ref",
            "0.7",
            "grains.phi_max",
        ],
    );
}

#[test]
fn two_phase_phi_c_not_below_phi_max() {
    two_phase_case(
        "phi_c = 0.592",
        "phi_c = 0.7",
        &["phi_c", "0.7", "grains.phi_max"],
    );
}

#[test]
fn two_phase_probe_outside_the_domain() {
    two_phase_case(
        "[2e-4, 1e-2]]",
        "[2e-4, 0.5]]",
        &["two_phase.probes[1]", "must lie in the domain"],
    );
}

#[test]
fn two_phase_initial_phi_above_phi_max() {
    two_phase_case(
        "value = 0.1",
        "value = 0.7",
        &["initial.phi", "0.7", "grains.phi_max"],
    );
}

#[test]
fn two_phase_without_grains_or_fluid() {
    two_phase_case(
        "[grains]                   # glass beads\nrho_s = 2500.0\nd = 1e-4\nphi_max = 0.64\n",
        "",
        &["grains"],
    );
    // a drag law needs a fluid: a scene whose fluid has no density is refused
    two_phase_case("rho = 1000.0", "rho = 0.0", &["fluid.rho", "> 0"]);
}

#[test]
fn two_phase_walls_of_the_phases_must_share_the_normal_condition() {
    two_phase_case(
        "phi_contact = 0.5",
        "phi_contact = 0.5\nfluid_boundary = { left = \"free_slip\", right = \"free_slip\", bottom = \"no_slip\", top = \"outlet\" }",
        &["two_phase.fluid_boundary", "normal condition"],
    );
}

#[test]
fn a_load_on_the_grains_in_the_wrong_place() {
    // negative, on the fluid's walls, in a dry scene
    scene_case(
        &base_scene(),
        &["boundary.top={kind=\"outlet\",load=-5.0}"],
        &["key `boundary.top.load` = -5", "finite number >= 0 (Pa)"],
    );
    scene_case(
        &base_scene(),
        &["boundary.top={kind=\"outlet\",load=5.0}"],
        &["key `boundary.top.load`", "needs a two-phase scene"],
    );
    two_phase_case(
        "phi_contact = 0.5",
        "phi_contact = 0.5\nfluid_boundary = { left = \"free_slip\", right = \"free_slip\", bottom = \"no_slip\", top = { kind = \"outlet\", load = 10.0 } }",
        &["two_phase.fluid_boundary.top", "acts on the grains"],
    );
}

#[test]
fn two_phase_tilted_tank_without_periodic_sides() {
    // the settling box has walls left and right: a tank's gradient along x has no meaning there
    two_phase_case(
        "phi_contact = 0.5",
        "phi_contact = 0.5\ntilted_tank = true",
        &["two_phase.tilted_tank", "periodic"],
    );
}

#[test]
fn friction_walls_with_bad_parameters() {
    // a missing, a negative or a mistyped friction law parameter, an unknown key, a zero
    // regularisation
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"coulomb\"}"],
        &["key `boundary.bottom.friction`", "needs `friction`"],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"coulomb\",friction=-0.2}"],
        &[
            "key `boundary.bottom.friction` = -0.2",
            "finite number >= 0",
        ],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"coulomb\",friction=0.3,slip_reg=0.0}"],
        &["key `boundary.bottom.slip_reg`", "> 0 (m/s)"],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"navier\",slip_length=\"long\"}"],
        &["key `boundary.bottom.slip_length` = \"long\"", ">= 0 (m)"],
    );
    scene_case(
        &base_scene(),
        &["boundary.bottom={kind=\"navier\",slip_length=0.1,friction=0.3}"],
        &[
            "key `boundary.bottom.friction`",
            "allowed: kind, slip_length",
        ],
    );
}

#[test]
fn coulomb_friction_on_the_fluids_walls() {
    two_phase_case(
        "phi_contact = 0.5",
        "phi_contact = 0.5\nfluid_boundary = { left = \"no_slip\", right = \"no_slip\", bottom = { kind = \"coulomb\", friction = 0.3 }, top = \"outlet\" }",
        &[
            "two_phase.fluid_boundary.bottom",
            "law of the grains' walls",
        ],
    );
}

/// Scenes that are valid but probably not meant: a warning names the file, the keys and the fix
/// (printed by `run` and `check`, kept in summary.json).
#[test]
fn warnings_for_a_frictionless_start_an_unbounded_jammed_start_and_a_lagged_coulomb_wall() {
    use jackson2d::scene::Scene;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let load = |scene: &str, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        Scene::load(&root.join(scene), &set).unwrap().warnings()
    };
    // one warning, naming each of `needles`
    let one_naming = |w: &[String], needles: &[&str]| {
        assert_eq!(w.len(), 1, "{w:?}");
        for needle in needles {
            assert!(w[0].contains(needle), "{needle:?} not in {}", w[0]);
        }
    };
    // the loose Pailha layer with the Rondon calibration's K_dil = 40: tan psi clipped at -0.4
    // against mu_1 = 0.32 (validation/pailha/README.md)
    let w = load(
        "validation/pailha/loose.toml",
        &["two_phase.rheology.dilatancy.k_dil=40"],
    );
    one_naming(
        &w,
        &[
            "loose.toml",
            "phi = 0.562",
            "frictionless",
            "tan_psi_max = 0.4",
            "mu_eq(0) = 0.32",
        ],
    );
    assert!(load("validation/pailha/loose.toml", &[]).is_empty());
    // the critical-pressure closure without its dilation bound on the dense Rondon column
    // (K_p p_c = 2e-3 x 655 Pa at phi = 0.60): the closure can feed its own dilation
    let w = load(
        "validation/rondon/dense_kp.toml",
        &["two_phase.closure={ law = \"critical_pressure\", k_p = 2e-3 }"],
    );
    one_naming(
        &w,
        &[
            "dense_kp.toml: --set `two_phase.closure=",
            "phi = 0.6",
            "K_p p_c = 1.309",
            "tan_psi_max",
        ],
    );
    assert!(load("validation/rondon/dense_kp.toml", &[]).is_empty());
    assert!(load("validation/rondon/loose_kp.toml", &[]).is_empty());
    let w = load(
        "validation/wall_friction/coulomb_plug.toml",
        &["numerics.picard_max_iters=1"],
    );
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("boundary.bottom is a Coulomb wall") && w[0].contains("picard_max_iters = 1")
    );
    // each warning names where its value was given: the --set here
    assert!(
        w[0].contains("coulomb_plug.toml: --set `numerics.picard_max_iters=1`"),
        "{}",
        w[0]
    );
    assert!(load("validation/wall_friction/coulomb_plug.toml", &[]).is_empty());
    // and the run keeps them
    let c = Case::new(
        &std::fs::read_to_string(root.join("validation/wall_friction/coulomb_plug.toml"))
            .unwrap()
            .replace("../../meshes/channel.toml", "mesh.toml")
            .replace("picard_max_iters = 30", "picard_max_iters = 1")
            .replace("t_end = 2.0", "t_end = 0.05"),
        &std::fs::read_to_string(root.join("meshes/channel.toml")).unwrap(),
    );
    let out = c.dir.path().join("out");
    let r = c.run_into(&out, &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("warning:") && r.stderr.contains("Coulomb wall"),
        "{}",
        r.stderr
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"warnings\"") && summary.contains("Coulomb wall"),
        "{summary}"
    );
    // a value of a base scene: the warning names the base
    let child = c.dir.path().join("child.toml");
    std::fs::write(
        &child,
        "extends = \"scene.toml\"\n[scene]\nname = \"child\"\n",
    )
    .unwrap();
    let w = Scene::load(&child, &[]).unwrap().warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    let base = format!(
        "{} (a base of {} through `extends`)",
        c.scene().display(),
        child.display()
    );
    assert!(w[0].starts_with(&base), "{base:?} does not start {}", w[0]);
}
