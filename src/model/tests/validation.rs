//! Validation of the model against the spec's computed tables and the paper's stated numbers.
//! Each test states its tolerance.

use gustrig_model::signal::{amplitude_at, dominant_frequency_hz, rms};
use gustrig_model::{
    DampingModel, Flow, GustInput, GustSignal, ModeKind, Model, ModelParams, flutter_sweep,
    natural_modes, static_equilibrium,
};

const TABLE2_KR: [f64; 5] = [22.7625, 40.019, 77.4417, 209.968, 487.925];

fn params_at(kr: f64) -> ModelParams {
    let mut p = ModelParams::duke_hale();
    p.root.kr_n_per_m = kr;
    p
}

/// Spec §9.2: Rayleigh–Ritz with the paper's basis, physical inertias, gravity on.
/// Columns flap1, flap2, lag1, flap3, tors1, flap4. Tolerance 0.5 %.
#[test]
fn frequency_table_at_all_table2_supports() {
    let table = [
        [1.252, 3.829, 16.004, 25.06, 30.92, 73.3],
        [1.623, 3.915, 16.004, 25.06, 30.92, 73.3],
        [2.132, 4.145, 16.004, 25.07, 30.92, 73.3],
        [2.783, 5.220, 16.004, 25.10, 30.92, 73.3],
        [3.020, 7.314, 16.004, 25.17, 30.92, 73.3],
    ];
    let kinds = [
        ModeKind::Flap,
        ModeKind::Flap,
        ModeKind::Lag,
        ModeKind::Flap,
        ModeKind::Torsion,
        ModeKind::Flap,
    ];
    for (kr, row) in TABLE2_KR.iter().zip(table) {
        let modes = natural_modes(&params_at(*kr)).expect("modes");
        assert_eq!(modes.len(), 6);
        for (i, m) in modes.iter().enumerate() {
            let rel = (m.frequency_hz - row[i]).abs() / row[i];
            assert!(
                rel <= 0.005,
                "kr {kr}: mode {i} {:.4} Hz vs spec {} Hz ({:.3} %)",
                m.frequency_hz,
                row[i],
                rel * 100.0
            );
            assert_eq!(m.kind, kinds[i], "kr {kr}: mode {i} kind");
        }
    }
}

/// Paper: third flap 24.7 Hz, lag 15.7 Hz, torsion 30.5 Hz (3 %); second flap 3.73 Hz at
/// kr = 22.76 N/m (5 %).
#[test]
fn paper_stated_frequencies() {
    let modes = natural_modes(&params_at(22.76)).expect("modes");
    let f = |i: usize| modes[i].frequency_hz;
    let within = |got: f64, want: f64, tol: f64| (got - want).abs() / want <= tol;
    assert!(within(f(3), 24.7, 0.03), "flap3 {}", f(3));
    assert!(within(f(2), 15.7, 0.03), "lag {}", f(2));
    assert!(within(f(4), 30.5, 0.03), "torsion {}", f(4));
    assert!(within(f(1), 3.73, 0.05), "flap2 {}", f(1));
}

/// The printed tip-inertia assignment lowers the kr-independent flap mode (spec §3.5: 23.2 Hz).
#[test]
fn printed_inertia_switch_changes_flap3() {
    let mut p = params_at(22.7625);
    p.tip.inertia_assignment = gustrig_model::InertiaAssignment::Printed;
    let modes = natural_modes(&p).expect("modes");
    let flap3 = modes
        .iter()
        .filter(|m| m.kind == ModeKind::Flap)
        .nth(2)
        .expect("flap3")
        .frequency_hz;
    assert!(
        (flap3 - 23.2).abs() < 0.3,
        "printed assignment flap3 {flap3}"
    );
}

/// Free vibration with aero and damping off conserves energy to 1e-6 relative over 2 s. At the
/// paper's dt RK4 itself dissipates ~2e-5 (spec §0.1), so the test runs at dt = 1/8192 s.
#[test]
fn energy_is_conserved_in_free_vibration() {
    let mut p = params_at(22.7625);
    p.aero.enabled = false;
    p.wing.damping_ratio_flap = 0.0;
    p.wing.damping_ratio_lag = 0.0;
    p.wing.damping_ratio_torsion = 0.0;
    p.dt_s = 1.0 / 8192.0;
    let flow = Flow {
        airspeed_mps: 0.0,
        theta0_rad: 0.0,
    };
    let mut m = Model::new(p, flow, GustInput::none()).expect("model");
    // A large initial deflection in every family so the nonlinear coupling does work.
    let mut x = m.state().to_vec();
    x[0] = 0.01; // lag
    x[1] = 0.02; // rigid flap
    x[2] = 0.01; // flap 2
    x[3] = 0.003;
    x[5] = 0.05; // torsion
    m.set_state(&x).expect("state");
    let e0 = m.mechanical_energy();
    let mut worst = 0.0f64;
    while m.time_s() < 2.0 {
        m.step().expect("step");
        worst = worst.max(((m.mechanical_energy() - e0) / e0).abs());
    }
    assert!(worst <= 1e-6, "energy drift {worst:e}");
}

/// Exact statics: kr times root displacement equals the total static normal aerodynamic force
/// (relative 1e-8), and the displacement is near the spec's 24.7 mm per degree (§9.4, 10 %).
#[test]
fn static_equilibrium_balances_root_spring() {
    for (kr, mm_per_deg) in [(22.7625, 24.7), (487.925, 1.15)] {
        let p = params_at(kr);
        let flow = Flow {
            airspeed_mps: 18.5,
            theta0_rad: 1f64.to_radians(),
        };
        let m = Model::new(p.clone(), flow, GustInput::none()).expect("model");
        let sol = static_equilibrium(&m).expect("equilibrium");
        let mut m2 = m.clone();
        m2.set_state(&sol.state).expect("state");
        let force = m2.normal_aero_force_n();
        let s = sol.outputs.root_displacement_m;
        let rel = (kr * s - force).abs() / force.abs();
        assert!(
            rel < 1e-8,
            "kr s = {} vs force {force} (rel {rel:e})",
            kr * s
        );
        let mm = s * 1e3;
        assert!(
            (mm - mm_per_deg).abs() / mm_per_deg < 0.10,
            "kr {kr}: {mm:.3} mm per degree vs spec {mm_per_deg}"
        );
    }
    // theta0 = 0: the symmetric hanging wing stays (almost) undeflected.
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let m = Model::new(params_at(22.7625), flow, GustInput::none()).expect("model");
    let sol = static_equilibrium(&m).expect("equilibrium");
    assert!(sol.outputs.root_displacement_m.abs() < 1e-6);
}

fn harmonic_run(p: ModelParams, f_hz: f64, a1_deg: f64, a2_deg: f64) -> Vec<[f64; 3]> {
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let gust = GustInput::uniform(GustSignal::Harmonic {
        frequency_hz: f_hz,
        a1_rad: a1_deg.to_radians(),
        a2_rad: a2_deg.to_radians(),
        phase2_rad: 0.0,
    });
    let mut m = Model::new(p, flow, gust).expect("model");
    m.advance_to(10.0).expect("settle");
    let mut out = Vec::with_capacity(1024);
    for _ in 0..1024 {
        for _ in 0..8 {
            m.step().expect("step");
        }
        let o = m.outputs();
        out.push([
            o.midspan_flap_accel_mps2,
            o.tip_lag_accel_mps2,
            o.tip_twist_rad,
        ]);
    }
    out
}

/// Linear range: the dominant response frequency is the gust frequency (exact spectral line).
/// With the nonlinear structure the tip lag response has a line at twice the gust frequency
/// that the linear structure does not (paper Figs. 12–14: 16 Hz lag for an 8 Hz gust).
#[test]
fn harmonic_gust_response_frequencies() {
    let f = 8.0;
    let nl = harmonic_run(params_at(22.7625), f, 1.26, 0.0);
    let col = |v: &[[f64; 3]], c: usize| v.iter().map(|r| r[c]).collect::<Vec<_>>();
    let mid = col(&nl, 0);
    assert!((dominant_frequency_hz(&mid, 256.0) - f).abs() < 0.01);
    let twist = col(&nl, 2);
    assert!((dominant_frequency_hz(&twist, 256.0) - f).abs() < 0.01);
    let lag_nl = col(&nl, 1);
    let mut lin = params_at(22.7625);
    lin.nonlinear_structure = false;
    lin.aero.lift_tilt = false;
    let lag_lin = col(&harmonic_run(lin, f, 1.26, 0.0), 1);
    let a2_nl = amplitude_at(&lag_nl, 256.0, 2.0 * f);
    let a2_lin = amplitude_at(&lag_lin, 256.0, 2.0 * f);
    assert!(
        a2_nl > 10.0 * a2_lin.max(1e-12),
        "2f lag line: nonlinear {a2_nl:e} vs linear {a2_lin:e}"
    );
    // Our own numbers, deterministic: the 2f lag line (its linear counterpart is 5.6e-9,
    // rounding) and the mid-span flap acceleration RMS.
    let pinned = |what: &str, got: f64, want: f64| {
        assert!(
            (got - want).abs() <= 1e-6 * want.abs(),
            "{what}: {got:.12e}, pinned at {want:.12e}"
        );
    };
    pinned("2f lag line, m/s^2", a2_nl, 1.5778563887399115);
    pinned(
        "mid-span flap acceleration RMS, m/s^2",
        rms(&mid),
        1.143792951446,
    );
}

/// With `paper` damping flutter is the flap-3/torsion coupling near 39.8 m/s and 27.7 Hz
/// (spec §9.6). Ours is pinned (38.8709 m/s at 27.698 Hz, EXPERIMENTS.md "Tip body volume"),
/// and held to the spec's within 3 % and 0.5 Hz: it is 2.3 % below and 0.002 Hz off.
#[test]
fn flutter_with_paper_damping_is_flap_torsion() {
    let mut p = params_at(22.7625);
    p.damping = DampingModel::Paper;
    let r = flutter_sweep(&p, 0.0, 20.0, 60.0, 2.0).expect("sweep");
    let uf = r.flutter_speed_mps.expect("flutter found");
    let ff = r.flutter_frequency_hz.expect("frequency");
    assert!((uf - 38.870910644531).abs() < 1e-6, "U_F {uf:.12}");
    assert!((ff - 27.698042752656).abs() < 1e-6, "f_F {ff:.12}");
    assert!((uf - 39.8).abs() / 39.8 < 0.03, "U_F {uf}");
    assert!((ff - 27.7).abs() < 0.5, "f_F {ff}");
    // Flap 89 %, lag nil, torsion 11 % of the flutter mode's energy.
    let e = r.flutter_mode_energy_fractions.expect("fractions");
    assert!((e[0] - 0.8908178454783909).abs() < 1e-6, "{e:?}");
    assert!(e[1] < 1e-12, "{e:?}");
    assert!((e[2] - 0.10918215452160905).abs() < 1e-6, "{e:?}");
}

/// At theta0 = 2 deg the static deflection is large near the flutter speed and the statics
/// fail just past it: the sweep must still find the crossing with a 1 m/s step rather than
/// report a divergence (it is at 40.2 m/s with a 0.25 m/s step; 2 % tolerance; ours at the
/// 1 m/s step is pinned at 40.2116 m/s).
#[test]
fn flutter_at_large_static_deflection_is_not_divergence() {
    let r = flutter_sweep(&params_at(487.925), 2f64.to_radians(), 30.0, 50.0, 1.0).expect("sweep");
    let uf = r.flutter_speed_mps.expect("flutter found");
    assert!((uf - 40.2).abs() / 40.2 < 0.02, "U_F {uf}");
    assert!((uf - 40.211608886719).abs() < 1e-6, "U_F {uf:.12}");
    assert!(r.divergence_speed_mps.is_none_or(|d| d > uf));
}

/// A time step too large for RK4 is rejected naming dt_s; a non-finite or unbounded state stops
/// the run with a typed error naming the time and the state.
#[test]
fn bad_time_step_and_divergence_are_typed_errors() {
    let mut p = params_at(22.7625);
    p.dt_s = 0.005;
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let e = Model::new(p, flow, GustInput::none()).expect_err("dt too large");
    assert!(e.to_string().contains("dt_s"), "{e}");

    // Well above the flutter speed (paper damping) a small disturbance grows without bound.
    let flow = Flow {
        airspeed_mps: 70.0,
        theta0_rad: 0.0,
    };
    let mut m = Model::new(params_at(22.7625), flow, GustInput::none()).expect("model");
    let mut x = m.state().to_vec();
    x[5] = 1e-3;
    m.set_state(&x).expect("state");
    let err = m.advance_to(60.0).expect_err("must diverge");
    match err {
        gustrig_model::ModelError::Diverged {
            time_s,
            ref state,
            value,
        } => {
            assert!(time_s > 0.0 && time_s < 60.0);
            assert!(!state.is_empty());
            assert!(!value.is_finite() || value.abs() > 1.0);
        }
        other => panic!("expected divergence, got {other}"),
    }
    let mut m = Model::new(params_at(22.7625), flow, GustInput::none()).expect("model");
    let mut x = m.state().to_vec();
    x[7] = f64::NAN;
    m.set_state(&x).expect("state");
    let e = m.step().expect_err("NaN");
    assert!(e.to_string().contains("state V1 = NaN"), "{e}");
}

/// Snapshots restore the exact trajectory (replay keyframes depend on it).
#[test]
fn snapshot_restore_is_bit_exact() {
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let gust = GustInput::uniform(GustSignal::Harmonic {
        frequency_hz: 12.5,
        a1_rad: 0.022,
        a2_rad: 0.0035,
        phase2_rad: 0.0,
    });
    let mut m = Model::new(params_at(22.7625), flow, gust).expect("model");
    m.advance_to(0.5).expect("run");
    let snap = m.snapshot();
    m.advance_to(1.0).expect("run");
    let a = m.state().to_vec();
    m.restore(&snap).expect("restore");
    m.advance_to(1.0).expect("run");
    assert_eq!(a, m.state().to_vec());
}

/// With the coupled damping model the first instability at theta0 = 0 is a static divergence
/// just below the flutter speed; refined by bisection it no longer depends on the sweep's
/// grid (at a 1 m/s step the grid alone put it at 68.0 m/s, after the flutter at 67.91).
/// 67.53 m/s with the tip body's paraboloidal ends (67.49 with the flat-ended cylinder's
/// larger Munk moment, EXPERIMENTS.md).
#[test]
fn divergence_is_refined_and_ordered_against_flutter() {
    let mut p = params_at(22.7625);
    p.damping = gustrig_model::DampingModel::Coupled;
    let coarse = flutter_sweep(&p, 0.0, 60.0, 70.0, 1.0).expect("sweep");
    let fine = flutter_sweep(&p, 0.0, 60.0, 70.0, 0.5).expect("sweep");
    let (dc, df) = (
        coarse.divergence_speed_mps.expect("divergence"),
        fine.divergence_speed_mps.expect("divergence"),
    );
    assert!((dc - df).abs() < 2e-3, "grid-dependent: {dc} vs {df}");
    assert!((dc - 67.53).abs() < 0.005, "divergence at {dc}");
    let uf = coarse.flutter_speed_mps.expect("flutter");
    assert!(dc < uf, "divergence {dc} comes before flutter {uf}");
}
