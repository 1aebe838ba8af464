//! Reading a run directory: the resolved scene, the snapshot series, the cell fields of one
//! snapshot, diagnostics.csv and summary.json (absent for a killed run).
//!
//! The snapshots are the `.vtu` files of [`crate::writers::vtk`]: `(nx+1)(ny+1)` points, x fastest,
//! and `nx ny` quads in the cell order of [`Grid::cell`] (`i + nx j`), cell data at the centres.
//! The grid is rebuilt from `scene.resolved.toml` and checked against the points of each snapshot.

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::physics::closures::Number;
use crate::physics::mixture::Mixing;
use crate::scene::Scene;
use crate::simulation::{Summary, read_summary};
use crate::writers::PvdSeries;
use std::path::{Path, PathBuf};
use vtkio::model::{Attribute, DataSet, Vtk};

/// Fraction of `phi_deposit` above which a cell counts as holding grains (a grain cell).
pub const GRAIN_CELL_FRACTION: f64 = 0.5;

/// The two kinds of runs, by the fields their snapshots hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunKind {
    /// the one-velocity mu(I) model ([`crate::simulation`])
    Dry,
    /// the Jackson two-phase model ([`crate::twophase::run`])
    TwoPhase,
}

/// The constants of a run the analysis needs, from the resolved scene.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Constants {
    /// grain density rho_p (kg/m3)
    pub rho_s: f64,
    /// fluid density (kg/m3): the passive ambient "air" of a dry run, the interstitial fluid of a
    /// two-phase run
    pub rho_f: f64,
    /// fluid viscosity eta (Pa s)
    pub eta_f: f64,
    /// grain diameter d (m)
    pub d: f64,
    /// magnitude of gravity |g| (m/s2)
    pub g: f64,
    /// `grains.phi_max`
    pub phi_max: f64,
    /// packing fraction of the layer thickness `h = int phi dy / phi_deposit`: as the run used
    /// it (dry: `collapse.phi_deposit`, else the largest initial phi; two-phase: the largest
    /// initial phi)
    pub phi_deposit: f64,
    /// alpha of `K = J + alpha I^2`: the scene's two-phase rheology when it is written in K,
    /// else 0.65 (Trulsson et al. 2012; 003 eq. 4.2)
    pub alpha: f64,
    /// the viscosity mixing of a dry run (how the grains' stress is taken out of the mixture's)
    #[serde(skip)]
    pub mixing: Option<Mixing>,
}

/// A run directory opened for analysis.
pub struct RunDir {
    pub dir: PathBuf,
    pub scene: Scene,
    pub grid: Grid,
    pub kind: RunKind,
    pub constants: Constants,
    /// (t, path) of every snapshot that series.pvd lists, in time order
    pub snapshots: Vec<(f64, PathBuf)>,
    pub diagnostics: Table,
    /// None for a killed run (summary.json is written at the end)
    pub summary: Option<Summary>,
}

/// A numeric CSV table (header of column names, one row per line).
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// Parse a CSV written by [`crate::writers::csv::CsvSeries`]; a torn last line (a killed
    /// run) and a line with the wrong number of values are dropped with the lines after them.
    pub fn parse(text: &str) -> Self {
        let mut lines = text.split_inclusive('\n');
        let Some(header) = lines.next() else {
            return Self::default();
        };
        let columns: Vec<String> = header.trim_end().split(',').map(str::to_string).collect();
        let mut rows = Vec::new();
        for l in lines {
            let values: Vec<f64> = l
                .trim_end()
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect();
            if !l.ends_with('\n') || values.len() != columns.len() {
                break;
            }
            rows.push(values);
        }
        Self { columns, rows }
    }

    /// The column `name`, if the table has it.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// The cell fields of one snapshot that the analysis uses, each `nx ny` long in cell order.
#[derive(Clone, Debug)]
pub struct Fields {
    pub t: f64,
    pub phi: Vec<f64>,
    /// speed of the grains: `|velocity|` (dry, the mixture velocity) or `|solid_velocity|`
    pub speed: Vec<f64>,
    /// granular pressure p_s: `granular_pressure` (dry) or `solid_pressure` (two-phase)
    pub p_s: Vec<f64>,
    /// `shear_rate` gammadot = sqrt(2 D':D') (of the solid velocity in a two-phase run)
    pub gammadot: Vec<f64>,
    /// the norm of the grains' deviatoric stress, `|tau_s| = sqrt(tau_s : tau_s / 2)`
    /// (see the module documentation of [`crate::analysis`])
    pub tau: Vec<f64>,
    /// dilatancy `tan_psi` (two-phase); 0 in a dry run (incompressible grains)
    pub tan_psi: Vec<f64>,
    /// grains in enduring contact: the `contact` flag of a two-phase run (outside it the closure
    /// gives no friction and `solid_viscosity` is 0); `p_s > 0` in a dry run
    pub contact: Vec<bool>,
}

fn input(file: &Path, message: impl Into<String>) -> Error {
    Error::Input {
        file: file.to_path_buf(),
        message: message.into(),
    }
}

impl RunDir {
    /// Open `dir`: scene.resolved.toml and series.pvd are required, diagnostics.csv and
    /// summary.json are read when present.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(input(
                dir,
                "not a directory (expected a jackson2d run directory)",
            ));
        }
        let scene_path = dir.join("scene.resolved.toml");
        if !scene_path.is_file() {
            return Err(input(
                &scene_path,
                "missing: not a jackson2d run directory (a run writes scene.resolved.toml first)",
            ));
        }
        let scene = Scene::load(&scene_path, &[])?;
        let grid = scene.grid()?;
        let kind = if scene.spec.two_phase.is_some() {
            RunKind::TwoPhase
        } else {
            RunKind::Dry
        };
        let pvd = dir.join("series.pvd");
        if !pvd.is_file() {
            return Err(input(
                &pvd,
                "missing: the run wrote no snapshot (output.vtk = false?); the analysis needs them",
            ));
        }
        let mut snapshots: Vec<(f64, PathBuf)> = PvdSeries::read(&pvd)?
            .entries
            .into_iter()
            .map(|(t, f)| (t, dir.join(f)))
            .collect();
        if snapshots.is_empty() {
            return Err(input(&pvd, "lists no snapshot"));
        }
        snapshots.sort_by(|a, b| a.0.total_cmp(&b.0));
        let diag_path = dir.join("diagnostics.csv");
        let diagnostics = match std::fs::read_to_string(&diag_path) {
            Ok(text) => Table::parse(&text),
            Err(_) => Table::default(),
        };
        let summary = if dir.join("summary.json").is_file() {
            Some(read_summary(dir).map_err(|e| input(&dir.join("summary.json"), e.to_string()))?)
        } else {
            None
        };
        let constants = constants(&scene, &grid, kind, &scene_path)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            scene,
            grid,
            kind,
            constants,
            snapshots,
            diagnostics,
            summary,
        })
    }

    /// Read the fields of snapshot `k`.
    pub fn fields(&self, k: usize) -> Result<Fields> {
        let (t, path) = &self.snapshots[k];
        read_fields(path, *t, &self.grid, self.kind, &self.constants)
    }
}

fn constants(scene: &Scene, grid: &Grid, kind: RunKind, file: &Path) -> Result<Constants> {
    let s = &scene.spec;
    let Some(gr) = &s.grains else {
        return Err(input(file, "the scene has no [grains]: nothing to analyse"));
    };
    let init_max = scene.initial_phi(grid).max();
    let phi_deposit = match kind {
        RunKind::Dry => s
            .collapse
            .as_ref()
            .and_then(|c| c.phi_deposit)
            .unwrap_or(init_max),
        RunKind::TwoPhase => init_max.max(1e-12),
    };
    if phi_deposit.is_nan() || phi_deposit <= 0.0 {
        return Err(input(file, "the initial state holds no grains"));
    }
    let alpha = match s.two_phase.as_ref().map(|t| t.rheology.number) {
        Some(Number::K { alpha }) => alpha,
        _ => 0.65,
    };
    Ok(Constants {
        rho_s: gr.rho_s,
        rho_f: s.fluid.rho,
        eta_f: s.fluid.eta,
        d: gr.d,
        g: s.gravity.g,
        phi_max: gr.phi_max,
        phi_deposit,
        alpha,
        mixing: (kind == RunKind::Dry).then_some(gr.mixing),
    })
}

/// Read one snapshot's fields, checking the mesh against `grid`.
pub fn read_fields(
    path: &Path,
    t: f64,
    grid: &Grid,
    kind: RunKind,
    c: &Constants,
) -> Result<Fields> {
    let vtk = Vtk::import(path).map_err(|e| input(path, format!("cannot read as VTK XML: {e}")))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        return Err(input(path, "not a VTK unstructured grid (.vtu)"));
    };
    let Some(piece) = pieces.into_iter().next() else {
        return Err(input(path, "holds no piece"));
    };
    let piece = piece
        .load_piece_data(None)
        .map_err(|e| input(path, format!("cannot load the piece: {e}")))?;
    let n = grid.ncells();
    if piece.cells.types.len() != n {
        return Err(input(
            path,
            format!(
                "{} cells, the scene's grid has {} x {} = {n}",
                piece.cells.types.len(),
                grid.nx(),
                grid.ny()
            ),
        ));
    }
    let points: Vec<f64> = piece
        .points
        .cast_into()
        .ok_or_else(|| input(path, "points are not numbers"))?;
    let npx = grid.nx() + 1;
    if points.len() != 3 * npx * (grid.ny() + 1) {
        return Err(input(path, "the points do not form the scene's grid"));
    }
    let tol = 1e-9 * (grid.x.length() + grid.y.length());
    for (i, j) in [
        (0, 0),
        (grid.nx(), 0),
        (0, grid.ny()),
        (grid.nx(), grid.ny()),
    ] {
        let p = 3 * (j * npx + i);
        if (points[p] - grid.x.node(i)).abs() > tol || (points[p + 1] - grid.y.node(j)).abs() > tol
        {
            return Err(input(
                path,
                format!(
                    "point ({i}, {j}) at ({}, {}), the scene's grid has ({}, {})",
                    points[p],
                    points[p + 1],
                    grid.x.node(i),
                    grid.y.node(j)
                ),
            ));
        }
    }
    let arrays: Vec<(String, Vec<f64>)> = piece
        .data
        .cell
        .into_iter()
        .filter_map(|a| match a {
            Attribute::DataArray(d) => Some((d.name, d.data.cast_into::<f64>()?)),
            Attribute::Field { .. } => None,
        })
        .collect();
    let get = |name: &str, ncomp: usize| -> Result<Vec<f64>> {
        let (_, v) = arrays.iter().find(|(a, _)| a == name).ok_or_else(|| {
            let names: Vec<&str> = arrays.iter().map(|(a, _)| a.as_str()).collect();
            input(
                path,
                format!(
                    "no cell array `{name}` (a {} run writes it; this file has {})",
                    match kind {
                        RunKind::Dry => "dry",
                        RunKind::TwoPhase => "two-phase",
                    },
                    names.join(", ")
                ),
            )
        })?;
        if v.len() != ncomp * n {
            return Err(input(
                path,
                format!(
                    "cell array `{name}` has {} values, expected {}",
                    v.len(),
                    ncomp * n
                ),
            ));
        }
        Ok(v.clone())
    };
    let speed_of =
        |v: Vec<f64>| -> Vec<f64> { (0..n).map(|k| v[3 * k].hypot(v[3 * k + 1])).collect() };
    let phi = get("phi", 1)?;
    let gammadot = get("shear_rate", 1)?;
    let (speed, p_s, tau, tan_psi, contact) = match kind {
        RunKind::Dry => {
            let eta = get("viscosity", 1)?;
            // the mixture viscosity holds the fluid's share (1 - c) eta_f for the stress and
            // arithmetic rules; the harmonic rule does not split, its whole stress is counted
            let fluid_share = !matches!(c.mixing, Some(Mixing::Harmonic));
            let tau = (0..n)
                .map(|k| {
                    let cf = (phi[k] / c.phi_max).clamp(0.0, 1.0);
                    let eta_s = if fluid_share {
                        (eta[k] - (1.0 - cf) * c.eta_f).max(0.0)
                    } else {
                        eta[k]
                    };
                    eta_s * gammadot[k]
                })
                .collect();
            let p_s = get("granular_pressure", 1)?;
            let contact = p_s.iter().map(|&p| p > 0.0).collect();
            (
                speed_of(get("velocity", 3)?),
                p_s,
                tau,
                vec![0.0; n],
                contact,
            )
        }
        RunKind::TwoPhase => {
            let eta_s = get("solid_viscosity", 1)?;
            let tau = (0..n).map(|k| eta_s[k] * gammadot[k]).collect();
            let contact = get("contact", 1)?.iter().map(|&c| c > 0.5).collect();
            (
                speed_of(get("solid_velocity", 3)?),
                get("solid_pressure", 1)?,
                tau,
                get("tan_psi", 1)?,
                contact,
            )
        }
    };
    Ok(Fields {
        t,
        phi,
        speed,
        p_s,
        gammadot,
        tau,
        tan_psi,
        contact,
    })
}
