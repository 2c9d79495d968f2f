//! The bi-beam root support beyond its first mode (paper Eq. 3, spec §3.6 "optional
//! extension"): the two leaves as one Euler–Bernoulli beam, clamped at the far end and guided
//! at the socket (slope zero), carrying the socket mass Mr.
//!
//! The paper keeps only the first mode, reduced to kr and Mr. Its second mode (27.8 Hz at
//! l = 0.297 m) sits next to the wing's 25 Hz flap mode and is what the authors blame for the
//! poor 25 Hz correlation, so the truth plant can carry it. Modes come from a Hermite finite
//! element model rather than the paper's Rayleigh–Ritz series: the same beam, with
//! convergence that does not depend on choosing comparison functions.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::ModelError;

/// Elements along the bi-beam: the second mode converges to 1e-5 relative well before this.
const ELEMENTS: usize = 24;

/// The bi-beam and socket, as built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bibeam {
    /// Bending stiffness of both leaves together.
    pub ei_n_m2: f64,
    /// Mass per length of both leaves together.
    pub mass_per_length_kg_per_m: f64,
    pub length_m: f64,
    pub socket_mass_kg: f64,
}

/// One mode of bi-beam plus socket (no wing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BibeamMode {
    pub frequency_hz: f64,
    /// Modal mass with the shape scaled to unit socket displacement: the mass that, moving
    /// with the socket, has this mode's kinetic energy.
    pub modal_mass_kg: f64,
}

impl Bibeam {
    /// The first `count` modes, lowest first.
    pub fn modes(&self, count: usize) -> Result<Vec<BibeamMode>, ModelError> {
        let checks = [
            ("root.bibeam_ei_n_m2", self.ei_n_m2),
            (
                "root.bibeam_mass_per_length_kg_per_m",
                self.mass_per_length_kg_per_m,
            ),
            ("root.bibeam_length_m", self.length_m),
            ("root.socket_mass_kg", self.socket_mass_kg),
        ];
        for (name, v) in checks {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::param(name, v, "a positive finite value"));
            }
        }
        let (k, m) = self.matrices();
        let chol = m.clone().cholesky().ok_or(ModelError::SingularMass)?;
        let l_inv = chol.l().try_inverse().ok_or(ModelError::SingularMass)?;
        let a = &l_inv * &k * l_inv.transpose();
        let eig = SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let socket = k.nrows() - 1;
        let mut out = Vec::with_capacity(count);
        for &i in order.iter().take(count) {
            let lambda = eig.eigenvalues[i];
            // Mass-normalised shape phi = L^-T y, so phi^T M phi = 1.
            let phi = l_inv.transpose() * eig.eigenvectors.column(i);
            let at_socket = phi[socket];
            if lambda <= 0.0 || at_socket.abs() < 1e-12 {
                return Err(ModelError::param(
                    "root.bibeam_length_m",
                    self.length_m,
                    "a bi-beam whose modes move the socket",
                ));
            }
            out.push(BibeamMode {
                frequency_hz: lambda.sqrt() / (2.0 * std::f64::consts::PI),
                modal_mass_kg: 1.0 / (at_socket * at_socket),
            });
        }
        Ok(out)
    }

    /// Stiffness and mass over the free degrees of freedom: (w, theta) at the inner nodes,
    /// then w at the socket (its slope is held at zero by the guide).
    fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let h = self.length_m / ELEMENTS as f64;
        let (ei, mu) = (self.ei_n_m2, self.mass_per_length_kg_per_m);
        let ke = [
            [12.0, 6.0 * h, -12.0, 6.0 * h],
            [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
            [-12.0, -6.0 * h, 12.0, -6.0 * h],
            [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
        ];
        let me = [
            [156.0, 22.0 * h, 54.0, -13.0 * h],
            [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
            [54.0, 13.0 * h, 156.0, -22.0 * h],
            [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
        ];
        let (kf, mf) = (ei / h.powi(3), mu * h / 420.0);
        // Global DOF 2i is w at node i, 2i + 1 its slope; node 0 is clamped, the last node's
        // slope is guided: both are dropped.
        let last = 2 * ELEMENTS;
        let free = |g: usize| -> Option<usize> {
            if g < 2 || g == last + 1 {
                None
            } else {
                Some(g - 2)
            }
        };
        let nf = last - 1;
        let mut k = DMatrix::zeros(nf, nf);
        let mut m = DMatrix::zeros(nf, nf);
        for e in 0..ELEMENTS {
            let dofs = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3];
            for (a, &ga) in dofs.iter().enumerate() {
                let Some(ra) = free(ga) else { continue };
                for (b, &gb) in dofs.iter().enumerate() {
                    let Some(rb) = free(gb) else { continue };
                    k[(ra, rb)] += kf * ke[a][b];
                    m[(ra, rb)] += mf * me[a][b];
                }
            }
        }
        m[(nf - 1, nf - 1)] += self.socket_mass_kg;
        (k, m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spec §3.6: EI_total = 0.0544 N m^2 reproduces the paper's 1.708 Hz first mode at
    /// l = 0.297 m and gives 27.35 / 74.7 Hz above it (two 4.445 cm x 0.5 mm aluminium leaves,
    /// 0.120 kg/m). Tolerance 1 %: the spec's own figures are rounded to 3–4 digits.
    #[test]
    fn reproduces_the_spec_frequencies_at_the_softest_support() {
        let b = Bibeam {
            ei_n_m2: 0.0544,
            mass_per_length_kg_per_m: 2.0 * 2700.0 * 0.04445 * 0.0005,
            length_m: 0.297,
            socket_mass_kg: 0.2027,
        };
        let m = b.modes(3).expect("modes");
        for (got, want) in m.iter().zip([1.708, 27.35, 74.7]) {
            let rel = (got.frequency_hz - want).abs() / want;
            assert!(rel < 0.01, "{} Hz vs {want} Hz", got.frequency_hz);
        }
        // First mode: the socket carries nearly all the kinetic energy (Mr >> m_sk, paper).
        assert!(m[0].modal_mass_kg > 0.2027 && m[0].modal_mass_kg < 0.25);
        // Second mode: the leaves move far more than the socket.
        assert!(m[1].modal_mass_kg > 1.0, "{}", m[1].modal_mass_kg);
    }

    #[test]
    fn bad_dimensions_name_the_parameter() {
        let b = Bibeam {
            ei_n_m2: 0.0544,
            mass_per_length_kg_per_m: 0.12,
            length_m: 0.0,
            socket_mass_kg: 0.2027,
        };
        let e = b.modes(2).expect_err("zero length");
        assert!(e.to_string().contains("bibeam_length_m"), "{e}");
    }
}
