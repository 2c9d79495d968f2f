//! The bi-beam's second mode as an extra coordinate (spec §3.6 optional extension).

use gustrig_model::signal::rms;
use gustrig_model::{
    Flow, GustInput, GustSignal, ModeKind, Model, ModelParams, natural_modes, static_equilibrium,
};

mod common;
use common::with_second_mode;

/// One more mode; the modes away from 20–40 Hz move by under 1 %; the new one lands between
/// the wing's 25 Hz flap mode and the bi-beam's own 27.6 Hz, and is flap-like.
#[test]
fn adds_one_mode_near_the_wing_flap_mode() {
    let base = natural_modes(&ModelParams::duke_hale()).expect("modes");
    let with = natural_modes(&with_second_mode()).expect("modes");
    assert_eq!(with.len(), base.len() + 1);
    let outside = |f: f64| !(20.0..40.0).contains(&f);
    let base_out: Vec<f64> = base
        .iter()
        .map(|m| m.frequency_hz)
        .filter(|&f| outside(f))
        .collect();
    let with_out: Vec<f64> = with
        .iter()
        .map(|m| m.frequency_hz)
        .filter(|&f| outside(f))
        .collect();
    assert_eq!(base_out.len(), with_out.len());
    for (a, b) in base_out.iter().zip(&with_out) {
        assert!((a - b).abs() / a < 0.01, "{a} Hz moved to {b} Hz");
    }
    let band: Vec<_> = with
        .iter()
        .filter(|m| (20.0..40.0).contains(&m.frequency_hz))
        .collect();
    assert_eq!(band.len(), 3, "{band:?}");
    assert_eq!(
        band.iter().filter(|m| m.kind == ModeKind::Flap).count(),
        2,
        "{band:?}"
    );
}

/// Free vibration with aero and damping off still conserves energy (1e-6 over 1 s at
/// dt = 1/8192 s) with the support coordinate displaced.
#[test]
fn energy_is_conserved_with_the_second_mode() {
    let mut p = with_second_mode();
    p.aero.enabled = false;
    p.wing.damping_ratio_flap = 0.0;
    p.wing.damping_ratio_lag = 0.0;
    p.wing.damping_ratio_torsion = 0.0;
    if let Some(m) = p.root.second_mode.as_mut() {
        m.damping_ratio = 0.0;
    }
    p.dt_s = 1.0 / 8192.0;
    let flow = Flow {
        airspeed_mps: 0.0,
        theta0_rad: 0.0,
    };
    let mut m = Model::new(p, flow, GustInput::none()).expect("model");
    let mut x = m.state().to_vec();
    x[1] = 0.02;
    x[3] = 0.003;
    x[5] = 1e-4; // r2, metres at the socket
    x[6] = 0.05;
    m.set_state(&x).expect("state");
    let e0 = m.mechanical_energy();
    let mut worst = 0.0f64;
    while m.time_s() < 1.0 {
        m.step().expect("step");
        worst = worst.max(((m.mechanical_energy() - e0) / e0).abs());
    }
    assert!(worst <= 1e-6, "energy drift {worst:e}");
}

/// Statically the two support springs are in series: the root moves by F (1/kr + 1/k2), a
/// relative change of kr / k2 (1e-4 here) against the first-mode-only model (tolerance 1e-3
/// of the displacement).
#[test]
fn statics_see_the_springs_in_series() {
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 1f64.to_radians(),
    };
    let root = |p: ModelParams| -> f64 {
        let m = Model::new(p, flow, GustInput::none()).expect("model");
        static_equilibrium(&m)
            .expect("static")
            .outputs
            .root_displacement_m
    };
    let (a, b) = (root(ModelParams::duke_hale()), root(with_second_mode()));
    let rel = (b - a) / a;
    assert!(rel.abs() < 1e-3, "{rel:e}");
}

/// Paper: near 25 Hz the bi-beam's second mode changes the wing's flap response (Figs. 10,
/// 11). With these masses (7.3 kg of modal mass at the socket against Mr = 0.2 kg) the coupling
/// is weak: flap-3 moves from 25.06 to 24.93 Hz and the tip response changes by up to ~18 %
/// between 24 and 28.5 Hz (most at 26–27 Hz, between the two modes). Tolerances: somewhere in
/// that band by more than 10 %; at 5 Hz, far from both, by under 2 %.
#[test]
fn changes_the_response_near_25_hz_only() {
    let tip_rms = |p: ModelParams, f_hz: f64| -> f64 {
        let gust = GustInput::uniform(GustSignal::Harmonic {
            frequency_hz: f_hz,
            a1_rad: 0.5f64.to_radians(),
            a2_rad: 0.0,
            phase2_rad: 0.0,
        });
        let flow = Flow {
            airspeed_mps: 18.5,
            theta0_rad: 0.0,
        };
        let mut m = Model::new(p, flow, gust).expect("model");
        m.advance_to(6.0).expect("settle");
        let mut tip = Vec::new();
        while m.time_s() < 8.0 {
            for _ in 0..8 {
                m.step().expect("step");
            }
            tip.push(m.outputs().tip_flap_accel_mps2);
        }
        rms(&tip)
    };
    let ratio = |f: f64| tip_rms(with_second_mode(), f) / tip_rms(ModelParams::duke_hale(), f);
    let near = [24.0, 25.0, 26.0, 27.0, 28.5]
        .map(|f| (ratio(f) - 1.0).abs())
        .into_iter()
        .fold(0.0, f64::max);
    let far = ratio(5.0);
    assert!(near > 0.10, "largest change in 24-28.5 Hz {near}");
    assert!((far - 1.0).abs() < 0.02, "5 Hz ratio {far}");
}
