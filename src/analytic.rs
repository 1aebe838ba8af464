//! Exact solutions used by the validation cases and tests.
//!
//! * [`poiseuille`]: plane Poiseuille flow between walls at y = 0 and y = h driven by a body
//!   force per unit volume `f`: `u = f y (h - y) / (2 eta)`.
//! * [`poiseuille_slip`]: the same flow with Navier slip, `u = l_0 u'` at y = 0 and
//!   `u = -l_1 u'` at y = h (slip lengths `l_0`, `l_1`):
//!   `u = f (-y^2 + A y + l_0 A) / (2 eta)`, `A = h (h + 2 l_1) / (h + l_0 + l_1)`.
//! * [`couette_startup`]: a plate at y = h set moving at U at t = 0 over a fluid at rest with a
//!   fixed wall at y = 0 (kinematic viscosity nu):
//!   `u = U y/h - (2U/pi) sum_n (-1)^{n+1}/n sin(n pi y/h) exp(-nu n^2 pi^2 t/h^2)`.
//! * [`bingham_poiseuille`]: the plug flow of a Bingham fluid (yield stress `tau_y`, plastic
//!   viscosity `eta_p`) in the same channel: the shear stress `f (h/2 - y)` is below `tau_y` in the
//!   plug `|y - h/2| < y_0 = tau_y / f`, which moves rigidly; outside it
//!   `eta_p du/dy = f (h/2 - y) - tau_y`, so `u = (f y (h - y)/2 - tau_y y) / eta_p` for
//!   `y <= h/2 - y_0` (mirror above).
//! * [`bagnold`]: steady uniform mu(I) flow down a slope `a` (GDR MiDi 2004; Jop et al. 2006):
//!   `mu(I) = tan a` everywhere, `I_a = I_0 (tan a - mu_s) / (mu_s + Delta_mu - tan a)`,
//!   `u(y) = (2/3) (I_a / d) sqrt(g cos a) [h^{3/2} - (h - y)^{3/2}]` (with `rho` the bulk density
//!   equal to the grain density of the inertial number).

/// Plane Poiseuille velocity.
pub fn poiseuille(y: f64, h: f64, f: f64, eta: f64) -> f64 {
    f * y * (h - y) / (2.0 * eta)
}

/// Plane Poiseuille velocity with Navier slip lengths `l0` (at y = 0) and `l1` (at y = h).
pub fn poiseuille_slip(y: f64, h: f64, f: f64, eta: f64, l0: f64, l1: f64) -> f64 {
    let a = h * (h + 2.0 * l1) / (h + l0 + l1);
    f * (-y * y + a * y + l0 * a) / (2.0 * eta)
}

/// Start-up Couette velocity (series summed until the terms are below 1e-16 U).
pub fn couette_startup(y: f64, t: f64, h: f64, u_wall: f64, nu: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut u = u_wall * y / h;
    if t <= 0.0 {
        return if y >= h { u_wall } else { 0.0 };
    }
    for n in 1..100_000 {
        let nf = n as f64;
        let decay = (-nu * nf * nf * pi * pi * t / (h * h)).exp();
        let term = 2.0 * u_wall / pi * (if n % 2 == 1 { 1.0 } else { -1.0 }) / nf
            * (nf * pi * y / h).sin()
            * decay;
        u -= term;
        if decay / nf < 1e-17 {
            break;
        }
    }
    u
}

/// Bingham plane Poiseuille velocity (needs `tau_y / f < h / 2`).
pub fn bingham_poiseuille(y: f64, h: f64, f: f64, eta_p: f64, tau_y: f64) -> f64 {
    let y0 = tau_y / f;
    assert!(y0 < 0.5 * h, "the plug fills the channel");
    let ys = if y > 0.5 * h { h - y } else { y };
    let yy = ys.min(0.5 * h - y0);
    (0.5 * f * yy * (h - yy) - tau_y * yy) / eta_p
}

/// The inertial number of the steady incline flow.
pub fn bagnold_inertial_number(slope: f64, mu_s: f64, mu_2: f64, i_0: f64) -> f64 {
    let t = slope.tan();
    i_0 * (t - mu_s) / (mu_2 - t)
}

/// Bagnold velocity profile.
pub fn bagnold(y: f64, h: f64, slope: f64, g: f64, d: f64, mu_s: f64, mu_2: f64, i_0: f64) -> f64 {
    let ia = bagnold_inertial_number(slope, mu_s, mu_2, i_0);
    (2.0 / 3.0) * ia / d * (g * slope.cos()).sqrt() * (h.powf(1.5) - (h - y).max(0.0).powf(1.5))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bagnold_check_values() {
        // ../shared/data/README.md: h = g = rho = 1, slope 0.43 rad, d = 0.04, mu_s = 0.38,
        // Delta_mu = 0.26, I_0 = 0.3: I_a = 0.130039, u(h) = 2.06631
        let ia = bagnold_inertial_number(0.43, 0.38, 0.64, 0.3);
        assert!((ia - 0.130039).abs() < 1e-6, "{ia}");
        let u = bagnold(1.0, 1.0, 0.43, 1.0, 0.04, 0.38, 0.64, 0.3);
        assert!((u - 2.06631).abs() < 1e-5, "{u}");
    }

    #[test]
    fn couette_limits() {
        assert!((couette_startup(0.5, 1e3, 1.0, 2.0, 1.0) - 1.0).abs() < 1e-12);
        assert!(couette_startup(0.5, 1e-6, 1.0, 2.0, 1.0).abs() < 1e-12);
    }

    #[test]
    fn bingham_plug_is_continuous_and_newtonian_without_yield() {
        let h = 1.0;
        let a = bingham_poiseuille(0.3, h, 1.0, 1.0, 0.2);
        let b = bingham_poiseuille(0.5, h, 1.0, 1.0, 0.2);
        assert!((a - b).abs() < 1e-15 && (a - 0.045).abs() < 1e-15);
        assert!(
            (bingham_poiseuille(0.25, h, 1.0, 2.0, 0.0) - poiseuille(0.25, h, 1.0, 2.0)).abs()
                < 1e-15
        );
    }
}
