//! `cargo bench -p gustrig-model --bench rk4_step`: ns per RK4 step of the paper
//! configuration (6 modes, 10 strips, dt 1/2048 s), attached flow at 18.5 m/s with the
//! paper's harmonic gust and stalled at 10 degrees of root pitch, best of five passes, with
//! the bench's own outputs call every 8th step as the predictor makes; in the instruction set
//! this CPU runs and, where that is not the baseline, in the baseline too (the same bits).
//! Reported, never asserted (timing here is noisy); `gustrig bench model` measures the same
//! in the binary.

use std::hint::black_box;
use std::time::Instant;

use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams};

fn ns_per_step(theta0_deg: f64, steps: u64, baseline: bool) -> (f64, &'static str) {
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: theta0_deg.to_radians(),
    };
    let gust = GustInput::uniform(GustSignal::Harmonic {
        frequency_hz: 12.5,
        a1_rad: 1.26f64.to_radians(),
        a2_rad: 0.2f64.to_radians(),
        phase2_rad: 0.0,
    });
    let Ok(mut m) = Model::new(ModelParams::duke_hale(), flow, gust) else {
        panic!("the paper configuration builds");
    };
    if baseline {
        m.use_baseline_instruction_set();
    }
    for _ in 0..2048 {
        if m.step().is_err() {
            panic!("the warm-up stays bounded");
        }
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = Instant::now();
        for i in 0..steps {
            if m.step().is_err() {
                panic!("the bench case stays bounded");
            }
            if i % 8 == 0 {
                black_box(m.outputs());
            }
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (1e9 * best / steps as f64, m.instruction_set())
}

fn main() {
    // `cargo test --benches` runs this once quickly; `cargo bench` passes --bench.
    let steps = if std::env::args().any(|a| a == "--bench") {
        40_960
    } else {
        256
    };
    // A case name after the options (`-- attached`) runs that case alone, for a profiler.
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    for (name, theta0_deg) in [("attached, 18.5 m/s", 0.0), ("stalled, 10 deg", 10.0)] {
        if !only.is_empty() && !only.iter().any(|o| name.starts_with(o.as_str())) {
            continue;
        }
        let (ns, set) = ns_per_step(theta0_deg, steps, false);
        println!("rk4 step, {name}: {ns:.0} ns/step ({set})");
        if set != "baseline" {
            let (base, _) = ns_per_step(theta0_deg, steps, true);
            println!("rk4 step, {name}: {base:.0} ns/step (baseline)");
        }
    }
}
