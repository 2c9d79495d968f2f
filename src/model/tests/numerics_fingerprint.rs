//! The bits of numerics revision 3, pinned: a hash of trajectories through every path of the
//! right-hand side (attached flow, stall states, large inflow angles, each gust kind, the
//! compile-time-sized instance and the general one). A speed-up must leave these hashes as
//! they are; a change of the maths bumps `NUMERICS_REVISION` and re-pins them, with its
//! reason in EXPERIMENTS.md. The hashes hold for this architecture and libm (the numerics
//! identity names both); elsewhere the test only checks that two runs agree.

use gustrig_model::{
    Flow, GustInput, GustSignal, Model, ModelParams, NUMERICS_REVISION, SampledGust,
};

mod common;

fn fnv1a(values: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn sampled() -> GustSignal {
    let mut g = SampledGust::with_capacity(4000);
    for i in 0..4000 {
        let t = f64::from(i) / 256.0;
        g.push(t, 0.02 * (7.0 * t).sin())
            .expect("increasing samples");
    }
    GustSignal::Sampled(g)
}

/// (case, strips, root pitch deg, airspeed m/s): 10 strips take the sized instance, 7 the
/// general one with a padded last lane; strips + 100 adds the bi-beam's second mode.
fn cases() -> Vec<(&'static str, GustSignal, usize, f64, f64)> {
    let harmonic = GustSignal::Harmonic {
        frequency_hz: 12.5,
        a1_rad: 1.26f64.to_radians(),
        a2_rad: 0.2f64.to_radians(),
        phase2_rad: 0.3,
    };
    let sweep = GustSignal::Sweep {
        f1_hz: 2.0,
        f2_hz: 30.0,
        period_s: 2.0,
        envelope_rad: [0.02, 0.001, 0.0, 0.0, 0.0],
    };
    let mut out = Vec::new();
    for strips in [10, 7] {
        out.push(("attached", harmonic.clone(), strips, 0.0, 18.5));
        out.push(("stalled", harmonic.clone(), strips, 10.0, 18.5));
        out.push(("sweep", sweep.clone(), strips, 2.0, 25.0));
        out.push(("sampled", sampled(), strips, 4.0, 18.5));
    }
    // Attached at first, stalled from the gust's first crest on: RK4 stops skipping the
    // stall states mid-run.
    out.push(("stall onset", harmonic.clone(), 10, 8.0, 18.5));
    out.push(("bi-beam, attached", harmonic.clone(), 110, 0.0, 18.5));
    out.push(("bi-beam, stalled", harmonic, 110, 10.0, 18.5));
    out
}

/// Hash of 8192 steps' tip accelerations (every 8th step, as the predictor reads them) and
/// the end state, and the number of steps after which the stall states were all exactly +0
/// (the steps that carry only the states before them). `baseline` runs the target's baseline
/// instruction set whatever this CPU has.
fn trajectory_hash(
    signal: &GustSignal,
    strips: usize,
    theta0_deg: f64,
    u: f64,
    baseline: bool,
) -> (u64, usize) {
    // The bi-beam's second mode: the virtual rig's truth, its own seven-mode sized instance.
    let mut p = if strips > 100 {
        common::with_second_mode()
    } else {
        ModelParams::duke_hale()
    };
    p.aero.strips = strips % 100;
    let flow = Flow {
        airspeed_mps: u,
        theta0_rad: theta0_deg.to_radians(),
    };
    let mut m = Model::new(p, flow, GustInput::uniform(signal.clone())).expect("model builds");
    if baseline {
        m.use_baseline_instruction_set();
    }
    let mut values = Vec::new();
    let stall_from = 2 * m.n_modes() + m.n_strips();
    let mut rest_steps = 0;
    for i in 0..8192 {
        m.step().expect("bounded");
        rest_steps += usize::from(m.state()[stall_from..].iter().all(|v| v.to_bits() == 0));
        if i % 8 == 0 {
            values.push(m.outputs().tip_flap_accel_mps2);
        }
    }
    values.extend_from_slice(m.state());
    (fnv1a(&values), rest_steps)
}

#[test]
fn revision_3_bits_are_unchanged() {
    assert_eq!(
        NUMERICS_REVISION, 3,
        "re-pin the hashes for the new revision"
    );
    let pinned: [u64; 11] = [
        0xa319_37ab_f43e_11cb,
        0xa21f_1578_73d8_c3a9,
        0x8b3f_9a4b_2146_cd3b,
        0x73dc_c0ad_8915_4753,
        0x9176_5de7_12bc_4c98,
        0x62c9_f9dc_5e6d_2e5b,
        0xde3f_c3c0_daef_e86c,
        0x2a0d_9877_046c_c600,
        0xdfc8_3d4b_b68e_4087,
        0xbb7e_aabd_7a27_3693,
        0xb532_b591_65cb_4442,
    ];
    // Pinned from the build before the stall states were skipped at rest (`stall onset`
    // was added then, its hash taken from that build).
    let pinned_here = cfg!(all(target_arch = "x86_64", target_os = "linux"));
    for ((name, signal, strips, theta0, u), want) in cases().into_iter().zip(pinned) {
        let (got, rest_steps) = trajectory_hash(&signal, strips, theta0, u, false);
        if name == "stall onset" {
            assert!(
                (1..8192).contains(&rest_steps),
                "{rest_steps} of 8192 steps at rest: the case must cross from one path to the other"
            );
        }
        // The second run in the baseline instruction set: on a CPU with AVX2 the two
        // instances' whole trajectories (stage skipping included) must agree too.
        assert_eq!(
            (got, rest_steps),
            trajectory_hash(&signal, strips, theta0, u, true),
            "{name}, {strips} strips: the run in the baseline instruction set differs"
        );
        if pinned_here {
            assert_eq!(
                got, want,
                "{name}, {strips} strips: the bits changed ({got:#018x}); a change of the \
                 numerics bumps NUMERICS_REVISION"
            );
        }
    }
}
