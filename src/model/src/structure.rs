//! Modal structural matrices of the hanging, flexibly suspended wing (spec §3.3–3.7):
//! mass, linear stiffness (bending, torsion, gravity tension, root spring), damping, and the
//! single energy-consistent coupling array T_ijk.

use nalgebra::{DMatrix, DVector};

use crate::error::ModelError;
use crate::modes::{ModeKind, ModeShape};
use crate::params::{DampingModel, InertiaAssignment, ModelParams};
use crate::quadrature::GaussLegendre;

/// Generalized coordinates are ordered lag (V), flap (W), torsion (Phi).
#[derive(Debug, Clone)]
pub struct Structure {
    pub n_lag: usize,
    pub n_flap: usize,
    pub n_torsion: usize,
    pub shapes: Vec<ModeShape>,
    pub kinds: Vec<ModeKind>,
    pub mass: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    /// T_ijk = int v_i'' psi_j'' varphi_k, flattened as [(i * n_flap + j) * n_torsion + k].
    pub t_ijk: Vec<f64>,
    /// (EI2 - EI1) / L: multiplies T_ijk in every coupling term.
    pub coupling_n_m: f64,
}

impl Structure {
    pub fn n(&self) -> usize {
        self.n_lag + self.n_flap + self.n_torsion
    }
    pub fn lag_index(&self, i: usize) -> usize {
        i
    }
    pub fn flap_index(&self, j: usize) -> usize {
        self.n_lag + j
    }
    pub fn torsion_index(&self, k: usize) -> usize {
        self.n_lag + self.n_flap + k
    }

    pub fn assemble(p: &ModelParams) -> Result<Self, ModelError> {
        // The bi-beam's second mode, when on, is the last flap-family coordinate: it moves in
        // the flap direction, and the wing's flap coordinates already describe w(0).
        let support_mode = p.root.second_mode.is_some();
        let (nv, nt) = (p.basis.lag_modes, p.basis.torsion_modes);
        let nw = p.basis.flap_modes + usize::from(support_mode);
        let n = nv + nw + nt;
        let mut shapes = Vec::with_capacity(n);
        let mut kinds = Vec::with_capacity(n);
        for i in 0..nv {
            shapes.push(ModeShape::lag(i));
            kinds.push(ModeKind::Lag);
        }
        for j in 0..p.basis.flap_modes {
            shapes.push(ModeShape::flap(j));
            kinds.push(ModeKind::Flap);
        }
        if support_mode {
            shapes.push(ModeShape::Support);
            kinds.push(ModeKind::Flap);
        }
        for k in 0..nt {
            shapes.push(ModeShape::torsion(k));
            kinds.push(ModeKind::Torsion);
        }
        let g = GaussLegendre::new(p.basis.quadrature_points);
        // Tabulate every shape at the quadrature nodes once.
        let tab: Vec<Vec<_>> = shapes
            .iter()
            .map(|s| g.nodes.iter().map(|&x| s.eval(x)).collect())
            .collect();
        let integ = |f: &dyn Fn(usize) -> f64| -> f64 {
            (0..g.nodes.len()).map(|q| g.weights[q] * f(q)).sum()
        };

        let w = &p.wing;
        let l = w.span_m;
        let m = w.mass_per_length_kg_per_m;
        let tip = &p.tip;
        let (j_lag, j_flap) = match tip.inertia_assignment {
            InertiaAssignment::Physical => (tip.inertia_z_kg_m2, tip.inertia_y_kg_m2),
            InertiaAssignment::Printed => (tip.inertia_y_kg_m2, tip.inertia_z_kg_m2),
        };
        let grav = p.gravity_mps2;
        let mut mass = DMatrix::zeros(n, n);
        let mut stiff = DMatrix::zeros(n, n);
        let tip_vals: Vec<_> = shapes.iter().map(|s| s.eval(1.0)).collect();
        let root_vals: Vec<_> = shapes.iter().map(|s| s.eval(0.0)).collect();

        for a in 0..n {
            for b in 0..n {
                let (ka, kb) = (kinds[a], kinds[b]);
                let (ta, tb) = (&tab[a], &tab[b]);
                let (mm, kk) = match (ka, kb) {
                    (ModeKind::Lag, ModeKind::Lag) => {
                        let mm = m * l.powi(3) * integ(&|q| ta[q].f * tb[q].f)
                            + l * l * tip.mass_kg * tip_vals[a].f * tip_vals[b].f
                            + j_lag * tip_vals[a].d1 * tip_vals[b].d1;
                        let kk = w.ei_lag_n_m2 / l * integ(&|q| ta[q].d2 * tb[q].d2)
                            + gravity_tension(grav, m, l, tip.mass_kg, &g, ta, tb);
                        (mm, kk)
                    }
                    (ModeKind::Flap, ModeKind::Flap) => {
                        let mm = m * l.powi(3) * integ(&|q| ta[q].f * tb[q].f)
                            + l * l * tip.mass_kg * tip_vals[a].f * tip_vals[b].f
                            + j_flap * tip_vals[a].d1 * tip_vals[b].d1
                            + l * l * p.root.socket_mass_kg * root_vals[a].f * root_vals[b].f;
                        let kk = w.ei_flap_n_m2 / l * integ(&|q| ta[q].d2 * tb[q].d2)
                            + gravity_tension(grav, m, l, tip.mass_kg, &g, ta, tb)
                            + l * l * p.root.kr_n_per_m * root_vals[a].f * root_vals[b].f;
                        (mm, kk)
                    }
                    (ModeKind::Flap, ModeKind::Torsion) | (ModeKind::Torsion, ModeKind::Flap) => {
                        let s = m * w.cg_ahead_of_ea_m * l * l * integ(&|q| ta[q].f * tb[q].f);
                        (s, 0.0)
                    }
                    (ModeKind::Torsion, ModeKind::Torsion) => {
                        let mm = w.pitch_inertia_kg_m * l * integ(&|q| ta[q].f * tb[q].f)
                            + tip.inertia_x_kg_m2 * tip_vals[a].f * tip_vals[b].f;
                        let kk = w.gj_n_m2 / l * integ(&|q| ta[q].d1 * tb[q].d1);
                        (mm, kk)
                    }
                    _ => (0.0, 0.0),
                };
                mass[(a, b)] = mm;
                stiff[(a, b)] = kk;
            }
        }

        if let Some(m2) = &p.root.second_mode {
            add_second_bibeam_mode(p, m2, nv + nw - 1, &root_vals, &mut mass, &mut stiff);
        }

        let mut t_ijk = vec![0.0; nv * nw * nt];
        for i in 0..nv {
            for j in 0..nw {
                for k in 0..nt {
                    let (ti, tj, tk) = (&tab[i], &tab[nv + j], &tab[nv + nw + k]);
                    t_ijk[(i * nw + j) * nt + k] = integ(&|q| ti[q].d2 * tj[q].d2 * tk[q].f);
                }
            }
        }

        let mut s = Structure {
            n_lag: nv,
            n_flap: nw,
            n_torsion: nt,
            shapes,
            kinds,
            mass,
            stiffness: stiff,
            damping: DMatrix::zeros(n, n),
            t_ijk,
            coupling_n_m: if p.nonlinear_structure {
                (w.ei_lag_n_m2 - w.ei_flap_n_m2) / l
            } else {
                0.0
            },
        };
        s.damping = match p.damping {
            DampingModel::Paper => s.paper_damping(p, &g, &tab),
            DampingModel::Coupled => s.coupled_damping(p)?,
        };
        Ok(s)
    }

    /// 2 xi omega_i m_i with the bare-beam modal mass and frequency (the paper's literal form):
    /// the rigid mode gets none, and the tip-loaded torsion mode about a quarter of the
    /// intended damping — which is what reproduces the paper's flutter mechanism.
    fn paper_damping(
        &self,
        p: &ModelParams,
        g: &GaussLegendre,
        tab: &[Vec<crate::modes::ShapeValue>],
    ) -> DMatrix<f64> {
        let n = self.n();
        let w = &p.wing;
        let l = w.span_m;
        let m = w.mass_per_length_kg_per_m;
        let integ = |f: &dyn Fn(usize) -> f64| -> f64 {
            (0..g.nodes.len()).map(|q| g.weights[q] * f(q)).sum()
        };
        let mut c = DMatrix::zeros(n, n);
        for a in 0..n {
            if matches!(self.shapes[a], ModeShape::Support) {
                // Its own modal damping, on its own (modal) coordinate.
                if let Some(m2) = &p.root.second_mode {
                    let omega = 2.0 * std::f64::consts::PI * m2.frequency_hz;
                    c[(a, a)] = 2.0 * m2.damping_ratio * omega * m2.modal_mass_kg;
                }
                continue;
            }
            let t = &tab[a];
            let (mi, ki, xi) = match self.kinds[a] {
                ModeKind::Lag => (
                    m * l.powi(3) * integ(&|q| t[q].f * t[q].f),
                    w.ei_lag_n_m2 / l * integ(&|q| t[q].d2 * t[q].d2),
                    w.damping_ratio_lag,
                ),
                ModeKind::Flap => (
                    m * l.powi(3) * integ(&|q| t[q].f * t[q].f),
                    w.ei_flap_n_m2 / l * integ(&|q| t[q].d2 * t[q].d2),
                    w.damping_ratio_flap,
                ),
                ModeKind::Torsion => (
                    w.pitch_inertia_kg_m * l * integ(&|q| t[q].f * t[q].f),
                    w.gj_n_m2 / l * integ(&|q| t[q].d1 * t[q].d1),
                    w.damping_ratio_torsion,
                ),
            };
            let omega = (ki / mi).max(0.0).sqrt();
            c[(a, a)] = 2.0 * xi * omega * mi;
        }
        c
    }

    /// C = M Phi diag(2 xi_r omega_r) Phi^T M on the in-vacuo coupled modes (spec §3.7),
    /// with xi_r chosen by the family that holds most of each mode's kinetic energy.
    fn coupled_damping(&self, p: &ModelParams) -> Result<DMatrix<f64>, ModelError> {
        let modes = normal_modes(&self.mass, &self.stiffness, &self.kinds)?;
        let n = self.n();
        let mut diag = DMatrix::zeros(n, n);
        for (r, md) in modes.iter().enumerate() {
            let xi = match md.kind {
                ModeKind::Flap => p.wing.damping_ratio_flap,
                ModeKind::Lag => p.wing.damping_ratio_lag,
                ModeKind::Torsion => p.wing.damping_ratio_torsion,
            };
            diag[(r, r)] = 2.0 * xi * md.omega_rad_s;
        }
        let mut phi = DMatrix::zeros(n, n);
        for (r, md) in modes.iter().enumerate() {
            phi.set_column(r, &md.shape);
        }
        let mp = &self.mass * &phi;
        Ok(&mp * diag * mp.transpose())
    }

    /// Potential energy of the flap–lag–torsion coupling, kappa sum T_ijk V_i W_j Phi_k.
    pub fn coupling_energy(&self, q: &[f64]) -> f64 {
        let (nv, nw, nt) = (self.n_lag, self.n_flap, self.n_torsion);
        let mut e = 0.0;
        for i in 0..nv {
            for j in 0..nw {
                for k in 0..nt {
                    e += self.t_ijk[(i * nw + j) * nt + k] * q[i] * q[nv + j] * q[nv + nw + k];
                }
            }
        }
        self.coupling_n_m * e
    }

    /// Gradient of the coupling energy: the nonlinear internal force of each equation.
    pub fn coupling_force(&self, q: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        let kappa = self.coupling_n_m;
        if kappa == 0.0 {
            return;
        }
        let (nv, nw, nt) = (self.n_lag, self.n_flap, self.n_torsion);
        for i in 0..nv {
            for j in 0..nw {
                for k in 0..nt {
                    let t = kappa * self.t_ijk[(i * nw + j) * nt + k];
                    let (v, w, f) = (q[i], q[nv + j], q[nv + nw + k]);
                    out[i] += t * w * f;
                    out[nv + j] += t * v * f;
                    out[nv + nw + k] += t * v * w;
                }
            }
        }
    }

    /// Tangent stiffness of the coupling about q (its Hessian), for linearisation.
    pub fn coupling_tangent(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.n();
        let mut h = DMatrix::zeros(n, n);
        let kappa = self.coupling_n_m;
        let (nv, nw, nt) = (self.n_lag, self.n_flap, self.n_torsion);
        for i in 0..nv {
            for j in 0..nw {
                for k in 0..nt {
                    let t = kappa * self.t_ijk[(i * nw + j) * nt + k];
                    let (a, b, c) = (i, nv + j, nv + nw + k);
                    h[(a, b)] += t * q[c];
                    h[(b, a)] += t * q[c];
                    h[(a, c)] += t * q[b];
                    h[(c, a)] += t * q[b];
                    h[(b, c)] += t * q[a];
                    h[(c, b)] += t * q[a];
                }
            }
        }
        h
    }
}

/// Tension stiffening of the hanging wing, T(x) = g [m (L - x) + M] (spec §3.4).
fn gravity_tension(
    grav: f64,
    m: f64,
    l: f64,
    tip_mass: f64,
    g: &GaussLegendre,
    ta: &[crate::modes::ShapeValue],
    tb: &[crate::modes::ShapeValue],
) -> f64 {
    if grav == 0.0 {
        return 0.0;
    }
    let mut distributed = 0.0;
    let mut tip = 0.0;
    for q in 0..g.nodes.len() {
        let s = ta[q].d1 * tb[q].d1 * g.weights[q];
        distributed += (1.0 - g.nodes[q]) * s;
        tip += s;
    }
    grav * (m * l * l * distributed + tip_mass * l * tip)
}

/// One in-vacuo normal mode: mass-normalised shape and the family holding most of its
/// kinetic energy.
#[derive(Debug, Clone)]
pub struct NormalMode {
    pub omega_rad_s: f64,
    pub kind: ModeKind,
    pub shape: DVector<f64>,
    /// Kinetic-energy fractions (flap, lag, torsion).
    pub energy_fractions: [f64; 3],
}

/// Generalized symmetric eigenproblem K x = w^2 M x by Cholesky reduction, sorted by frequency.
pub fn normal_modes(
    mass: &DMatrix<f64>,
    stiffness: &DMatrix<f64>,
    kinds: &[ModeKind],
) -> Result<Vec<NormalMode>, ModelError> {
    let chol = mass.clone().cholesky().ok_or(ModelError::SingularMass)?;
    let lmat = chol.l();
    let linv = lmat.clone().try_inverse().ok_or(ModelError::SingularMass)?;
    let a = &linv * stiffness * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = a.symmetric_eigen();
    let mut out: Vec<NormalMode> = (0..eig.eigenvalues.len())
        .map(|r| {
            let y = eig.eigenvectors.column(r).into_owned();
            let x = linv.transpose() * y;
            let fr = energy_fractions(mass, &x, kinds);
            NormalMode {
                omega_rad_s: eig.eigenvalues[r].max(0.0).sqrt(),
                kind: dominant(fr),
                shape: x,
                energy_fractions: fr,
            }
        })
        .collect();
    out.sort_by(|a, b| a.omega_rad_s.total_cmp(&b.omega_rad_s));
    Ok(out)
}

/// Share of x^T M x carried by each family's rows (flap, lag, torsion).
pub fn energy_fractions(mass: &DMatrix<f64>, x: &DVector<f64>, kinds: &[ModeKind]) -> [f64; 3] {
    let mx = mass * x;
    let mut e = [0.0; 3];
    for (r, kind) in kinds.iter().enumerate() {
        let slot = match kind {
            ModeKind::Flap => 0,
            ModeKind::Lag => 1,
            ModeKind::Torsion => 2,
        };
        e[slot] += x[r] * mx[r];
    }
    let total: f64 = e
        .iter()
        .map(|v| v.abs())
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    e.map(|v| v.abs() / total)
}

pub fn dominant(fr: [f64; 3]) -> ModeKind {
    let mut best = (ModeKind::Flap, fr[0]);
    if fr[1] > best.1 {
        best = (ModeKind::Lag, fr[1]);
    }
    if fr[2] > best.1 {
        best = (ModeKind::Torsion, fr[2]);
    }
    best.0
}

/// Couples the bi-beam's second mode r2 (index `r`) to the wing. In the support's own modal
/// coordinates the energies are 1/2 Mr r1'^2 + 1/2 mu2 r2'^2 and 1/2 kr r1^2 + 1/2 mu2 w2^2 r2^2
/// (the first mode reduced to Mr and kr exactly as without r2); the wing sees the socket at
/// w(0) = r1 + r2, so r1 = w(0) - r2 with w(0) = L sum psi_j(0) W_j.
fn add_second_bibeam_mode(
    p: &ModelParams,
    m2: &crate::params::BibeamSecondMode,
    r: usize,
    root_vals: &[crate::modes::ShapeValue],
    mass: &mut DMatrix<f64>,
    stiff: &mut DMatrix<f64>,
) {
    let l = p.wing.span_m;
    let (mr, kr) = (p.root.socket_mass_kg, p.root.kr_n_per_m);
    let omega2 = 2.0 * std::f64::consts::PI * m2.frequency_hz;
    for (a, v) in root_vals.iter().enumerate() {
        if a == r || v.f == 0.0 {
            continue;
        }
        mass[(a, r)] = -mr * l * v.f;
        mass[(r, a)] = -mr * l * v.f;
        stiff[(a, r)] = -kr * l * v.f;
        stiff[(r, a)] = -kr * l * v.f;
    }
    mass[(r, r)] = mr + m2.modal_mass_kg;
    stiff[(r, r)] = kr + m2.modal_mass_kg * omega2 * omega2;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spec appendix fixture: 6x6 mass and stiffness at kr = 22.7625 with gravity.
    #[test]
    fn matrices_match_appendix_fixture() {
        let p = ModelParams::duke_hale();
        let s = Structure::assemble(&p).expect("assemble");
        #[rustfmt::skip]
        let m_ref: [f64; 36] = [
            5.51596e-02, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 7.30977e-02, -3.56214e-02, 7.61538e-02, -4.40199e-02, 1.61162e-05,
            0.0, -3.56214e-02, 1.17179e-01, -4.14732e-02, 1.04625e-01, 7.23202e-06,
            0.0, 7.61538e-02, -4.14732e-02, 1.40321e-01, -5.33711e-02, -2.77271e-06,
            0.0, -4.40199e-02, 1.04625e-01, -5.33711e-02, 1.39359e-01, 5.85445e-07,
            0.0, 1.61162e-05, 7.23202e-06, -2.77271e-06, 5.85445e-07, 8.42600e-05,
        ];
        #[rustfmt::skip]
        let k_ref: [f64; 36] = [
            5.57758e+02, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 4.75809e+00, -5.78414e+00, 6.76781e+00, -6.72727e+00, 0.0,
            0.0, -5.78414e+00, 6.21643e+01, -7.57918e+00, 9.87983e+00, 0.0,
            0.0, 6.76781e+00, -7.57918e+00, 1.51736e+03, -1.03105e+01, 0.0,
            0.0, -6.72727e+00, 9.87983e+00, -1.03105e+01, 9.14267e+03, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 3.17869e+00,
        ];
        // The fixture is printed to 6 significant digits, so 1e-6 relative is the agreement of
        // the printed digits (half an ulp of the 6th digit is up to 1e-5 relative).
        for r in 0..6 {
            for c in 0..6 {
                for (name, got, want) in [
                    ("M", s.mass[(r, c)], m_ref[r * 6 + c]),
                    ("K", s.stiffness[(r, c)], k_ref[r * 6 + c]),
                ] {
                    let tol = 6e-6 * want.abs() + 1e-12;
                    assert!(
                        (got - want).abs() <= tol,
                        "{name}[{r},{c}] = {got:e}, fixture {want:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn coupling_array_matches_fixture_and_is_conservative() {
        let s = Structure::assemble(&ModelParams::duke_hale()).expect("assemble");
        let want: [f64; 4] = [0.0, 6.23053, 16.25392, -17.21793];
        for (j, w) in want.iter().enumerate() {
            // Lag mode sign convention may differ from the fixture's; compare magnitudes and
            // the sign pattern relative to j = 1.
            let got = s.t_ijk[j];
            assert!(
                (got.abs() - w.abs()).abs() < 2e-5 * w.abs().max(1.0),
                "T_1{j}1 = {got}"
            );
            // One convention for the whole row: each sign agrees with the fixture's exactly
            // when the j = 1 entry's does.
            if j > 1 {
                let flip_1 = (s.t_ijk[1] * want[1]).signum();
                assert_eq!(
                    (got * w).signum(),
                    flip_1,
                    "T_1{j}1 = {got} against {w}: the sign pattern differs from the fixture's"
                );
            }
        }
        // Gradient of the energy equals the force (finite differences).
        let q = [0.01, 0.02, -0.01, 0.005, 0.002, 0.03];
        let mut f = [0.0; 6];
        s.coupling_force(&q, &mut f);
        for a in 0..6 {
            let h = 1e-7;
            let mut qp = q;
            let mut qm = q;
            qp[a] += h;
            qm[a] -= h;
            let g = (s.coupling_energy(&qp) - s.coupling_energy(&qm)) / (2.0 * h);
            assert!((g - f[a]).abs() < 1e-8, "dE/dq{a} = {g}, force {}", f[a]);
        }
    }
}
