//! Constitutive closures of the two-phase (Jackson) model: drag, fluid stress, granular rheology
//! in a number X in {I, J, K}, dilatancy, the out-of-equilibrium law of 003, the critical-state
//! pressure and its continuation past jamming. Pure functions on scalars (per cell or per face),
//! SI units; every configuration type deserialises from a TOML table
//! (`{ law = "richardson_zaki", xi = 1.0 }`). MODEL.md sections 2-4 is the specification.
//!
//! # Drag ([`DragLaw`])
//!
//! The force per volume on the solid is `beta (u - v)` (on the fluid `-beta (u - v)`), with
//! `slip = |u - v|`:
//!
//! ```text
//!   Richardson-Zaki (003 eq. 2.6):  beta = 18 eta_f / d^2 phi (1 - phi)^(-xi) (1 + Re_p / 60),
//!                                   Re_p = rho_f d slip / eta_f,   xi in [1, 3]
//!   Kozeny-Carman:                  beta = C eta_f phi^2 / ((1 - phi) d^2),   C = 180
//!   Ergun (Gidaspow form):          beta = 150 eta_f phi^2 / ((1 - phi) d^2) + 1.75 rho_f phi slip / d
//! ```
//!
//! `1 - phi` is clamped at `>= 1e-6` so that `beta` stays finite. The steady settling speed of a
//! uniform suspension in a closed box (zero mixture flux, `u - v = -v / (1 - phi)`) solves
//! `|v| beta(phi, |v| / (1 - phi)) = phi (1 - phi)^2 (rho_s - rho_f) g`
//! ([`DragLaw::hindered_settling_velocity`]); with Richardson-Zaki and `Re_p -> 0` it is
//! `v_St (1 - phi)^(2 + xi)`, `v_St = (rho_s - rho_f) g d^2 / (18 eta_f)`.
//!
//! # Fluid stress ([`FluidStress`])
//!
//! ```text
//!   Jackson:  tau_f = eta_f (1 - phi) (grad u + grad u^T - 2/3 div u I)      (on the fluid velocity)
//!   Mixture:  tau = eta_eff(phi) (grad w + grad w^T),  w = phi v + (1 - phi) u,
//!             eta_eff / eta_f = 1 + 5/2 phi + 7.6 phi^2 + zeta phi^3                 (003 eq. 2.8)
//! ```
//!
//! # Granular rheology ([`GranularRheology`])
//!
//! Written in one number X ([`Number`]; 003 eq. 4.2, Trulsson et al. 2012):
//!
//! ```text
//!   I = gammadot d / sqrt(p_s / rho_s),   J = eta_f gammadot / p_s,   K = J + alpha I^2
//! ```
//!
//! infinite where `p_s <= 0` (no enduring contacts). Friction ([`FrictionCurve`]) and equilibrium
//! volume fraction ([`PackingCurve`]):
//!
//! ```text
//!   Jop:    mu_eq(X) = mu_1 + (mu_2 - mu_1) / (1 + X_0 / X)                (Jop et al. 2006; 001)
//!   Sqrt:   mu_eq(X) = mu_c + Delta_mu / (sqrt(X_0 / X) + 1)                     (003 eq. 4.3)
//!   Boyer:  mu_eq(X) = mu_1 + (mu_2 - mu_1) / (1 + J_0 / X) + X + 5/2 phi_m sqrt(X)
//!                                                               (Boyer et al. 2011; 002)
//!   Linear: phi_eq(X) = max(phi_c - a sqrt(X), 0)                               (003 eq. 4.3)
//!   Boyer:  phi_eq(X) = phi_m / (1 + sqrt(X))                        (Boyer et al. 2011; 002)
//! ```
//!
//! Dilatancy (Roux & Radjai 1998; Pailha & Pouliquen 2009; 003 eq. 4.5), [`Dilatancy`]:
//!
//! ```text
//!   tan psi = K_dil (phi - phi_eq(X))   (optionally clipped to +-tan_psi_max),
//!   mu = max(0, mu_eq(X) + tan psi)
//! ```
//!
//! The clamp of `mu` at 0 is ours: with a large `K_dil` and no clip (003's `b = 5.5`) a very loose
//! packing would otherwise get a negative friction, i.e. a negative viscosity.
//!
//! Out-of-equilibrium law (003 eq. 4.7), [`OutOfEquilibrium`], in the rheology's number X:
//!
//! ```text
//!   phi_oeq = phi_eq + (phi_ref - phi_c) J_1 / (X + J_1),
//!   mu_oeq  = mu_eq  + b (phi_ref - phi_c) J_1 / (X + J_1),
//! ```
//!
//! `phi_ref` is the `{phi_i; phi_c}` of the paper (`phi_i` in the initiation stage, `phi_c` in
//! the resting stage, where the law reduces to equilibrium), `b` the dilatancy constant. 003
//! writes it in J, at St = 6e-3, where its number K = J + alpha I^2 is J; in the rheology's own
//! number the preparation is forgotten as a flow speeds up at any St, where in J it would be
//! remembered by every flow of a light fluid (J -> 0). Measured on the 003 dense column at St = 6
//! (96 x 26): r = 0.898 with the equilibrium law, 0.807 with the law in X, 0.651 in J, where the
//! shift never relaxes (validation/collapse003/README.md, "The out-of-equilibrium law").
//!
//! The law replaces the equilibrium curve wherever the model uses it: in the friction and the
//! dilatancy of [`GranularRheology::local`], and in the closures, which invert it
//! ([`GranularRheology::equilibrium_fraction`], [`GranularRheology::critical_pressure_and_slope`]).
//! The curve is a function of the number alone,
//!
//! ```text
//!   G(X) = phi_eq(X) + Delta J_1 / (X + J_1),   Delta = phi_ref - phi_c,
//! ```
//!
//! and the critical pressure is `p_c = c / X_c^n` at its root `G(X_c) = phi` (`(c, n)` the
//! number's pressure scale, as in the closed form below). For `Delta >= 0` both terms fall with
//! X, from `phi_ref` at X = 0 to `G(X_CAP)`: the root is unique for `G(X_CAP) < phi < phi_ref`
//! (below it the number is capped, as in the closed form: an all but empty cell gets `c /
//! X_CAP^n`), the packing jams at `phi_ref` instead of `phi_c` ([`GranularRheology::phi_limit`]),
//! and the root is found by a safeguarded Newton iteration in `ln X` inside the bracket
//! `[X_eq(phi), min(X_eq(phi - Delta), X_CAP)]` (for `phi < phi_c`, the second end only where
//! `phi - Delta > 0`; above phi_c below the X where the shift alone reaches `phi - phi_c`), with
//! `dp_c / dphi = (dp/dX) / G'(X_c)`. For `Delta < 0` the two terms oppose and G is not monotone
//! (003's constants: a maximum of 0.577 near X = 2.5 J_1 for phi_ref = 0.57), so the
//! closures could not invert it: `phi_ref < phi_c` is rejected (003 applies the law to the dense
//! column; its loose one follows the equilibrium curve, section 4.2).
//!
//! # Critical-state pressure
//!
//! `p_c(phi, gammadot)` is the pressure at which `phi` is the equilibrium fraction at the present
//! shear rate: `X(gammadot, p_c) = X_eq(phi)`, with `X_eq` the inverse of `phi_eq`
//! ([`critical_pressure`]). In closed form
//!
//! ```text
//!   X = J:  p_c = eta_f gammadot / X_eq
//!   X = I:  p_c = rho_s (gammadot d / X_eq)^2
//!   X = K:  p_c = (eta_f gammadot + alpha rho_s d^2 gammadot^2) / X_eq
//! ```
//!
//! With the linear packing curve `X_eq = ((phi_c - phi) / a)^2`, so the K law gives MODEL.md's
//! `p_c = (eta_f gammadot + alpha rho_s d^2 gammadot^2) a^2 / (phi_c - phi)^2`. NOTE: MODEL.md
//! section 3 says the I-only law "follows by dropping a term"; that holds for `X = alpha I^2`
//! (the K law without its J term, i.e. `eta_f = 0`), whereas `X = I` with `phi_eq = phi_c - a sqrt(I)`
//! gives `p_c = rho_s d^2 gammadot^2 a^4 / (phi_c - phi)^4`. Both are implemented and tested.
//!
//! At and above the jamming fraction `phi_j` (`phi_c` or `phi_m`) the inversion has no solution;
//! [`critical_pressure_total`] continues the rate-dependent part by its tangent line in phi at
//! `phi_j - margin` (C1, finite, increasing) and adds a rate-independent contact part
//! `p_contact (phi - phi_j) / max(phi_max - phi, 1e-6)` for `phi > phi_j` ([`Jamming`]).

use crate::physics::dimensionless::{inertial_number, k_number, viscous_number};

/// Lower bound of the fluid fraction `1 - phi` inside the drag laws (keeps `beta` finite).
pub const MIN_FLUID_FRACTION: f64 = 1e-6;

/// Cap of the number X: the Boyer friction curve grows without bound (`mu ~ X`) and the Boyer
/// packing curve needs `X -> inf` at `phi -> 0`; both are evaluated at `min(X, X_CAP)`.
pub const X_CAP: f64 = 1e6;

/// Lower bound of `phi_max - phi` in the contact pressure of [`Jamming`].
pub const MIN_CONTACT_GAP: f64 = 1e-6;

// ---------------------------------------------------------------------------------------------
// validation helpers: messages name the key and the allowed range

fn check_nonneg(key: &str, v: f64) -> Result<(), String> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} = {v}: must be finite and >= 0"))
    }
}

fn check_pos(key: &str, v: f64) -> Result<(), String> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} = {v}: must be finite and > 0"))
    }
}

fn check_unit_open(key: &str, v: f64) -> Result<(), String> {
    if v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err(format!("{key} = {v}: must be in (0, 1)"))
    }
}

fn check_ordered(key_hi: &str, hi: f64, key_lo: &str, lo: f64) -> Result<(), String> {
    if hi >= lo && hi.is_finite() {
        Ok(())
    } else {
        Err(format!(
            "{key_hi} = {hi}: must be finite and >= {key_lo} = {lo}"
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// drag

fn default_xi() -> f64 {
    1.0
}

fn default_kc_constant() -> f64 {
    180.0
}

/// Interphase drag coefficient `beta` (kg m^-3 s^-1): the force per volume on the solid is
/// `beta (u - v)`. A scene names its law: `{ law = "richardson_zaki", xi = 1.0 }`,
/// `{ law = "kozeny_carman", constant = 180.0 }` or `{ law = "ergun" }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum DragLaw {
    /// 003 eq. 2.6 (Richardson & Zaki 1954; Maurin et al. 2015):
    /// `beta = 18 eta_f / d^2 phi (1 - phi)^(-xi) (1 + Re_p / 60)`, `Re_p = rho_f d slip / eta_f`.
    RichardsonZaki {
        /// hindrance exponent xi (-), in [1, 3]; 003 runs with 1 (default), SedFoam's Rondon
        /// calibration with 2.65
        #[serde(default = "default_xi")]
        xi: f64,
    },
    /// Kozeny-Carman permeability of a packed bed, `beta = C eta_f phi^2 / ((1 - phi) d^2)`.
    ///
    /// A dense-bed law: it underestimates the Stokes drag of dilute suspensions. It equals the
    /// Stokes-type drag `18 eta_f phi / ((1 - phi) d^2)` (Richardson-Zaki with xi = 1, Re_p = 0)
    /// at `phi = 18 / C` (0.1 for C = 180) and falls below it, down to zero, for smaller phi (so a
    /// grain alone settles infinitely fast). Kept as published; not patched.
    KozenyCarman {
        /// Kozeny-Carman constant C (-), default 180
        #[serde(default = "default_kc_constant")]
        constant: f64,
    },
    /// Ergun (1952) in the form of Gidaspow (1994):
    /// `beta = 150 eta_f phi^2 / ((1 - phi) d^2) + 1.75 rho_f phi slip / d`.
    Ergun,
}

impl Default for DragLaw {
    fn default() -> Self {
        DragLaw::RichardsonZaki { xi: 1.0 }
    }
}

impl DragLaw {
    /// Name of the law as written in scene files and outputs.
    pub fn name(&self) -> &'static str {
        match self {
            DragLaw::RichardsonZaki { .. } => "richardson_zaki",
            DragLaw::KozenyCarman { .. } => "kozeny_carman",
            DragLaw::Ergun => "ergun",
        }
    }

    /// `beta / phi` (kg m^-3 s^-1), finite at `phi = 0` (the drag per grain volume); phi is
    /// taken in [0, 1] and `1 - phi` clamped at [`MIN_FLUID_FRACTION`].
    #[inline]
    fn beta_per_phi(&self, phi: f64, slip: f64, eta_f: f64, rho_f: f64, d: f64) -> f64 {
        let phi = phi.max(0.0);
        let eps = (1.0 - phi).max(MIN_FLUID_FRACTION);
        match *self {
            DragLaw::RichardsonZaki { xi } => {
                let re_p = rho_f * d * slip.abs() / eta_f;
                18.0 * eta_f / (d * d) * eps.powf(-xi) * (1.0 + re_p / 60.0)
            }
            DragLaw::KozenyCarman { constant } => constant * eta_f * phi / (eps * d * d),
            DragLaw::Ergun => 150.0 * eta_f * phi / (eps * d * d) + 1.75 * rho_f * slip.abs() / d,
        }
    }

    /// `d (beta / phi) / d slip` (kg m^-3 s^-1 per m/s), for `slip >= 0`.
    #[inline]
    fn dbeta_per_phi_dslip(&self, phi: f64, eta_f: f64, rho_f: f64, d: f64) -> f64 {
        let phi = phi.max(0.0);
        let eps = (1.0 - phi).max(MIN_FLUID_FRACTION);
        match *self {
            DragLaw::RichardsonZaki { xi } => {
                18.0 * eta_f / (d * d) * eps.powf(-xi) * rho_f * d / (60.0 * eta_f)
            }
            DragLaw::KozenyCarman { .. } => 0.0,
            DragLaw::Ergun => 1.75 * rho_f / d,
        }
    }

    /// Drag coefficient `beta` (kg m^-3 s^-1) at solid fraction `phi` (-), slip speed
    /// `slip = |u - v|` (m/s), fluid viscosity `eta_f` (Pa s), fluid density `rho_f` (kg/m^3)
    /// and grain diameter `d` (m). `1 - phi` is clamped at `>= 1e-6`; `phi < 0` counts as 0.
    #[inline]
    pub fn beta(&self, phi: f64, slip: f64, eta_f: f64, rho_f: f64, d: f64) -> f64 {
        phi.max(0.0) * self.beta_per_phi(phi, slip, eta_f, rho_f, d)
    }

    /// `d beta / d slip` (kg m^-3 s^-1 per m/s) at fixed phi, for `slip >= 0` (zero for
    /// Kozeny-Carman). Every law here is affine in the slip, so this does not depend on it.
    #[inline]
    pub fn dbeta_dslip(&self, phi: f64, eta_f: f64, rho_f: f64, d: f64) -> f64 {
        phi.max(0.0) * self.dbeta_per_phi_dslip(phi, eta_f, rho_f, d)
    }

    /// Magnitude (m/s) of the steady settling speed `|v|` of a uniform suspension at `phi` in a
    /// closed box (zero mixture flux `phi v + (1 - phi) u = 0`, so `u - v = -v / (1 - phi)`), at
    /// grain and fluid densities `rho_s`, `rho_f` (kg/m^3), viscosity `eta_f` (Pa s), diameter
    /// `d` (m) and gravity `g` (m/s^2). The momentum balances give
    /// `beta(phi, |u - v|) (u - v) = phi (1 - phi) (rho_s - rho_f) g`, i.e.
    /// `|v| beta(phi, |v| / (1 - phi)) = phi (1 - phi)^2 |rho_s - rho_f| g`, solved by a
    /// safeguarded Newton iteration (bracketed, bisection fallback) to 1e-14 relative.
    ///
    /// The factor phi is divided out, so `phi = 0` gives the single-grain limit (Stokes with the
    /// Re_p correction for Richardson-Zaki, Newton drag for Ergun, `+inf` for Kozeny-Carman,
    /// which has no drag on a lone grain). Returns 0 for `phi >= 1` or `rho_s = rho_f`; a buoyant
    /// grain (`rho_s < rho_f`) rises at the returned speed.
    pub fn hindered_settling_velocity(
        &self,
        phi: f64,
        rho_s: f64,
        rho_f: f64,
        eta_f: f64,
        d: f64,
        g: f64,
    ) -> f64 {
        let phi = phi.max(0.0);
        if phi >= 1.0 {
            return 0.0;
        }
        let eps = (1.0 - phi).max(MIN_FLUID_FRACTION);
        let rhs = eps * eps * (rho_s - rho_f).abs() * g.abs();
        if rhs.is_nan() || rhs <= 0.0 {
            return 0.0;
        }
        // h(w) = w B(w / eps) - rhs with B = beta / phi, nondecreasing in the slip: h(0) < 0 and h
        // increasing; convex for the affine laws here, so Newton from the right is monotone.
        let h = |w: f64| w * self.beta_per_phi(phi, w / eps, eta_f, rho_f, d) - rhs;
        let dh = |w: f64| {
            self.beta_per_phi(phi, w / eps, eta_f, rho_f, d)
                + w * self.dbeta_per_phi_dslip(phi, eta_f, rho_f, d) / eps
        };
        let b0 = self.beta_per_phi(phi, 0.0, eta_f, rho_f, d);
        // an upper bound: B(w) >= B(0) so w = rhs / B(0) has h >= 0; else grow until h >= 0
        let mut hi = if b0 > 0.0 { rhs / b0 } else { 1.0 };
        while h(hi) < 0.0 {
            hi *= 2.0;
            if !hi.is_finite() || hi > 1e300 {
                return f64::INFINITY;
            }
        }
        let mut lo = 0.0;
        let mut w = hi;
        for _ in 0..200 {
            let hw = h(w);
            if hw == 0.0 {
                return w;
            }
            if hw > 0.0 {
                hi = w;
            } else {
                lo = w;
            }
            let slope = dh(w);
            let mut next = if slope > 0.0 {
                w - hw / slope
            } else {
                f64::NAN
            };
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            let done = (next - w).abs() <= 1e-14 * next.abs() || hi - lo <= 1e-15 * hi;
            w = next;
            if done {
                break;
            }
        }
        w
    }

    /// Check: `xi` in [1, 3] (003 eq. 2.6), Kozeny-Carman `constant > 0`.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            DragLaw::RichardsonZaki { xi } => {
                if (1.0..=3.0).contains(&xi) {
                    Ok(())
                } else {
                    Err(format!("xi = {xi}: must be in [1, 3] (003 eq. 2.6)"))
                }
            }
            DragLaw::KozenyCarman { constant } => check_pos("constant", constant),
            DragLaw::Ergun => Ok(()),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// fluid stress

/// Viscous stress of the fluid phase: `{ law = "jackson" }` or `{ law = "mixture", zeta = 16.0 }`.
/// The output records which one ran ([`FluidStress::name`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum FluidStress {
    /// Jackson's stress on the fluid velocity,
    /// `tau_f = eta_f (1 - phi) (grad u + grad u^T - 2/3 div u I)`: it keeps the coupled momentum
    /// operator symmetric. Its viscosity ratio ([`FluidStress::eta_eff_ratio`]) is 1: the
    /// `(1 - phi)` factor is part of the stress, applied by the momentum operator.
    #[default]
    Jackson,
    /// 003 eq. 2.5-2.8: `tau = eta_eff(phi) (grad w + grad w^T)` on the mixture velocity
    /// `w = phi v + (1 - phi) u`, shared between the phases in proportion phi and `1 - phi`, with
    /// `eta_eff / eta_f = 1 + 5/2 phi + 7.6 phi^2 + zeta phi^3`. **Not implemented**: parsed, and
    /// refused by [`FluidStress::validate`] (a stress on `w` couples each fluid unknown to the
    /// grains' beyond the drag of its face, which the momentum's elimination of the fluid,
    /// [`crate::linsolve::Elimination`], relies on; before 2026-12-25 the law ran as its
    /// viscosity ratio on Jackson's stress of `u`, under this name: not 003's law).
    Mixture {
        /// third-order coefficient zeta (-), >= 0; default 0, about 16 in 003's resolved runs
        #[serde(default)]
        zeta: f64,
    },
}

impl FluidStress {
    /// Name of the law as written in scene files and outputs.
    pub fn name(&self) -> &'static str {
        match self {
            FluidStress::Jackson => "jackson",
            FluidStress::Mixture { .. } => "mixture",
        }
    }

    /// `eta_eff / eta_f` (-) at solid fraction phi: `1 + 5/2 phi + 7.6 phi^2 + zeta phi^3` for
    /// [`FluidStress::Mixture`] (Einstein, Batchelor, and 003's third-order term); 1.0 for
    /// [`FluidStress::Jackson`], whose stress is `eta_f (1 - phi)(grad u + grad u^T - 2/3 div u I)`
    /// on the fluid velocity.
    #[inline]
    pub fn eta_eff_ratio(&self, phi: f64) -> f64 {
        match *self {
            FluidStress::Jackson => 1.0,
            FluidStress::Mixture { zeta } => 1.0 + phi * (2.5 + phi * (7.6 + phi * zeta)),
        }
    }

    /// Check: the law is implemented (`jackson`).
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            FluidStress::Jackson => Ok(()),
            FluidStress::Mixture { .. } => Err(
                "law = \"mixture\": the 003 stress on the mixture velocity w = phi v + (1 - phi) u \
                 is not implemented; allowed: \"jackson\" (Jackson's stress on the fluid velocity)"
                    .into(),
            ),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// the number X

/// The dimensionless number X the rheology is written in: `{ law = "i" }`, `{ law = "j" }` or
/// `{ law = "k", alpha = 0.65 }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum Number {
    /// inertial number `I = gammadot d / sqrt(p_s / rho_s)` (dry / free fall)
    I,
    /// viscous number `J = eta_f gammadot / p_s`
    J,
    /// `K = J + alpha I^2` (003 eq. 4.2; Trulsson et al. 2012)
    K {
        /// weight alpha (-) of the inertial part, >= 0; 0.65 in Trulsson et al. (2012) and 003
        /// (their beta)
        alpha: f64,
    },
}

impl Number {
    /// The number X (-) at shear rate `gammadot` (1/s), solid pressure `p_s` (Pa), grain
    /// diameter `d` (m), grain density `rho_s` (kg/m^3) and fluid viscosity `eta_f` (Pa s);
    /// `+inf` when `p_s <= 0` (no enduring contacts).
    #[inline]
    pub fn number(&self, gammadot: f64, p_s: f64, d: f64, rho_s: f64, eta_f: f64) -> f64 {
        if p_s.is_nan() || p_s <= 0.0 {
            return f64::INFINITY;
        }
        match *self {
            Number::I => inertial_number(gammadot, d, p_s, rho_s),
            Number::J => viscous_number(gammadot, eta_f, p_s),
            Number::K { alpha } => k_number(
                viscous_number(gammadot, eta_f, p_s),
                inertial_number(gammadot, d, p_s, rho_s),
                alpha,
            ),
        }
    }

    /// `(C, n)` such that `X = (C / p)^(1/n)`, i.e. the pressure at which the number is X is
    /// `p = C / X^n` (C in Pa): J: `(eta_f gammadot, 1)`, I: `(rho_s (gammadot d)^2, 2)`,
    /// K: `(eta_f gammadot + alpha rho_s d^2 gammadot^2, 1)`.
    #[inline]
    pub fn pressure_scale(&self, gammadot: f64, d: f64, rho_s: f64, eta_f: f64) -> (f64, i32) {
        let gd = gammadot * d;
        match *self {
            Number::I => (rho_s * gd * gd, 2),
            Number::J => (eta_f * gammadot, 1),
            Number::K { alpha } => (eta_f * gammadot + alpha * rho_s * gd * gd, 1),
        }
    }

    /// Check: `alpha >= 0`.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Number::K { alpha } => check_nonneg("alpha", alpha),
            _ => Ok(()),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// friction

/// Equilibrium friction coefficient `mu_eq(X)` (-): `{ law = "jop", ... }`, `{ law = "sqrt", ... }`
/// or `{ law = "boyer", ... }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum FrictionCurve {
    /// Jop, Forterre & Pouliquen (2006): `mu_1 + (mu_2 - mu_1) / (1 + x_0 / X)`.
    Jop {
        /// friction at X -> 0 (-)
        mu_1: f64,
        /// friction at X -> inf (-), >= mu_1
        mu_2: f64,
        /// X_0 (-) (I_0 or J_0), > 0
        x_0: f64,
    },
    /// 003 eq. 4.3: `mu_c + delta_mu / (sqrt_x0 / sqrt(X) + 1)`.
    Sqrt {
        /// friction at X -> 0 (-)
        mu_c: f64,
        /// rise of friction from X = 0 to X = inf (-)
        delta_mu: f64,
        /// sqrt(X_0) (-), > 0
        sqrt_x0: f64,
    },
    /// Boyer, Guazzelli & Pouliquen (2011; 002): contact plus hydrodynamic friction,
    /// `mu_1 + (mu_2 - mu_1) / (1 + j_0 / X) + X + 5/2 phi_m sqrt(X)`. It grows without bound, so
    /// it is evaluated at `min(X, X_CAP)`, X_CAP = 1e6 (its X -> inf "limit" is the value there).
    ///
    /// The term `X` is, for X = J, the stress `eta_f gammadot` of the suspending fluid itself
    /// (Boyer et al. fitted the suspension's whole stress). A two-phase model that also gives the
    /// fluid phase its own viscous stress (Jackson's `eta_f (1 - phi) 2 D'(u)`, the default
    /// `fluid_stress`) counts that stress about twice: 1.4 % of mu at J = 0.01 with the Pailha
    /// constants (validation/twophase/README.md finding 19). `viscous_term = false` drops it
    /// (the `5/2 phi_m sqrt(X)` enhancement by the grains stays); the default keeps the published
    /// form, as the calibrations that use it (the Rondon two-fluid set) were fitted with it.
    Boyer {
        /// contact friction at X -> 0 (-)
        mu_1: f64,
        /// contact friction at X -> inf (-), >= mu_1
        mu_2: f64,
        /// J_0 (-), > 0
        j_0: f64,
        /// maximum packing phi_m (-) of the hydrodynamic term, in (0, 1)
        phi_m: f64,
        /// keep the term `X` (the fluid's own viscous stress over p_s); default true
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        viscous_term: bool,
    },
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

impl FrictionCurve {
    /// `mu_eq(X)` (-), finite for every `X` in [0, +inf]: `X <= 0` gives the X -> 0 limit
    /// (`mu_1`, `mu_c`), `X = +inf` the X -> inf limit (`mu_2`, `mu_c + delta_mu`, the Boyer value
    /// at X_CAP).
    #[inline]
    pub fn mu_eq(&self, x: f64) -> f64 {
        let x = if x > 0.0 { x } else { 0.0 };
        match *self {
            FrictionCurve::Jop { mu_1, mu_2, x_0 } => {
                if x.is_infinite() {
                    mu_2
                } else {
                    mu_1 + (mu_2 - mu_1) * x / (x + x_0)
                }
            }
            FrictionCurve::Sqrt {
                mu_c,
                delta_mu,
                sqrt_x0,
            } => {
                if x.is_infinite() {
                    mu_c + delta_mu
                } else {
                    let s = x.sqrt();
                    mu_c + delta_mu * s / (sqrt_x0 + s)
                }
            }
            FrictionCurve::Boyer {
                mu_1,
                mu_2,
                j_0,
                phi_m,
                viscous_term,
            } => {
                let x = x.min(X_CAP);
                let viscous = if viscous_term { x } else { 0.0 };
                mu_1 + (mu_2 - mu_1) * x / (x + j_0) + viscous + 2.5 * phi_m * x.sqrt()
            }
        }
    }

    /// Check: coefficients >= 0, `mu_2 >= mu_1`, `x_0`, `sqrt_x0`, `j_0` > 0, `phi_m` in (0, 1).
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            FrictionCurve::Jop { mu_1, mu_2, x_0 } => {
                check_nonneg("mu_1", mu_1)?;
                check_ordered("mu_2", mu_2, "mu_1", mu_1)?;
                check_pos("x_0", x_0)
            }
            FrictionCurve::Sqrt {
                mu_c,
                delta_mu,
                sqrt_x0,
            } => {
                check_nonneg("mu_c", mu_c)?;
                check_nonneg("delta_mu", delta_mu)?;
                check_pos("sqrt_x0", sqrt_x0)
            }
            FrictionCurve::Boyer {
                mu_1,
                mu_2,
                j_0,
                phi_m,
                ..
            } => {
                check_nonneg("mu_1", mu_1)?;
                check_ordered("mu_2", mu_2, "mu_1", mu_1)?;
                check_pos("j_0", j_0)?;
                check_unit_open("phi_m", phi_m)
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// packing

/// Equilibrium (critical-state) volume fraction `phi_eq(X)` (-): `{ law = "linear", phi_c, a }`
/// or `{ law = "boyer", phi_m }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum PackingCurve {
    /// 003 eq. 4.3: `phi_eq = max(phi_c - a sqrt(X), 0)`.
    Linear {
        /// jamming (critical) fraction phi_c (-), in (0, 1)
        phi_c: f64,
        /// slope a (-), > 0
        a: f64,
    },
    /// Boyer et al. (2011; 002): `phi_eq = phi_m / (1 + sqrt(X))`.
    Boyer {
        /// jamming fraction phi_m (-), in (0, 1)
        phi_m: f64,
    },
}

impl PackingCurve {
    /// The jamming fraction phi_j (-): `phi_eq(0)`, i.e. `phi_c` or `phi_m`.
    #[inline]
    pub fn phi_jam(&self) -> f64 {
        match *self {
            PackingCurve::Linear { phi_c, .. } => phi_c,
            PackingCurve::Boyer { phi_m } => phi_m,
        }
    }

    /// `phi_eq(X)` (-) for X in [0, +inf]: phi_j at `X <= 0`, 0 at `X = +inf` (the linear curve
    /// reaches 0 already at `X = (phi_c / a)^2` and is clamped there).
    #[inline]
    pub fn phi_eq(&self, x: f64) -> f64 {
        let s = if x > 0.0 { x.sqrt() } else { 0.0 };
        match *self {
            PackingCurve::Linear { phi_c, a } => (phi_c - a * s).max(0.0),
            PackingCurve::Boyer { phi_m } => {
                if s.is_infinite() {
                    0.0
                } else {
                    phi_m / (1.0 + s)
                }
            }
        }
    }

    /// `(phi_eq(X), X d phi_eq / dX)` (-): the curve and its slope in `ln X`, finite at `X = 0`
    /// (where `d phi_eq / dX` itself is not); zero slope where the curve is clamped at 0.
    #[inline]
    pub fn phi_eq_and_log_slope(&self, x: f64) -> (f64, f64) {
        let s = if x > 0.0 { x.sqrt() } else { 0.0 };
        match *self {
            PackingCurve::Linear { phi_c, a } => {
                let phi = phi_c - a * s;
                if phi > 0.0 {
                    (phi, -0.5 * a * s)
                } else {
                    (0.0, 0.0)
                }
            }
            PackingCurve::Boyer { phi_m } => {
                if s.is_infinite() {
                    (0.0, 0.0)
                } else {
                    (
                        phi_m / (1.0 + s),
                        -0.5 * phi_m * s / ((1.0 + s) * (1.0 + s)),
                    )
                }
            }
        }
    }

    /// `(X_eq, d X_eq / d phi)`; None for `phi >= phi_j`.
    #[inline]
    fn x_eq_and_slope(&self, phi: f64) -> Option<(f64, f64)> {
        match *self {
            PackingCurve::Linear { phi_c, a } => {
                if phi.is_nan() || phi >= phi_c {
                    return None;
                }
                let gap = phi_c - phi.max(0.0);
                let x = (gap / a).powi(2);
                if x >= X_CAP {
                    Some((X_CAP, 0.0))
                } else if phi < 0.0 {
                    Some((x, 0.0))
                } else {
                    Some((x, -2.0 * gap / (a * a)))
                }
            }
            PackingCurve::Boyer { phi_m } => {
                if phi.is_nan() || phi >= phi_m {
                    return None;
                }
                if phi <= 0.0 {
                    return Some((X_CAP, 0.0));
                }
                let s = phi_m / phi - 1.0;
                let x = s * s;
                if x.is_nan() || x >= X_CAP {
                    Some((X_CAP, 0.0))
                } else {
                    Some((x, -2.0 * s * phi_m / (phi * phi)))
                }
            }
        }
    }

    /// The X (-) at which `phi` is the equilibrium fraction, the inverse of [`Self::phi_eq`]:
    /// `((phi_c - phi) / a)^2` (Linear), `(phi_m / phi - 1)^2` (Boyer); None for `phi >= phi_j`
    /// (jammed: no shear rate makes it an equilibrium). Large X is capped at [`X_CAP`] = 1e6, and
    /// `phi <= 0` gives the value at `phi = 0`: `(phi_c / a)^2` for the linear curve (where its
    /// clamp starts), `X_CAP` for the Boyer curve (`X -> inf` there; the cap is reached at
    /// `phi = phi_m / 1001`). So an (almost) empty cell has a small, finite critical pressure.
    #[inline]
    pub fn x_eq(&self, phi: f64) -> Option<f64> {
        self.x_eq_and_slope(phi).map(|(x, _)| x)
    }

    /// `d X_eq / d phi` (-) for `phi < phi_j` (<= 0; zero where X_eq is capped or phi < 0).
    #[inline]
    pub fn dx_eq_dphi(&self, phi: f64) -> Option<f64> {
        self.x_eq_and_slope(phi).map(|(_, s)| s)
    }

    /// Check: `phi_c`, `phi_m` in (0, 1), `a > 0`.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            PackingCurve::Linear { phi_c, a } => {
                check_unit_open("phi_c", phi_c)?;
                check_pos("a", a)
            }
            PackingCurve::Boyer { phi_m } => check_unit_open("phi_m", phi_m),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// critical-state pressure

/// The critical-state pressure `p_c` (Pa) of a packing at `phi` (-) sheared at `gammadot` (1/s):
/// the p such that `number.number(gammadot, p) = packing.x_eq(phi)`, for grain diameter `d` (m),
/// grain density `rho_s` (kg/m^3) and fluid viscosity `eta_f` (Pa s). None at or above the
/// jamming fraction. Closed forms, with `X = x_eq(phi)`:
///
/// ```text
///   J:  p_c = eta_f gammadot / X
///   I:  p_c = rho_s (gammadot d / X)^2
///   K:  p_c = (eta_f gammadot + alpha rho_s d^2 gammadot^2) / X
/// ```
///
/// With the linear packing curve the K law is MODEL.md's
/// `(eta_f gammadot + alpha rho_s d^2 gammadot^2) a^2 / (phi_c - phi)^2`; "dropping a term" from it
/// gives the law for `X = alpha I^2` (and for `X = J`), not for `X = I`, which gives
/// `rho_s d^2 gammadot^2 a^4 / (phi_c - phi)^4`.
pub fn critical_pressure(
    number: &Number,
    packing: &PackingCurve,
    phi: f64,
    gammadot: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
) -> Option<f64> {
    let x = packing.x_eq(phi)?;
    let (c, n) = number.pressure_scale(gammadot, d, rho_s, eta_f);
    Some(c / x.powi(n))
}

/// `(p_c, d p_c / d phi)` below jamming.
fn critical_pressure_and_slope(
    number: &Number,
    packing: &PackingCurve,
    phi: f64,
    gammadot: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
) -> Option<(f64, f64)> {
    let (x, dx) = packing.x_eq_and_slope(phi)?;
    let (c, n) = number.pressure_scale(gammadot, d, rho_s, eta_f);
    let p = c / x.powi(n);
    Some((p, -(n as f64) * p / x * dx))
}

// ---------------------------------------------------------------------------------------------
// dilatancy and the out-of-equilibrium law

/// Critical-state dilatancy (Roux & Radjai 1998; Pailha & Pouliquen 2009; 003 eq. 4.5):
/// `tan psi = k_dil (phi - phi_eq)`, clipped to `+-tan_psi_max` if given.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dilatancy {
    /// K_dil (-), >= 0 (003's b = 5.5; SedFoam's Rondon calibration 40)
    pub k_dil: f64,
    /// bound of |tan psi| (-), > 0 if given (the published Rondon calibration clips at 0.4)
    #[serde(default)]
    pub tan_psi_max: Option<f64>,
}

impl Dilatancy {
    /// `tan psi` (-) of a packing at `phi` whose equilibrium fraction is `phi_eq`: positive for a
    /// dense packing (it dilates, friction rises), negative for a loose one.
    #[inline]
    pub fn tan_psi(&self, phi: f64, phi_eq: f64) -> f64 {
        let t = self.k_dil * (phi - phi_eq);
        match self.tan_psi_max {
            Some(m) => t.clamp(-m, m),
            None => t,
        }
    }

    /// Check: `k_dil >= 0`, `tan_psi_max > 0`.
    pub fn validate(&self) -> Result<(), String> {
        check_nonneg("k_dil", self.k_dil)?;
        if let Some(m) = self.tan_psi_max
            && (m.is_nan() || m <= 0.0)
        {
            return Err(format!("tan_psi_max = {m}: must be > 0"));
        }
        Ok(())
    }
}

fn default_j_1() -> f64 {
    1e-3
}

/// The out-of-equilibrium law of 003 eq. 4.7 (Bougouin, Lacaze & Bonometti 2021), in the
/// rheology's number X (003's J at its St = 6e-3; module doc):
///
/// ```text
///   phi_oeq = phi_eq + (phi_ref - phi_c) J_1 / (X + J_1),
///   mu_oeq  = mu_eq  + b (phi_ref - phi_c) J_1 / (X + J_1).
/// ```
///
/// `phi_ref` is the paper's `{phi_i; phi_c}`: the initial fraction `phi_i` in the initiation
/// stage, `phi_c` in the resting stage (where the law is the equilibrium one).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutOfEquilibrium {
    /// J_1 (-), > 0: the number below which the preparation is remembered; default 1e-3 (003)
    #[serde(default = "default_j_1")]
    pub j_1: f64,
    /// reference fraction phi_ref (-) in (0, 1): phi_i (initiation) or phi_c (resting)
    pub phi_ref: f64,
}

impl OutOfEquilibrium {
    /// The law with 003's `J_1 = 1e-3` and the given `phi_ref`.
    pub fn new(phi_ref: f64) -> Self {
        Self {
            j_1: default_j_1(),
            phi_ref,
        }
    }

    /// Weight `J_1 / (X + J_1)` (-): 1 at X = 0, 0 at X = inf.
    #[inline]
    fn weight(&self, x: f64) -> f64 {
        if x.is_infinite() {
            0.0
        } else {
            self.j_1 / (x.max(0.0) + self.j_1)
        }
    }

    /// `phi_oeq = phi_eq + (phi_ref - phi_c) J_1 / (X + J_1)` (-).
    #[inline]
    pub fn phi_oeq(&self, phi_eq: f64, phi_c: f64, x: f64) -> f64 {
        phi_eq + (self.phi_ref - phi_c) * self.weight(x)
    }

    /// `mu_oeq = mu_eq + b (phi_ref - phi_c) J_1 / (X + J_1)` (-), b the dilatancy constant.
    #[inline]
    pub fn mu_oeq(&self, mu_eq: f64, b: f64, phi_c: f64, x: f64) -> f64 {
        mu_eq + b * (self.phi_ref - phi_c) * self.weight(x)
    }

    /// Check: `j_1 > 0`, `phi_ref` in (0, 1).
    pub fn validate(&self) -> Result<(), String> {
        check_pos("j_1", self.j_1)?;
        check_unit_open("phi_ref", self.phi_ref)
    }
}

// ---------------------------------------------------------------------------------------------
// the assembled rheology

/// Local state of the rheology at one point (all dimensionless).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// the number X (+inf where `p_s <= 0`)
    pub x: f64,
    /// equilibrium friction (the out-of-equilibrium `mu_oeq` when that law is on)
    pub mu_eq: f64,
    /// equilibrium volume fraction (`phi_oeq` when the out-of-equilibrium law is on)
    pub phi_eq: f64,
    /// dilatancy `tan psi = k_dil (phi - phi_eq)` (0 without dilatancy)
    pub tan_psi: f64,
    /// effective friction `max(0, mu_eq + tan_psi)`
    pub mu: f64,
}

/// The granular rheology: number, friction and packing curves, optional dilatancy and
/// out-of-equilibrium law. A scene writes it as a TOML table:
///
/// ```toml
/// number = { law = "k", alpha = 0.65 }
/// friction = { law = "sqrt", mu_c = 0.24, delta_mu = 0.6, sqrt_x0 = 0.2 }
/// packing = { law = "linear", phi_c = 0.592, a = 0.18 }
/// dilatancy = { k_dil = 5.5 }
/// ```
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GranularRheology {
    /// the number X the laws are written in
    pub number: Number,
    /// mu_eq(X)
    pub friction: FrictionCurve,
    /// phi_eq(X)
    pub packing: PackingCurve,
    /// tan psi = K_dil (phi - phi_eq); none: tan psi = 0
    #[serde(default)]
    pub dilatancy: Option<Dilatancy>,
    /// 003 eq. 4.7; none: equilibrium rheology
    #[serde(default)]
    pub out_of_equilibrium: Option<OutOfEquilibrium>,
}

impl GranularRheology {
    /// 003 (Bougouin, Lacaze & Bonometti 2021) sections 4.1-4.2, the DEM collapse in the viscous
    /// plateau: X = K with alpha = 0.65 (Trulsson et al. 2012), `mu_eq = 0.24 + 0.6 /
    /// (0.2 / sqrt(K) + 1)`, `phi_eq = 0.592 - 0.18 sqrt(K)` (figure 7), dilatancy b = 5.5 (figure 9,
    /// unclipped), no out-of-equilibrium law (add `OutOfEquilibrium::new(phi_i)` for the
    /// initiation stage; J_1 = 1e-3). The free-fall plateau of figure 7 differs by phi_c = 0.6,
    /// mu_c = 0.29.
    pub fn bougouin_2021_viscous() -> Self {
        Self {
            number: Number::K { alpha: 0.65 },
            friction: FrictionCurve::Sqrt {
                mu_c: 0.24,
                delta_mu: 0.6,
                sqrt_x0: 0.2,
            },
            packing: PackingCurve::Linear {
                phi_c: 0.592,
                a: 0.18,
            },
            dilatancy: Some(Dilatancy {
                k_dil: 5.5,
                tan_psi_max: None,
            }),
            out_of_equilibrium: None,
        }
    }

    /// A published two-fluid calibration for the Rondon et al. (2011) beads (MODEL.md section 4,
    /// "the SedFoam collapse tutorial's parameters (Montella et al.)"): X = J,
    /// `mu_eq = 0.425 + 0.34 / (1 + 0.004 / J)`, dilatancy `K_dil = 40` clipped at `|tan psi| <= 0.4`,
    /// and `phi_eq = 0.57 / (1 + sqrt(J))` (Boyer form with phi_m = phi_c = 0.57).
    ///
    /// The packing curve is our reading: MODEL.md gives phi_c = 0.57 but no slope `a`. SedFoam's
    /// dilatancy model `MuIvdila` (`solver/granularRheologyModels/DilatancyModel/MuIvdila/`) uses
    /// `alphaEq = alpha_c / (1 + sqrt(J))` with `J = rho_f nu_f |D| / p` and `|D| = sqrt(2) |symm
    /// grad u|` (our gammadot for an isochoric flow), so the Boyer form with phi_m = 0.57 is
    /// taken. Uncertainties: (i) SedFoam's rate-dependent particle pressure (`MuIvPPressure`) uses
    /// a second curve, `(B_phi phi / (phi_max - phi))^2 eta_f gammadot`, jamming at phi_max = 0.625
    /// with a `B_phi` MODEL.md does not give; one packing curve here serves dilatancy and p_c, so
    /// p_c jams at 0.57, and a Rondon scene should put phi_max = 0.625 in its [`Jamming`] (the
    /// dense column, phi_i about 0.60, lies between the two); (ii) the SedFoam version read clips
    /// tan psi at 0.5 in code, MODEL.md says 0.4: 0.4 is used; (iii) the drag of that calibration
    /// (Richardson-Zaki, xi = 2.65) and gammadot_reg = 1e-6 1/s belong to other closures.
    pub fn rondon_two_fluid() -> Self {
        Self {
            number: Number::J,
            friction: FrictionCurve::Jop {
                mu_1: 0.425,
                mu_2: 0.765,
                x_0: 0.004,
            },
            packing: PackingCurve::Boyer { phi_m: 0.57 },
            dilatancy: Some(Dilatancy {
                k_dil: 40.0,
                tan_psi_max: Some(0.4),
            }),
            out_of_equilibrium: None,
        }
    }

    /// The jamming fraction phi_j (-) of the packing curve.
    #[inline]
    pub fn phi_jam(&self) -> f64 {
        self.packing.phi_jam()
    }

    /// The out-of-equilibrium law where it shifts the curve (`phi_ref > phi_c`; at `phi_ref =
    /// phi_c` it is the equilibrium law, evaluated in closed form). [`Self::validate`] rejects
    /// `phi_ref < phi_c`; such a law, unvalidated, would shift [`Self::local`] and
    /// [`Self::equilibrium_fraction`] but not the critical pressure, which then no longer inverts
    /// them.
    #[inline]
    fn shift(&self) -> Option<&OutOfEquilibrium> {
        self.out_of_equilibrium
            .as_ref()
            .filter(|o| o.phi_ref > self.phi_jam())
    }

    /// The fraction (-) at which the critical pressure diverges: `phi_ref` with the
    /// out-of-equilibrium law (the limit of its curve as `X -> 0`), else the jamming fraction.
    #[inline]
    pub fn phi_limit(&self) -> f64 {
        self.shift().map_or(self.phi_jam(), |o| o.phi_ref)
    }

    /// The equilibrium fraction (-) at shear rate `gammadot` (1/s) and pressure `p_s` (Pa):
    /// `phi_eq(X)`, or `phi_oeq` with the out-of-equilibrium law (the fraction of
    /// [`Self::local`], which the closures drive the packing to).
    #[inline]
    pub fn equilibrium_fraction(
        &self,
        gammadot: f64,
        p_s: f64,
        d: f64,
        rho_s: f64,
        eta_f: f64,
    ) -> f64 {
        let x = self.number.number(gammadot, p_s, d, rho_s, eta_f);
        let phi_eq = self.packing.phi_eq(x);
        match &self.out_of_equilibrium {
            Some(o) => o.phi_oeq(phi_eq, self.phi_jam(), x),
            None => phi_eq,
        }
    }

    /// `(p_c, d p_c / d phi)` of the out-of-equilibrium curve: the root of `G(X_c) = phi` in the
    /// number (module doc), by Newton's method in `ln X` kept inside a bracket, then `p_c = c /
    /// X_c^n`; None at or above `phi_ref`.
    fn shifted_critical_pressure(
        &self,
        o: &OutOfEquilibrium,
        phi: f64,
        gammadot: f64,
        d: f64,
        rho_s: f64,
        eta_f: f64,
    ) -> Option<(f64, f64)> {
        let phi_c = self.phi_jam();
        let delta = o.phi_ref - phi_c;
        if phi.is_nan() || phi >= o.phi_ref {
            return None;
        }
        let (c, n) = self.number.pressure_scale(gammadot, d, rho_s, eta_f);
        if c.is_nan() {
            // (as the closed form: a NaN rate gives a NaN pressure)
            return Some((f64::NAN, f64::NAN));
        }
        if c == 0.0 {
            // no shear: p_c = 0 below the limit, as the closed form
            return Some((0.0, 0.0));
        }
        // (G(s), dG/ds) at s = ln X
        let eval = |s: f64| {
            let x = s.exp();
            let (phi_e, log_slope) = self.packing.phi_eq_and_log_slope(x);
            let w = o.j_1 / (x + o.j_1);
            (phi_e + delta * w, log_slope - delta * w * x / (x + o.j_1))
        };
        // the bracket [lo, hi] in ln X with G(lo) >= phi >= G(hi), G falling: at the capped
        // number the closed form stops too
        let mut hi = X_CAP.ln();
        if eval(hi).0 >= phi {
            return Some((c / X_CAP.powi(n), 0.0));
        }
        let x_eq = |phi: f64| self.packing.x_eq(phi).filter(|x| *x > 0.0);
        let mut lo = match x_eq(phi) {
            // G(X_eq(phi)) >= phi (the shift is not negative)
            Some(x) if phi < phi_c => x.ln(),
            _ => {
                // past phi_c: G <= phi_c + Delta w(X), below phi beyond the X where the shift
                // alone is phi - phi_c; down by factors of 4 from there
                if phi >= phi_c {
                    hi = hi.min((o.j_1 * (delta / (phi - phi_c) - 1.0)).ln());
                }
                let mut l = hi;
                let mut k = 0;
                while eval(l).0 < phi {
                    l -= 4f64.ln();
                    k += 1;
                    if k > 2000 {
                        return None;
                    }
                }
                l
            }
        };
        // G(X_eq(phi - Delta)) <= phi (the shift is at most Delta), where phi - Delta is a
        // fraction (below 0 the packing curve's clamp would not bound the root)
        if let Some(x) = x_eq(phi - delta).filter(|_| phi - delta > 0.0) {
            hi = hi.min(x.ln());
        }
        let mut s = lo;
        for _ in 0..200 {
            let (g, d) = eval(s);
            let r = g - phi;
            if r == 0.0 {
                break;
            }
            if r > 0.0 {
                lo = s;
            } else {
                hi = s;
            }
            let newton = s - r / d;
            let next = if d < 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            let tol = 1e-15 * s.abs().max(1.0);
            let done = (next - s).abs() <= tol || hi - lo <= tol;
            s = next;
            if done {
                break;
            }
        }
        // p = c X^-n: dp/dphi = (dp/ds) / (dG/ds) = -n p / (dG/ds), at the last iterate
        let dg = eval(s).1;
        let p = c / s.exp().powi(n);
        Some((
            p,
            if dg < 0.0 {
                -(n as f64) * p / dg
            } else {
                f64::INFINITY
            },
        ))
    }

    /// The local rheology at solid fraction `phi` (-), shear rate `gammadot` (1/s), solid
    /// pressure `p_s` (Pa), grain diameter `d` (m), grain density `rho_s` (kg/m^3) and fluid
    /// viscosity `eta_f` (Pa s): `mu_eq(X)`, `phi_eq(X)`, `tan psi = k_dil (phi - phi_eq)`,
    /// `mu = max(0, mu_eq + tan psi)`.
    ///
    /// With the out-of-equilibrium law, mu_eq and phi_eq are replaced by `mu_oeq` and `phi_oeq`
    /// (003 eq. 4.7) evaluated with the number X (J in 003's viscous regime), `b` = k_dil (0
    /// without dilatancy) and `phi_c` = the jamming fraction. Note: with that `b` and no clipping,
    /// the shift cancels in mu (`mu = mu_eq(X) + k_dil (phi - phi_eq(X))` either way); the law then
    /// changes `phi_eq` and `tan psi` (the dilatancy rate), not the friction.
    ///
    /// Where `p_s <= 0`, `x = +inf` and the curves take their finite X -> inf limits (`phi_eq` = 0,
    /// the out-of-equilibrium shift vanishes).
    pub fn local(
        &self,
        phi: f64,
        gammadot: f64,
        p_s: f64,
        d: f64,
        rho_s: f64,
        eta_f: f64,
    ) -> Local {
        let x = self.number.number(gammadot, p_s, d, rho_s, eta_f);
        let mut mu_eq = self.friction.mu_eq(x);
        let mut phi_eq = self.packing.phi_eq(x);
        if let Some(oeq) = &self.out_of_equilibrium {
            let b = self.dilatancy.map_or(0.0, |dl| dl.k_dil);
            let phi_c = self.packing.phi_jam();
            phi_eq = oeq.phi_oeq(phi_eq, phi_c, x);
            mu_eq = oeq.mu_oeq(mu_eq, b, phi_c, x);
        }
        let tan_psi = self.dilatancy.map_or(0.0, |dl| dl.tan_psi(phi, phi_eq));
        Local {
            x,
            mu_eq,
            phi_eq,
            tan_psi,
            mu: (mu_eq + tan_psi).max(0.0),
        }
    }

    /// The critical-state pressure (Pa), see [`critical_pressure`]; None at or above jamming.
    pub fn critical_pressure(
        &self,
        phi: f64,
        gammadot: f64,
        d: f64,
        rho_s: f64,
        eta_f: f64,
    ) -> Option<f64> {
        match self.shift() {
            Some(o) => self
                .shifted_critical_pressure(o, phi, gammadot, d, rho_s, eta_f)
                .map(|(p, _)| p),
            None => critical_pressure(&self.number, &self.packing, phi, gammadot, d, rho_s, eta_f),
        }
    }

    /// `(p_c, d p_c / d phi)` of [`critical_pressure`] (no continuation); None at or above
    /// jamming ([`Self::phi_limit`]). With the out-of-equilibrium law, the inverse of its curve.
    pub fn critical_pressure_and_slope(
        &self,
        phi: f64,
        gammadot: f64,
        d: f64,
        rho_s: f64,
        eta_f: f64,
    ) -> Option<(f64, f64)> {
        match self.shift() {
            Some(o) => self.shifted_critical_pressure(o, phi, gammadot, d, rho_s, eta_f),
            None => critical_pressure_and_slope(
                &self.number,
                &self.packing,
                phi,
                gammadot,
                d,
                rho_s,
                eta_f,
            ),
        }
    }

    /// Check every part; the message names the part and the key, e.g.
    /// `"packing: phi_c = 1.2: must be in (0, 1)"`.
    pub fn validate(&self) -> Result<(), String> {
        self.number.validate().map_err(|e| format!("number: {e}"))?;
        self.friction
            .validate()
            .map_err(|e| format!("friction: {e}"))?;
        self.packing
            .validate()
            .map_err(|e| format!("packing: {e}"))?;
        if let Some(dl) = &self.dilatancy {
            dl.validate().map_err(|e| format!("dilatancy: {e}"))?;
        }
        if let Some(o) = &self.out_of_equilibrium {
            o.validate()
                .map_err(|e| format!("out_of_equilibrium: {e}"))?;
            let phi_c = self.phi_jam();
            if o.phi_ref < phi_c {
                return Err(format!(
                    "out_of_equilibrium: phi_ref = {}: must be >= the packing's phi_c = {phi_c} (below it the law's equilibrium fraction is not monotone in the pressure, and the closures cannot invert it; a loose packing follows the equilibrium curve, phi_ref = phi_c)",
                    o.phi_ref
                ));
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// jamming

/// Continuation of the critical-state pressure at and above the jamming fraction phi_j, where
/// the inversion of phi_eq has no solution:
///
/// ```text
///   phi <  phi_s = phi_j - margin:  p_c(phi)                                   (the inversion)
///   phi >= phi_s:                   p_c(phi_s) + p_c'(phi_s) (phi - phi_s)     (tangent line, C1)
///   phi >  phi_j:                   + p_contact (phi - phi_j) / max(phi_max - phi, 1e-6)
/// ```
///
/// The rate-dependent part stays finite and increasing (and proportional to the shear-rate
/// factor, so it vanishes with gammadot); the contact part is rate independent, continuous at
/// phi_j but with a slope jump there, and diverges (up to the 1e-6 clamp) at phi_max.
///
/// Defaults: margin = 1e-3, p_contact = 0, phi_max = 0.64 (random close packing; only used when
/// p_contact > 0). With p_contact = 0 nothing rate-independent resists compaction past phi_j: a
/// static jammed packing (gammadot -> gammadot_reg) is carried by the bulk viscosity
/// `lambda = 1 / (K_p gammadot)` alone, through a slow compaction `div v = -K_p gammadot p_s`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Jamming {
    /// distance (-) below phi_j where the tangent continuation starts, in (0, 0.1)
    pub margin: f64,
    /// contact pressure scale (Pa), >= 0
    pub p_contact: f64,
    /// fraction (-) where the contact pressure diverges, in (phi_j, 1)
    pub phi_max: f64,
    /// how the rate-dependent part continues from phi_j - margin upwards
    pub continuation: Continuation,
    /// how the contact part starts at phi_j
    pub onset: Onset,
}

/// The onset of the contact pressure at phi_j.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Onset {
    /// `p_contact (phi - phi_j) / (phi_max - phi)`: its slope jumps at phi_j
    Linear,
    /// `p_contact (phi - phi_j)^2 / ((phi_max - phi)(phi_max - phi_j))`: slope continuous at
    /// phi_j (the default: a jump there makes the Picard passes diverge where cells dilate
    /// through phi_j, validation/twophase/README.md finding 7)
    #[default]
    Quadratic,
}

/// The continuation of the rate-dependent critical pressure past `phi_j - margin`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Continuation {
    /// its tangent line (C1; grows without bound in phi at a rate proportional to the shear
    /// rate factor: a sheared jammed packing then carries a large rate-dependent pressure)
    Tangent,
    /// held at its value at `phi_j - margin`: past jamming only the rate-independent contact part
    /// grows with phi (with the tangent, a settled bed whose own compaction shears it at 0.5 1/s
    /// carries a critical pressure 500 times its weight and never comes to rest: the settling
    /// case, validation/twophase); but its slope jumps to 0 at the join
    Constant,
    /// `p0 + s0 margin (1 - exp(-(phi - phi_s)/margin))`: C1 at the join (slope s0 there) and
    /// bounded by `p0 + s0 margin` (three times the value at the join for the sqrt laws). The
    /// default.
    #[default]
    Saturating,
}

impl Default for Jamming {
    fn default() -> Self {
        Self {
            margin: 1e-3,
            p_contact: 0.0,
            phi_max: 0.64,
            continuation: Continuation::Saturating,
            onset: Onset::Quadratic,
        }
    }
}

impl Jamming {
    /// Check against the jamming fraction `phi_j` of the rheology ([`GranularRheology::phi_jam`]):
    /// `margin` in (0, 0.1) and `< phi_j`, `p_contact >= 0`, `phi_max` in (phi_j, 1).
    pub fn validate(&self, phi_j: f64) -> Result<(), String> {
        if !(self.margin > 0.0 && self.margin < 0.1 && self.margin < phi_j) {
            return Err(format!(
                "margin = {}: must be in (0, 0.1) and < phi_j = {phi_j}",
                self.margin
            ));
        }
        check_nonneg("p_contact", self.p_contact)?;
        if !(self.phi_max > phi_j && self.phi_max < 1.0) {
            return Err(format!(
                "phi_max = {}: must be in (phi_j, 1) = ({phi_j}, 1)",
                self.phi_max
            ));
        }
        Ok(())
    }

    /// `(p, dp/dphi)` of the contact part.
    #[inline]
    fn contact(&self, phi: f64, phi_j: f64) -> (f64, f64) {
        if phi.is_nan() || phi <= phi_j || self.p_contact == 0.0 {
            return (0.0, 0.0);
        }
        let gap = (self.phi_max - phi).max(MIN_CONTACT_GAP);
        let span = self.phi_max - phi_j;
        let e = phi - phi_j;
        match self.onset {
            // p = P e / gap: the slope jumps from 0 to P / span at phi_j
            Onset::Linear => (
                self.p_contact * e / gap,
                self.p_contact * span / (gap * gap),
            ),
            // p = P e^2 / (gap span): C1 at phi_j (slope 0 there), the same divergence at phi_max
            Onset::Quadratic => (
                self.p_contact * e * e / (gap * span),
                self.p_contact * e * (2.0 * gap + e) / (gap * gap * span),
            ),
        }
    }
}

/// `(p_c, d p_c / d phi)` of [`critical_pressure_total`] in one evaluation (the stepper needs both
/// per cell and step).
pub fn critical_pressure_with_slope(
    rheo: &GranularRheology,
    jam: &Jamming,
    phi: f64,
    gammadot: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
) -> (f64, f64) {
    let phi_j = rheo.phi_limit();
    let phi_s = phi_j - jam.margin;
    let eval = |p: f64| rheo.critical_pressure_and_slope(p, gammadot, d, rho_s, eta_f);
    let rate = if phi < phi_s {
        eval(phi)
    } else {
        match jam.continuation {
            Continuation::Tangent => eval(phi_s).map(|(p0, s0)| (p0 + s0 * (phi - phi_s), s0)),
            Continuation::Constant => eval(phi_s).map(|(p0, _)| (p0, 0.0)),
            Continuation::Saturating => eval(phi_s).map(|(p0, s0)| {
                // p0 + s0 m (1 - exp(-(phi - phi_s)/m)): slope s0 at the join, bounded by p0 + s0 m
                let m = jam.margin;
                let x = (phi - phi_s) / m;
                (p0 + s0 * m * (1.0 - (-x).exp()), s0 * (-x).exp())
            }),
        }
    };
    // None only with an invalid margin (<= 0), which validate() rejects
    let (p_rate, dp_rate) = rate.unwrap_or((f64::INFINITY, f64::INFINITY));
    let (p_con, dp_con) = jam.contact(phi, phi_j);
    (p_rate + p_con, dp_rate + dp_con)
}

/// The critical-state pressure (Pa) for every phi (-), continued past jamming by `jam`
/// (see [`Jamming`]): finite, nondecreasing in phi, C1 except at phi_j when `p_contact > 0`.
/// Arguments as in [`critical_pressure`].
pub fn critical_pressure_total(
    rheo: &GranularRheology,
    jam: &Jamming,
    phi: f64,
    gammadot: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
) -> f64 {
    critical_pressure_with_slope(rheo, jam, phi, gammadot, d, rho_s, eta_f).0
}

/// `d p_c / d phi` (Pa) of [`critical_pressure_total`] at fixed gammadot, analytic (at phi_j
/// itself, the left derivative).
pub fn critical_pressure_derivative(
    rheo: &GranularRheology,
    jam: &Jamming,
    phi: f64,
    gammadot: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
) -> f64 {
    critical_pressure_with_slope(rheo, jam, phi, gammadot, d, rho_s, eta_f).1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
    }

    fn assert_err_names(r: Result<(), String>, key: &str) {
        let e = r.expect_err(&format!("expected an error naming {key}"));
        assert!(e.contains(key), "message {e:?} does not name {key}");
    }

    // --- drag ---------------------------------------------------------------------------------

    #[test]
    fn drag_hand_values() {
        // phi = 0.5, eta_f = 1e-3, rho_f = 1000, d = 1 mm
        let rz = DragLaw::RichardsonZaki { xi: 1.0 };
        // slip 0.06 m/s: Re_p = 60, 18e3 * 0.5 * 2 * 2
        assert!(rel(rz.beta(0.5, 0.06, 1e-3, 1000.0, 1e-3), 36_000.0) < 1e-14);
        let rz2 = DragLaw::RichardsonZaki { xi: 2.0 };
        // Re_p = 0: 18e3 * 0.5 * 4
        assert!(rel(rz2.beta(0.5, 0.0, 1e-3, 1000.0, 1e-3), 36_000.0) < 1e-14);
        let kc = DragLaw::KozenyCarman { constant: 180.0 };
        assert!(rel(kc.beta(0.5, 7.0, 1e-3, 1000.0, 1e-3), 90_000.0) < 1e-14);
        // 75000 + 1.75 * 1000 * 0.5 * 0.1 / 1e-3
        let er = DragLaw::Ergun;
        assert!(rel(er.beta(0.5, 0.1, 1e-3, 1000.0, 1e-3), 162_500.0) < 1e-14);
        assert!(rel(er.dbeta_dslip(0.5, 1e-3, 1000.0, 1e-3), 875_000.0) < 1e-14);
        assert!(rel(rz.dbeta_dslip(0.5, 1e-3, 1000.0, 1e-3), 18_000.0 / 0.06) < 1e-14);
        assert_eq!(kc.dbeta_dslip(0.5, 1e-3, 1000.0, 1e-3), 0.0);
        // no grains, no drag; phi = 1 stays finite
        for law in [rz, kc, er] {
            assert_eq!(law.beta(0.0, 0.1, 1e-3, 1000.0, 1e-3), 0.0);
            assert!(law.beta(1.0, 0.1, 1e-3, 1000.0, 1e-3).is_finite());
        }
        assert_eq!(DragLaw::default(), rz);
    }

    #[test]
    fn kozeny_carman_meets_stokes_at_18_over_c() {
        let kc = DragLaw::KozenyCarman { constant: 180.0 };
        let st = DragLaw::RichardsonZaki { xi: 1.0 };
        let b = |law: DragLaw, phi| law.beta(phi, 0.0, 1e-3, 1000.0, 1e-3);
        assert!(rel(b(kc, 0.1), b(st, 0.1)) < 1e-13);
        assert!(b(kc, 0.05) < b(st, 0.05));
        assert!(b(kc, 0.3) > b(st, 0.3));
    }

    #[test]
    fn settling_velocity_richardson_zaki_stokes_limit() {
        // very viscous fluid: Re_p ~ 1e-9, the Stokes closed form holds to ~1e-11
        let (rho_s, rho_f, eta_f, d, g) = (2500.0, 1000.0, 1e3, 1e-3, 9.81);
        let v_st = (rho_s - rho_f) * g * d * d / (18.0 * eta_f);
        for xi in [1.0, 2.0, 2.65, 3.0] {
            let law = DragLaw::RichardsonZaki { xi };
            for phi in [0.0, 0.1, 0.3, 0.55] {
                let v = law.hindered_settling_velocity(phi, rho_s, rho_f, eta_f, d, g);
                let expect = v_st * (1.0f64 - phi).powf(2.0 + xi);
                assert!(rel(v, expect) < 1e-9, "xi {xi} phi {phi}: {v} vs {expect}");
            }
        }
    }

    #[test]
    fn settling_velocity_solves_its_equation_at_finite_re() {
        // water, 1 mm glass: Re_p of order 10, the drag quadratic in |v|
        let (rho_s, rho_f, eta_f, d, g) = (2500.0, 1000.0, 1e-3, 1e-3, 9.81);
        for law in [
            DragLaw::RichardsonZaki { xi: 1.0 },
            DragLaw::RichardsonZaki { xi: 2.65 },
            DragLaw::KozenyCarman { constant: 180.0 },
            DragLaw::Ergun,
        ] {
            for phi in [0.05, 0.2, 0.4, 0.6] {
                let v = law.hindered_settling_velocity(phi, rho_s, rho_f, eta_f, d, g);
                let eps = 1.0 - phi;
                // residual of |v| beta(phi, |v|/(1-phi)) = phi (1-phi)^2 drho g
                let lhs = v * law.beta(phi, v / eps, eta_f, rho_f, d);
                let rhs = phi * eps * eps * (rho_s - rho_f) * g;
                assert!(rel(lhs, rhs) < 1e-13, "{law:?} phi {phi}");
                // closed form of the quadratic B0 w + B1 w^2 / eps = rhs / phi
                let b0 = law.beta(phi, 0.0, eta_f, rho_f, d) / phi;
                let b1 = law.dbeta_dslip(phi, eta_f, rho_f, d) / phi / eps;
                let r = rhs / phi;
                let w = 2.0 * r / (b0 + (b0 * b0 + 4.0 * b1 * r).sqrt());
                assert!(rel(v, w) < 1e-13, "{law:?} phi {phi}: {v} vs {w}");
            }
        }
        // single grain: Ergun gives Newton drag 1.75 rho_f w^2 / d = drho g
        let v = DragLaw::Ergun.hindered_settling_velocity(0.0, rho_s, rho_f, eta_f, d, g);
        assert!(rel(v, (1500.0 * g * d / (1.75 * rho_f)).sqrt()) < 1e-13);
        // Kozeny-Carman has no drag on a lone grain; no density difference, no settling
        let kc = DragLaw::KozenyCarman { constant: 180.0 };
        assert!(
            kc.hindered_settling_velocity(0.0, rho_s, rho_f, eta_f, d, g)
                .is_infinite()
        );
        assert_eq!(
            DragLaw::Ergun.hindered_settling_velocity(0.3, rho_f, rho_f, eta_f, d, g),
            0.0
        );
    }

    #[test]
    fn drag_validate() {
        assert!(DragLaw::RichardsonZaki { xi: 2.65 }.validate().is_ok());
        for xi in [0.5, 3.5, f64::NAN] {
            let e = DragLaw::RichardsonZaki { xi }.validate().unwrap_err();
            assert!(e.contains("xi") && e.contains("[1, 3]"), "{e}");
        }
        assert_err_names(
            DragLaw::KozenyCarman { constant: 0.0 }.validate(),
            "constant",
        );
        assert!(DragLaw::Ergun.validate().is_ok());
    }

    #[test]
    fn drag_serde() {
        let rz: DragLaw = toml::from_str("law = \"richardson_zaki\"\nxi = 2.65").unwrap();
        assert_eq!(rz, DragLaw::RichardsonZaki { xi: 2.65 });
        let rz: DragLaw = toml::from_str("law = \"richardson_zaki\"").unwrap();
        assert_eq!(rz, DragLaw::RichardsonZaki { xi: 1.0 });
        let kc: DragLaw = toml::from_str("law = \"kozeny_carman\"").unwrap();
        assert_eq!(kc, DragLaw::KozenyCarman { constant: 180.0 });
        let er: DragLaw = toml::from_str("law = \"ergun\"").unwrap();
        assert_eq!(er, DragLaw::Ergun);
        assert!(toml::from_str::<DragLaw>("law = \"richardson_zaki\"\nzeta = 1.0").is_err());
        assert!(toml::from_str::<DragLaw>("law = \"stokes\"").is_err());
        // round trip
        let s = toml::to_string(&DragLaw::RichardsonZaki { xi: 2.0 }).unwrap();
        assert_eq!(
            toml::from_str::<DragLaw>(&s).unwrap(),
            DragLaw::RichardsonZaki { xi: 2.0 }
        );
        assert_eq!(rz.name(), "richardson_zaki");
    }

    // --- fluid stress -------------------------------------------------------------------------

    #[test]
    fn fluid_stress() {
        assert_eq!(FluidStress::default(), FluidStress::Jackson);
        assert_eq!(FluidStress::Jackson.eta_eff_ratio(0.5), 1.0);
        let m = FluidStress::Mixture { zeta: 16.0 };
        // 1 + 1.25 + 1.9 + 2
        assert!(rel(m.eta_eff_ratio(0.5), 6.15) < 1e-15);
        assert!(rel(FluidStress::Mixture { zeta: 0.0 }.eta_eff_ratio(0.2), 1.804) < 1e-15);
        assert_eq!(m.eta_eff_ratio(0.0), 1.0);
        // (not implemented: refused, naming the law and what is allowed)
        assert_err_names(m.validate(), "mixture");
        assert_err_names(m.validate(), "allowed: \"jackson\"");
        assert!(FluidStress::Jackson.validate().is_ok());
        let f: FluidStress = toml::from_str("law = \"mixture\"\nzeta = 16.0").unwrap();
        assert_eq!(f, m);
        let f: FluidStress = toml::from_str("law = \"mixture\"").unwrap();
        assert_eq!(f, FluidStress::Mixture { zeta: 0.0 });
        let f: FluidStress = toml::from_str("law = \"jackson\"").unwrap();
        assert_eq!(f.name(), "jackson");
    }

    // --- numbers and curves -------------------------------------------------------------------

    #[test]
    fn numbers() {
        // gammadot = 2, p = 100, d = 1 mm, rho_s = 2500, eta_f = 1e-3
        let i = Number::I.number(2.0, 100.0, 1e-3, 2500.0, 1e-3);
        assert!(rel(i, 1e-2) < 1e-14);
        let j = Number::J.number(2.0, 100.0, 1e-3, 2500.0, 1e-3);
        assert!(rel(j, 2e-5) < 1e-14);
        let k = Number::K { alpha: 0.65 }.number(2.0, 100.0, 1e-3, 2500.0, 1e-3);
        assert!(rel(k, 2e-5 + 0.65e-4) < 1e-14);
        for n in [Number::I, Number::J, Number::K { alpha: 0.0 }] {
            assert_eq!(n.number(1.0, 0.0, 1e-3, 2500.0, 1e-3), f64::INFINITY);
            assert_eq!(n.number(1.0, -5.0, 1e-3, 2500.0, 1e-3), f64::INFINITY);
            assert_eq!(n.number(0.0, 10.0, 1e-3, 2500.0, 1e-3), 0.0);
        }
        assert_err_names(Number::K { alpha: -0.1 }.validate(), "alpha");
        let n: Number = toml::from_str("law = \"k\"\nalpha = 0.65").unwrap();
        assert_eq!(n, Number::K { alpha: 0.65 });
        assert_eq!(toml::from_str::<Number>("law = \"j\"").unwrap(), Number::J);
    }

    #[test]
    fn friction_curves() {
        let jop = FrictionCurve::Jop {
            mu_1: 0.38,
            mu_2: 0.64,
            x_0: 0.3,
        };
        assert!(rel(jop.mu_eq(0.3), 0.51) < 1e-15);
        assert_eq!(jop.mu_eq(0.0), 0.38);
        assert_eq!(jop.mu_eq(f64::INFINITY), 0.64);
        let sq = FrictionCurve::Sqrt {
            mu_c: 0.24,
            delta_mu: 0.6,
            sqrt_x0: 0.2,
        };
        assert!(rel(sq.mu_eq(0.04), 0.54) < 1e-15);
        // K = 0.01: 0.24 + 0.6 / (2 + 1)
        assert!(rel(sq.mu_eq(0.01), 0.44) < 1e-15);
        assert_eq!(sq.mu_eq(0.0), 0.24);
        assert!(rel(sq.mu_eq(f64::INFINITY), 0.84) < 1e-15);
        let by = FrictionCurve::Boyer {
            mu_1: 0.32,
            mu_2: 0.7,
            j_0: 0.005,
            phi_m: 0.585,
            viscous_term: true,
        };
        // 0.32 + 0.38 / 1.5 + 0.01 + 2.5 * 0.585 * 0.1
        assert!(rel(by.mu_eq(0.01), 0.729_583_333_333_333_4) < 1e-14);
        // without the fluid's own term: 0.01 less
        let contact = FrictionCurve::Boyer {
            mu_1: 0.32,
            mu_2: 0.7,
            j_0: 0.005,
            phi_m: 0.585,
            viscous_term: false,
        };
        assert!(rel(contact.mu_eq(0.01), 0.719_583_333_333_333_4) < 1e-14);
        // the key defaults to the published form and is written only when it is off (a
        // resolved scene of before reads the same)
        let text = "law = \"boyer\"\nmu_1 = 0.32\nmu_2 = 0.7\nj_0 = 0.005\nphi_m = 0.585";
        assert_eq!(toml::from_str::<FrictionCurve>(text).unwrap(), by);
        let off: FrictionCurve = toml::from_str(&format!("{text}\nviscous_term = false")).unwrap();
        assert_eq!(off, contact);
        assert!(!toml::to_string(&by).unwrap().contains("viscous_term"));
        assert!(
            toml::to_string(&off)
                .unwrap()
                .contains("viscous_term = false")
        );
        assert_eq!(by.mu_eq(0.0), 0.32);
        let cap = by.mu_eq(f64::INFINITY);
        assert!(cap.is_finite() && cap == by.mu_eq(X_CAP) && cap == by.mu_eq(1e9));
        assert!(
            rel(
                cap,
                0.32 + 0.38 * 1e6 / (1e6 + 0.005) + 1e6 + 2.5 * 0.585 * 1e3
            ) < 1e-15
        );
        // monotone
        for c in [jop, sq, by] {
            let mut last = c.mu_eq(0.0);
            for k in 0..100 {
                let m = c.mu_eq(10f64.powf(-8.0 + 0.14 * k as f64));
                assert!(m >= last);
                last = m;
            }
        }
    }

    #[test]
    fn friction_validate() {
        let jop = |mu_1, mu_2, x_0| FrictionCurve::Jop { mu_1, mu_2, x_0 }.validate();
        assert!(jop(0.4, 0.7, 0.3).is_ok());
        assert_err_names(jop(-0.1, 0.7, 0.3), "mu_1");
        assert_err_names(jop(0.4, 0.3, 0.3), "mu_2");
        assert_err_names(jop(0.4, 0.7, 0.0), "x_0");
        let sq = |mu_c, delta_mu, sqrt_x0| {
            FrictionCurve::Sqrt {
                mu_c,
                delta_mu,
                sqrt_x0,
            }
            .validate()
        };
        assert!(sq(0.24, 0.6, 0.2).is_ok());
        assert_err_names(sq(-0.24, 0.6, 0.2), "mu_c");
        assert_err_names(sq(0.24, -0.6, 0.2), "delta_mu");
        assert_err_names(sq(0.24, 0.6, 0.0), "sqrt_x0");
        let by = |mu_1, mu_2, j_0, phi_m| {
            FrictionCurve::Boyer {
                mu_1,
                mu_2,
                j_0,
                phi_m,
                viscous_term: true,
            }
            .validate()
        };
        assert!(by(0.32, 0.7, 0.005, 0.585).is_ok());
        assert_err_names(by(-0.32, 0.7, 0.005, 0.585), "mu_1");
        assert_err_names(by(0.32, 0.2, 0.005, 0.585), "mu_2");
        assert_err_names(by(0.32, 0.7, -0.005, 0.585), "j_0");
        let e = by(0.32, 0.7, 0.005, 1.2).unwrap_err();
        assert_eq!(e, "phi_m = 1.2: must be in (0, 1)");
    }

    #[test]
    fn packing_curves() {
        let lin = PackingCurve::Linear {
            phi_c: 0.592,
            a: 0.18,
        };
        assert!(rel(lin.phi_eq(0.01), 0.574) < 1e-15);
        assert_eq!(lin.phi_eq(0.0), 0.592);
        assert_eq!(lin.phi_eq(f64::INFINITY), 0.0);
        assert_eq!(lin.phi_eq(100.0), 0.0);
        let by = PackingCurve::Boyer { phi_m: 0.585 };
        assert!(rel(by.phi_eq(0.04), 0.4875) < 1e-15);
        assert_eq!(by.phi_eq(0.0), 0.585);
        assert_eq!(by.phi_eq(f64::INFINITY), 0.0);
        // inverse
        for c in [lin, by] {
            for phi in [0.05, 0.3, 0.5, 0.57] {
                let x = c.x_eq(phi).unwrap();
                assert!(rel(c.phi_eq(x), phi) < 1e-13, "{c:?} {phi}");
            }
            assert_eq!(c.x_eq(c.phi_jam()), None);
            assert_eq!(c.x_eq(0.7), None);
            assert!(c.x_eq(0.0).unwrap().is_finite());
            assert_eq!(c.x_eq(-0.01), c.x_eq(0.0));
        }
        assert!(rel(lin.x_eq(0.5).unwrap(), (0.092f64 / 0.18).powi(2)) < 1e-14);
        assert!(rel(lin.x_eq(0.0).unwrap(), (0.592f64 / 0.18).powi(2)) < 1e-14);
        assert_eq!(by.x_eq(0.0), Some(X_CAP));
        assert_eq!(by.x_eq(1e-5), Some(X_CAP));
        // derivative of x_eq
        for c in [lin, by] {
            for phi in [0.1, 0.4, 0.55] {
                let h = 1e-6;
                let fd = (c.x_eq(phi + h).unwrap() - c.x_eq(phi - h).unwrap()) / (2.0 * h);
                assert!(rel(c.dx_eq_dphi(phi).unwrap(), fd) < 1e-7);
            }
        }
        assert_err_names(
            PackingCurve::Linear {
                phi_c: 1.2,
                a: 0.18,
            }
            .validate(),
            "phi_c",
        );
        assert_eq!(
            PackingCurve::Linear {
                phi_c: 1.2,
                a: 0.18
            }
            .validate()
            .unwrap_err(),
            "phi_c = 1.2: must be in (0, 1)"
        );
        assert_err_names(PackingCurve::Linear { phi_c: 0.6, a: 0.0 }.validate(), "a");
        assert_err_names(PackingCurve::Boyer { phi_m: 0.0 }.validate(), "phi_m");
    }

    // --- critical pressure --------------------------------------------------------------------

    #[test]
    fn critical_pressure_closed_forms() {
        let lin = PackingCurve::Linear {
            phi_c: 0.592,
            a: 0.18,
        };
        let (phi, gd, d, rho_s, eta_f) = (0.5, 10.0, 1e-3, 2500.0, 1e-3);
        let gap: f64 = 0.592 - 0.5;
        let a2 = 0.18f64 * 0.18;
        let k = Number::K { alpha: 0.65 };
        let pk = critical_pressure(&k, &lin, phi, gd, d, rho_s, eta_f).unwrap();
        let expect_k = (eta_f * gd + 0.65 * rho_s * d * d * gd * gd) * a2 / (gap * gap);
        assert!(rel(pk, expect_k) < 1e-13);
        assert!(rel(pk, 0.660_326_086_956_522_2) < 1e-13);
        let pj = critical_pressure(&Number::J, &lin, phi, gd, d, rho_s, eta_f).unwrap();
        assert!(rel(pj, eta_f * gd * a2 / (gap * gap)) < 1e-13);
        assert!(rel(pj, 0.038_279_773_156_899_836) < 1e-13);
        let pi = critical_pressure(&Number::I, &lin, phi, gd, d, rho_s, eta_f).unwrap();
        assert!(rel(pi, rho_s * d * d * gd * gd * a2 * a2 / gap.powi(4)) < 1e-13);
        assert!(rel(pi, 3.663_352_582_359_272) < 1e-13);
        // "dropping a term" from MODEL.md's K law gives X = alpha I^2 (K with eta_f = 0)
        let p_ai2 = critical_pressure(&k, &lin, phi, gd, d, rho_s, 0.0).unwrap();
        assert!(rel(p_ai2, 0.65 * rho_s * d * d * gd * gd * a2 / (gap * gap)) < 1e-13);
        // Boyer packing in J: p = eta_f gammadot (phi / (phi_m - phi))^2
        let by = PackingCurve::Boyer { phi_m: 0.57 };
        let pb = critical_pressure(&Number::J, &by, phi, gd, d, rho_s, eta_f).unwrap();
        assert!(rel(pb, 0.510_204_081_632_653_7) < 1e-13);
        // jammed
        assert_eq!(
            critical_pressure(&k, &lin, 0.592, gd, d, rho_s, eta_f),
            None
        );
        assert_eq!(critical_pressure(&k, &lin, 0.6, gd, d, rho_s, eta_f), None);
        // no shear, no critical pressure
        assert_eq!(
            critical_pressure(&k, &lin, 0.5, 0.0, d, rho_s, eta_f),
            Some(0.0)
        );
    }

    #[test]
    fn critical_pressure_inverts_the_number() {
        let (d, rho_s, eta_f) = (2.25e-4, 2500.0, 1.2e-2);
        for packing in [
            PackingCurve::Linear {
                phi_c: 0.592,
                a: 0.18,
            },
            PackingCurve::Boyer { phi_m: 0.57 },
        ] {
            for number in [Number::I, Number::J, Number::K { alpha: 0.65 }] {
                for phi in [0.01, 0.2, 0.45, 0.55, 0.565] {
                    for gd in [1e-4, 0.3, 50.0] {
                        let p =
                            critical_pressure(&number, &packing, phi, gd, d, rho_s, eta_f).unwrap();
                        let x = number.number(gd, p, d, rho_s, eta_f);
                        let x_eq = packing.x_eq(phi).unwrap();
                        assert!(rel(x, x_eq) < 1e-12, "{number:?} {packing:?} {phi} {gd}");
                    }
                }
            }
        }
    }

    fn bougouin_contact() -> (GranularRheology, Jamming) {
        (
            GranularRheology::bougouin_2021_viscous(),
            Jamming {
                margin: 1e-3,
                p_contact: 1e3,
                phi_max: 0.64,
                continuation: Continuation::Tangent,
                onset: Onset::Linear,
            },
        )
    }

    fn rondon_contact() -> (GranularRheology, Jamming) {
        (
            GranularRheology::rondon_two_fluid(),
            Jamming {
                margin: 1e-3,
                p_contact: 50.0,
                phi_max: 0.625,
                continuation: Continuation::Tangent,
                onset: Onset::Linear,
            },
        )
    }

    #[test]
    fn critical_pressure_total_is_finite_increasing_and_continuous() {
        let (d, rho_s, eta_f, gd) = (1e-3, 2500.0, 1e-3, 2.0);
        for (rheo, mut jam) in [bougouin_contact(), rondon_contact()] {
            for p_contact in [0.0, jam.p_contact] {
                jam.p_contact = p_contact;
                jam.validate(rheo.phi_jam()).unwrap();
                let f = |phi| critical_pressure_total(&rheo, &jam, phi, gd, d, rho_s, eta_f);
                let mut last = f(0.0);
                for k in 1..=2000 {
                    let phi = 0.7 * k as f64 / 2000.0;
                    let p = f(phi);
                    assert!(p.is_finite() && p >= last, "phi {phi}: {p} < {last}");
                    last = p;
                }
                // continuity at the join and at phi_j
                let phi_s = rheo.phi_jam() - jam.margin;
                for at in [phi_s, rheo.phi_jam()] {
                    let (l, r) = (f(at - 1e-12), f(at + 1e-12));
                    assert!(rel(l, r) < 1e-6, "jump at {at}: {l} {r}");
                }
                // below the join, the inversion itself
                let p = rheo.critical_pressure(0.5, gd, d, rho_s, eta_f).unwrap();
                assert_eq!(f(0.5), p);
            }
        }
        // p_contact = 0: the jammed part vanishes with the shear rate
        let (rheo, mut jam) = bougouin_contact();
        jam.p_contact = 0.0;
        assert_eq!(
            critical_pressure_total(&rheo, &jam, 0.62, 0.0, d, rho_s, eta_f),
            0.0
        );
        jam.p_contact = 1e3;
        // the contact part alone at gammadot = 0: 1e3 (0.62 - 0.592) / (0.64 - 0.62)
        let p = critical_pressure_total(&rheo, &jam, 0.62, 0.0, d, rho_s, eta_f);
        assert!(rel(p, 1e3 * 0.028 / 0.02) < 1e-12);
        // clamped beyond phi_max, still finite and increasing
        let a = critical_pressure_total(&rheo, &jam, 0.65, 1.0, d, rho_s, eta_f);
        let b = critical_pressure_total(&rheo, &jam, 0.66, 1.0, d, rho_s, eta_f);
        assert!(a.is_finite() && b > a);
    }

    #[test]
    fn critical_pressure_derivative_matches_finite_differences() {
        let (d, rho_s, eta_f, gd) = (1e-3, 2500.0, 1e-3, 2.0);
        for (rheo, jam) in [bougouin_contact(), rondon_contact()] {
            let phi_j = rheo.phi_jam();
            let phi_s = phi_j - jam.margin;
            let f = |phi| critical_pressure_total(&rheo, &jam, phi, gd, d, rho_s, eta_f);
            for phi in [
                0.1,
                0.3,
                0.5,
                phi_s - 2e-4,
                phi_s + 2e-4,
                phi_j - 2e-4,
                phi_j + 5e-3,
                phi_j + 0.02,
                jam.phi_max - 5e-3,
            ] {
                let h = 1e-7;
                let fd = (f(phi + h) - f(phi - h)) / (2.0 * h);
                let an = critical_pressure_derivative(&rheo, &jam, phi, gd, d, rho_s, eta_f);
                assert!(an > 0.0);
                assert!(rel(an, fd) < 1e-5, "{phi}: analytic {an} vs fd {fd}");
            }
            // C1 at the join
            let l = critical_pressure_derivative(&rheo, &jam, phi_s - 1e-12, gd, d, rho_s, eta_f);
            let r = critical_pressure_derivative(&rheo, &jam, phi_s + 1e-12, gd, d, rho_s, eta_f);
            assert!(rel(l, r) < 1e-6);
        }
    }

    #[test]
    fn default_critical_pressure_is_c1_bounded_in_its_rate_part_and_diverges_at_phi_max() {
        let (d, rho_s, eta_f, gd) = (1e-3, 2500.0, 1e-3, 2.0);
        for (rheo, jam0) in [bougouin_contact(), rondon_contact()] {
            let jam = Jamming {
                margin: jam0.margin,
                p_contact: jam0.p_contact,
                phi_max: jam0.phi_max,
                ..Jamming::default()
            };
            let phi_j = rheo.phi_jam();
            let phi_s = phi_j - jam.margin;
            let f = |phi| critical_pressure_total(&rheo, &jam, phi, gd, d, rho_s, eta_f);
            let df = |phi| critical_pressure_derivative(&rheo, &jam, phi, gd, d, rho_s, eta_f);
            // the slope is continuous through the join and through phi_j
            for x in [phi_s, phi_j] {
                let (a, b) = (df(x - 1e-9), df(x + 1e-9));
                assert!(
                    (a - b).abs() <= 1e-5 * a.abs().max(b.abs()).max(1.0),
                    "slope jump at {x}: {a} vs {b}"
                );
            }
            // the analytic slope against central differences on every branch
            for phi in [
                phi_s - 0.01,
                phi_s + 3e-4,
                0.5 * (phi_s + phi_j),
                phi_j + 1e-3,
                0.5 * (phi_j + jam.phi_max),
            ] {
                let h = 1e-7;
                let fd = (f(phi + h) - f(phi - h)) / (2.0 * h);
                assert!(rel(df(phi), fd) < 1e-5, "phi {phi}: {} vs {fd}", df(phi));
            }
            // the rate part is bounded past the join by p0 + s0 margin (about 3 p0)
            let p_join = rheo.critical_pressure(phi_s, gd, d, rho_s, eta_f).unwrap();
            let jam_rate = Jamming {
                p_contact: 0.0,
                ..jam
            };
            let g = |phi| critical_pressure_total(&rheo, &jam_rate, phi, gd, d, rho_s, eta_f);
            let s0 =
                critical_pressure_derivative(&rheo, &jam_rate, phi_s - 1e-12, gd, d, rho_s, eta_f);
            let bound = p_join + s0 * jam.margin;
            assert!(
                g(jam.phi_max - 1e-6) <= bound * (1.0 + 1e-6),
                "g {} bound {bound} p0 {p_join} s0 {s0} g(phi_s+m) {}",
                g(jam.phi_max - 1e-6),
                g(phi_s + jam.margin)
            );
            assert!(bound < 3.5 * p_join, "bound {bound} against p0 {p_join}");
            // the contact part diverges at phi_max
            let contact = |phi| f(phi) - g(phi);
            assert!(contact(jam.phi_max - 1e-5) > 1e3 * contact(0.5 * (phi_j + jam.phi_max)));
        }
    }

    #[test]
    fn constant_continuation_holds_the_rate_part_past_the_join() {
        let (d, rho_s, eta_f, gd) = (1e-3, 2500.0, 1e-3, 2.0);
        for (rheo, mut jam) in [bougouin_contact(), rondon_contact()] {
            jam.continuation = Continuation::Constant;
            let phi_j = rheo.phi_jam();
            let phi_s = phi_j - jam.margin;
            let f = |phi| critical_pressure_total(&rheo, &jam, phi, gd, d, rho_s, eta_f);
            let df = |phi| critical_pressure_derivative(&rheo, &jam, phi, gd, d, rho_s, eta_f);
            let p_join = rheo.critical_pressure(phi_s, gd, d, rho_s, eta_f).unwrap();
            // between the join and phi_j: the rate part held, no slope
            for phi in [phi_s + 1e-5, 0.5 * (phi_s + phi_j), phi_j - 1e-6] {
                assert!(rel(f(phi), p_join) < 1e-12);
                assert_eq!(df(phi), 0.0);
            }
            // past phi_j: held rate part plus the contact part only
            let phi = 0.5 * (phi_j + jam.phi_max);
            let contact = jam.p_contact * (phi - phi_j) / (jam.phi_max - phi);
            assert!(rel(f(phi), p_join + contact) < 1e-12);
            assert!(
                rel(
                    df(phi),
                    jam.p_contact * (jam.phi_max - phi_j) / (jam.phi_max - phi).powi(2)
                ) < 1e-12
            );
            // below the join: the inverted law
            let phi = phi_s - 0.01;
            assert!(
                rel(
                    f(phi),
                    rheo.critical_pressure(phi, gd, d, rho_s, eta_f).unwrap()
                ) < 1e-12
            );
        }
    }

    #[test]
    fn jamming_validate_and_serde() {
        let phi_j = 0.592;
        assert!(Jamming::default().validate(phi_j).is_ok());
        let bad = |margin, p_contact, phi_max| {
            Jamming {
                margin,
                p_contact,
                phi_max,
                ..Jamming::default()
            }
            .validate(phi_j)
        };
        assert_err_names(bad(0.0, 0.0, 0.64), "margin");
        assert_err_names(bad(0.2, 0.0, 0.64), "margin");
        assert_err_names(bad(1e-3, -1.0, 0.64), "p_contact");
        assert_err_names(bad(1e-3, 0.0, 0.58), "phi_max");
        assert_err_names(bad(1e-3, 0.0, 1.0), "phi_max");
        let j: Jamming = toml::from_str("p_contact = 10.0").unwrap();
        assert_eq!(
            j,
            Jamming {
                p_contact: 10.0,
                ..Jamming::default()
            }
        );
        assert!(toml::from_str::<Jamming>("stiffness = 1.0").is_err());
    }

    // --- dilatancy, out of equilibrium, local -------------------------------------------------

    #[test]
    fn dilatancy_and_clip() {
        let dl = Dilatancy {
            k_dil: 5.5,
            tan_psi_max: None,
        };
        assert!(rel(dl.tan_psi(0.63, 0.592), 5.5 * 0.038) < 1e-13);
        assert!(rel(dl.tan_psi(0.5, 0.6), -0.55) < 1e-13);
        let clipped = Dilatancy {
            k_dil: 40.0,
            tan_psi_max: Some(0.4),
        };
        assert_eq!(clipped.tan_psi(0.6, 0.57), 0.4);
        assert_eq!(clipped.tan_psi(0.5, 0.57), -0.4);
        assert!(rel(clipped.tan_psi(0.575, 0.57), 0.2) < 1e-12);
        assert_err_names(
            Dilatancy {
                k_dil: -1.0,
                tan_psi_max: None,
            }
            .validate(),
            "k_dil",
        );
        assert_err_names(
            Dilatancy {
                k_dil: 1.0,
                tan_psi_max: Some(0.0),
            }
            .validate(),
            "tan_psi_max",
        );
    }

    #[test]
    fn out_of_equilibrium_law() {
        let o = OutOfEquilibrium::new(0.63);
        assert_eq!(o.j_1, 1e-3);
        // J = 0: the full shift, J = J_1: half, J = inf: none
        assert!(rel(o.phi_oeq(0.592, 0.592, 0.0), 0.63) < 1e-15);
        assert!(rel(o.phi_oeq(0.55, 0.592, 1e-3), 0.55 + 0.019) < 1e-14);
        assert_eq!(o.phi_oeq(0.55, 0.592, f64::INFINITY), 0.55);
        assert!(rel(o.mu_oeq(0.3, 5.5, 0.592, 0.0), 0.3 + 5.5 * 0.038) < 1e-14);
        assert!(rel(o.mu_oeq(0.3, 5.5, 0.592, 3e-3), 0.3 + 5.5 * 0.038 * 0.25) < 1e-14);
        // resting stage: phi_ref = phi_c is the equilibrium law
        let rest = OutOfEquilibrium::new(0.592);
        assert_eq!(rest.phi_oeq(0.55, 0.592, 0.0), 0.55);
        assert_err_names(
            OutOfEquilibrium {
                j_1: 0.0,
                phi_ref: 0.6,
            }
            .validate(),
            "j_1",
        );
        assert_err_names(OutOfEquilibrium::new(1.0).validate(), "phi_ref");
        let o: OutOfEquilibrium = toml::from_str("phi_ref = 0.63").unwrap();
        assert_eq!(o, OutOfEquilibrium::new(0.63));
    }

    /// The critical pressure of the out-of-equilibrium curve inverts it: `F(p_c(phi)) = phi` to
    /// round-off, its slope is that of finite differences, it rises with phi, lies below the
    /// equilibrium one (the law's packing is denser at every pressure) and diverges at phi_ref,
    /// not phi_c; at phi_ref = phi_c it is the equilibrium law to the bit. For X = K (003) and
    /// X = J (Rondon), from a creeping to a flowing shear rate.
    #[test]
    fn the_out_of_equilibrium_curve_is_inverted_by_its_critical_pressure() {
        let (d, rho_s, eta_f) = (225e-6, 2500.0, 0.01212);
        // (and the 003 curves in the inertial number, n = 2 in p = c / X^n)
        let mut inertial = GranularRheology::bougouin_2021_viscous();
        inertial.number = Number::I;
        for (base, phi_ref) in [
            (GranularRheology::bougouin_2021_viscous(), 0.63),
            (GranularRheology::rondon_two_fluid(), 0.6),
            (inertial, 0.63),
        ] {
            let mut r = base;
            r.out_of_equilibrium = Some(OutOfEquilibrium::new(phi_ref));
            assert_eq!(r.phi_limit(), phi_ref);
            let phi_c = base.phi_jam();
            for gd in [1e-6, 1e-3, 1.0, 30.0] {
                let mut last = 0.0;
                // (from all but empty cells, where the linear curve is clamped at 0 and the
                // shift alone is the curve, to the limit)
                for phi in [
                    1e-8,
                    1e-6,
                    0.2,
                    0.45,
                    0.52,
                    0.56,
                    phi_c - 1e-3,
                    phi_c + 1e-3,
                    0.595,
                    phi_ref - 1e-3,
                ] {
                    if phi <= 0.0 || phi >= phi_ref {
                        continue;
                    }
                    let (p, dp) = r
                        .critical_pressure_and_slope(phi, gd, d, rho_s, eta_f)
                        .unwrap();
                    let f = r.equilibrium_fraction(gd, p, d, rho_s, eta_f);
                    if f > phi + 1e-12 {
                        // below the capped number's fraction (the Boyer curve's phi_m / 1001):
                        // the capped pressure, as the closed form
                        let (c, n) = r.number.pressure_scale(gd, d, rho_s, eta_f);
                        assert_eq!((p, dp), (c / X_CAP.powi(n), 0.0), "gd {gd}, phi {phi}");
                        assert!(f < 1e-3, "gd {gd}, phi {phi}: capped at {f}");
                        last = p;
                        continue;
                    }
                    assert!(p > last, "gd {gd}, phi {phi}: p_c {p} not rising ({last})");
                    last = p;
                    assert!((f - phi).abs() < 1e-13, "gd {gd}, phi {phi}: F(p_c) = {f}");
                    assert_eq!(r.critical_pressure(phi, gd, d, rho_s, eta_f), Some(p));
                    let h = (1e-3 * phi).min(1e-6);
                    let pp = r.critical_pressure(phi + h, gd, d, rho_s, eta_f).unwrap();
                    let pm = r.critical_pressure(phi - h, gd, d, rho_s, eta_f).unwrap();
                    let fd = (pp - pm) / (2.0 * h);
                    assert!(
                        rel(dp, fd) < 1e-5,
                        "gd {gd}, phi {phi}: slope {dp} against {fd}"
                    );
                    if let Some(pe) = base.critical_pressure(phi, gd, d, rho_s, eta_f) {
                        assert!(p < pe, "gd {gd}, phi {phi}: {p} not below {pe}");
                    }
                }
                assert_eq!(r.critical_pressure(phi_ref, gd, d, rho_s, eta_f), None);
            }
            // no shear: p_c = 0 below the limit, as the closed form
            let between = 0.5 * (phi_c + phi_ref);
            assert_eq!(
                r.critical_pressure_and_slope(between, 0.0, d, rho_s, eta_f),
                Some((0.0, 0.0))
            );
            // at phi_ref = phi_c: the equilibrium law itself
            let mut rest = base;
            rest.out_of_equilibrium = Some(OutOfEquilibrium::new(phi_c));
            assert_eq!(rest.phi_limit(), phi_c);
            for phi in [0.3, 0.55, phi_c - 1e-3] {
                assert_eq!(
                    rest.critical_pressure_and_slope(phi, 1.0, d, rho_s, eta_f),
                    base.critical_pressure_and_slope(phi, 1.0, d, rho_s, eta_f)
                );
            }
            // below phi_c the curve is not monotone in p: rejected, naming the key
            let mut loose = base;
            loose.out_of_equilibrium = Some(OutOfEquilibrium::new(phi_c - 0.02));
            assert_err_names(loose.validate(), "phi_ref");
            assert!(r.validate().is_ok() && rest.validate().is_ok());
        }
    }

    #[test]
    fn local_rheology() {
        let r = GranularRheology::bougouin_2021_viscous();
        let (d, rho_s, eta_f) = (1e-3, 2500.0, 1e-3);
        // choose p so that K = 0.01: the scale at gammadot = 10 is 0.1725 Pa
        let p = 0.1725 / 0.01;
        let l = r.local(0.6, 10.0, p, d, rho_s, eta_f);
        assert!(rel(l.x, 0.01) < 1e-13);
        assert!(rel(l.mu_eq, 0.44) < 1e-13);
        assert!(rel(l.phi_eq, 0.574) < 1e-13);
        assert!(rel(l.tan_psi, 5.5 * 0.026) < 1e-12);
        assert!(rel(l.mu, 0.44 + 0.143) < 1e-12);
        // no contact: finite limits
        for p_s in [0.0, -3.0] {
            let l = r.local(0.3, 10.0, p_s, d, rho_s, eta_f);
            assert_eq!(l.x, f64::INFINITY);
            assert!(rel(l.mu_eq, 0.84) < 1e-15);
            assert_eq!(l.phi_eq, 0.0);
            assert!(rel(l.tan_psi, 5.5 * 0.3) < 1e-15);
            assert!(l.mu.is_finite());
        }
        // Boyer friction without contact: its capped value
        let mut rb = GranularRheology::rondon_two_fluid();
        rb.friction = FrictionCurve::Boyer {
            mu_1: 0.32,
            mu_2: 0.7,
            j_0: 0.005,
            phi_m: 0.585,
            viscous_term: true,
        };
        let l = rb.local(0.3, 1.0, 0.0, d, rho_s, eta_f);
        assert!(l.mu_eq.is_finite() && l.mu.is_finite());
        // no shear: X = 0, the static limits
        let l = r.local(0.592, 0.0, 100.0, d, rho_s, eta_f);
        assert_eq!((l.x, l.mu_eq, l.phi_eq, l.tan_psi), (0.0, 0.24, 0.592, 0.0));
        // friction never negative: a very loose unclipped packing
        let l = r.local(0.2, 10.0, p, d, rho_s, eta_f);
        assert!(l.mu_eq + l.tan_psi < 0.0 && l.mu == 0.0);
        // without dilatancy, tan psi = 0 and mu = mu_eq
        let mut nd = r;
        nd.dilatancy = None;
        let l = nd.local(0.6, 10.0, p, d, rho_s, eta_f);
        assert_eq!((l.tan_psi, l.mu), (0.0, l.mu_eq));
    }

    #[test]
    fn local_with_out_of_equilibrium() {
        let mut r = GranularRheology::bougouin_2021_viscous();
        r.out_of_equilibrium = Some(OutOfEquilibrium::new(0.63));
        let eq = GranularRheology::bougouin_2021_viscous();
        let (d, rho_s, eta_f, gd) = (1e-3, 2500.0, 1e-3, 10.0);
        let p = 0.1725 / 0.01; // K = 0.01 (J = 5.797e-4): the weight is in K
        let w = 1e-3 / (0.01 + 1e-3);
        let l = r.local(0.6, gd, p, d, rho_s, eta_f);
        let le = eq.local(0.6, gd, p, d, rho_s, eta_f);
        assert!(rel(l.phi_eq, 0.574 + 0.038 * w) < 1e-13);
        assert!(rel(l.mu_eq, 0.44 + 5.5 * 0.038 * w) < 1e-13);
        assert!(rel(l.tan_psi, 5.5 * (0.6 - 0.574 - 0.038 * w)) < 1e-12);
        // with b = k_dil and no clip, the shift cancels in mu
        assert!(rel(l.mu, le.mu) < 1e-13);
        assert_eq!(l.x, le.x);
        // no contact: the shift vanishes
        let l0 = r.local(0.3, gd, 0.0, d, rho_s, eta_f);
        assert_eq!(l0.phi_eq, 0.0);
    }

    #[test]
    fn parameter_sets_validate_and_serde() {
        let b = GranularRheology::bougouin_2021_viscous();
        let r = GranularRheology::rondon_two_fluid();
        assert!(b.validate().is_ok() && r.validate().is_ok());
        assert_eq!(b.phi_jam(), 0.592);
        assert_eq!(r.phi_jam(), 0.57);
        let text = r#"
number = { law = "k", alpha = 0.65 }
friction = { law = "sqrt", mu_c = 0.24, delta_mu = 0.6, sqrt_x0 = 0.2 }
packing = { law = "linear", phi_c = 0.592, a = 0.18 }
dilatancy = { k_dil = 5.5 }
"#;
        assert_eq!(toml::from_str::<GranularRheology>(text).unwrap(), b);
        let text = r#"
number = { law = "j" }
friction = { law = "jop", mu_1 = 0.425, mu_2 = 0.765, x_0 = 0.004 }
packing = { law = "boyer", phi_m = 0.57 }
dilatancy = { k_dil = 40.0, tan_psi_max = 0.4 }
"#;
        assert_eq!(toml::from_str::<GranularRheology>(text).unwrap(), r);
        let with_oeq = format!("{text}out_of_equilibrium = {{ phi_ref = 0.6 }}\n");
        let parsed: GranularRheology = toml::from_str(&with_oeq).unwrap();
        assert_eq!(parsed.out_of_equilibrium, Some(OutOfEquilibrium::new(0.6)));
        let typo = text.replace("k_dil", "kdil");
        assert!(toml::from_str::<GranularRheology>(&typo).is_err());
        // round trip
        let s = toml::to_string(&b).unwrap();
        assert_eq!(toml::from_str::<GranularRheology>(&s).unwrap(), b);
    }

    #[test]
    fn rheology_validate_names_part_and_key() {
        let base = GranularRheology::bougouin_2021_viscous();
        let mut r = base;
        r.packing = PackingCurve::Linear {
            phi_c: 1.2,
            a: 0.18,
        };
        assert_eq!(
            r.validate().unwrap_err(),
            "packing: phi_c = 1.2: must be in (0, 1)"
        );
        let mut r = base;
        r.number = Number::K { alpha: -1.0 };
        assert_err_names(r.validate(), "alpha");
        let mut r = base;
        r.friction = FrictionCurve::Sqrt {
            mu_c: 0.24,
            delta_mu: 0.6,
            sqrt_x0: -0.2,
        };
        assert_err_names(r.validate(), "sqrt_x0");
        let mut r = base;
        r.dilatancy = Some(Dilatancy {
            k_dil: -5.5,
            tan_psi_max: None,
        });
        assert_err_names(r.validate(), "k_dil");
        let mut r = base;
        r.out_of_equilibrium = Some(OutOfEquilibrium {
            j_1: -1e-3,
            phi_ref: 0.6,
        });
        assert_err_names(r.validate(), "j_1");
        let mut r = base;
        r.out_of_equilibrium = Some(OutOfEquilibrium::new(0.0));
        assert_err_names(r.validate(), "phi_ref");
    }
}
