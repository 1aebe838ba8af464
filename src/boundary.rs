//! Boundary conditions: one [`Wall`] per side of the box.
//!
//! | wall | normal velocity | tangential velocity | pressure |
//! |---|---|---|---|
//! | `NoSlip { velocity }` | 0 | = `velocity` (a moving lid or belt) | zero normal gradient |
//! | `FreeSlip` | 0 | zero shear stress | zero normal gradient |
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

use crate::error::{Error, Result};

/// The condition on one side of the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wall {
    /// Impermeable wall with the tangential velocity prescribed (0 for a fixed wall).
    NoSlip { velocity: f64 },
    /// Impermeable wall without shear stress (symmetry plane).
    FreeSlip,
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
    /// True for an impermeable wall (no-slip or free-slip).
    #[inline]
    pub fn is_wall(&self) -> bool {
        matches!(self, Wall::NoSlip { .. } | Wall::FreeSlip)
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
