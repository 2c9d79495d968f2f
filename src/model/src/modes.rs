//! Closed-form mode shapes of the uniform bare beam (spec §3.2), evaluated in forms that stay
//! accurate for large wavenumbers (the textbook cosh/sinh expressions cancel catastrophically
//! above beta ~ 30).
//!
//! Every shape returns (value, d/dx, d2/dx2) with x the span fraction in [0, 1].

use std::f64::consts::PI;

/// The three families of the modal expansion (paper Eq. 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeKind {
    Flap,
    Lag,
    Torsion,
}

impl ModeKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ModeKind::Flap => "flap",
            ModeKind::Lag => "lag",
            ModeKind::Torsion => "torsion",
        }
    }
}

/// Value, slope and curvature of a shape at one station.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeValue {
    pub f: f64,
    pub d1: f64,
    pub d2: f64,
}

/// One mode function of the expansion.
#[derive(Debug, Clone)]
pub enum ModeShape {
    /// Flap rigid translation psi_1 = 1 (guided root).
    FlapRigid,
    /// Guided(root)–free elastic flap mode, normalised to unit mean square.
    FlapGuidedFree { beta: f64, scale: f64 },
    /// Clamped–free bending mode (lag), unit mean square.
    ClampedFree {
        beta: f64,
        sigma: f64,
        one_minus_sigma: f64,
    },
    /// Clamped–free torsion sin((2j-1) pi x / 2).
    TorsionSine { k: f64 },
    /// A coordinate that does not deform the wing: the bi-beam's second mode, which moves only
    /// the support (its coupling enters the mass and stiffness directly).
    Support,
}

impl ModeShape {
    /// j-th flap mode (j = 0 is the rigid translation).
    pub fn flap(j: usize) -> Self {
        if j == 0 {
            return ModeShape::FlapRigid;
        }
        let beta = guided_free_root(j);
        let raw = ModeShape::FlapGuidedFree { beta, scale: 1.0 };
        let ms = mean_square(&raw);
        ModeShape::FlapGuidedFree {
            beta,
            scale: 1.0 / ms.sqrt(),
        }
    }

    /// j-th clamped–free bending mode (j = 0 is the first), used for lag.
    pub fn lag(j: usize) -> Self {
        let beta = clamped_free_root(j + 1);
        let (sh, s, ch, c) = (beta.sinh(), beta.sin(), beta.cosh(), beta.cos());
        let sigma = (ch + c) / (sh + s);
        // 1 - sigma without cancellation: (sinh - cosh + sin - cos) / (sinh + sin).
        let one_minus_sigma = (-(-beta).exp() + s - c) / (sh + s);
        ModeShape::ClampedFree {
            beta,
            sigma,
            one_minus_sigma,
        }
    }

    /// j-th torsion mode (j = 0 is the first).
    pub fn torsion(j: usize) -> Self {
        ModeShape::TorsionSine {
            k: (2.0 * j as f64 + 1.0) * PI / 2.0,
        }
    }

    /// Wavenumber beta (rad per span); 0 for the rigid mode.
    pub fn beta(&self) -> f64 {
        match *self {
            ModeShape::FlapRigid => 0.0,
            ModeShape::FlapGuidedFree { beta, .. } => beta,
            ModeShape::ClampedFree { beta, .. } => beta,
            ModeShape::TorsionSine { k } => k,
            ModeShape::Support => 0.0,
        }
    }

    pub fn eval(&self, x: f64) -> ShapeValue {
        match *self {
            ModeShape::FlapRigid => ShapeValue {
                f: 1.0,
                d1: 0.0,
                d2: 0.0,
            },
            ModeShape::FlapGuidedFree { beta, scale } => {
                // cosh(bx)/cosh(b) in exponentials of non-positive arguments.
                let denom = 1.0 + (-2.0 * beta).exp();
                let ep = (beta * (x - 1.0)).exp();
                let em = (-beta * (x + 1.0)).exp();
                let ch = (ep + em) / denom;
                let sh = (ep - em) / denom;
                let cb = beta.cos();
                let (cx, sx) = ((beta * x).cos(), (beta * x).sin());
                ShapeValue {
                    f: scale * (ch + cx / cb),
                    d1: scale * beta * (sh - sx / cb),
                    d2: scale * beta * beta * (ch - cx / cb),
                }
            }
            ModeShape::ClampedFree {
                beta,
                sigma,
                one_minus_sigma,
            } => {
                let y = beta * x;
                let e = (-y).exp();
                // A = cosh y - sigma sinh y, A' = sinh y - sigma cosh y, both stable.
                let a = e + one_minus_sigma * y.sinh();
                let ad = -e + one_minus_sigma * y.cosh();
                let (c, s) = (y.cos(), y.sin());
                ShapeValue {
                    f: a - c + sigma * s,
                    d1: beta * (ad + s + sigma * c),
                    d2: beta * beta * (a + c - sigma * s),
                }
            }
            ModeShape::TorsionSine { k } => ShapeValue {
                f: (k * x).sin(),
                d1: k * (k * x).cos(),
                d2: -k * k * (k * x).sin(),
            },
            ModeShape::Support => ShapeValue {
                f: 0.0,
                d1: 0.0,
                d2: 0.0,
            },
        }
    }
}

fn mean_square(shape: &ModeShape) -> f64 {
    let g = crate::quadrature::GaussLegendre::new(96);
    g.integrate(|x| shape.eval(x).f.powi(2))
}

/// n-th positive root (n >= 1) of cos b cosh b = -1 (clamped–free beam).
pub fn clamped_free_root(n: usize) -> f64 {
    let mut b = (2.0 * n as f64 - 1.0) * PI / 2.0;
    for _ in 0..60 {
        // f = cos b + 1/cosh b keeps the magnitude bounded.
        let f = b.cos() + 1.0 / b.cosh();
        let d = -b.sin() - b.tanh() / b.cosh();
        let step = f / d;
        b -= step;
        if step.abs() < 1e-14 {
            break;
        }
    }
    b
}

/// n-th positive root (n >= 1) of tan b + tanh b = 0 (guided–free beam).
pub fn guided_free_root(n: usize) -> f64 {
    let mut b = (n as f64 - 0.25) * PI;
    for _ in 0..60 {
        let f = b.sin() + b.cos() * b.tanh();
        let d = b.cos() - b.sin() * b.tanh() + b.cos() / b.cosh().powi(2);
        let step = f / d;
        b -= step;
        if step.abs() < 1e-14 {
            break;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::GaussLegendre;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-12)
    }

    #[test]
    fn roots_match_the_spec_fixtures() {
        assert!(close(clamped_free_root(1), 1.8751, 1e-5));
        assert!(close(clamped_free_root(2), 4.69409, 1e-5));
        assert!(close(guided_free_root(1), 2.36502, 1e-5));
        assert!(close(guided_free_root(2), 5.4978, 1e-5));
        assert!(close(guided_free_root(3), 8.63938, 1e-5));
    }

    #[test]
    fn flap_shapes_match_fixtures() {
        // Spec appendix, to the printed 6 digits.
        let p0 = [1.0, -1.21564, 1.42238, -1.41386];
        let d1 = [0.0, 4.64728, 10.99524, 17.27876];
        for j in 0..4 {
            let m = ModeShape::flap(j);
            assert!(close(m.eval(0.0).f, p0[j], 2e-5), "psi_{j}(0)");
            assert!(close(m.eval(1.0).f, if j == 0 { 1.0 } else { 2.0 }, 1e-6));
            if j > 0 {
                assert!(close(m.eval(1.0).d1, d1[j], 2e-5), "psi_{j}'(1)");
                // Boundary conditions: guided root, free tip.
                assert!(m.eval(0.0).d1.abs() < 1e-9);
                assert!(m.eval(1.0).d2.abs() < 1e-7);
            }
        }
    }

    #[test]
    fn lag_shape_matches_fixtures_and_bcs() {
        let m = ModeShape::lag(0);
        let g = GaussLegendre::new(64);
        assert!(close(m.eval(1.0).f.abs(), 2.0, 1e-6));
        assert!(close(m.eval(1.0).d1.abs(), 2.75301, 1e-5));
        assert!(close(g.integrate(|x| m.eval(x).f.powi(2)), 1.0, 1e-9));
        assert!(close(g.integrate(|x| m.eval(x).d2.powi(2)), 12.36236, 1e-6));
        assert!(m.eval(0.0).f.abs() < 1e-12 && m.eval(0.0).d1.abs() < 1e-12);
    }

    #[test]
    fn high_modes_stay_accurate() {
        // A 12th clamped–free mode (beta ~ 36.9) must still be unit mean square and free at the tip.
        let g = GaussLegendre::new(160);
        let m = ModeShape::lag(11);
        assert!(close(g.integrate(|x| m.eval(x).f.powi(2)), 1.0, 1e-8));
        let f = ModeShape::flap(11);
        assert!(close(g.integrate(|x| f.eval(x).f.powi(2)), 1.0, 1e-8));
        assert!(f.eval(1.0).d2.abs() / f.beta().powi(2) < 1e-8);
    }
}
