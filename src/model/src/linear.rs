//! Dynamic perturbation analysis about the static equilibrium (paper Eq. 9): natural
//! frequencies with the aerodynamics off, and the flutter boundary by a speed sweep with root
//! tracking.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use crate::error::ModelError;
use crate::gust::GustInput;
use crate::modes::ModeKind;
use crate::params::ModelParams;
use crate::statics::{jacobian_at, static_equilibrium};
use crate::structure::{Structure, dominant, normal_modes};
use crate::system::{Flow, Model};

#[derive(Debug, Clone, Serialize)]
pub struct NaturalMode {
    pub frequency_hz: f64,
    pub kind: ModeKind,
    /// Kinetic-energy shares (flap, lag, torsion).
    pub energy_fractions: [f64; 3],
}

/// In-vacuo natural frequencies about the hanging wing's static state (aero off), sorted.
/// With the aerodynamics off and no gust the static state is the undeformed wing under gravity
/// tension, so the coupling's tangent stiffness vanishes and K is the linear stiffness.
pub fn natural_modes(params: &ModelParams) -> Result<Vec<NaturalMode>, ModelError> {
    params.validate()?;
    let s = Structure::assemble(params)?;
    let modes = normal_modes(&s.mass, &s.stiffness, &s.kinds)?;
    Ok(modes
        .into_iter()
        .map(|m| NaturalMode {
            frequency_hz: m.omega_rad_s / (2.0 * std::f64::consts::PI),
            kind: m.kind,
            energy_fractions: m.energy_fractions,
        })
        .collect())
}

/// One root of the linearised system.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Root {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    #[serde(skip)]
    pub lambda: Complex<f64>,
}

impl Root {
    pub fn from_lambda(l: Complex<f64>) -> Self {
        let mag = l.norm().max(f64::MIN_POSITIVE);
        Root {
            frequency_hz: l.im.abs() / (2.0 * std::f64::consts::PI),
            damping_ratio: -l.re / mag,
            lambda: l,
        }
    }
}

/// Eigenvalues, equilibrium state and Jacobian at one flow condition.
pub type LinearPoint = (Vec<Complex<f64>>, Vec<f64>, DMatrix<f64>);

/// Eigenvalues of the Jacobian at the static equilibrium for one flow condition.
pub fn linear_roots(
    params: &ModelParams,
    flow: Flow,
    start: Option<&[f64]>,
) -> Result<LinearPoint, ModelError> {
    let mut m = Model::new(params.clone(), flow, GustInput::none())?;
    if let Some(x) = start {
        m.set_state(x)?;
    }
    let eq = static_equilibrium(&m)?;
    let j = jacobian_at(&mut m, &eq.state);
    let ev = eigenvalues(&j).ok_or_else(|| ModelError::NoEquilibrium {
        airspeed_mps: flow.airspeed_mps,
        reason: "the eigenvalue iteration of the linearised system did not converge".into(),
    })?;
    Ok((ev, eq.state, j))
}

/// Eigenvalues of a real matrix. The Jacobian mixes modal amplitudes with aerodynamic
/// circulations (entries from 1e-3 to 1e5), so it is balanced first; an unbalanced QR
/// iteration may never converge on it. Iterations are bounded so a bad matrix is an error,
/// not a hang.
pub fn eigenvalues(j: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let mut b = j.clone();
    nalgebra::linalg::balancing::balance_parlett_reinsch(&mut b);
    for eps in [1e-15, 1e-13, 1e-11] {
        if let Some(s) = nalgebra::linalg::Schur::try_new(b.clone(), eps, 50_000) {
            return Some(s.complex_eigenvalues().iter().copied().collect());
        }
    }
    None
}

#[derive(Debug, Clone, Serialize)]
pub struct TrackedPoint {
    pub airspeed_mps: f64,
    pub roots: Vec<Root>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FlutterResult {
    pub flutter_speed_mps: Option<f64>,
    pub flutter_frequency_hz: Option<f64>,
    /// Kinetic-energy shares (flap, lag, torsion) of the root that goes unstable.
    pub flutter_mode_energy_fractions: Option<[f64; 3]>,
    pub flutter_mode_kind: Option<ModeKind>,
    /// First speed where a real root crosses into the right half plane (static divergence).
    pub divergence_speed_mps: Option<f64>,
    /// Tracked structural roots along the sweep.
    pub sweep: Vec<TrackedPoint>,
}

/// Oscillatory roots that belong to the structure (aero lag states are real or heavily damped).
const MAX_TRACK_HZ: f64 = 120.0;
const MIN_OSC_HZ: f64 = 0.2;
/// The ONERA stall states are decoupled in attached flow and appear as roots with damping
/// ratio ~0.83; structural roots of interest are far less damped.
const MAX_TRACK_DAMPING: f64 = 0.6;
/// A failed equilibrium halves the speed step down to du / 16 before it counts as divergence.
const MAX_STEP_HALVINGS: f64 = 16.0;

fn oscillatory(ev: &[Complex<f64>]) -> Vec<Complex<f64>> {
    let mut v: Vec<_> = ev
        .iter()
        .copied()
        .filter(|l| {
            let f = l.im / (2.0 * std::f64::consts::PI);
            f > MIN_OSC_HZ && f < MAX_TRACK_HZ && -l.re / l.norm() < MAX_TRACK_DAMPING
        })
        .collect();
    v.sort_by(|a, b| a.im.total_cmp(&b.im));
    v
}

fn nearest(pool: &[Complex<f64>], target: Complex<f64>, used: &[bool]) -> Option<usize> {
    pool.iter()
        .enumerate()
        .filter(|(i, _)| !used[*i])
        .min_by(|a, b| (a.1 - target).norm().total_cmp(&(b.1 - target).norm()))
        .map(|(i, _)| i)
}

/// Speed sweep from u_min to u_max in steps of du, tracking each structural root by continuity;
/// the crossing is refined by bisection on the tracked root's real part.
pub fn flutter_sweep(
    params: &ModelParams,
    theta0_rad: f64,
    u_min_mps: f64,
    u_max_mps: f64,
    du_mps: f64,
) -> Result<FlutterResult, ModelError> {
    if !(u_min_mps >= 0.0 && u_max_mps > u_min_mps && du_mps > 0.0) {
        return Err(ModelError::param(
            "u_max_mps",
            u_max_mps,
            "u_min_mps >= 0, u_max_mps > u_min_mps and a positive step",
        ));
    }
    let mut result = FlutterResult {
        flutter_speed_mps: None,
        flutter_frequency_hz: None,
        flutter_mode_energy_fractions: None,
        flutter_mode_kind: None,
        divergence_speed_mps: None,
        sweep: Vec::new(),
    };
    let mut u = u_min_mps.max(0.5);
    let mut state: Option<Vec<f64>> = None;
    // The equilibrium at `prev_u`, where the sweep was last stable: divergence bisects from it.
    let mut prev_state: Option<Vec<f64>> = None;
    let mut tracked: Vec<Complex<f64>> = Vec::new();
    let mut prev_u = u;
    let mut prev_real_max = f64::NEG_INFINITY;
    let mut step = du_mps;
    while u <= u_max_mps + 1e-9 {
        let flow = Flow {
            airspeed_mps: u,
            theta0_rad,
        };
        let (ev, eq, _) = match linear_roots(params, flow, state.as_deref()) {
            Ok(r) => r,
            // Past a static divergence the equilibrium ceases to exist: stop the sweep there.
            // But past flutter the time-marching fallback of the statics diverges too, so a
            // failure right after a good speed may be a flutter crossing the step jumped over
            // (large static deflection at theta0 = 2 deg): close in on it first.
            Err(ModelError::NoEquilibrium { .. }) | Err(ModelError::Diverged { .. }) => {
                if !result.sweep.is_empty() && step > du_mps / MAX_STEP_HALVINGS {
                    step *= 0.5;
                    u = prev_u + step;
                    continue;
                }
                if result.divergence_speed_mps.is_none() {
                    result.divergence_speed_mps = Some(if result.sweep.is_empty() {
                        u
                    } else {
                        bisect_divergence(params, theta0_rad, prev_u, u, state.clone())
                    });
                }
                break;
            }
            Err(e) => return Err(e),
        };
        state = Some(eq);
        let osc = oscillatory(&ev);
        if tracked.is_empty() {
            tracked = osc.clone();
        } else {
            let mut used = vec![false; osc.len()];
            for t in tracked.iter_mut() {
                if let Some(i) = nearest(&osc, *t, &used) {
                    used[i] = true;
                    *t = osc[i];
                }
            }
        }
        let real_root_max = ev
            .iter()
            .filter(|l| l.im.abs() < 1e-9)
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        if real_root_max > 0.0 && result.divergence_speed_mps.is_none() {
            result.divergence_speed_mps = Some(if result.sweep.is_empty() {
                u
            } else {
                bisect_divergence(params, theta0_rad, prev_u, u, prev_state.clone())
            });
        }
        result.sweep.push(TrackedPoint {
            airspeed_mps: u,
            roots: tracked.iter().map(|l| Root::from_lambda(*l)).collect(),
        });
        let (imax, real_max) = tracked
            .iter()
            .enumerate()
            .map(|(i, l)| (i, l.re))
            .fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        if real_max > 0.0 && result.flutter_speed_mps.is_none() {
            if prev_real_max.is_finite() {
                let (uf, lam, x, j) = bisect(params, theta0_rad, prev_u, u, tracked[imax])?;
                let fr = mode_energy(params, &j, &x, lam)?;
                result.flutter_speed_mps = Some(uf);
                result.flutter_frequency_hz = Some(lam.im.abs() / (2.0 * std::f64::consts::PI));
                result.flutter_mode_energy_fractions = Some(fr);
                result.flutter_mode_kind = Some(dominant(fr));
            } else {
                // Unstable already at the first speed: report that speed honestly.
                result.flutter_speed_mps = Some(u);
                result.flutter_frequency_hz = Some(tracked[imax].im / (2.0 * std::f64::consts::PI));
            }
            break;
        }
        prev_real_max = real_max;
        prev_u = u;
        prev_state = state.clone();
        u += step;
    }
    Ok(result)
}

/// The static divergence speed between a stable `lo` and a diverged `hi`, to 1e-3 m/s: the
/// first speed with a real root in the right half plane or no static equilibrium at all (the
/// fold), so that its order against the flutter speed is right (the grid alone put it at
/// 68.0 m/s, after a flutter at 67.91, where it is at 67.53). `state` is the equilibrium at
/// `lo`, the warm start a fold needs. Returns the diverged side.
fn bisect_divergence(
    params: &ModelParams,
    theta0_rad: f64,
    mut lo: f64,
    mut hi: f64,
    mut state: Option<Vec<f64>>,
) -> f64 {
    while hi - lo > 1e-3 {
        let mid = 0.5 * (lo + hi);
        let flow = Flow {
            airspeed_mps: mid,
            theta0_rad,
        };
        match linear_roots(params, flow, state.as_deref()) {
            Ok((ev, eq, _)) => {
                if ev.iter().any(|l| l.im.abs() < 1e-9 && l.re > 0.0) {
                    hi = mid;
                } else {
                    lo = mid;
                    state = Some(eq);
                }
            }
            Err(ModelError::NoEquilibrium { .. }) | Err(ModelError::Diverged { .. }) => hi = mid,
            // Anything else says nothing about divergence: keep the bracket found so far.
            Err(_) => break,
        }
    }
    hi
}

type Crossing = (f64, Complex<f64>, Vec<f64>, DMatrix<f64>);

fn bisect(
    params: &ModelParams,
    theta0_rad: f64,
    mut lo: f64,
    mut hi: f64,
    mut root: Complex<f64>,
) -> Result<Crossing, ModelError> {
    let mut best = None;
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        let (ev, x, j) = linear_roots(
            params,
            Flow {
                airspeed_mps: mid,
                theta0_rad,
            },
            None,
        )?;
        let osc = oscillatory(&ev);
        let used = vec![false; osc.len()];
        let Some(i) = nearest(&osc, root, &used) else {
            break;
        };
        root = osc[i];
        if root.re > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        best = Some((mid, root, x, j));
        if hi - lo < 1e-4 {
            break;
        }
    }
    best.ok_or_else(|| ModelError::NoEquilibrium {
        airspeed_mps: hi,
        reason: "flutter bisection lost the root".into(),
    })
}

/// Energy shares of the eigenvector of lambda (inverse iteration on J - lambda I).
fn mode_energy(
    params: &ModelParams,
    j: &DMatrix<f64>,
    _x: &[f64],
    lambda: Complex<f64>,
) -> Result<[f64; 3], ModelError> {
    let s = Structure::assemble(params)?;
    let n = s.n();
    let nx = j.nrows();
    let shift = lambda * Complex::new(1.0 + 1e-9, 1e-9);
    let a = DMatrix::from_fn(nx, nx, |r, c| {
        Complex::new(j[(r, c)], 0.0)
            - if r == c {
                shift
            } else {
                Complex::new(0.0, 0.0)
            }
    });
    let lu = a.lu();
    let mut v = DVector::from_element(nx, Complex::new(1.0, 0.0));
    for _ in 0..4 {
        if let Some(w) = lu.solve(&v) {
            let norm = w.norm().max(f64::MIN_POSITIVE);
            v = w / Complex::new(norm, 0.0);
        }
    }
    let q: Vec<Complex<f64>> = (0..n).map(|i| v[i]).collect();
    let mut e = [0.0f64; 3];
    for (r, kind) in s.kinds.iter().enumerate() {
        let mq: Complex<f64> = (0..n).map(|c| q[c] * s.mass[(r, c)]).sum();
        let slot = match kind {
            ModeKind::Flap => 0,
            ModeKind::Lag => 1,
            ModeKind::Torsion => 2,
        };
        e[slot] += (q[r].conj() * mq).re.abs();
    }
    let total = e.iter().sum::<f64>().max(f64::MIN_POSITIVE);
    Ok(e.map(|v| v / total))
}
