//! The checkpoint of a two-phase run ([`crate::writers::checkpoint`] format, magic `J2DTPCK1`):
//! phi, the solid and fluid velocities, the pore and solid pressures, the last pressure
//! increment, the accumulated energy terms and, for BDF2, both velocities and the pore pressure
//! one step back; everything the next step reads, so that a restart continues bit for bit. The
//! header also holds the run loop's statistics and the run's resolved scene.

use super::stepper::{EnergyAccount, TwoPhaseState};
use crate::error::Result;
use crate::field::{CellField, FaceVelocity, XFaceField, YFaceField};
use crate::grid::Grid;
use crate::writers::checkpoint;
use std::path::Path;

const MAGIC: &[u8; 8] = b"J2DTPCK1";

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    t: f64,
    step: u64,
    dt: f64,
    nx: usize,
    ny: usize,
    n_cells: usize,
    n_x: usize,
    n_y: usize,
    has_prev: bool,
    energy: EnergyAccount,
    /// what the run loop carries across a restart (accumulated statistics)
    #[serde(default)]
    carry: serde_json::Value,
    /// the resolved scene of the run ([`crate::writers::checkpoint`]; absent in older ones)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    scene: Option<String>,
}

fn velocity(grid: &Grid, vals: &mut checkpoint::Values, h: &Header) -> Result<FaceVelocity> {
    Ok(FaceVelocity {
        x: XFaceField::from_vec(grid, vals.take(h.n_x)?),
        y: YFaceField::from_vec(grid, vals.take(h.n_y)?),
    })
}

impl TwoPhaseState {
    /// Write a checkpoint atomically, with the run loop's statistics and the run's resolved
    /// scene in its header.
    pub fn write_checkpoint(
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
            n_cells: self.phi.len(),
            n_x: self.v.x.len(),
            n_y: self.v.y.len(),
            has_prev: self.prev.is_some(),
            energy: self.energy,
            carry,
            scene: scene.map(String::from),
        };
        let mut fields = vec![
            self.phi.as_slice(),
            self.v.x.as_slice(),
            self.v.y.as_slice(),
            self.u.x.as_slice(),
            self.u.y.as_slice(),
            self.p_f.as_slice(),
            self.p_s.as_slice(),
            self.dp.as_slice(),
        ];
        if let Some(p) = &self.prev {
            let (v, u, pf) = &**p;
            fields.extend_from_slice(&[
                v.x.as_slice(),
                v.y.as_slice(),
                u.x.as_slice(),
                u.y.as_slice(),
                pf.as_slice(),
            ]);
        }
        checkpoint::write(path, MAGIC, &h, &fields)
    }

    /// Read a checkpoint written for the same grid, and the run loop's statistics stored with it.
    pub fn read_checkpoint(grid: &Grid, path: &Path) -> Result<(Self, serde_json::Value)> {
        let (h, mut vals): (Header, _) = checkpoint::read(path, MAGIC, "two-phase")?;
        crate::writers::checkpoint::check_grid(path, (h.nx, h.ny), grid)?;
        let phi = CellField::from_vec(grid, vals.take(h.n_cells)?);
        let v = velocity(grid, &mut vals, &h)?;
        let u = velocity(grid, &mut vals, &h)?;
        let p_f = CellField::from_vec(grid, vals.take(h.n_cells)?);
        let p_s = CellField::from_vec(grid, vals.take(h.n_cells)?);
        let dp = CellField::from_vec(grid, vals.take(h.n_cells)?);
        let prev = if h.has_prev {
            let pv = velocity(grid, &mut vals, &h)?;
            let pu = velocity(grid, &mut vals, &h)?;
            let pp = CellField::from_vec(grid, vals.take(h.n_cells)?);
            Some(Box::new((pv, pu, pp)))
        } else {
            None
        };
        let s = Self {
            t: h.t,
            step: h.step,
            dt: h.dt,
            phi,
            v,
            u,
            p_f,
            p_s,
            prev,
            dp,
            energy: h.energy,
        };
        Ok((s, h.carry))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_round_trip() {
        let g = Grid::uniform(1.0, 1.0, 3, 2, false).unwrap();
        let phi = CellField::from_fn(&g, |x, y| 0.1 * (x + y));
        let mut s = TwoPhaseState::at_rest(
            &g,
            phi,
            CellField::constant(&g, 2.0),
            CellField::constant(&g, 0.5),
        );
        s.t = 1.5;
        s.step = 7;
        s.dt = 1.0 / 3.0;
        s.v.x[3] = 0.25;
        s.u.y[2] = -1e-17;
        s.energy.drag = std::f64::consts::PI;
        s.prev = Some(Box::new((s.v.clone(), s.u.clone(), s.p_f.clone())));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.bin");
        s.write_checkpoint(&g, &p, serde_json::json!({ "k": 1 }), Some("[scene]"))
            .unwrap();
        let h = crate::writers::checkpoint::read_header(&p).unwrap();
        assert_eq!(h["scene"], "[scene]");
        assert_eq!(h["step"], 7);
        let (r, carry) = TwoPhaseState::read_checkpoint(&g, &p).unwrap();
        assert_eq!(r, s);
        assert_eq!(carry["k"], 1);
        let g2 = Grid::uniform(1.0, 1.0, 4, 2, false).unwrap();
        assert!(TwoPhaseState::read_checkpoint(&g2, &p).is_err());
        // a one-velocity checkpoint is refused with a message that says so
        let dry = dir.path().join("dry.bin");
        crate::state::State::new(&g, CellField::zeros(&g), CellField::zeros(&g))
            .write_checkpoint(&g, &dry)
            .unwrap();
        let e = TwoPhaseState::read_checkpoint(&g, &dry)
            .unwrap_err()
            .to_string();
        assert!(e.contains("two-phase"), "{e}");
        std::fs::write(&p, b"garbage").unwrap();
        assert!(TwoPhaseState::read_checkpoint(&g, &p).is_err());
    }
}
