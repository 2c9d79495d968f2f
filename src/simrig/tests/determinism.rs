mod common;

use common::{MS, Plan, S, Sim, faults};

const SCHEDULE: &str = r#"
[[fault]]
at_s = 0.3
duration_s = 0.1
kind = "frame-drop"
node = "daq"
magnitude = 0.5

[[fault]]
at_s = 0.5
kind = "sensor-noise"
channel = "tip_flap_accel"
"#;

fn run(seed: u64) -> Vec<gustrig_rig::can::virtual_bus::LogEntry> {
    let plan = Plan {
        setpoint: 5.0,
        ..Plan::default()
    };
    let mut sim = Sim::new(faults(SCHEDULE), seed, plan);
    sim.run_until(S + 200 * MS);
    sim.log()
}

#[test]
fn same_seed_same_log_different_seed_different_log() {
    let a = run(7);
    let b = run(7);
    assert!(a.len() > 1000, "only {} log entries", a.len());
    assert_eq!(a, b, "same seed and schedule must replay byte for byte");
    let c = run(8);
    assert_ne!(a, c, "a different seed must change the noise");
}
