//! `cargo bench -p gustrig-model --bench rk4_step`: ns per RK4 step of the paper
//! configuration (6 modes, 10 strips, dt 1/2048 s), attached flow at 18.5 m/s with the
//! paper's harmonic gust and stalled at 10 degrees of root pitch, best of five passes, with
//! the bench's own outputs call every 8th step as the predictor makes; in the instruction set
//! this CPU runs and, where that is not the baseline, in the baseline too (the same bits).
//! Reported, never asserted (timing here is noisy); `gustrig bench model` measures the same
//! in the binary.
//!
//! The cost varies from process to process (the shared machine's slow phases, and perhaps
//! where the stack and the heap rows happen to land, which was not shown apart from the
//! phases), so `-- --processes 32`
//! runs the bench in 32 processes, each with the stack moved by another 128 bytes (an
//! environment variable of growing length), and reports the minimum, median and maximum over
//! them: the median is the number to quote, measured alternately with the build it is
//! compared with.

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

/// Runs this bench in `n` processes, the stack moved 128 bytes further in each, and reports
/// min / median / max ns per step of every line they print.
fn over_processes(n: usize) {
    let Ok(me) = std::env::current_exe() else {
        panic!("the bench finds its own executable");
    };
    let passed: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--processes" && a.parse::<usize>().is_err())
        .collect();
    let mut lines: Vec<(String, Vec<f64>)> = Vec::new();
    for i in 0..n {
        let out = std::process::Command::new(&me)
            .args(&passed)
            .env("GUSTRIG_BENCH_STACK_PAD", "x".repeat(128 * i))
            .output();
        let Ok(out) = out else {
            panic!("the bench runs itself");
        };
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            // "rk4 step, CASE: NNN ns/step (SET)"
            let Some((head, rest)) = line.split_once(": ") else {
                continue;
            };
            let Some((ns, set)) = rest.split_once(" ns/step ") else {
                continue;
            };
            let Ok(ns) = ns.parse::<f64>() else {
                continue;
            };
            let key = format!("{head} {set}");
            match lines.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(ns),
                None => lines.push((key, vec![ns])),
            }
        }
    }
    for (key, mut v) in lines {
        v.sort_by(f64::total_cmp);
        println!(
            "{key}: median {:.0} ns/step over {} processes (min {:.0}, max {:.0})",
            v[v.len() / 2],
            v.len(),
            v[0],
            v[v.len() - 1]
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--processes") {
        let n = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(32);
        over_processes(n);
        return;
    }
    // `cargo test --benches` runs this once quickly; `cargo bench` passes --bench.
    let steps = if std::env::args().any(|a| a == "--bench") {
        40_960
    } else {
        256
    };
    // A case name after the options (`-- attached`) runs that case alone, for a profiler.
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--") && a.parse::<usize>().is_err())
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
