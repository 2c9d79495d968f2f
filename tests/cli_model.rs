//! End-to-end: the model subcommands of the real binary, their JSON contracts and exit codes.

mod common;
use common::{gustrig, scratch};

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}\nstderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

const RIG: &str = "rig-config/duke-hale.toml";

#[test]
fn modes_json_is_sorted_with_kinds() {
    let v = json_of(&gustrig(&["modes", "--rig", RIG, "--json"]));
    let modes = v["modes"].as_array().expect("modes array");
    assert_eq!(modes.len(), 6);
    let f: Vec<f64> = modes
        .iter()
        .map(|m| m["frequency_hz"].as_f64().expect("f"))
        .collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]));
    let kinds: Vec<&str> = modes
        .iter()
        .map(|m| m["kind"].as_str().expect("kind"))
        .collect();
    assert_eq!(kinds, ["flap", "flap", "lag", "flap", "torsion", "flap"]);
    // The stiff support by name: second flap mode rises to ~7.3 Hz (spec §9.2).
    let v = json_of(&gustrig(&[
        "modes",
        "--rig",
        RIG,
        "--support",
        "l-9.7cm",
        "--json",
    ]));
    let f2 = v["modes"][1]["frequency_hz"].as_f64().expect("f2");
    assert!((f2 - 7.314).abs() < 0.05, "{f2}");
    let v = json_of(&gustrig(&[
        "modes", "--rig", RIG, "--kr", "487.925", "--json",
    ]));
    assert!((v["modes"][1]["frequency_hz"].as_f64().expect("f2") - f2).abs() < 1e-9);
}

#[test]
fn static_json_fields() {
    let v = json_of(&gustrig(&[
        "static",
        "--rig",
        RIG,
        "--u-mps",
        "18.5",
        "--theta0-deg",
        "1",
        "--json",
    ]));
    let s = v["root_displacement_m"].as_f64().expect("root");
    assert!(s > 0.02 && s < 0.03, "{s}");
    for k in ["tip_twist_rad", "tip_flap_m", "tip_lag_m"] {
        assert!(v[k].as_f64().expect(k).is_finite());
    }
}

#[test]
fn flutter_json_paper_damping() {
    let v = json_of(&gustrig(&[
        "flutter",
        "--rig",
        RIG,
        "--damping",
        "paper",
        "--u-min-mps",
        "30",
        "--u-max-mps",
        "50",
        "--du-mps",
        "2",
        "--json",
    ]));
    let u = v["flutter_speed_mps"].as_f64().expect("speed");
    let f = v["flutter_frequency_hz"].as_f64().expect("freq");
    assert!(
        (35.0..45.0).contains(&u) && (25.0..31.0).contains(&f),
        "{u} {f}"
    );
    // No flutter below 30 m/s: null, not NaN.
    let v = json_of(&gustrig(&[
        "flutter",
        "--rig",
        RIG,
        "--u-min-mps",
        "10",
        "--u-max-mps",
        "20",
        "--json",
    ]));
    assert!(v["flutter_speed_mps"].is_null() && v["flutter_frequency_hz"].is_null());
}

#[test]
fn simulate_json_rms_and_csv() {
    let dir = std::env::temp_dir().join(format!("gustrig-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let csv = dir.join("h.csv");
    let v = json_of(&gustrig(&[
        "simulate",
        "--rig",
        RIG,
        "--u-mps",
        "18.5",
        "--gust",
        "harmonic:f-hz=12.5,a1-deg=1.26,a2-deg=0.2",
        "--duration-s",
        "6",
        "--record-s",
        "2",
        "--out",
        csv.to_str().expect("utf8"),
        "--json",
    ]));
    // The model is deterministic: its RMS at the paper's 12.5 Hz point, pinned (a change of
    // the physics moves them and must say so in EXPERIMENTS.md).
    for (k, want) in [
        ("root_displacement_m", 1.8078939650620834e-4),
        ("midspan_flap_accel_mps2", 6.1056725056704515),
        ("tip_flap_accel_mps2", 4.274455143091059),
        ("tip_lag_accel_mps2", 5.737305304831759e-2),
        ("tip_twist_rad", 1.4298937487140684e-3),
    ] {
        let r = v["rms"][k].as_f64().expect(k);
        assert!((r / want - 1.0).abs() < 1e-9, "{k} = {r}, pinned {want}");
    }
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text.lines().count(), 1 + 6 * 256);
    assert!(text.starts_with("time_s,root_displacement_m,"));
}

#[test]
fn bad_input_exits_2_with_a_named_reason() {
    let cases: [(&[&str], &str); 6] = [
        (&["modes", "--rig", "no/such/rig.toml"], "no/such/rig.toml"),
        (&["modes", "--rig", RIG, "--kr", "-3"], "--kr"),
        (&["static", "--rig", RIG, "--u-mps", "nan"], "--u-mps"),
        (
            &[
                "simulate",
                "--rig",
                RIG,
                "--u-mps",
                "18.5",
                "--gust",
                "harmonic:f-hz=x,a1-deg=1",
            ],
            "f-hz",
        ),
        // Beyond the generator (and what dt = 1/2048 s resolves): once exit 0, 16 % off.
        (
            &[
                "simulate",
                "--rig",
                RIG,
                "--u-mps",
                "18.5",
                "--gust",
                "harmonic:f-hz=1000,a1-deg=1",
            ],
            "highest frequency 50 Hz",
        ),
        (&["modes", "--rig", RIG, "--support", "l-99cm"], "l-99cm"),
    ];
    for (args, needle) in cases {
        let out = gustrig(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: stderr lacks `{needle}`: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // Unknown subcommand / flag: clap's usage error, also exit 2.
    assert_eq!(gustrig(&["frobnicate"]).status.code(), Some(2));
    assert_eq!(
        gustrig(&["modes", "--rig", RIG, "--bogus"]).status.code(),
        Some(2)
    );
    assert_eq!(gustrig(&["modes", "--help"]).status.code(), Some(0));
}

/// `bench model --reference-data` writes what the numpy reference reads (the right-hand
/// side's data, a start state and the state 2048 steps on), and never over an existing file.
#[test]
fn bench_writes_the_numpy_references_data_and_never_over_a_file() {
    let dir = scratch("bench-ref");
    let file = dir.join("ref.json");
    let _ = std::fs::remove_file(&file);
    let path = file.to_str().expect("utf-8 path");
    let args = [
        "bench",
        "model",
        "--seconds",
        "1",
        "--json",
        "--reference-data",
        path,
    ];
    let bench = json_of(&gustrig(&args));
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&file).expect("written")).expect("JSON");
    let rhs = &doc["rhs"];
    let (n, na) = (rhs["n"].as_u64(), rhs["na"].as_u64());
    assert_eq!((n, na), (Some(6), Some(10)), "the paper configuration");
    // q, q_dot and seven aerodynamic states per strip, at the start and 2048 steps on.
    assert_eq!(rhs["x"].as_array().map(Vec::len), Some(82));
    assert_eq!(doc["x_end"].as_array().map(Vec::len), Some(82));
    assert_eq!(doc["steps"], 2048);
    assert_ne!(rhs["x"], doc["x_end"], "the state moved");
    assert_eq!(rhs["strip_cols"].as_array().map(Vec::len), Some(60));
    assert_eq!(rhs["gust"]["frequency_hz"], 12.5);
    // The exported rows are the strips' only: the lanes' padding stays inside the model.
    assert_eq!(rhs["gust_w"].as_array().map(Vec::len), Some(10));
    assert_eq!(doc["rust_ns_per_step"], bench["ns_per_step"]);
    let set = bench["instruction_set"].as_str();
    assert!(matches!(set, Some("avx2" | "baseline")), "{set:?}");
    assert_eq!(doc["rust_instruction_set"], bench["instruction_set"]);
    let before = std::fs::read(&file).expect("read");
    let again = gustrig(&args);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
    assert_eq!(
        std::fs::read(&file).expect("read"),
        before,
        "left as it was"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
