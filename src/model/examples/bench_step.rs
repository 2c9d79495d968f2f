//! Per-step cost of the paper configuration (the same loop as `gustrig bench model`), for
//! comparing build profiles without building the whole workspace.
use gustrig_model::{Flow, GustInput, GustSignal, Model, ModelParams};

fn main() -> Result<(), gustrig_model::ModelError> {
    let p = ModelParams::duke_hale();
    let gust = GustInput::uniform(GustSignal::Harmonic {
        frequency_hz: 12.5,
        a1_rad: 1.26f64.to_radians(),
        a2_rad: 0.2f64.to_radians(),
        phase2_rad: 0.0,
    });
    let flow = Flow {
        airspeed_mps: 18.5,
        theta0_rad: 0.0,
    };
    let mut m = Model::new(p, flow, gust)?;
    let steps = 2048 * 30;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = std::time::Instant::now();
        for i in 0..steps {
            m.step()?;
            if i % 8 == 0 {
                std::hint::black_box(m.outputs());
            }
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let ns = best / steps as f64 * 1e9;
    println!("{ns:.0} ns/step, {:.0}x real time", 1e9 / 2048.0 / ns);
    Ok(())
}
