//! The aeroelastic system: structure + ONERA strips + tip body + gust, as a first-order ODE
//! integrated by fixed-step RK4 (spec §5). `step()` does no allocation and no I/O.
//!
//! State layout: [q (n), q_dot (n), then the aerodynamic states by kind, each a row over the
//! strips: G~_L, G_L2, G_L2', G_M2, G_M2', G_D2, G_D2' (entry 2n + kind * Na + strip).

mod export;
mod lane_matrix;
mod lanes;
mod rhs;
mod simd;

pub use export::{HarmonicGust, RhsData};
use lane_matrix::LaneMatrix;
#[cfg(target_arch = "x86_64")]
use rhs::rhs_avx2_body;
use rhs::{Scratch, rhs};
use simd::Simd;

use crate::error::ModelError;
use crate::gust::{GustInput, Side};
use crate::modes::ModeKind;
use crate::params::ModelParams;
use crate::structure::{Structure, normal_modes};

/// Aerodynamic states per strip.
pub const AERO_STATES: usize = 7;
/// Zeros after the rows of strip values, and the strip work rows' padding: a lane value (at
/// most four strips) then loads and stores whole at any strip, with no bounds branch.
const STRIP_PAD: usize = 4;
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
    /// Mode values at strip centres by mode [mode * na + l], so that a mode's values at a
    /// run of strips load as one lane value (the kinematics, the lag and torsion forces, the
    /// stall states' accelerations); followed by `STRIP_PAD` zeros, so that a value loads
    /// whole at any strip.
    strip_cols: Vec<f64>,
    tip_f: Vec<f64>,
    root_f: Vec<f64>,
    mid_f: Vec<f64>,
    tipacc_f: Vec<f64>,
    /// Followed by `STRIP_PAD` zeros, as `strip_cols`.
    gust_w: Vec<f64>,
    gust_tip: f64,
    /// The flap modes at the strip centres (nw x Na): their generalized forces with the
    /// flap modes as lanes.
    flap_at_strips: LaneMatrix,
    /// Inverse of structural + apparent mass.
    minv: LaneMatrix,
    /// [K C] (n x 2n), so the restoring force is one product with [q; q_dot]. The damping
    /// diagonal includes the extra damping below.
    kc: LaneMatrix,
    /// Structural damping diagonal, kept so that the extra damping can be re-applied.
    damping_diag: Vec<f64>,
    aero_on: bool,
    munk_volume_m3: f64,
    /// The non-zero structural coupling terms as (lag, flap, torsion coordinate, kappa T_ijk),
    /// so the right-hand side walks a short list instead of the index cube.
    coupling: Vec<(usize, usize, usize, f64)>,
    /// (lag, torsion) when every coupling term has the same lag and torsion coordinate (one
    /// of each, as in the paper) and no flap coordinate is either: their sums then run in
    /// registers, in the terms' order, rather than through memory.
    coupling_shared: Option<(usize, usize)>,
    /// Extra diagonal modal damping (N s per unit modal velocity), zero unless a caller
    /// (the virtual rig's flutter-onset fault) sets it.
    extra_damping: Vec<f64>,
    /// The instruction set of the right-hand side (the same bits in each).
    simd: Simd,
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
        let scratch = Scratch::new(n, core.na);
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

    /// The instruction set the right-hand side runs in on this CPU ("avx2" or "baseline").
    pub fn instruction_set(&self) -> &'static str {
        self.core.simd.name()
    }

    /// Runs the right-hand side in the target's baseline instruction set, for benchmarks and
    /// tests comparing the instances: every instance computes the same bits.
    pub fn use_baseline_instruction_set(&mut self) {
        self.core.simd = Simd::Baseline;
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
        self.core.gust_w[..w.len()].copy_from_slice(&w);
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
        let n = self.core.n;
        for (r, e) in c.iter().enumerate() {
            self.core.kc.set(r, n + r, self.core.damping_diag[r] + e);
        }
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

    /// Continues another model's clock (a hardware change mid-run): model time stays
    /// `steps × dt`, so it is set through the step count.
    pub fn set_step_count(&mut self, steps: u64) {
        self.steps = steps;
        self.time_s = steps as f64 * self.dt_s();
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
        let sound = match self.core.simd {
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2(cpu) => simd::rk4_avx2(cpu, self),
            Simd::Baseline => self.rk4_stages(rhs::rhs_baseline),
        };
        self.steps += 1;
        // Time from the step count, so long runs do not accumulate rounding.
        self.time_s = self.steps as f64 * self.params.dt_s;
        if sound { Ok(()) } else { self.bad_state() }
    }

    /// The four stages, their combination into the new state and the bounds check's fast
    /// path, with `eval` the right-hand side of one instruction set (inlined into each
    /// instance so that these loops, too, are compiled for it). Returns whether the new
    /// state is finite and bounded.
    #[inline(always)]
    fn rk4_stages(&mut self, eval: impl Fn(rhs::RhsArgs<'_>) -> bool) -> bool {
        let h = self.params.dt_s;
        let t = self.time_s;
        let Self {
            core,
            gust,
            flow,
            x,
            scratch,
            params,
            ..
        } = self;
        let mut k = std::mem::take(&mut scratch.k);
        let mut xt = std::mem::take(&mut scratch.xt);
        let (c, p, g, f) = (&*core, &*params, &*gust, &*flow);
        let eval = |t: (f64, Side),
                    x: &[f64],
                    dx: &mut [f64],
                    scratch: &mut Scratch,
                    stall: rhs::StallHint| {
            eval(rhs::RhsArgs {
                c,
                p,
                gust: g,
                flow: f,
                t,
                x,
                dx,
                scratch,
                stall,
            })
        };
        // In attached flow the stall states (most of the state) usually sit at exact +0 with
        // exactly zero derivatives: x + a * 0 is then x again, bit for bit, so a stage whose
        // derivative says so (`rhs` returns it) carries only the states before them.
        // Exactly +0 (no bits set), since -0 + 0 would be +0.
        let nx = x.len();
        let live = 2 * core.n + core.na;
        let x_rest = x[live..].iter().fold(0u64, |acc, v| acc | v.to_bits()) == 0;
        let mut xt_zero = scratch.xt_stall_zero;
        // Index loops over slices cut to one length: the bounds checks go before the loop and
        // it vectorises (zips of zips did not).
        let mut stage = |xt: &mut [f64], x: &[f64], k: &[f64], k_rest: bool, a: f64| {
            let len = if x_rest && k_rest {
                if !xt_zero {
                    xt[live..nx].fill(0.0);
                    xt_zero = true;
                }
                live
            } else {
                xt_zero = false;
                nx
            };
            let (xt, x, k) = (&mut xt[..len], &x[..len], &k[..len]);
            for i in 0..len {
                xt[i] = x[i] + a * k[i];
            }
        };
        // Each evaluation is told what the ones before it established: the stall states of
        // its argument are +0 when the stage before skipped them (x at rest, derivative
        // zero), and its output's stall part holds +0 when the last evaluation into the same
        // buffer was at rest.
        let mut kz = scratch.k_stall_zero;
        let hint = |x_zero: bool, dx_zero: bool| rhs::StallHint { x_zero, dx_zero };
        if !scratch.k0_current {
            kz[0] = eval((t, Side::Right), x, &mut k[0], scratch, hint(x_rest, kz[0]));
        }
        scratch.k0_current = false;
        // Classic RK4: stage i's argument is x + a_i k[i - 1], at time t + a_i.
        let stages = [
            (0.5 * h, Side::Right),
            (0.5 * h, Side::Right),
            (h, Side::Left),
        ];
        for (i, (a, side)) in (1..4).zip(stages) {
            let (done, next) = k.split_at_mut(i);
            stage(&mut xt, x, &done[i - 1], kz[i - 1], a);
            let at_rest = x_rest && kz[i - 1];
            kz[i] = eval(
                (t + a, side),
                &xt,
                &mut next[0],
                scratch,
                hint(at_rest, kz[i]),
            );
        }
        scratch.k_stall_zero = kz;
        scratch.xt_stall_zero = xt_zero;
        let w = h / 6.0;
        let len = if x_rest && kz.iter().all(|&r| r) {
            live
        } else {
            nx
        };
        let [k0, k1, k2, k3] = &k;
        let (a, b, c, d) = (&k0[..len], &k1[..len], &k2[..len], &k3[..len]);
        let xs = &mut x[..len];
        // The new state and the bounds check's fast path in one pass: AND-reductions of
        // comparisons (false for NaN) vectorise, where a float sum or max is one chain of
        // dependent operations in the order written. Skipped stall states stay +0 (finite).
        let mut sound = true;
        for i in 0..len {
            xs[i] += w * (a[i] + 2.0 * (b[i] + c[i]) + d[i]);
            sound &= xs[i].abs() <= f64::MAX;
        }
        for v in &xs[..core.n] {
            sound &= v.abs() <= AMPLITUDE_BOUND;
        }
        scratch.k = k;
        scratch.xt = xt;
        sound
    }

    /// Advances until the model time reaches `t_end_s` (whole steps).
    pub fn advance_to(&mut self, t_end_s: f64) -> Result<(), ModelError> {
        while self.time_s + 0.5 * self.params.dt_s < t_end_s {
            self.step()?;
        }
        Ok(())
    }

    /// The error naming the first non-finite or unbounded state (the step found one).
    fn bad_state(&self) -> Result<(), ModelError> {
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
            _ if matches!(s.shapes[j], crate::modes::ModeShape::Support) => {
                "r2 (bi-beam second mode)".to_string()
            }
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
            let na = self.core.na;
            format!("strip {} {}", a % na + 1, NAMES[a / na])
        }
    }

    /// Evaluates the right-hand side at the current state (fills the accelerations).
    pub fn derivative(&mut self, dx: &mut [f64]) {
        self.derivative_stall_rest(dx);
    }

    /// `derivative`, returning whether the stall derivatives are at rest (see `rhs`).
    fn derivative_stall_rest(&mut self, dx: &mut [f64]) -> bool {
        let Self {
            core,
            gust,
            flow,
            x,
            scratch,
            params,
            time_s,
            ..
        } = self;
        rhs(
            core,
            params,
            gust,
            flow,
            (*time_s, Side::Left),
            x,
            dx,
            scratch,
        )
    }

    /// Right-hand side at an arbitrary state and time (statics and linearisation).
    pub fn derivative_at(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let Self {
            core,
            gust,
            flow,
            scratch,
            params,
            ..
        } = self;
        rhs(core, params, gust, flow, (t, Side::Left), x, dx, scratch);
    }

    /// Sensor readings at the current state. Accelerations need one right-hand-side
    /// evaluation; call it only on output ticks (every 8th step at 256 Hz).
    pub fn outputs(&mut self) -> SensorOutputs {
        let mut k0 = std::mem::take(&mut self.scratch.k[0]);
        self.scratch.k_stall_zero[0] = self.derivative_stall_rest(&mut k0);
        self.scratch.k[0] = k0;
        // The next step's first stage is this same evaluation, unless the state's time is a
        // sample of a sampled gust with another segment after it (first stages look right).
        let t = self.time_s;
        self.scratch.k0_current = !self.gust.depends_on_side()
            || self.gust.eval_side(t, Side::Left) == self.gust.eval_side(t, Side::Right);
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
        self.scratch.k_stall_zero[0] = self.derivative_stall_rest(&mut k0);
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

/// `rk4_stages` compiled for AVX2 (see `simd.rs`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rk4_avx2_body(m: &mut Model) -> bool {
    m.rk4_stages(|args| rhs_avx2_body(args))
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
    let munk_volume_m3 = if p.tip.munk_moment {
        tip_body_volume_m3(&p.tip)
    } else {
        0.0
    };
    let coupling = coupling_terms(s);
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
            .chain([0.0; STRIP_PAD])
            .collect(),

        tip_f: at(1.0),
        root_f: at(0.0),
        mid_f: at(p.sensors.midspan_accel_station),
        tipacc_f: at(p.sensors.tip_accel_station),
        gust_w: gust_w.into_iter().chain([0.0; STRIP_PAD]).collect(),
        gust_tip,
        flap_at_strips: LaneMatrix::new(s.n_flap, na, |j, l| strip_modes[l * n + s.n_lag + j]),
        minv: LaneMatrix::new(n, n, |r, c| minv[(r, c)]),
        kc: LaneMatrix::new(n, 2 * n, |r, c| {
            if c < n {
                s.stiffness[(r, c)]
            } else {
                s.damping[(r, c - n)]
            }
        }),
        damping_diag: (0..n).map(|r| s.damping[(r, r)]).collect(),
        aero_on,
        munk_volume_m3,
        extra_damping: vec![0.0; n],
        simd: Simd::detect(),
        coupling_shared: shared_coupling(&coupling),
        coupling,
    })
}

/// A bar with a paraboloid at each end: a paraboloid holds half the volume of its enclosing
/// cylinder, so each end of length h counts h/2 of the bar's cross-section.
pub(crate) fn tip_body_volume_m3(t: &crate::params::TipBodyParams) -> f64 {
    std::f64::consts::PI * t.radius_m.powi(2) * (t.length_m - t.end_length_m)
}

fn shared_coupling(terms: &[(usize, usize, usize, f64)]) -> Option<(usize, usize)> {
    let &(a, _, k, _) = terms.first()?;
    terms
        .iter()
        .all(|&(ta, tb, tk, _)| ta == a && tk == k && tb != a && tb != k && a != k)
        .then_some((a, k))
}

fn coupling_terms(s: &Structure) -> Vec<(usize, usize, usize, f64)> {
    let (nv, nw, nt) = (s.n_lag, s.n_flap, s.n_torsion);
    let mut terms = Vec::new();
    for i in 0..nv {
        for j in 0..nw {
            for k in 0..nt {
                let t = s.coupling_n_m * s.t_ijk[(i * nw + j) * nt + k];
                if t != 0.0 {
                    terms.push((i, nv + j, nv + nw + k, t));
                }
            }
        }
    }
    terms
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

#[cfg(test)]
mod tip_body_tests {
    use super::tip_body_volume_m3;
    use crate::ModelParams;

    /// The body's profile integrated slice by slice: r(x)^2 grows linearly over each
    /// paraboloidal end and is R^2 along the bar.
    fn integrated_volume_m3(length_m: f64, end_m: f64, radius_m: f64) -> f64 {
        let n = 200_000;
        let dx = length_m / n as f64;
        (0..n)
            .map(|i| {
                let x = (i as f64 + 0.5) * dx;
                let from_end = x.min(length_m - x);
                let r2 = if end_m > 0.0 && from_end < end_m {
                    radius_m * radius_m * from_end / end_m
                } else {
                    radius_m * radius_m
                };
                std::f64::consts::PI * r2 * dx
            })
            .sum()
    }

    #[test]
    fn volume_is_the_bar_with_paraboloidal_ends() {
        let t = ModelParams::duke_hale().tip;
        let v = tip_body_volume_m3(&t);
        let want = integrated_volume_m3(t.length_m, t.end_length_m, t.radius_m);
        assert!((v - want).abs() / want < 1e-6, "{v:e} vs {want:e}");
        // Paper geometry: 8.8 % less than the flat-ended cylinder of the same length.
        let flat = std::f64::consts::PI * t.radius_m.powi(2) * t.length_m;
        assert!((flat / v - 1.088).abs() < 1e-3, "ratio {}", flat / v);
        let mut cyl = t.clone();
        cyl.end_length_m = 0.0;
        assert_eq!(tip_body_volume_m3(&cyl), flat);
    }
}

#[cfg(test)]
mod coupling_tests {
    use super::shared_coupling;
    use crate::{Flow, GustInput, GustSignal, Model, ModelParams};

    #[test]
    fn the_paper_configuration_shares_its_lag_and_torsion_coordinates() {
        let flow = Flow {
            airspeed_mps: 18.5,
            theta0_rad: 0.0,
        };
        let m = Model::new(
            ModelParams::duke_hale(),
            flow,
            GustInput::uniform(GustSignal::None),
        )
        .expect("paper configuration");
        assert!(!m.core.coupling.is_empty());
        assert_eq!(m.core.coupling_shared, Some((0, m.core.n - 1)));
    }

    #[test]
    fn terms_that_differ_in_either_shared_coordinate_take_the_general_sums() {
        assert_eq!(shared_coupling(&[]), None);
        assert_eq!(
            shared_coupling(&[(0, 1, 5, 1.0), (0, 2, 5, 2.0)]),
            Some((0, 5))
        );
        assert_eq!(shared_coupling(&[(0, 1, 5, 1.0), (1, 2, 5, 2.0)]), None);
        assert_eq!(shared_coupling(&[(0, 1, 5, 1.0), (0, 2, 6, 2.0)]), None);
        // A flap coordinate equal to a shared one would be summed in two places.
        assert_eq!(shared_coupling(&[(0, 5, 5, 1.0)]), None);
    }
}
