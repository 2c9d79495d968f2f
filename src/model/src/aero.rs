//! Section aerodynamics: the smooth static polar and the ONERA stall-law coefficients.
//! The state equations themselves live in `system`, where they share the strip kinematics.

use crate::params::{PolarParams, StallLaw};

/// Smooth (C^1) static polar of a symmetric NACA 0012 section at the rig's Reynolds numbers
/// (6e4–9e4). Below the stall angle it is exactly thin-airfoil theory (C_L = a0 alpha,
/// C_D = C_D0, C_M = C_M0), so the stall deficits are exactly zero there (spec §0.1, §4.4).
/// Above it, C_L bends over within `stall_width` to a plateau and drops by `lift_drop`; drag and
/// nose-down moment rise quadratically. The shape follows the low-Reynolds NACA 0012 data of
/// Sheldahl & Klimas, SAND80-2114 (1981): C_Lmax about 1 near 10 deg, a post-stall plateau of
/// 0.8–0.9, C_D of about 0.2 at 20 deg. Analytic rather than tabulated so that the deficit and
/// its slope are smooth and cheap on the real-time path.
#[derive(Debug, Clone, Copy)]
pub struct Polar<'a> {
    pub p: &'a PolarParams,
    pub lift_slope_per_rad: f64,
}

/// Stall deficits DeltaC = C_linear(alpha) - C_static(alpha) for lift, moment and drag.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Deficits {
    pub lift: f64,
    pub moment: f64,
    pub drag: f64,
}

impl Polar<'_> {
    pub fn deficits(&self, alpha_rad: f64) -> Deficits {
        let p = self.p;
        let x = alpha_rad.abs() - p.stall_angle_rad;
        if x <= 0.0 {
            return Deficits::default();
        }
        let s = alpha_rad.signum();
        let d = p.stall_width_rad;
        let bend = self.lift_slope_per_rad * x * x / (x + d);
        let drop = p.lift_drop * (1.0 - (-(x * x) / (d * d)).exp());
        Deficits {
            lift: s * (bend + drop),
            // Nose-down break: static C_M falls below C_M0, so the deficit is positive for
            // positive alpha.
            moment: s * p.cm_stall_growth_per_rad2 * x * x,
            // C_D,lin - C_D,static is negative in stall (more drag than linear).
            drag: -p.cd_stall_growth_per_rad2 * x * x,
        }
    }

    pub fn static_lift(&self, alpha_rad: f64) -> f64 {
        self.lift_slope_per_rad * alpha_rad - self.deficits(alpha_rad).lift
    }
    pub fn static_drag(&self, alpha_rad: f64) -> f64 {
        self.p.cd0 - self.deficits(alpha_rad).drag
    }
    pub fn static_moment(&self, alpha_rad: f64) -> f64 {
        self.p.cm0 - self.deficits(alpha_rad).moment
    }
}

/// (a, r, e) of one stall equation at the current lift deficit.
#[inline]
pub fn stall_coefficients(law: &StallLaw, lift_deficit: f64) -> (f64, f64, f64) {
    let d2 = lift_deficit * lift_deficit;
    let sr = law.r0 + law.r2 * d2;
    (law.a0 + law.a2 * d2, sr * sr, law.e2 * d2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polar_is_linear_below_stall_and_c1_at_stall() {
        let pp = PolarParams::default();
        let pol = Polar {
            p: &pp,
            lift_slope_per_rad: 2.0 * std::f64::consts::PI,
        };
        assert_eq!(pol.deficits(5f64.to_radians()), Deficits::default());
        let a = pp.stall_angle_rad;
        let h = 1e-7;
        let slope_above = (pol.static_lift(a + 2.0 * h) - pol.static_lift(a + h)) / h;
        assert!((slope_above - 2.0 * std::f64::consts::PI).abs() < 1e-3);
        // Post-stall plateau and odd symmetry.
        let cl20 = pol.static_lift(20f64.to_radians());
        assert!(cl20 > 0.6 && cl20 < 1.0, "{cl20}");
        assert!((pol.static_lift(-0.3) + pol.static_lift(0.3)).abs() < 1e-12);
        assert!(pol.static_drag(20f64.to_radians()) > 0.15);
    }
}
