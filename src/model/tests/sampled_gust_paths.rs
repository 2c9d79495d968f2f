//! The two ways the live system feeds the model a sampled gust must integrate the same
//! steps: the virtual rig's truth plant pushes one sample per step and reads its sensors
//! after every step; the predictor pushes a tick's eight samples ahead and reads once per
//! tick. Until numerics revision 3 they differed by 0.14 % at the wing's 25 Hz resonance
//! (the gust rate at a step's ends: EXPERIMENTS.md), which a model fit read as damping.

use gustrig_model::{
    Flow, GustInput, GustSignal, Model, ModelParams, SampledGust, static_equilibrium,
};

const STEPS_PER_TICK: usize = 8;

fn settled(p: &ModelParams, flow: Flow, signal: GustSignal) -> Model {
    let mut m = Model::new(p.clone(), flow, GustInput::uniform(signal)).expect("model");
    let eq = static_equilibrium(&m).expect("equilibrium");
    m.set_state(&eq.state).expect("state");
    m
}

fn push(m: &mut Model, t: f64, a: f64) {
    if let GustSignal::Sampled(s) = &mut m.gust_mut().signal {
        s.push(t, a).expect("push");
    }
}

/// First-harmonic (sin, cos) coefficients of y(t) at ω.
fn line(ys: &[(f64, f64)], w: f64) -> (f64, f64) {
    let n = ys.len() as f64;
    let (s, c) = ys.iter().fold((0.0, 0.0), |(s, c), &(t, y)| {
        (s + y * (w * t).sin(), c + y * (w * t).cos())
    });
    (2.0 * s / n, 2.0 * c / n)
}

#[test]
fn truth_plant_and_predictor_feeding_integrate_the_same_steps() {
    let (f, a1) = (25.0, 0.02);
    let w = std::f64::consts::TAU * f;
    let gust = |t: f64| a1 * (w * t).sin();
    let p = ModelParams::duke_hale();
    let h = p.dt_s;
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let sampled = || {
        let mut s = SampledGust::with_capacity(64);
        s.push(0.0, 0.0).expect("push");
        GustSignal::Sampled(s)
    };
    let mut truth = settled(&p, flow, sampled());
    let mut predictor = settled(&p, flow, sampled());
    let mut exact = settled(
        &p,
        flow,
        GustSignal::Harmonic {
            frequency_hz: f,
            a1_rad: a1,
            a2_rad: 0.0,
            phase2_rad: 0.0,
        },
    );
    let (mut yt, mut ye) = (Vec::new(), Vec::new());
    for tick in 1..=256 * 8 {
        for _ in 0..STEPS_PER_TICK {
            let t_end = truth.time_s() + truth.dt_s();
            push(&mut truth, t_end, gust(t_end));
            truth.set_flow(flow).expect("flow");
            truth.step().expect("step");
            let _ = truth.outputs();
        }
        let t0 = (tick - 1) as f64 * STEPS_PER_TICK as f64 * h;
        for j in 1..=STEPS_PER_TICK {
            let ti = t0 + j as f64 * h;
            push(&mut predictor, ti, gust(ti));
        }
        let t = tick as f64 * STEPS_PER_TICK as f64 * h;
        while predictor.time_s() + 1e-12 < t {
            predictor.step().expect("step");
        }
        exact.advance_to(t).expect("step");
        let (a, b) = (truth.outputs(), predictor.outputs());
        assert_eq!(
            a.midspan_flap_accel_mps2.to_bits(),
            b.midspan_flap_accel_mps2.to_bits(),
            "tick {tick}: the two feeds integrate different steps"
        );
        assert_eq!(
            a.tip_flap_accel_mps2.to_bits(),
            b.tip_flap_accel_mps2.to_bits()
        );
        if tick > 256 * 4 {
            yt.push((t, a.midspan_flap_accel_mps2));
            ye.push((t, exact.outputs().midspan_flap_accel_mps2));
        }
    }
    // Against the analytic gust only the chord between 2048 Hz samples is lost: sinc²(f h)
    // is 0.05 % at 25 Hz.
    let (lt, le) = (line(&yt, w), line(&ye, w));
    let ratio = lt.0.hypot(lt.1) / le.0.hypot(le.1);
    let sinc = (std::f64::consts::PI * f * h).sin() / (std::f64::consts::PI * f * h);
    assert!(
        (ratio - sinc * sinc).abs() < 2e-4,
        "amplitude ratio {ratio}"
    );
    let dphi = (lt.1.atan2(lt.0) - le.1.atan2(le.0)).to_degrees();
    assert!(dphi.abs() < 0.1, "phase {dphi} deg");
}
