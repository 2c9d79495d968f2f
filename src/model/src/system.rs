//! The aeroelastic system: structure + ONERA strips + tip body + gust, as a first-order ODE
//! integrated by fixed-step RK4 (spec §5). `step()` does no allocation and no I/O.
//!
//! State layout: [q (n), q_dot (n), per strip l: G~_L, G_L2, G_L2', G_M2, G_M2', G_D2, G_D2'].

use nalgebra::DMatrix;

use crate::aero::{Polar, stall_coefficients};
use crate::error::ModelError;
use crate::gust::GustInput;
use crate::modes::ModeKind;
use crate::params::ModelParams;
use crate::structure::{Structure, normal_modes};

/// Aerodynamic states per strip.
pub const AERO_STATES: usize = 7;
/// Below this airspeed the strips carry no load (and no division by U is attempted).
const MIN_AIRSPEED_MPS: f64 = 0.1;
/// A modal amplitude of one span length (or one radian of twist) is far outside the beam
/// theory: call it divergence rather than integrate garbage.
const AMPLITUDE_BOUND: f64 = 1.0;
/// RK4's stability limit on the imaginary axis is 2.83; keep a margin.
const MAX_OMEGA_DT: f64 = 2.5;

/// Tunnel condition seen by the wing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flow {
    pub airspeed_mps: f64,
    pub theta0_rad: f64,
}

/// What the rig's sensors would read (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SensorOutputs {
    pub root_displacement_m: f64,
    pub midspan_flap_accel_mps2: f64,
    pub tip_flap_accel_mps2: f64,
    pub tip_lag_accel_mps2: f64,
    pub tip_twist_rad: f64,
    pub body_flap_accel_mps2: f64,
    /// (body - tip accelerometer) / chordwise separation: the rig's twist-acceleration estimate.
    pub twist_accel_estimate_radps2: f64,
    pub tip_flap_m: f64,
    pub tip_lag_m: f64,
}

/// Precomputed, immutable data of the right-hand side.
#[derive(Debug, Clone)]
struct Core {
    n: usize,
    nv: usize,
    nw: usize,
    na: usize,
    span: f64,
    chord: f64,
    semichord: f64,
    rho: f64,
    strip_weight: f64,
    /// Mode values at strip centres, row-major [l * n + mode].
    /// The same values column-major [mode * na + l]: strip kinematics and generalized forces
    /// then become contiguous multiply-adds over the strips.
    strip_cols: Vec<f64>,
    tip_f: Vec<f64>,
    root_f: Vec<f64>,
    mid_f: Vec<f64>,
    tipacc_f: Vec<f64>,
    gust_w: Vec<f64>,
    gust_tip: f64,
    /// Inverse of structural + apparent mass, row-major.
    minv: Vec<f64>,
    stiffness: Vec<f64>,
    damping: Vec<f64>,
    aero_on: bool,
    munk_volume_m3: f64,
    /// Extra diagonal modal damping (N s per unit modal velocity), zero unless a caller
    /// (the virtual rig's flutter-onset fault) sets it.
    extra_damping: Vec<f64>,
}

/// Scratch buffers so that evaluating the right-hand side never allocates.
#[derive(Debug, Clone)]
struct Scratch {
    k: [Vec<f64>; 4],
    xt: Vec<f64>,
    force: Vec<f64>,
    nl: Vec<f64>,
    qddot: Vec<f64>,
    /// Per strip: lift deficit, moment deficit, drag deficit, tau, W0' without accelerations, U_r.
    strip: Vec<[f64; 6]>,
    /// Per-strip kinematics and loads: w_dot, v_dot, phi, phi_dot, f_w, f_v, m_ea.
    kin: [Vec<f64>; 7],
    /// (t, alpha_G0, rate) of the last gust evaluation.
    gust_cache: (f64, f64, f64),
    /// k[0] holds f(t, x) for the current state (set by `outputs`, cleared by any change).
    k0_current: bool,
}

/// The nonlinear aeroelastic model of the wing.
#[derive(Debug, Clone)]
pub struct Model {
    params: ModelParams,
    structure: Structure,
    core: Core,
    gust: GustInput,
    flow: Flow,
    x: Vec<f64>,
    time_s: f64,
    steps: u64,
    scratch: Scratch,
}

/// A restorable copy of the whole dynamic state (replay keyframes).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub x: Vec<f64>,
    pub time_s: f64,
    pub steps: u64,
    pub flow: Flow,
}

impl Model {
    pub fn new(params: ModelParams, flow: Flow, gust: GustInput) -> Result<Self, ModelError> {
        params.validate()?;
        gust.validate()?;
        check_flow(&flow)?;
        let structure = Structure::assemble(&params)?;
        let core = build_core(&params, &structure, &gust)?;
        check_time_step(&params, &structure)?;
        let n = structure.n();
        let nx = 2 * n + AERO_STATES * core.na;
        let scratch = Scratch {
            k: [vec![0.0; nx], vec![0.0; nx], vec![0.0; nx], vec![0.0; nx]],
            xt: vec![0.0; nx],
            force: vec![0.0; n],
            nl: vec![0.0; n],
            qddot: vec![0.0; n],
            strip: vec![[0.0; 6]; core.na],
            kin: std::array::from_fn(|_| vec![0.0; core.na]),
            gust_cache: (f64::NAN, 0.0, 0.0),
            k0_current: false,
        };
        let m = Self {
            params,
            structure,
            core,
            gust,
            flow,
            x: vec![0.0; nx],
            time_s: 0.0,
            steps: 0,
            scratch,
        };
        m.check_aero_poles()?;
        Ok(m)
    }

    pub fn params(&self) -> &ModelParams {
        &self.params
    }
    pub fn structure(&self) -> &Structure {
        &self.structure
    }
    pub fn flow(&self) -> Flow {
        self.flow
    }
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn dt_s(&self) -> f64 {
        self.params.dt_s
    }
    pub fn state(&self) -> &[f64] {
        &self.x
    }
    pub fn state_len(&self) -> usize {
        self.x.len()
    }
    pub fn n_modes(&self) -> usize {
        self.core.n
    }
    pub fn n_strips(&self) -> usize {
        self.core.na
    }
    pub fn gust(&self) -> &GustInput {
        &self.gust
    }
    /// Mutable access for live feeding (push samples into a `GustSignal::Sampled`).
    pub fn gust_mut(&mut self) -> &mut GustInput {
        // The caller may change the signal (push samples): forget the cached evaluation.
        self.scratch.gust_cache.0 = f64::NAN;
        self.scratch.k0_current = false;
        &mut self.gust
    }

    /// Changes the tunnel condition between steps (the live predictor follows the measured
    /// airspeed). The apparent mass does not depend on U, so nothing is refactorised.
    pub fn set_flow(&mut self, flow: Flow) -> Result<(), ModelError> {
        check_flow(&flow)?;
        self.flow = flow;
        self.scratch.k0_current = false;
        self.check_aero_poles()
    }

    pub fn set_gust(&mut self, gust: GustInput) -> Result<(), ModelError> {
        gust.validate()?;
        let xs = strip_centres(self.core.na);
        let (w, tip) = gust.distribution.weights(&xs);
        self.core.gust_w.copy_from_slice(&w);
        self.core.gust_tip = tip;
        self.gust = gust;
        self.scratch.gust_cache.0 = f64::NAN;
        self.scratch.k0_current = false;
        Ok(())
    }

    /// Adds a diagonal damping term to each generalized coordinate (negative values
    /// destabilise: the virtual rig drives a mode through zero damping to rehearse flutter
    /// onset). Allocation-free, so it can change every step.
    pub fn set_extra_damping(&mut self, c: &[f64]) -> Result<(), ModelError> {
        if c.len() != self.core.n || c.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::Gust(format!(
                "extra damping needs {} finite entries, got {}",
                self.core.n,
                c.len()
            )));
        }
        self.core.extra_damping.copy_from_slice(c);
        self.scratch.k0_current = false;
        Ok(())
    }

    pub fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        if x.len() != self.x.len() {
            return Err(ModelError::Gust(format!(
                "state has {} entries, model needs {}",
                x.len(),
                self.x.len()
            )));
        }
        self.x.copy_from_slice(x);
        self.scratch.k0_current = false;
        Ok(())
    }

    pub fn set_time(&mut self, time_s: f64) {
        self.time_s = time_s;
        self.scratch.k0_current = false;
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            x: self.x.clone(),
            time_s: self.time_s,
            steps: self.steps,
            flow: self.flow,
        }
    }

    pub fn restore(&mut self, s: &Snapshot) -> Result<(), ModelError> {
        self.set_state(&s.x)?;
        self.time_s = s.time_s;
        self.steps = s.steps;
        self.set_flow(s.flow)
    }

    /// Generalized coordinates q = [V, W, Phi].
    pub fn q(&self) -> &[f64] {
        &self.x[..self.core.n]
    }
    pub fn q_dot(&self) -> &[f64] {
        &self.x[self.core.n..2 * self.core.n]
    }

    /// One RK4 step of dt. Allocation-free; a non-finite or unbounded state is a typed error
    /// naming the time and the state.
    pub fn step(&mut self) -> Result<(), ModelError> {
        let h = self.params.dt_s;
        let t = self.time_s;
        let Self {
            core,
            structure,
            gust,
            flow,
            x,
            scratch,
            params,
            ..
        } = self;
        let mut k = std::mem::take(&mut scratch.k);
        let mut xt = std::mem::take(&mut scratch.xt);
        let eval = |t: f64, x: &[f64], dx: &mut [f64], scratch: &mut Scratch| {
            rhs(core, structure, params, gust, flow, t, x, dx, scratch)
        };
        let stage = |xt: &mut [f64], x: &[f64], k: &[f64], a: f64| {
            for ((o, xi), ki) in xt.iter_mut().zip(x).zip(k) {
                *o = xi + a * ki;
            }
        };
        let [k0, k1, k2, k3] = &mut k;
        if !scratch.k0_current {
            eval(t, x, k0, scratch);
        }
        scratch.k0_current = false;
        stage(&mut xt, x, k0, 0.5 * h);
        eval(t + 0.5 * h, &xt, k1, scratch);
        stage(&mut xt, x, k1, 0.5 * h);
        eval(t + 0.5 * h, &xt, k2, scratch);
        stage(&mut xt, x, k2, h);
        eval(t + h, &xt, k3, scratch);
        let w = h / 6.0;
        for ((((xi, a), b), c), d) in x.iter_mut().zip(&*k0).zip(&*k1).zip(&*k2).zip(&*k3) {
            *xi += w * (a + 2.0 * (b + c) + d);
        }
        scratch.k = k;
        scratch.xt = xt;
        self.steps += 1;
        // Time from the step count, so long runs do not accumulate rounding.
        self.time_s = self.steps as f64 * h;
        self.check_bounded()
    }

    /// Advances until the model time reaches `t_end_s` (whole steps).
    pub fn advance_to(&mut self, t_end_s: f64) -> Result<(), ModelError> {
        while self.time_s + 0.5 * self.params.dt_s < t_end_s {
            self.step()?;
        }
        Ok(())
    }

    fn check_bounded(&self) -> Result<(), ModelError> {
        let n = self.core.n;
        for (i, &v) in self.x.iter().enumerate() {
            let bad = !v.is_finite() || (i < n && v.abs() > AMPLITUDE_BOUND);
            if bad {
                return Err(ModelError::Diverged {
                    time_s: self.time_s,
                    state: self.state_name(i),
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// Human-readable name of state entry i (only built on the error path).
    pub fn state_name(&self, i: usize) -> String {
        let n = self.core.n;
        let s = &self.structure;
        let coord = |j: usize| match s.kinds[j] {
            ModeKind::Lag => format!("V{}", j + 1),
            ModeKind::Flap => format!("W{}", j - s.n_lag + 1),
            ModeKind::Torsion => format!("Phi{}", j - s.n_lag - s.n_flap + 1),
        };
        if i < n {
            coord(i)
        } else if i < 2 * n {
            format!("d/dt {}", coord(i - n))
        } else {
            const NAMES: [&str; AERO_STATES] = [
                "lift circulation G~_L",
                "stall lift G_L2",
                "stall lift rate",
                "stall moment G_M2",
                "stall moment rate",
                "stall drag G_D2",
                "stall drag rate",
            ];
            let a = i - 2 * n;
            format!("strip {} {}", a / AERO_STATES + 1, NAMES[a % AERO_STATES])
        }
    }

    /// Evaluates the right-hand side at the current state (fills the accelerations).
    pub fn derivative(&mut self, dx: &mut [f64]) {
        let Self {
            core,
            structure,
            gust,
            flow,
            x,
            scratch,
            params,
            time_s,
            ..
        } = self;
        rhs(core, structure, params, gust, flow, *time_s, x, dx, scratch);
    }

    /// Right-hand side at an arbitrary state and time (statics and linearisation).
    pub fn derivative_at(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let Self {
            core,
            structure,
            gust,
            flow,
            scratch,
            params,
            ..
        } = self;
        rhs(core, structure, params, gust, flow, t, x, dx, scratch);
    }

    /// Sensor readings at the current state. Accelerations need one right-hand-side
    /// evaluation; call it only on output ticks (every 8th step at 256 Hz).
    pub fn outputs(&mut self) -> SensorOutputs {
        let mut k0 = std::mem::take(&mut self.scratch.k[0]);
        self.derivative(&mut k0);
        self.scratch.k[0] = k0;
        // The next step's first stage is this same evaluation: let it reuse k0.
        self.scratch.k0_current = true;
        let c = &self.core;
        let q = &self.x[..c.n];
        let qdd = &self.scratch.qddot;
        let dot = |a: &[f64], b: &[f64], r: std::ops::Range<usize>| -> f64 {
            r.map(|i| a[i] * b[i]).sum()
        };
        let (nv, nw) = (c.nv, c.nw);
        let flap = nv..nv + nw;
        let tors = nv + nw..c.n;
        let l = c.span;
        let tip_acc = l * dot(qdd, &c.tipacc_f, flap.clone());
        let twist_acc = dot(qdd, &c.tip_f, tors.clone());
        let d = self.params.sensors.body_accel_offset_m;
        let body = tip_acc + d * twist_acc;
        SensorOutputs {
            root_displacement_m: l * dot(q, &c.root_f, flap.clone()),
            midspan_flap_accel_mps2: l * dot(qdd, &c.mid_f, flap.clone()),
            tip_flap_accel_mps2: tip_acc,
            tip_lag_accel_mps2: l * dot(qdd, &c.tip_f, 0..nv),
            tip_twist_rad: dot(q, &c.tip_f, tors),
            body_flap_accel_mps2: body,
            twist_accel_estimate_radps2: if d != 0.0 { (body - tip_acc) / d } else { 0.0 },
            tip_flap_m: l * dot(q, &c.tip_f, flap),
            tip_lag_m: l * dot(q, &c.tip_f, 0..nv),
        }
    }

    /// Flap acceleration (m/s^2) at any span fraction, from the last derivative evaluation.
    pub fn flap_accel_at(&self, station: f64) -> f64 {
        let c = &self.core;
        let s = &self.structure;
        (0..c.nw)
            .map(|j| s.shapes[c.nv + j].eval(station).f * self.scratch.qddot[c.nv + j])
            .sum::<f64>()
            * c.span
    }

    /// Mechanical energy of the structure (kinetic + strain + gravity + coupling), J.
    pub fn mechanical_energy(&self) -> f64 {
        let n = self.core.n;
        let (q, qd) = (&self.x[..n], &self.x[n..2 * n]);
        let m = &self.structure.mass;
        let k = &self.structure.stiffness;
        let mut e = 0.0;
        for a in 0..n {
            for b in 0..n {
                e += 0.5 * (qd[a] * m[(a, b)] * qd[b] + q[a] * k[(a, b)] * q[b]);
            }
        }
        e + self.structure.coupling_energy(q)
    }

    /// Total static normal (flap-direction) aerodynamic force on wing and tip body, N, at the
    /// current state: the force the root spring must balance in equilibrium.
    pub fn normal_aero_force_n(&mut self) -> f64 {
        let mut k0 = std::mem::take(&mut self.scratch.k[0]);
        self.derivative(&mut k0);
        self.scratch.k[0] = k0;
        // Generalized force of the rigid translation (psi = 1) is L * total normal force.
        let c = &self.core;
        self.scratch.force[c.nv] / c.span
    }

    fn check_aero_poles(&self) -> Result<(), ModelError> {
        if !self.core.aero_on {
            return Ok(());
        }
        let o = &self.params.aero.onera;
        let u = self.flow.airspeed_mps;
        let lam = o.lambda_l * u / self.core.semichord;
        let r_max =
            (o.stall_lift.r0 + o.stall_lift.r2 * 4.0).max(o.stall_drag.r0 + o.stall_drag.r2 * 4.0);
        let stall = r_max * u / self.core.semichord;
        let fastest = lam.max(stall);
        if fastest * self.params.dt_s > MAX_OMEGA_DT {
            return Err(ModelError::UnstableTimeStep {
                dt_s: self.params.dt_s,
                fastest_hz: fastest / (2.0 * std::f64::consts::PI),
                max_dt_s: MAX_OMEGA_DT / fastest,
            });
        }
        Ok(())
    }
}

fn check_flow(flow: &Flow) -> Result<(), ModelError> {
    if !(flow.airspeed_mps.is_finite() && (0.0..=200.0).contains(&flow.airspeed_mps)) {
        return Err(ModelError::param(
            "airspeed_mps",
            flow.airspeed_mps,
            "an airspeed in [0, 200] m/s",
        ));
    }
    if !(flow.theta0_rad.is_finite() && flow.theta0_rad.abs() <= 0.5) {
        return Err(ModelError::param(
            "theta0_rad",
            flow.theta0_rad,
            "a root pitch within +-0.5 rad",
        ));
    }
    Ok(())
}

pub(crate) fn strip_centres(na: usize) -> Vec<f64> {
    (0..na).map(|l| (l as f64 + 0.5) / na as f64).collect()
}

fn build_core(p: &ModelParams, s: &Structure, gust: &GustInput) -> Result<Core, ModelError> {
    let n = s.n();
    let na = p.aero.strips;
    let xs = strip_centres(na);
    let mut strip_modes = vec![0.0; na * n];
    for (l, &x) in xs.iter().enumerate() {
        for (j, sh) in s.shapes.iter().enumerate() {
            strip_modes[l * n + j] = sh.eval(x).f;
        }
    }
    let at = |x: f64| -> Vec<f64> { s.shapes.iter().map(|sh| sh.eval(x).f).collect() };
    let (gust_w, gust_tip) = gust.distribution.weights(&xs);
    let span = p.wing.span_m;
    let chord = p.wing.chord_m;
    let b = 0.5 * chord;
    let rho = p.aero.air_density_kg_per_m3;
    let aero_on = p.aero.enabled && rho > 0.0;

    // Apparent mass (spec §5.2): the acceleration parts of lift and moment, moved to the left.
    let mut mtot = s.mass.clone();
    if aero_on {
        let o = &p.aero.onera;
        let ws = 1.0 / na as f64;
        let half_rho_c = 0.5 * rho * chord;
        // Lift and quarter-chord moment per unit wddot and phiddot at a strip.
        let lift_w = half_rho_c * b * (-o.s_l);
        let lift_p = half_rho_c * b * (-o.s_l * 0.5 * b + o.k_vl * b);
        let mom_w = half_rho_c * chord * b * (-o.sigma_m_prime) + 0.25 * chord * lift_w;
        let mom_p = half_rho_c * chord * b * (-o.sigma_m_prime * 0.5 * b + o.s_m * b)
            + 0.25 * chord * lift_p;
        for l in 0..na {
            let row = &strip_modes[l * n..(l + 1) * n];
            for a in 0..n {
                for c in 0..n {
                    let (ka, kc) = (s.kinds[a], s.kinds[c]);
                    let coeff = match (ka, kc) {
                        (ModeKind::Flap, ModeKind::Flap) => span * span * lift_w * span,
                        (ModeKind::Flap, ModeKind::Torsion) => span * span * lift_p,
                        (ModeKind::Torsion, ModeKind::Flap) => span * mom_w * span,
                        (ModeKind::Torsion, ModeKind::Torsion) => span * mom_p,
                        _ => 0.0,
                    };
                    mtot[(a, c)] -= ws * coeff * row[a] * row[c];
                }
            }
        }
    }
    let minv = mtot
        .clone()
        .cholesky()
        .map(|c| c.inverse())
        .or_else(|| mtot.clone().try_inverse())
        .ok_or(ModelError::SingularMass)?;
    let flat = |m: &DMatrix<f64>| -> Vec<f64> {
        let mut v = vec![0.0; n * n];
        for r in 0..n {
            for c in 0..n {
                v[r * n + c] = m[(r, c)];
            }
        }
        v
    };
    let munk_volume_m3 = if p.tip.munk_moment {
        std::f64::consts::PI * p.tip.radius_m.powi(2) * p.tip.length_m
    } else {
        0.0
    };
    Ok(Core {
        n,
        nv: s.n_lag,
        nw: s.n_flap,
        na,
        span,
        chord,
        semichord: b,
        rho,
        strip_weight: 1.0 / na as f64,
        strip_cols: (0..n * na)
            .map(|i| strip_modes[(i % na) * n + i / na])
            .collect(),

        tip_f: at(1.0),
        root_f: at(0.0),
        mid_f: at(p.sensors.midspan_accel_station),
        tipacc_f: at(p.sensors.tip_accel_station),
        gust_w,
        gust_tip,
        minv: flat(&minv),
        stiffness: flat(&s.stiffness),
        damping: flat(&s.damping),
        aero_on,
        munk_volume_m3,
        extra_damping: vec![0.0; n],
    })
}

/// Rejects a dt at which RK4 would be unstable for the fastest structural mode.
fn check_time_step(p: &ModelParams, s: &Structure) -> Result<(), ModelError> {
    let modes = normal_modes(&s.mass, &s.stiffness, &s.kinds)?;
    let fastest = modes.iter().map(|m| m.omega_rad_s).fold(0.0, f64::max);
    if fastest * p.dt_s > MAX_OMEGA_DT {
        return Err(ModelError::UnstableTimeStep {
            dt_s: p.dt_s,
            fastest_hz: fastest / (2.0 * std::f64::consts::PI),
            max_dt_s: MAX_OMEGA_DT / fastest,
        });
    }
    Ok(())
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// sin and cos of the inflow angle. The angle is a few degrees on this rig, where a
/// degree-5 Taylor series is exact to 1e-9 and several times cheaper than libm's sin_cos, which
/// would otherwise be the largest cost of a strip evaluation.
#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < 0.1 {
        let x2 = x * x;
        (
            x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0)),
            1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0)),
        )
    } else {
        x.sin_cos()
    }
}

/// dx/dt = f(t, x). Fills `scratch.qddot` and `scratch.force` as by-products.
#[allow(clippy::too_many_arguments)]
fn rhs(
    c: &Core,
    s: &Structure,
    p: &ModelParams,
    gust: &GustInput,
    flow: &Flow,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
    scratch: &mut Scratch,
) {
    let n = c.n;
    let (nv, nw) = (c.nv, c.nw);
    let (q, rest) = x.split_at(n);
    let (qd, aero) = rest.split_at(n);
    dx[..n].copy_from_slice(qd);
    let force = &mut scratch.force;
    force.iter_mut().for_each(|f| *f = 0.0);

    let u = flow.airspeed_mps;
    let aero_active = c.aero_on && u > MIN_AIRSPEED_MPS;
    let o = &p.aero.onera;
    let polar = Polar {
        p: &p.aero.polar,
        lift_slope_per_rad: o.lift_slope_per_rad,
    };
    let (b, chord, span, rho) = (c.semichord, c.chord, c.span, c.rho);
    let flap = nv..nv + nw;
    let tors = nv + nw..n;
    if aero_active {
        // RK4 evaluates the two midpoint stages at the same time: reuse the gust there.
        let (ag0, ag0_rate) = if scratch.gust_cache.0 == t {
            (scratch.gust_cache.1, scratch.gust_cache.2)
        } else {
            let (a, r) = gust.eval(t);
            scratch.gust_cache = (t, a, r);
            (a, r)
        };
        let theta0 = flow.theta0_rad;
        let half_rho_c = 0.5 * rho * chord;
        let ws = c.strip_weight;
        let inv_u = 1.0 / u;
        let inv_b = 1.0 / b;
        let na = c.na;
        let [k_wdot, k_vdot, k_phi, k_phidot, k_fw, k_fv, k_mea] = &mut scratch.kin;
        for v in [&mut *k_wdot, &mut *k_vdot, &mut *k_phi, &mut *k_phidot] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        for j in 0..n {
            let col = &c.strip_cols[j * na..(j + 1) * na];
            let (qj, qdj) = (q[j], qd[j]);
            if j < nv {
                axpy(k_vdot, span * qdj, col);
            } else if j < nv + nw {
                axpy(k_wdot, span * qdj, col);
            } else {
                axpy(k_phi, qj, col);
                axpy(k_phidot, qdj, col);
            }
        }
        for l in 0..na {
            let (wdot, vdot, phi, phidot) = (k_wdot[l], k_vdot[l], k_phi[l], k_phidot[l]);
            let ur = if p.aero.lag_velocity_in_airspeed {
                (u + vdot).max(0.1 * u)
            } else {
                u
            };
            let ag = c.gust_w[l] * ag0;
            let agr = c.gust_w[l] * ag0_rate;
            let theta = theta0 + phi;
            let w0 = ur * (theta + ag) - wdot - 0.5 * b * phidot;
            let w1 = b * phidot;
            let inv_ur = 1.0 / ur;
            let alpha = w0 * inv_ur;
            let def = polar.deficits(alpha);
            let a = &aero[l * AERO_STATES..(l + 1) * AERO_STATES];
            let circ_drive = o.lift_slope_per_rad * w0 + o.sigma_l * w1;
            let gl1 = a[0] + o.alpha_l * circ_drive;
            let w0dot_na = ur * (phidot + agr);
            let lift = half_rho_c * (ur * (gl1 + a[1]) + o.s_l * b * w0dot_na);
            let mc4 = half_rho_c
                * chord
                * (ur * ur * p.aero.polar.cm0
                    + ur * a[3]
                    + o.sigma_m_prime * b * w0dot_na
                    + o.sigma_m * ur * w1);
            let mea = mc4 + 0.25 * chord * lift;
            let drag = half_rho_c * (ur * ur * p.aero.polar.cd0 + ur * a[5]);
            let (fw, fv) = if p.aero.lift_tilt {
                let phi_in = theta0 + ag - wdot * inv_u;
                let (sn, cs) = small_sin_cos(phi_in);
                (lift * cs + drag * sn, lift * sn - drag * cs)
            } else {
                (lift, -drag)
            };
            k_fw[l] = fw;
            k_fv[l] = fv;
            k_mea[l] = mea;
            let tau = b * inv_ur;
            dx[2 * n + l * AERO_STATES] =
                o.lambda_l * ur * inv_b * ((1.0 - o.alpha_l) * circ_drive - a[0]);
            scratch.strip[l] = [def.lift, def.moment, def.drag, tau, w0dot_na, ur];
        }
        let gw = span * span * ws;
        for (j, f) in force.iter_mut().enumerate() {
            let col = &c.strip_cols[j * na..(j + 1) * na];
            *f = if j < nv {
                gw * dot(col, k_fv)
            } else if j < nv + nw {
                gw * dot(col, k_fw)
            } else {
                span * ws * dot(col, k_mea)
            };
        }
        if c.munk_volume_m3 > 0.0 {
            let (mut phi_t, mut wdot_t) = (0.0, 0.0);
            for k in tors.clone() {
                phi_t += c.tip_f[k] * q[k];
            }
            for j in flap.clone() {
                wdot_t += c.tip_f[j] * qd[j];
            }
            let alpha_b = theta0 + phi_t + c.gust_tip * ag0 - span * wdot_t / u;
            let dm = rho * u * u * c.munk_volume_m3 * alpha_b;
            for k in tors.clone() {
                force[k] += c.tip_f[k] * dm;
            }
        }
    }

    // Structure: M_tot qdd = Q - C qd - K q - f_NL(q).
    s.coupling_force(q, &mut scratch.nl);
    for (r, nl) in scratch.nl.iter_mut().enumerate() {
        let kr = &c.stiffness[r * n..(r + 1) * n];
        let cr = &c.damping[r * n..(r + 1) * n];
        *nl = force[r] - *nl - dot(kr, q) - dot(cr, qd) - c.extra_damping[r] * qd[r];
    }
    for (r, qdd) in scratch.qddot.iter_mut().enumerate() {
        *qdd = dot(&c.minv[r * n..(r + 1) * n], &scratch.nl);
    }
    dx[n..2 * n].copy_from_slice(&scratch.qddot);

    if !aero_active {
        dx[2 * n..].iter_mut().for_each(|d| *d = 0.0);
        return;
    }
    // Stall states, forced by W0' that now includes the accelerations just solved for.
    let qdd = &scratch.qddot;
    let laws = [&o.stall_lift, &o.stall_moment, &o.stall_drag];
    let na = c.na;
    let [k_wdd, k_pdd, ..] = &mut scratch.kin;
    k_wdd.iter_mut().for_each(|x| *x = 0.0);
    k_pdd.iter_mut().for_each(|x| *x = 0.0);
    for j in nv..n {
        let col = &c.strip_cols[j * na..(j + 1) * na];
        if j < nv + nw {
            axpy(k_wdd, span * qdd[j], col);
        } else {
            axpy(k_pdd, qdd[j], col);
        }
    }
    for l in 0..na {
        let (wdd, pdd) = (k_wdd[l], k_pdd[l]);
        let [dcl, dcm, dcd, tau, w0dot_na, ur] = scratch.strip[l];
        let w0dot = w0dot_na - wdd - 0.5 * b * pdd;
        let base = 2 * n + l * AERO_STATES;
        let stall = &x[base + 1..base + AERO_STATES];
        if dcl == 0.0 && dcm == 0.0 && dcd == 0.0 && stall.iter().all(|&g| g == 0.0) {
            // Attached flow with the stall states at rest: their derivatives are exactly zero,
            // so skipping them changes no bit of the result.
            dx[base + 1..base + AERO_STATES]
                .iter_mut()
                .for_each(|d| *d = 0.0);
            continue;
        }
        let inv_tau2 = 1.0 / (tau * tau);
        for (m, (law, dc)) in laws.iter().zip([dcl, dcm, dcd]).enumerate() {
            let (aa, rr, ee) = stall_coefficients(law, dcl);
            let g = x[base + 1 + 2 * m];
            let gd = x[base + 2 + 2 * m];
            dx[base + 1 + 2 * m] = gd;
            dx[base + 2 + 2 * m] =
                (-(rr * ur * dc + ee * tau * w0dot) - aa * tau * gd - rr * g) * inv_tau2;
        }
    }
}
