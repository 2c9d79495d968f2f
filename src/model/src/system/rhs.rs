//! dx/dt = f(t, x): the hot path of every simulation (four calls per RK4 step).
//!
//! The strips are processed L at a time as packed values (`lanes.rs`), kinematics,
//! loads and their tilt in one pass, with the configuration branches outside the arithmetic;
//! the rare paths (stall, large inflow angles) run only when a strip needs them. The
//! aerodynamic states are stored by kind ([kind * Na + strip]) so that a row of strips loads
//! as one value.

use std::ops::{Mul, Sub};

use super::lane_matrix::dot;
use super::lanes::Lanes;
use super::simd::Simd;
use super::{AERO_STATES, Core, Flow, MIN_AIRSPEED_MPS, STRIP_PAD};
use crate::aero::{Polar, stall_coefficients};
use crate::gust::{GustInput, Side};
use crate::params::ModelParams;

/// Work arrays of one right-hand-side evaluation, one row of Na entries per quantity, in one
/// buffer.
#[derive(Debug, Clone)]
pub(super) struct StripWork {
    buf: Vec<f64>,
}

const STRIP_ROWS: usize = 11;

/// The rows of `StripWork`, as slices whose length the caller states, so that with a
/// compile-time Na every index into them is checked once, here, rather than in the loops.
struct Rows<'a> {
    /// Resultant velocity U_r.
    ur: &'a mut [f64],
    /// W0' without the structural accelerations (they are solved for later).
    w0dot_na: &'a mut [f64],
    /// Effective angle of attack.
    alpha: &'a mut [f64],
    /// Strip loads in the flap and lag directions and the moment about the elastic axis.
    fw: &'a mut [f64],
    fv: &'a mut [f64],
    mea: &'a mut [f64],
    /// Stall deficits of lift, moment and drag.
    dcl: &'a mut [f64],
    dcm: &'a mut [f64],
    dcd: &'a mut [f64],
    /// Flap and twist accelerations.
    wdd: &'a mut [f64],
    pdd: &'a mut [f64],
}

fn take<'a>(rest: &mut &'a mut [f64], na: usize) -> &'a mut [f64] {
    let (a, b) = std::mem::take(rest).split_at_mut(na);
    *rest = b;
    a
}

/// A work row's length: the strips and `STRIP_PAD` more, so that a lane value stores whole
/// at any strip (the padding's values are never read).
#[inline(always)]
fn row_len(na: usize) -> usize {
    na + STRIP_PAD
}

impl StripWork {
    pub(super) fn new(na: usize) -> Self {
        Self {
            buf: vec![0.0; STRIP_ROWS * row_len(na)],
        }
    }

    /// Zero stall deficits (no strip past the stall angle).
    fn clear_deficits(&mut self, na: usize) {
        let s = self.rows(na);
        for v in [s.dcl, s.dcm, s.dcd] {
            v.fill(0.0);
        }
    }

    /// The rows, each `row_len(na)` long.
    #[inline(always)]
    fn rows(&mut self, na: usize) -> Rows<'_> {
        let na = row_len(na);
        let mut rest = &mut self.buf[..STRIP_ROWS * na];
        Rows {
            ur: take(&mut rest, na),
            w0dot_na: take(&mut rest, na),
            alpha: take(&mut rest, na),
            fw: take(&mut rest, na),
            fv: take(&mut rest, na),
            mea: take(&mut rest, na),
            dcl: take(&mut rest, na),
            dcm: take(&mut rest, na),
            dcd: take(&mut rest, na),
            wdd: take(&mut rest, na),
            pdd: take(&mut rest, na),
        }
    }
}

/// Scratch buffers so that evaluating the right-hand side never allocates.
#[derive(Debug, Clone)]
pub(super) struct Scratch {
    pub(super) k: [Vec<f64>; 4],
    pub(super) xt: Vec<f64>,
    pub(super) force: Vec<f64>,
    pub(super) nl: Vec<f64>,
    /// [K C] [q; qd], computed before the strips.
    pub(super) kx: Vec<f64>,
    pub(super) qddot: Vec<f64>,
    pub(super) strips: StripWork,
    /// (t, side, alpha_G0, rate) of the last gust evaluation.
    pub(super) gust_cache: (f64, Side, f64, f64),
    /// k[0] holds f(t, x) for the current state (set by `outputs`, cleared by any change).
    pub(super) k0_current: bool,
    /// Whether k[i]'s stall derivatives are all +0 (the last evaluation into it found the
    /// stall states at rest, see `rhs`), so that the next one need not write them again.
    pub(super) k_stall_zero: [bool; 4],
    /// Whether `xt`'s stall states are all +0 (a stage that skips them relies on it).
    pub(super) xt_stall_zero: bool,
}

impl Scratch {
    pub(super) fn new(n: usize, na: usize) -> Self {
        let nx = 2 * n + AERO_STATES * na;
        Self {
            k: std::array::from_fn(|_| vec![0.0; nx]),
            xt: vec![0.0; nx],
            force: vec![0.0; n],
            nl: vec![0.0; n],
            kx: vec![0.0; n],
            qddot: vec![0.0; n],
            strips: StripWork::new(na),
            gust_cache: (f64::NAN, Side::Right, 0.0, 0.0),
            k0_current: false,
            k_stall_zero: [false; 4],
            xt_stall_zero: false,
        }
    }
}

#[inline]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Below this inflow angle the degree-5 series of sin and cos is exact to 1e-11.
const SERIES_LIMIT_RAD: f64 = 0.1;

/// sin and cos of a small angle by series: several times cheaper than libm's sin_cos, which
/// would otherwise be the largest cost of a strip, and lane-wise. Multiplications by
/// reciprocal constants rather than divisions, which the compiler may not substitute itself.
#[inline(always)]
fn series_sin_cos<T>(x: T) -> (T, T)
where
    T: Copy + From<f64> + Mul<Output = T> + Sub<Output = T>,
{
    const I6: f64 = 1.0 / 6.0;
    const I20: f64 = 1.0 / 20.0;
    const I12: f64 = 1.0 / 12.0;
    const I30: f64 = 1.0 / 30.0;
    let k = T::from;
    let x2 = x * x;
    (
        x * (k(1.0) - x2 * k(I6) * (k(1.0) - x2 * k(I20))),
        k(1.0) - x2 * k(0.5) * (k(1.0) - x2 * k(I12) * (k(1.0) - x2 * k(I30))),
    )
}

#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < SERIES_LIMIT_RAD {
        series_sin_cos(x)
    } else {
        x.sin_cos()
    }
}

/// A size known at compile time when `K` is non-zero, else the runtime one. The paper
/// configuration (6 modes: 1 lag, 4 flap, 1 torsion; 10 strips; a fifth flap mode with the
/// bi-beam's second) gets its own instance of the right-hand side, in
/// which every loop has a constant trip count: the compiler then unrolls the short loops and
/// drops their bounds checks, which otherwise cost more than the arithmetic. Floating-point
/// results are the same bits in both instances (no reassociation either way).
#[inline(always)]
fn dim<const K: usize>(runtime: usize) -> usize {
    if K == 0 { runtime } else { K }
}

/// One right-hand-side evaluation's inputs and outputs.
pub(super) struct RhsArgs<'a> {
    pub(super) c: &'a Core,
    pub(super) p: &'a ModelParams,
    pub(super) gust: &'a GustInput,
    pub(super) flow: &'a Flow,
    pub(super) t: (f64, Side),
    pub(super) x: &'a [f64],
    pub(super) dx: &'a mut [f64],
    pub(super) scratch: &'a mut Scratch,
    /// What the caller knows of the stall states, to skip what would change no bit.
    pub(super) stall: StallHint,
}

/// Facts about the stall states the caller (RK4) knows from the evaluations before.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct StallHint {
    /// x's stall states are all +0: no need to look at them.
    pub(super) x_zero: bool,
    /// dx's stall derivatives already hold +0: at rest, no need to write them.
    pub(super) dx_zero: bool,
}

/// dx/dt = f(t, x). Fills `scratch.qddot` and `scratch.force` as by-products. Returns
/// whether the stall derivatives were set to exact +0 because the flow is attached with the
/// stall states at rest (RK4 then need not carry those states through its stages).
#[allow(clippy::too_many_arguments)]
pub(super) fn rhs(
    c: &Core,
    p: &ModelParams,
    gust: &GustInput,
    flow: &Flow,
    t: (f64, Side),
    x: &[f64],
    dx: &mut [f64],
    scratch: &mut Scratch,
) -> bool {
    let args = RhsArgs {
        c,
        p,
        gust,
        flow,
        t,
        x,
        dx,
        scratch,
        stall: StallHint::default(),
    };
    match c.simd {
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2(cpu) => super::simd::rhs_avx2(cpu, args),
        Simd::Baseline => rhs_baseline(args),
    }
}

/// The right-hand side in the target's baseline instruction set: two strips per value, five
/// values a block (the paper's ten strips).
pub(super) fn rhs_baseline(args: RhsArgs<'_>) -> bool {
    match shape(args.c) {
        Shape::Paper => baseline_paper(args),
        Shape::BiBeam => baseline_bibeam(args),
        Shape::General => baseline_general(args),
    }
}

/// The right-hand side with AVX2 code generation: four strips per value, three values a
/// block (the paper's ten strips and two repeated ones).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn rhs_avx2_body(args: RhsArgs<'_>) -> bool {
    match shape(args.c) {
        Shape::Paper => avx2_paper(args),
        Shape::BiBeam => avx2_bibeam(args),
        Shape::General => avx2_general(args),
    }
}

/// The configurations with an instance of their own, every loop of known length: the paper's
/// (6 modes: 1 lag, 4 flap, 1 torsion; 10 strips), the same with the bi-beam's second mode
/// (the virtual rig's truth), and any other (sizes at run time).
enum Shape {
    Paper,
    BiBeam,
    General,
}

#[inline(always)]
fn shape(c: &Core) -> Shape {
    match (c.n, c.na, c.nv, c.nw) {
        (6, 10, 1, 4) => Shape::Paper,
        (7, 10, 1, 5) => Shape::BiBeam,
        _ => Shape::General,
    }
}

// Each instance is a function of its own, not inlined into one dispatcher: one dispatcher
// holding all three had a 3.7 kB stack frame for their spills (the paper's instance alone
// needs 1.3 kB). A frame that large spans nearly every 4 kB offset, so some spill slot sits
// 4 kB from a heap row the same code stores and loads, which the processor may take for
// one another; the split measured 5-10 % faster in the binary, run alternately.
macro_rules! instance {
    ($name:ident, $($feature:literal)?, $n:literal, $na:literal, $nv:literal, $nw:literal, $l:literal, $b:literal) => {
        #[inline(never)]
        $(#[cfg(target_arch = "x86_64")] #[target_feature(enable = $feature)])?
        fn $name(args: RhsArgs<'_>) -> bool {
            rhs_sized::<$n, $na, $nv, $nw, $l, $b>(args)
        }
    };
}
instance!(baseline_paper, , 6, 10, 1, 4, 2, 5);
instance!(baseline_bibeam, , 7, 10, 1, 5, 2, 5);
instance!(baseline_general, , 0, 0, 0, 0, 2, 5);
instance!(avx2_paper, "avx2", 6, 10, 1, 4, 4, 3);
instance!(avx2_bibeam, "avx2", 7, 10, 1, 5, 4, 3);
instance!(avx2_general, "avx2", 0, 0, 0, 0, 4, 3);

#[inline(always)]
fn rhs_sized<
    const N: usize,
    const NA: usize,
    const NV: usize,
    const NW: usize,
    const L: usize,
    const B: usize,
>(
    args: RhsArgs<'_>,
) -> bool {
    let RhsArgs {
        c,
        p,
        gust,
        flow,
        t: (t, side),
        x,
        dx,
        scratch,
        stall,
    } = args;
    let n = dim::<N>(c.n);
    let (nv, nw) = (dim::<NV>(c.nv), dim::<NW>(c.nw));
    let na = dim::<NA>(c.na);
    let x = &x[..2 * n + AERO_STATES * na];
    let dx = &mut dx[..2 * n + AERO_STATES * na];
    let (q, rest) = x.split_at(n);
    let (qd, aero) = rest.split_at(n);
    dx[..n].copy_from_slice(qd);
    let u = flow.airspeed_mps;
    let aero_active = c.aero_on && u > MIN_AIRSPEED_MPS;

    let force = &mut scratch.force[..n];
    let mut any_stall = false;
    if aero_active {
        // RK4 evaluates the two midpoint stages at the same time, and a step's last stage is
        // the next step's first: reuse the gust there (the sides of one time agree unless
        // the signal is sampled).
        let (ct, cside, ..) = scratch.gust_cache;
        let (ag0, ag0_rate) = if ct == t && (cside == side || !gust.depends_on_side()) {
            (scratch.gust_cache.2, scratch.gust_cache.3)
        } else {
            let (a, r) = gust.eval_side(t, side);
            scratch.gust_cache = (t, side, a, r);
            (a, r)
        };
        // The tip body's moment before the strips: with two lanes (the baseline) it measured
        // faster there, with four the same.
        let munk = (c.munk_volume_m3 > 0.0).then(|| munk_moment::<N, NV, NW>(c, flow, ag0, q, qd));
        any_stall = strip_loads::<N, NA, NV, NW, L, B>(
            c,
            p,
            flow,
            (ag0, ag0_rate),
            q,
            qd,
            aero,
            &mut dx[2 * n..2 * n + na],
            &mut scratch.strips,
        );
        let s = scratch.strips.rows(na);
        let gw = c.span * c.span * c.strip_weight;
        let gm = c.span * c.strip_weight;
        let (fv, fw, mea) = (&*s.fv, &*s.fw, &*s.mea);
        let col = |j: usize| &c.strip_cols[j * na..(j + 1) * na];
        for j in 0..nv {
            force[j] = gw * dot(col(j), fv);
        }
        for r0 in (0..nw).step_by(L) {
            let f = Lanes::<L>::splat(gw) * c.flap_at_strips.dot_rows::<L>(nw, r0, na, fw);
            f.store(&mut force[nv..nv + nw], r0);
        }
        for j in nv + nw..n {
            force[j] = gm * dot(col(j), mea);
        }
        if let Some(dm) = munk {
            // The tip body's moment on the torsion modes.
            for k in nv + nw..n {
                force[k] += c.tip_f[k] * dm;
            }
        }
    } else {
        force.fill(0.0);
    }

    // Structure: M_tot qdd = Q - [K C] [q; qd] - f_NL(q). The sums of the state alone come
    // after the strips in the code, so that the strips' longer chain starts first and these
    // fill the slots it leaves: the restoring force (rows as lanes, `lane_matrix.rs`: the
    // bits of one dot product per row) and the coupling.
    let nl = &mut scratch.nl[..n];
    coupling_force(c, q, nl);
    let qqd = &x[..2 * n];
    let kx = &mut scratch.kx[..n];
    for r0 in (0..n).step_by(L) {
        c.kc.dot_rows::<L>(n, r0, 2 * n, qqd).store(kx, r0);
    }
    let kx = &scratch.kx[..n];
    for r0 in (0..n).step_by(L) {
        (Lanes::<L>::load(force, r0) - Lanes::load(nl, r0) - Lanes::load(kx, r0)).store(nl, r0);
    }
    let nl = &*nl;
    let qddot = &mut scratch.qddot[..n];
    for r0 in (0..n).step_by(L) {
        c.minv.dot_rows::<L>(n, r0, n, nl).store(qddot, r0);
    }
    dx[n..2 * n].copy_from_slice(&scratch.qddot);

    let stall_dx = &mut dx[2 * n + na..];
    let stall_x = &aero[na..];
    // Integer OR of the bits without the sign: zero exactly when every state is +-0, and,
    // unlike an early-exit search, one vectorised pass.
    let stall_bits = if stall.x_zero {
        0
    } else {
        stall_x.iter().fold(0u64, |acc, g| acc | (g.to_bits() << 1))
    };
    if !aero_active || (!any_stall && stall_bits == 0) {
        // Attached flow with the stall states at rest: their derivatives are exactly zero.
        if !stall.dx_zero {
            stall_dx.iter_mut().for_each(|d| *d = 0.0);
        }
        return true;
    }
    if !any_stall {
        scratch.strips.clear_deficits(na);
    }
    stall_states::<N, NA, NV, NW>(c, p, &scratch.qddot, aero, stall_dx, &mut scratch.strips);
    false
}

/// The structural coupling f_NL(q) into `nl`: the same products in the same order as
/// `Structure::coupling_force`.
#[inline(always)]
fn coupling_force(c: &Core, q: &[f64], nl: &mut [f64]) {
    nl.fill(0.0);
    if let Some((a, k)) = c.coupling_shared {
        // The same sums from 0 in the same order, the shared two in registers.
        let (v, f) = (q[a], q[k]);
        let (mut sa, mut sk) = (0.0, 0.0);
        for &(_, b, _, t) in &c.coupling {
            let w = q[b];
            sa += t * w * f;
            nl[b] += t * v * f;
            sk += t * v * w;
        }
        (nl[a], nl[k]) = (sa, sk);
    } else {
        for &(a, b, k, t) in &c.coupling {
            let (v, w, f) = (q[a], q[b], q[k]);
            nl[a] += t * w * f;
            nl[b] += t * v * f;
            nl[k] += t * v * w;
        }
    }
}

/// Strip kinematics, ONERA attached-flow loads and the circulation derivative (row 0 of the
/// aerodynamic states), L strips at a time in blocks of B values. Returns whether any strip is past the static
/// stall angle.
///
/// Each strip's arithmetic is the scalar expression of numerics revision 3, operation for
/// operation (the kinematics sum the modes in order from zero, as the axpy passes did), so
/// the lanes change no bit.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn strip_loads<
    const N: usize,
    const NA: usize,
    const NV: usize,
    const NW: usize,
    const L: usize,
    const B: usize,
>(
    c: &Core,
    p: &ModelParams,
    flow: &Flow,
    (ag0, ag0_rate): (f64, f64),
    q: &[f64],
    qd: &[f64],
    aero: &[f64],
    dcirc: &mut [f64],
    work: &mut StripWork,
) -> bool {
    let (n, na) = (dim::<N>(c.n), dim::<NA>(c.na));
    let (nv, nw) = (dim::<NV>(c.nv), dim::<NW>(c.nw));
    let s = work.rows(na);
    let o = &p.aero.onera;
    let (b, chord, span) = (c.semichord, c.chord, c.span);
    let u = flow.airspeed_mps;
    let theta0 = flow.theta0_rad;
    let half_rho_c = 0.5 * c.rho * chord;
    let inv_u = 1.0 / u;
    let inv_b = 1.0 / b;
    // With the lag velocity off, U + 0 * v' = U and max(U, 0.1 U) = U: the same bits as a
    // separate branch, without one in the loop.
    let lag_gain = if p.aero.lag_velocity_in_airspeed {
        1.0
    } else {
        0.0
    };
    let (cm0, cd0) = (p.aero.polar.cm0, p.aero.polar.cd0);
    // Rows to load from run on into what follows them (the next row, the stall states, the
    // zeros after the mode values), so that a lane value past the last strip loads whole;
    // the lanes past it compute what is never stored.
    let g_circ = aero;
    let g_lift = &aero[na..];
    let g_mom = &aero[3 * na..];
    let g_drag = &aero[5 * na..];
    let gust_w = &c.gust_w[..na + STRIP_PAD];
    let dcirc = &mut dcirc[..na];
    let cols = &c.strip_cols[..n * na + STRIP_PAD];
    let stall_angle = p.aero.polar.stall_angle_rad;
    let lift_tilt = p.aero.lift_tilt;
    let v = Lanes::<L>::splat;
    let mut any_stall = false;
    // Each quantity is a pass over a block of lane values, so the passes' operations are
    // independent across the block (the divisions pipeline, nothing waits on one strip)
    // and the block's constant size lets every pass unroll into registers.
    // One value per chunk of the block, by an index loop (no closures or `array::from_fn`,
    // which can stay out-of-line calls in the AVX2 instance).
    macro_rules! blk {
        (|$c:ident| $e:expr) => {{
            let mut out = [v(0.0); B];
            for $c in 0..B {
                out[$c] = $e;
            }
            out
        }};
    }
    for i0 in (0..na).step_by(B * L) {
        macro_rules! load {
            ($row:expr, $c:expr) => {
                Lanes::<L>::load($row, i0 + $c * L)
            };
        }
        let zero = [v(0.0); B];
        let (mut wdot, mut vdot, mut phi, mut phidot) = (zero, zero, zero, zero);
        for j in 0..nv {
            let (g, col) = (v(span * qd[j]), &cols[j * na..]);
            for c in 0..B {
                vdot[c] = vdot[c] + g * load!(col, c);
            }
        }
        for j in nv..nv + nw {
            let (g, col) = (v(span * qd[j]), &cols[j * na..]);
            for c in 0..B {
                wdot[c] = wdot[c] + g * load!(col, c);
            }
        }
        for j in nv + nw..n {
            let (gq, gqd, col) = (v(q[j]), v(qd[j]), &cols[j * na..]);
            for c in 0..B {
                let cj = load!(col, c);
                phi[c] = phi[c] + gq * cj;
                phidot[c] = phidot[c] + gqd * cj;
            }
        }
        // Each result is stored as soon as it is made, and what the tilt needs is formed
        // early, so that few values live across the passes (the AVX2 registers hold sixteen).
        let at = |c: usize| i0 + c * L;
        let lanes = |c: usize| na - at(c).min(na);
        let gw = blk!(|c| load!(gust_w, c));
        let ur = blk!(|c| (v(u) + v(lag_gain) * vdot[c]).max(v(0.1 * u)));
        let ag = blk!(|c| gw[c] * v(ag0));
        let w0 = blk!(|c| ur[c] * (v(theta0) + phi[c] + ag[c]) - wdot[c] - v(0.5 * b) * phidot[c]);
        let phi_in = blk!(|c| v(theta0) + ag[c] - wdot[c] * v(inv_u));
        let w0dot_na = blk!(|c| ur[c] * (phidot[c] + gw[c] * v(ag0_rate)));
        // The passes run in the order of the longest chain to the forces: the tilt of the
        // lift and the flap and lag loads first, then the moment, the circulation's rate and
        // the stall test (used only by a branch after the block), since the block is longer
        // than the processor's window and a later pass cannot start before it is reached.
        // Per lane the series or libm exactly as `small_sin_cos` chooses.
        let tilt = |phi_in: Lanes<L>, lanes: usize| {
            if phi_in.all_abs_below(SERIES_LIMIT_RAD, lanes) {
                series_sin_cos(phi_in)
            } else {
                let (mut sn, mut cs) = (v(0.0), v(0.0));
                for k in 0..L {
                    (sn.0[k], cs.0[k]) = small_sin_cos(phi_in.0[k]);
                }
                (sn, cs)
            }
        };
        // With two lanes (five values a block) the tilt made early kept too many values
        // live for the sixteen registers; it is made where it is used there.
        let early_tilt = lift_tilt && L >= 4;
        let zero = [v(0.0); B];
        let (mut sn, mut cs) = (zero, zero);
        if early_tilt {
            for c in 0..B {
                (sn[c], cs[c]) = tilt(phi_in[c], lanes(c));
            }
        }
        let w1 = blk!(|c| v(b) * phidot[c]);
        let circ_drive = blk!(|c| v(o.lift_slope_per_rad) * w0[c] + v(o.sigma_l) * w1[c]);
        let gc = blk!(|c| load!(g_circ, c));
        let lift = blk!(|c| {
            let gl1 = gc[c] + v(o.alpha_l) * circ_drive[c];
            v(half_rho_c) * (ur[c] * (gl1 + load!(g_lift, c)) + v(o.s_l * b) * w0dot_na[c])
        });
        let drag = blk!(|c| v(half_rho_c) * (ur[c] * ur[c] * v(cd0) + ur[c] * load!(g_drag, c)));
        for c in 0..B {
            let (lift, drag) = (lift[c], drag[c]);
            let (fw, fv) = if !lift_tilt {
                (lift, -drag)
            } else {
                let (sn, cs) = if early_tilt {
                    (sn[c], cs[c])
                } else {
                    tilt(phi_in[c], lanes(c))
                };
                (lift * cs + drag * sn, lift * sn - drag * cs)
            };
            fw.store(s.fw, at(c));
            fv.store(s.fv, at(c));
        }
        for c in 0..B {
            let (ur, w1) = (ur[c], w1[c]);
            let mc4 = v(half_rho_c * chord)
                * (ur * ur * v(cm0)
                    + ur * load!(g_mom, c)
                    + v(o.sigma_m_prime * b) * w0dot_na[c]
                    + v(o.sigma_m) * ur * w1);
            (mc4 + v(0.25 * chord) * lift[c]).store(s.mea, at(c));
        }
        for c in 0..B {
            let dc =
                v(o.lambda_l) * ur[c] * v(inv_b) * (v(1.0 - o.alpha_l) * circ_drive[c] - gc[c]);
            dc.store(dcirc, at(c));
        }
        // Whether a strip is past the stall angle (a NaN strip is not). With four lanes, by
        // the largest |alpha| of the block, one horizontal step per block; with two (SSE2,
        // without a blend for `f64::max`) a test per value measured faster.
        let mut alpha_max = v(0.0);
        for c in 0..B {
            let alpha = w0[c] * (v(1.0) / ur[c]);
            alpha.store(s.alpha, at(c));
            if L >= 4 {
                alpha_max = alpha_max.max(alpha.abs_first(lanes(c)));
            } else {
                any_stall |= alpha.any_abs_above(stall_angle, lanes(c));
            }
            w0dot_na[c].store(s.w0dot_na, at(c));
            ur[c].store(s.ur, at(c));
        }
        any_stall |= alpha_max.max_lane() > stall_angle;
    }

    // The polar is exactly linear below the stall angle, so the deficits are exactly zero
    // there; only a strip past it needs the (exp-bearing) stall polar. Without one the rows
    // are zeroed only if the stall states are evaluated (`rhs_sized`): in attached flow at
    // rest nothing reads them.
    if any_stall {
        let polar = Polar {
            p: &p.aero.polar,
            lift_slope_per_rad: o.lift_slope_per_rad,
        };
        for l in 0..na {
            let d = polar.deficits(s.alpha[l]);
            (s.dcl[l], s.dcm[l], s.dcd[l]) = (d.lift, d.moment, d.drag);
        }
    }
    any_stall
}

/// Munk moment of the tip slender body (N m), which acts on the torsion modes.
#[inline(always)]
fn munk_moment<const N: usize, const NV: usize, const NW: usize>(
    c: &Core,
    flow: &Flow,
    ag0: f64,
    q: &[f64],
    qd: &[f64],
) -> f64 {
    let (nv, nw, n) = (dim::<NV>(c.nv), dim::<NW>(c.nw), dim::<N>(c.n));
    let (q, qd, tip_f) = (&q[..n], &qd[..n], &c.tip_f[..n]);
    let u = flow.airspeed_mps;
    let (mut phi_t, mut wdot_t) = (0.0, 0.0);
    for k in nv + nw..n {
        phi_t += tip_f[k] * q[k];
    }
    for j in nv..nv + nw {
        wdot_t += tip_f[j] * qd[j];
    }
    let alpha_b = flow.theta0_rad + phi_t + c.gust_tip * ag0 - c.span * wdot_t / u;
    c.rho * u * u * c.munk_volume_m3 * alpha_b
}

/// Stall states (rows 1..7), forced by W0' that now includes the accelerations just solved
/// for.
fn stall_states<const N: usize, const NA: usize, const NV: usize, const NW: usize>(
    c: &Core,
    p: &ModelParams,
    qdd: &[f64],
    aero: &[f64],
    stall_dx: &mut [f64],
    work: &mut StripWork,
) {
    let (n, na) = (dim::<N>(c.n), dim::<NA>(c.na));
    let (nv, nw) = (dim::<NV>(c.nv), dim::<NW>(c.nw));
    let s = work.rows(na);
    let (b, span) = (c.semichord, c.span);
    let o = &p.aero.onera;
    let laws = [&o.stall_lift, &o.stall_moment, &o.stall_drag];
    s.wdd.fill(0.0);
    s.pdd.fill(0.0);
    for j in nv..n {
        let col = &c.strip_cols[j * na..(j + 1) * na];
        if j < nv + nw {
            axpy(s.wdd, span * qdd[j], col);
        } else {
            axpy(s.pdd, qdd[j], col);
        }
    }
    // Row r of the aerodynamic states is aero[r * na..]; stall_dx starts at row 1.
    let row = |r: usize, l: usize| r * na + l;
    for l in 0..na {
        let (dcl, dcm, dcd) = (s.dcl[l], s.dcm[l], s.dcd[l]);
        let at_rest = (1..AERO_STATES).all(|r| aero[row(r, l)] == 0.0);
        if dcl == 0.0 && dcm == 0.0 && dcd == 0.0 && at_rest {
            for r in 1..AERO_STATES {
                stall_dx[row(r - 1, l)] = 0.0;
            }
            continue;
        }
        let ur = s.ur[l];
        let tau = b / ur;
        let w0dot = s.w0dot_na[l] - s.wdd[l] - 0.5 * b * s.pdd[l];
        let inv_tau2 = 1.0 / (tau * tau);
        for (m, (law, dc)) in laws.iter().zip([dcl, dcm, dcd]).enumerate() {
            let (aa, rr, ee) = stall_coefficients(law, dcl);
            let g = aero[row(1 + 2 * m, l)];
            let gd = aero[row(2 + 2 * m, l)];
            stall_dx[row(2 * m, l)] = gd;
            stall_dx[row(2 * m + 1, l)] =
                (-(rr * ur * dc + ee * tau * w0dot) - aa * tau * gd - rr * g) * inv_tau2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gust::GustSignal;
    use crate::system::Model;

    /// The compile-time-sized instance must give the same bits as the general one, on the
    /// attached path and on the stall and large-angle paths.
    #[test]
    fn sized_and_general_instances_agree_bit_for_bit() {
        let gust = GustInput::uniform(GustSignal::Harmonic {
            frequency_hz: 12.5,
            a1_rad: 0.02,
            a2_rad: 0.003,
            phase2_rad: 0.4,
        });
        for theta0_rad in [0.0, 0.05, 0.3] {
            let flow = Flow {
                airspeed_mps: 18.5,
                theta0_rad,
            };
            let mut m = Model::new(ModelParams::duke_hale(), flow, gust.clone())
                .expect("paper configuration");
            assert_eq!((m.core.n, m.core.na), (6, 10));
            let mut x: Vec<f64> = (0..m.state_len())
                .map(|i| 1e-3 * ((i as f64) * 0.7).sin())
                .collect();
            if theta0_rad == 0.0 {
                // Stall states at rest: the skip path.
                let n = m.core.n;
                x[2 * n + m.core.na..].fill(0.0);
            }
            let mut a = vec![0.0; x.len()];
            let mut b = vec![0.0; x.len()];
            let Model {
                core,
                params,
                gust,
                scratch,
                ..
            } = &mut m;
            let t = (0.013, Side::Right);
            let (c, p, g) = (&*core, &*params, &*gust);
            macro_rules! eval {
                ($f:expr, $dx:expr) => {
                    $f(RhsArgs {
                        c,
                        p,
                        gust: g,
                        flow: &flow,
                        t,
                        x: &x,
                        dx: $dx,
                        scratch,
                        stall: StallHint::default(),
                    })
                };
            }
            let rest = eval!(rhs_sized::<6, 10, 1, 4, 2, 5>, &mut a);
            // Only the case with the stall states at rest and attached flow skips them.
            assert_eq!(rest, theta0_rad == 0.0, "theta0 = {theta0_rad}");
            assert_eq!(eval!(rhs_sized::<0, 0, 0, 0, 2, 5>, &mut b), rest);
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "theta0 = {theta0_rad}");
            assert!(a.iter().all(|v| v.is_finite()));
            // Other widths and blocks, and the AVX2 code where the CPU has it: same bits.
            assert_eq!(eval!(rhs_sized::<6, 10, 1, 4, 4, 3>, &mut b), rest);
            assert_eq!(bits(&a), bits(&b), "4 lanes, theta0 = {theta0_rad}");
            assert_eq!(eval!(rhs_sized::<0, 0, 0, 0, 2, 1>, &mut b), rest);
            assert_eq!(bits(&a), bits(&b), "1-value blocks, theta0 = {theta0_rad}");
            #[cfg(target_arch = "x86_64")]
            if let Simd::Avx2(cpu) = Simd::detect() {
                let avx2 = eval!(|args| crate::system::simd::rhs_avx2(cpu, args), &mut b);
                assert_eq!(avx2, rest);
                assert_eq!(bits(&a), bits(&b), "AVX2, theta0 = {theta0_rad}");
            }
        }
    }
}
