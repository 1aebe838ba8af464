//! The state of a run and its checkpoint.
//!
//! One velocity in this version (the mixture's); the two-phase model adds the fluid velocity and
//! the solid pressure beside these fields.
//!
//! Checkpoints ([`crate::writers::checkpoint`], magic `J2DCKPT1`): a JSON header (time, step,
//! dt, grid shape, field lengths), then the raw f64 values of phi, u_x, u_y, the last pressure
//! increment, p (and u_x, u_y, p one step back for BDF2), so that a restart continues bit for bit;
//! the header also holds the run loop's statistics and the run's resolved scene.

use crate::error::Result;
use crate::field::{CellField, FaceVelocity, XFaceField, YFaceField};
use crate::grid::Grid;
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// simulated time (s)
    pub t: f64,
    /// steps taken
    pub step: u64,
    /// the last accepted time step (s)
    pub dt: f64,
    /// solid volume fraction
    pub phi: CellField,
    /// mixture velocity (m/s)
    pub u: FaceVelocity,
    /// mixture pressure (Pa)
    pub p: CellField,
    /// the velocity and pressure one step back (for BDF2)
    pub prev: Option<Box<Previous>>,
    /// the last pressure increment (the initial guess of the next projection; checkpointed so
    /// that a restart continues bit for bit)
    pub dp: CellField,
}

/// The fields of the previous time level.
#[derive(Clone, Debug, PartialEq)]
pub struct Previous {
    pub u: FaceVelocity,
    pub p: CellField,
}

const MAGIC: &[u8; 8] = b"J2DCKPT1";

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    t: f64,
    step: u64,
    dt: f64,
    nx: usize,
    ny: usize,
    n_phi: usize,
    n_ux: usize,
    n_uy: usize,
    n_p: usize,
    has_prev: bool,
    /// what the run loop carries across a restart (accumulated statistics)
    #[serde(default)]
    carry: serde_json::Value,
    /// the resolved scene of the run ([`crate::writers::checkpoint`]; absent in older ones)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    scene: Option<String>,
}

impl State {
    pub fn new(grid: &Grid, phi: CellField, p: CellField) -> Self {
        Self {
            t: 0.0,
            step: 0,
            dt: 0.0,
            phi,
            u: FaceVelocity::zeros(grid),
            p,
            prev: None,
            dp: CellField::zeros(grid),
        }
    }

    pub fn all_finite(&self) -> bool {
        self.phi.all_finite() && self.u.all_finite() && self.p.all_finite()
    }

    fn fields(&self) -> Vec<&[f64]> {
        let mut f = vec![
            self.phi.as_slice(),
            self.u.x.as_slice(),
            self.u.y.as_slice(),
            self.dp.as_slice(),
            self.p.as_slice(),
        ];
        if let Some(p) = &self.prev {
            f.extend_from_slice(&[p.u.x.as_slice(), p.u.y.as_slice(), p.p.as_slice()]);
        }
        f
    }

    /// Write a checkpoint atomically.
    pub fn write_checkpoint(&self, grid: &Grid, path: &Path) -> Result<()> {
        self.write_checkpoint_with(grid, path, serde_json::Value::Null, None)
    }

    /// Write a checkpoint atomically, with the run loop's accumulated statistics and the run's
    /// resolved scene in its header.
    pub fn write_checkpoint_with(
        &self,
        grid: &Grid,
        path: &Path,
        carry: serde_json::Value,
        scene: Option<&str>,
    ) -> Result<()> {
        let h = Header {
            t: self.t,
            step: self.step,
            dt: self.dt,
            nx: grid.nx(),
            ny: grid.ny(),
            n_phi: self.phi.len(),
            n_ux: self.u.x.len(),
            n_uy: self.u.y.len(),
            n_p: self.p.len(),
            has_prev: self.prev.is_some(),
            carry,
            scene: scene.map(String::from),
        };
        crate::writers::checkpoint::write(path, MAGIC, &h, &self.fields())
    }

    /// Read a checkpoint written for the same grid.
    pub fn read_checkpoint(grid: &Grid, path: &Path) -> Result<Self> {
        Self::read_checkpoint_with(grid, path).map(|(s, _)| s)
    }

    /// Read a checkpoint and the run loop's statistics stored with it.
    pub fn read_checkpoint_with(grid: &Grid, path: &Path) -> Result<(Self, serde_json::Value)> {
        let (h, mut vals): (Header, _) =
            crate::writers::checkpoint::read(path, MAGIC, "one-velocity")?;
        crate::writers::checkpoint::check_grid(path, (h.nx, h.ny), grid)?;
        let mut take = |n: usize| vals.take(n);
        let phi = CellField::from_vec(grid, take(h.n_phi)?);
        let ux = XFaceField::from_vec(grid, take(h.n_ux)?);
        let uy = YFaceField::from_vec(grid, take(h.n_uy)?);
        let dp = CellField::from_vec(grid, take(h.n_p)?);
        let p = CellField::from_vec(grid, take(h.n_p)?);
        let prev = if h.has_prev {
            let ux = XFaceField::from_vec(grid, take(h.n_ux)?);
            let uy = YFaceField::from_vec(grid, take(h.n_uy)?);
            let pp = CellField::from_vec(grid, take(h.n_p)?);
            Some(Box::new(Previous {
                u: FaceVelocity { x: ux, y: uy },
                p: pp,
            }))
        } else {
            None
        };
        let state = Self {
            t: h.t,
            step: h.step,
            dt: h.dt,
            phi,
            u: FaceVelocity { x: ux, y: uy },
            p,
            prev,
            dp,
        };
        Ok((state, h.carry))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_round_trip() {
        let g = Grid::uniform(1.0, 1.0, 3, 2, false).unwrap();
        let mut s = State::new(
            &g,
            CellField::from_fn(&g, |x, y| x + y),
            CellField::constant(&g, 2.0),
        );
        s.t = 1.5;
        s.step = 7;
        s.u.x[3] = 0.25;
        s.prev = Some(Box::new(Previous {
            u: s.u.clone(),
            p: s.p.clone(),
        }));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.bin");
        s.write_checkpoint(&g, &p).unwrap();
        let r = State::read_checkpoint(&g, &p).unwrap();
        assert_eq!(r, s);
        // the header alone; no scene recorded here
        let h = crate::writers::checkpoint::read_header(&p).unwrap();
        assert_eq!((h["t"].as_f64(), h.get("scene")), (Some(1.5), None));
        let g2 = Grid::uniform(1.0, 1.0, 4, 2, false).unwrap();
        assert!(State::read_checkpoint(&g2, &p).is_err());
        std::fs::write(&p, b"garbage").unwrap();
        assert!(State::read_checkpoint(&g, &p).is_err());
        assert!(crate::writers::checkpoint::read_header(&p).is_err());
    }
}
