//! The committed session `tests/fixtures/session-v1.mcap` (session schema version 1, written
//! by an earlier build, see `tests/fixtures/README.md`) must keep working with every later
//! build: `mcap info` reads it exactly as it was written, `report` makes its figures, and
//! `replay` re-simulates its controller bit for bit. A failure here means the current code
//! dropped support for a format that exists on disk: restore it; never regenerate the file.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

mod common;
use common::{gustrig, scratch};

const FIXTURE: &str = "tests/fixtures/session-v1.mcap";

/// Size and FNV-1a hash of the file as committed: proof it was not regenerated.
const FIXTURE_BYTES: usize = 213_925;
const FIXTURE_FNV1A: u64 = 0x37a9_2924_0f12_7cb7;

/// (topic, schema, messages) as written; every channel is JSON with a jsonschema schema.
const CHANNELS: [(&str, &str, u64); 6] = [
    ("/can/rx", "gustrig.CanFrame", 2044),
    ("/can/tx", "gustrig.CanFrame", 1342),
    ("/controller/tick", "gustrig.TickRecord", 644),
    ("/predictor/prediction", "gustrig.Prediction", 644),
    ("/controller/events", "gustrig.Event", 7),
    ("/controller/point_results", "gustrig.PointResult", 2),
];

const POINTS: [&str; 2] = ["static 18.5 m/s", "harmonic 12.5 Hz at 18.5 m/s"];

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(FIXTURE)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

/// Fails loudly, saying what the failure means for users' files.
fn must_succeed(o: &Output, what: &str) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "`gustrig {what}` no longer accepts {FIXTURE}, a session written by an earlier build \
         (session schema version 1). Sessions like it exist on disk and must stay readable: \
         keep the reader supporting version 1 (do not regenerate the fixture).\nexit {:?}\n\
         stderr: {}\nstdout: {out}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn the_fixture_is_the_committed_file() {
    let bytes = std::fs::read(fixture()).expect("the fixture is committed");
    assert_eq!(
        (bytes.len(), fnv1a(&bytes)),
        (FIXTURE_BYTES, FIXTURE_FNV1A),
        "{FIXTURE} changed: it must never be regenerated, only new fixtures added beside it \
         (tests/fixtures/README.md)"
    );
}

#[test]
fn mcap_info_reads_the_fixture_as_written() {
    let o = gustrig(&["mcap", "info", s(&fixture()), "--json"]);
    let out = must_succeed(&o, "mcap info --json");
    let v: Value = serde_json::from_str(&out).expect("mcap info --json prints JSON");
    assert_eq!(v["session_schema_version"], 1, "{v}");
    assert_eq!(v["metadata"]["session_schema_version"], "1");
    let channels = v["channels"].as_array().expect("channels");
    let got: Vec<(&str, &str, u64)> = channels
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().expect("topic"),
                c["schema"].as_str().expect("schema"),
                c["messages"].as_u64().expect("messages"),
            )
        })
        .collect();
    assert_eq!(got, CHANNELS);
    for c in channels {
        assert_eq!(c["message_encoding"], "json", "{c}");
        assert_eq!(c["schema_encoding"], "jsonschema", "{c}");
        assert!(c["schema_bytes"].as_u64().is_some_and(|n| n > 0), "{c}");
    }
    let total: u64 = CHANNELS.iter().map(|c| c.2).sum();
    assert_eq!(v["messages"], total);
    let tick = &channels[2];
    assert_eq!(
        (&tick["first_log_time_ns"], &tick["last_log_time_ns"]),
        (&Value::from(0), &Value::from(643 * 3_906_250u64)),
        "644 ticks at 256 Hz"
    );
    let att: Vec<&str> = v["attachments"]
        .as_array()
        .expect("attachments")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(att, ["rig.toml", "plan.toml", "gustrig.dbc"]);
    for (k, want) in [("plan", "fixture"), ("seed", "1"), ("clock", "virtual")] {
        assert_eq!(v["metadata"][k], want, "metadata {k}");
    }
    assert!(v["metadata"]["control_limits"].is_string());

    // The library's strict reader agrees, topic by topic.
    let m = gustrig_telemetry::read_messages(&fixture()).unwrap_or_else(|e| {
        panic!("the telemetry reader no longer reads {FIXTURE} (schema version 1): {e}")
    });
    for (topic, _, n) in CHANNELS {
        assert_eq!(m.topic(topic).len() as u64, n, "{topic}");
    }
}

#[test]
fn report_of_the_fixture_writes_every_figure() {
    let out = scratch("fixture-report").join("report");
    let o = gustrig(&["report", s(&fixture()), "--out", s(&out)]);
    let stdout = must_succeed(&o, "report");
    assert!(stdout.contains("5 figures for 2 points"), "{stdout}");
    let index = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    for stem in [
        "point_rms",
        "point_ratio",
        "frequency_response",
        "point01_time",
        "point01_fft",
    ] {
        let png = std::fs::read(out.join(format!("{stem}.png"))).expect(stem);
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{stem}.png");
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).expect(stem);
        assert!(svg.contains("<svg"), "{stem}.svg");
        let csv = std::fs::read_to_string(out.join(format!("{stem}.csv"))).expect(stem);
        assert!(csv.lines().count() > 1, "{stem}.csv is empty");
        for ext in ["png", "svg", "csv"] {
            assert!(
                index.contains(&format!("{stem}.{ext}")),
                "index lacks {stem}.{ext}"
            );
        }
    }
    // Two points, five channels each.
    let rms = std::fs::read_to_string(out.join("point_rms.csv")).expect("csv");
    assert_eq!(rms.lines().count(), 1 + 2 * 5, "{rms}");
    for p in POINTS {
        assert!(rms.contains(p), "point_rms.csv lacks {p}");
    }
}

#[test]
fn replay_of_the_fixture_resimulates_the_controller() {
    let names = [
        "root_displacement_m",
        "midspan_flap_accel_mps2",
        "tip_flap_accel_mps2",
    ];
    let out = must_succeed(&gustrig(&["replay", s(&fixture())]), "replay");
    for p in POINTS {
        assert!(out.contains(p), "replay lacks point {p}: {out}");
    }
    for n in names {
        assert_eq!(out.matches(n).count(), POINTS.len(), "{n}: {out}");
    }

    // Controller records are deterministic: bit for bit whatever build wrote the file.
    // Predictions only under the same model numerics; otherwise the difference is reported.
    let o = gustrig(&["replay", s(&fixture()), "--verify"]);
    let out = must_succeed(&o, "replay --verify");
    let logged = gustrig_telemetry::read_summary(&fixture())
        .expect("summary")
        .metadata
        .get(gustrig_session::MODEL_NUMERICS_KEY)
        .cloned();
    if logged == Some(gustrig_model::numerics_identity()) {
        assert!(
            out.contains("644 TickRecords and 644 predictions identical to the log, bit for bit"),
            "{out}"
        );
    } else {
        assert!(
            out.contains("644 TickRecords identical to the log, bit for bit")
                && out.contains("predictions not compared bit for bit"),
            "{out}"
        );
        for n in names {
            assert!(out.contains(n), "no difference reported for {n}: {out}");
        }
    }

    // Replayed into the current format, the session verifies fully under this build.
    let new = scratch("fixture-replay").join("replayed.mcap");
    must_succeed(
        &gustrig(&["replay", s(&fixture()), "--out", s(&new)]),
        "replay --out",
    );
    let out = must_succeed(
        &gustrig(&["replay", s(&new), "--verify"]),
        "replay --verify",
    );
    assert!(
        out.contains("644 TickRecords and 644 predictions identical"),
        "{out}"
    );
    // ... and it is a file of this build's schema (v4): the v1 per-frame messages packed into blocks, every
    // frame kept.
    let info: serde_json::Value = serde_json::from_str(&must_succeed(
        &gustrig(&["mcap", "info", s(&new), "--json"]),
        "mcap info",
    ))
    .expect("info json");
    assert_eq!(info["metadata"]["session_schema_version"], "4", "{info}");
    let topic = |t: &str| {
        info["channels"]
            .as_array()
            .and_then(|c| c.iter().find(|c| c["topic"] == t))
            .cloned()
            .unwrap_or_else(|| panic!("no {t}: {info}"))
    };
    assert_eq!(topic("/can/rx")["schema"], "gustrig.Block");
    assert!(topic("/can/tx")["messages"].as_u64() <= Some(4), "{info}");
    let frames = |path: &std::path::Path, t: &str| -> usize {
        let m = gustrig_session::read_session(path).expect("readable");
        m.topic(t)
            .iter()
            .map(|(_, d)| gustrig_telemetry::decode_can(d).expect("frames").len())
            .sum()
    };
    for (t, n) in [("/can/rx", 2044), ("/can/tx", 1342)] {
        assert_eq!(frames(&fixture(), t), n, "{t} in the fixture");
        assert_eq!(frames(&new, t), n, "{t} packed");
    }
}

/// `bench step` drives the control step from a session's logged inputs and reports its cost
/// per tick (a measurement, so only its shape is checked here).
#[test]
fn bench_step_measures_the_control_step_on_logged_inputs() {
    let o = gustrig(&[
        "bench",
        "step",
        "--session",
        s(&fixture()),
        "--repeat",
        "2",
        "--json",
    ]);
    let out = must_succeed(&o, "bench step");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["ticks"], 644, "{v}");
    assert!(
        v["ns_per_tick_median"].as_f64().is_some_and(|x| x > 0.0),
        "{v}"
    );
    let o = gustrig(&["bench", "step", "--session", "no-such.mcap"]);
    assert_eq!(o.status.code(), Some(2));
}
