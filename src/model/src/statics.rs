//! Nonlinear static equilibrium (paper §III.D): Newton on the full first-order system with the
//! gust off, falling back to damped time marching when Newton does not converge.

use nalgebra::{DMatrix, DVector};

use crate::error::ModelError;
use crate::gust::GustInput;
use crate::system::{Model, SensorOutputs};

#[derive(Debug, Clone)]
pub struct StaticSolution {
    pub state: Vec<f64>,
    pub outputs: SensorOutputs,
    pub newton_iterations: usize,
    pub used_time_marching: bool,
    /// Infinity norm of dx/dt at the solution.
    pub residual: f64,
}

const MAX_NEWTON: usize = 40;
const MARCH_S: f64 = 20.0;

/// Finds x with f(x) = 0 for the model's flow, starting from its current state (continuation in
/// a speed sweep). The model itself is left unchanged.
pub fn static_equilibrium(model: &Model) -> Result<StaticSolution, ModelError> {
    let mut m = model.clone();
    m.set_gust(GustInput::none())?;
    let n = m.n_modes();
    let mut x = m.state().to_vec();
    x[n..2 * n].iter_mut().for_each(|v| *v = 0.0);
    match newton(&mut m, &mut x) {
        Ok(it) => finish(m, x, it, false),
        Err(_) => {
            // Time marching with the physical damping: slower but robust (the paper's method).
            m.set_state(&x)?;
            m.set_time(0.0);
            let u = m.flow().airspeed_mps;
            // Past a static fold or divergence there is nothing to march to: say so, rather
            // than report the march's blow-up as if a simulation had been asked for.
            m.advance_to(MARCH_S).map_err(|e| match e {
                ModelError::Diverged { .. } => ModelError::NoEquilibrium {
                    airspeed_mps: u,
                    reason: format!(
                        "Newton did not converge and the time march towards it diverged ({e}): \
                         past a static fold or divergence near this speed (gustrig flutter \
                         gives the divergence speed)"
                    ),
                },
                other => other,
            })?;
            let mut x = m.state().to_vec();
            let it = newton(&mut m, &mut x).map_err(|reason| ModelError::NoEquilibrium {
                airspeed_mps: m.flow().airspeed_mps,
                reason,
            })?;
            finish(m, x, it, true)
        }
    }
}

fn finish(
    mut m: Model,
    x: Vec<f64>,
    it: usize,
    marched: bool,
) -> Result<StaticSolution, ModelError> {
    m.set_state(&x)?;
    let mut f = vec![0.0; x.len()];
    m.derivative_at(0.0, &x, &mut f);
    let residual = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    Ok(StaticSolution {
        outputs: m.outputs(),
        state: x,
        newton_iterations: it,
        used_time_marching: marched,
        residual,
    })
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

fn newton(m: &mut Model, x: &mut [f64]) -> Result<usize, String> {
    let nx = x.len();
    let mut f = vec![0.0; nx];
    m.derivative_at(0.0, x, &mut f);
    let mut fnorm = norm(&f);
    for it in 0..MAX_NEWTON {
        if fnorm < 1e-10 {
            return Ok(it);
        }
        let j = jacobian_at(m, x);
        let rhs = DVector::from_iterator(nx, f.iter().map(|v| -v));
        let dx = j
            .lu()
            .solve(&rhs)
            .ok_or_else(|| "singular Jacobian (divergence or a free mode)".to_string())?;
        let mut lam = 1.0;
        let mut trial = vec![0.0; nx];
        let mut ft = vec![0.0; nx];
        loop {
            for i in 0..nx {
                trial[i] = x[i] + lam * dx[i];
            }
            m.derivative_at(0.0, &trial, &mut ft);
            let tn = norm(&ft);
            if tn.is_finite() && tn < fnorm {
                x.copy_from_slice(&trial);
                f.copy_from_slice(&ft);
                fnorm = tn;
                break;
            }
            lam *= 0.5;
            if lam < 1e-6 {
                // Stagnated: accept if already tiny, else report.
                if fnorm < 1e-7 {
                    return Ok(it);
                }
                return Err(format!("Newton stagnated at residual {fnorm:.3e}"));
            }
        }
        let step = dx.amax() * lam;
        if step < 1e-13 {
            return Ok(it + 1);
        }
    }
    if fnorm < 1e-7 {
        Ok(MAX_NEWTON)
    } else {
        Err(format!(
            "no convergence in {MAX_NEWTON} Newton iterations (residual {fnorm:.3e})"
        ))
    }
}

/// Central-difference Jacobian of f at x (the structural part is polynomial and the aero part
/// smooth, so this is accurate to ~1e-9 relative).
pub fn jacobian_at(m: &mut Model, x: &[f64]) -> DMatrix<f64> {
    let nx = x.len();
    let mut j = DMatrix::zeros(nx, nx);
    let mut xp = x.to_vec();
    let mut fp = vec![0.0; nx];
    let mut fm = vec![0.0; nx];
    for c in 0..nx {
        let h = 1e-7 * x[c].abs().max(1e-2);
        xp[c] = x[c] + h;
        m.derivative_at(0.0, &xp, &mut fp);
        xp[c] = x[c] - h;
        m.derivative_at(0.0, &xp, &mut fm);
        xp[c] = x[c];
        for r in 0..nx {
            j[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}
