//! Boundary conditions: one [`Wall`] per side of the box.
//!
//! | wall | normal velocity | tangential velocity | pressure |
//! |---|---|---|---|
//! | `NoSlip { velocity }` | 0 | = `velocity` (a moving lid or belt) | zero normal gradient |
//! | `FreeSlip` | 0 | zero shear stress | zero normal gradient |
//! | `Navier { slip_length }` | 0 | slip: `tau = eta u_w / slip_length` | zero normal gradient |
//! | `Coulomb { friction, slip_reg }` | 0 | slip: `tau = friction p u_w / sqrt(u_w^2 + slip_reg^2)` | zero normal gradient |
//! | `Outlet { pressure, load }` | unknown (from continuity) | zero shear stress | `p = pressure` |
//! | `Periodic` | wraps | wraps | wraps |
//!
//! An outlet is a traction-free pressure boundary: the normal face velocities on it are unknowns of
//! the momentum solve (with a half control volume) and of the projection, where the pressure on the
//! boundary is held at `pressure`; the shear stress there is zero. It is the "open top" of a tank.
//!
//! `load` (two-phase scenes, on the grains' walls only) makes the outlet a cut through a packing
//! that continues beyond it, loaded by a normal stress: the solid pressure beyond the boundary is
//! `load` (a surcharge; without it 0, a free surface), and the grains pass it both ways, entering
//! at the fraction of the cell inside (zero gradient; without a load none enter). A drained
//! porous piston on a consolidating layer, in the frame of the boundary: the Terzaghi case of
//! validation/terzaghi.
//! Periodic applies to the x-direction only (left and right together).
//!
//! The two friction walls (Navier slip, Coulomb friction: Bouchut et al. 2016, source 000) let the
//! tangential velocity at the wall `u_w` differ from the wall's (0): the shear stress there is a
//! friction law of the slip, `tau = k(u_w) u_w`. Navier's `k = eta / slip_length` (000's `k_b`
//! for a phase of viscosity `eta`); Coulomb's `k = friction p / sqrt(u_w^2 + slip_reg^2)`, `p` the
//! normal stress of the grains on the wall and `slip_reg` the regularisation of `v / |v|`.
//! [`crate::wall_friction`] eliminates `u_w` node by node.

use crate::error::{Error, Result};

/// The condition on one side of the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wall {
    /// Impermeable wall with the tangential velocity prescribed (0 for a fixed wall).
    NoSlip { velocity: f64 },
    /// Impermeable wall without shear stress (symmetry plane).
    FreeSlip,
    /// Impermeable wall with Navier slip: shear stress `eta u_w / slip_length` (m; 0 is no-slip).
    Navier { slip_length: f64 },
    /// Impermeable wall with regularised Coulomb friction on the grains: shear stress
    /// `friction p u_w / sqrt(u_w^2 + slip_reg^2)` (`slip_reg` in m/s; `None`: the scene's
    /// `gammadot_reg` times the half cell at the wall).
    Coulomb {
        friction: f64,
        slip_reg: Option<f64>,
    },
    /// Open boundary at the prescribed pressure (Pa), traction free; with `load` (Pa) the grains
    /// pass it and feel that normal stress beyond it (two-phase only).
    Outlet { pressure: f64, load: Option<f64> },
    /// Periodic (left and right only).
    Periodic,
}

impl Wall {
    #[inline]
    pub fn is_outlet(&self) -> bool {
        matches!(self, Wall::Outlet { .. })
    }
    /// True for an impermeable wall (no-slip, free-slip, Navier or Coulomb).
    #[inline]
    pub fn is_wall(&self) -> bool {
        matches!(
            self,
            Wall::NoSlip { .. } | Wall::FreeSlip | Wall::Navier { .. } | Wall::Coulomb { .. }
        )
    }
    /// True for a wall with a friction law on the slip (Navier or Coulomb).
    #[inline]
    pub fn is_friction(&self) -> bool {
        matches!(self, Wall::Navier { .. } | Wall::Coulomb { .. })
    }
    /// The tangential velocity the strain rows take at the wall: the wall's own for no-slip, 0
    /// for a friction wall (whose slip [`crate::wall_friction`] then eliminates), none where the
    /// shear stress is zero.
    #[inline]
    pub fn tangential_velocity(&self) -> Option<f64> {
        match self {
            Wall::NoSlip { velocity } => Some(*velocity),
            Wall::Navier { .. } | Wall::Coulomb { .. } => Some(0.0),
            _ => None,
        }
    }
    /// The solid pressure (Pa) beyond a loaded outlet, if the wall is one.
    #[inline]
    pub fn load(&self) -> Option<f64> {
        match self {
            Wall::Outlet { load, .. } => *load,
            _ => None,
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Wall::NoSlip { .. } => "no_slip",
            Wall::FreeSlip => "free_slip",
            Wall::Navier { .. } => "navier",
            Wall::Coulomb { .. } => "coulomb",
            Wall::Outlet { .. } => "outlet",
            Wall::Periodic => "periodic",
        }
    }
}

/// Which side of the box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
    Bottom,
    Top,
}

impl Side {
    /// The side's key in a boundary table (`left`, `right`, `bottom`, `top`).
    pub fn key(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
            Side::Bottom => "bottom",
            Side::Top => "top",
        }
    }
}

/// The four sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boundaries {
    pub left: Wall,
    pub right: Wall,
    pub bottom: Wall,
    pub top: Wall,
}

impl Boundaries {
    /// Check the combination: periodic on both left and right or on neither, never on top/bottom.
    pub fn validate(&self) -> Result<()> {
        let lp = self.left == Wall::Periodic;
        let rp = self.right == Wall::Periodic;
        if lp != rp {
            return Err(Error::Boundary(
                "left and right must both be periodic or neither".into(),
            ));
        }
        if self.bottom == Wall::Periodic || self.top == Wall::Periodic {
            return Err(Error::Boundary(
                "periodic is allowed on left and right only".into(),
            ));
        }
        for (side, w) in self.iter() {
            if let Wall::NoSlip { velocity } = w {
                if !velocity.is_finite() {
                    return Err(Error::Boundary(format!(
                        "{side:?}: wall velocity must be finite"
                    )));
                }
            }
            if let Wall::Navier { slip_length } = w {
                if !(slip_length.is_finite() && slip_length >= 0.0) {
                    return Err(Error::Boundary(format!(
                        "{side:?}: slip_length must be a finite number >= 0 (m)"
                    )));
                }
            }
            if let Wall::Coulomb { friction, slip_reg } = w {
                if !(friction.is_finite() && friction >= 0.0) {
                    return Err(Error::Boundary(format!(
                        "{side:?}: friction must be a finite number >= 0"
                    )));
                }
                if slip_reg.is_some_and(|r| !(r.is_finite() && r > 0.0)) {
                    return Err(Error::Boundary(format!(
                        "{side:?}: slip_reg must be a finite number > 0 (m/s)"
                    )));
                }
            }
            if let Wall::Outlet { pressure, load } = w {
                if !pressure.is_finite() {
                    return Err(Error::Boundary(format!(
                        "{side:?}: outlet pressure must be finite"
                    )));
                }
                if load.is_some_and(|q| !(q.is_finite() && q >= 0.0)) {
                    return Err(Error::Boundary(format!(
                        "{side:?}: outlet load must be a finite number >= 0 (Pa)"
                    )));
                }
            }
        }
        Ok(())
    }
    pub fn periodic_x(&self) -> bool {
        self.left == Wall::Periodic
    }
    pub fn get(&self, side: Side) -> Wall {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
            Side::Bottom => self.bottom,
            Side::Top => self.top,
        }
    }
    pub fn iter(&self) -> impl Iterator<Item = (Side, Wall)> {
        [
            (Side::Left, self.left),
            (Side::Right, self.right),
            (Side::Bottom, self.bottom),
            (Side::Top, self.top),
        ]
        .into_iter()
    }
    /// True when some side is an outlet (the pressure level is then fixed by it).
    pub fn has_outlet(&self) -> bool {
        self.iter().any(|(_, w)| w.is_outlet())
    }
    /// True when some side is a friction wall (Navier or Coulomb).
    pub fn has_friction(&self) -> bool {
        self.iter().any(|(_, w)| w.is_friction())
    }
    /// The lid-driven cavity and closed tanks: walls everywhere.
    pub fn closed_box() -> Self {
        let w = Wall::NoSlip { velocity: 0.0 };
        Self {
            left: w,
            right: w,
            bottom: w,
            top: w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_must_pair() {
        let mut b = Boundaries::closed_box();
        b.left = Wall::Periodic;
        assert!(b.validate().is_err());
        b.right = Wall::Periodic;
        assert!(b.validate().is_ok());
        b.top = Wall::Periodic;
        assert!(b.validate().is_err());
    }
}
