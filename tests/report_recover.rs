//! End-to-end: `gustrig report` on a quickstart session writes every figure (PNG, SVG, CSV)
//! and an index whose numbers are the session's point results; `gustrig recover` salvages
//! truncated and corrupted sessions with the documented exit codes and never panics.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use serde_json::Value;

mod common;
use common::gustrig;

fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("gustrig-report-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn run_plan(plan: &Path, out: &Path) {
    let o = gustrig(&["run", "--plan", s(plan), "--out", s(out)]);
    assert!(
        o.status.success(),
        "run {}: {}",
        plan.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// One quickstart session shared by the tests (about a second to make).
fn quickstart() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let out = dir().join("quickstart.mcap");
        run_plan(Path::new("rig-config/plans/quickstart.toml"), &out);
        out
    })
}

/// A short plan: one harmonic dwell with half-second settle and record windows.
fn small_session() -> &'static Path {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let plan = dir().join("small.toml");
        std::fs::write(
            &plan,
            r#"[plan]
name = "small"
description = "one short harmonic dwell"
airspeed_tolerance_mps = 0.6
airspeed_timeout_s = 30.0

[[point]]
kind = "harmonic"
airspeed_mps = 18.5
support = "l-29.7cm"
frequencies_hz = [12.5]
settle_s = 0.5
record_s = 0.5
"#,
        )
        .expect("write plan");
        let out = dir().join("small.mcap");
        run_plan(&plan, &out);
        out
    })
}

fn point_results(session: &Path) -> Vec<Value> {
    let m = gustrig_telemetry::read_messages(session).expect("read session");
    m.topic("/controller/point_results")
        .iter()
        .map(|(_, d)| serde_json::from_slice(d).expect("point result JSON"))
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

/// CSV rows as (segment, channel) -> (measured, predicted); quoted labels hold no commas.
fn rms_rows(csv: &str) -> Vec<(u64, String, f64, f64)> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).expect(n);
    let (seg, ch, m, p) = (
        col("segment"),
        col("channel"),
        col("measured_rms"),
        col("predicted_rms"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[seg].parse().expect("segment"),
                f[ch].to_string(),
                f[m].parse().expect("measured"),
                f[p].parse().expect("predicted"),
            )
        })
        .collect()
}

#[test]
fn report_writes_figures_whose_numbers_are_the_point_results() {
    let session = quickstart();
    let out = dir().join("report");
    let o = gustrig(&["report", s(session), "--out", s(&out)]);
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    let results = point_results(session);
    assert_eq!(results.len(), 5, "static, three harmonic dwells, one sweep");

    // Harmonic dwells are segments 1-3 (time history and FFT), the sweep is segment 4 (PSD).
    let stems = [
        "point_rms",
        "point_ratio",
        "frequency_response",
        "point01_time",
        "point01_fft",
        "point02_time",
        "point02_fft",
        "point03_time",
        "point03_fft",
        "point04_psd",
    ];
    let index = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    for stem in stems {
        let png = std::fs::read(out.join(format!("{stem}.png"))).expect(stem);
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{stem}.png is not a PNG"
        );
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).expect(stem);
        assert!(svg.contains("<svg") && svg.contains("<text"), "{stem}.svg");
        let csv = std::fs::read_to_string(out.join(format!("{stem}.csv"))).expect(stem);
        assert!(csv.lines().count() > 1, "{stem}.csv is empty");
        for ext in ["png", "svg", "csv"] {
            assert!(
                index.contains(&format!("{stem}.{ext}")),
                "index lacks {stem}.{ext}"
            );
        }
    }

    // The RMS tables are the logged point results, value for value.
    let all = rms_rows(&std::fs::read_to_string(out.join("point_rms.csv")).expect("csv"));
    let frf = rms_rows(&std::fs::read_to_string(out.join("frequency_response.csv")).expect("csv"));
    assert_eq!(all.len(), 25, "5 points x 5 channels");
    assert_eq!(frf.len(), 15, "3 harmonic points x 5 channels");
    for r in &results {
        let seg = r["segment"].as_u64().expect("segment");
        for c in r["channels"].as_array().expect("channels") {
            let name = c["channel"].as_str().expect("name");
            let m = c["measured_rms"].as_f64().expect("measured");
            let p = c["predicted_rms"].as_f64().expect("predicted");
            let row = all
                .iter()
                .find(|(s, ch, _, _)| *s == seg && ch == name)
                .unwrap_or_else(|| panic!("point_rms.csv lacks {seg}/{name}"));
            assert!(
                close(row.2, m) && close(row.3, p),
                "{seg}/{name}: {row:?} vs {m} {p}"
            );
            assert!(index.contains(&format!("{m:.4e}")), "index lacks {m:.4e}");
            if r["label"]
                .as_str()
                .is_some_and(|l| l.starts_with("harmonic"))
            {
                assert!(
                    frf.iter()
                        .any(|f| f.0 == seg && f.1 == name && close(f.2, m) && close(f.3, p))
                );
            }
        }
    }

    // Every ratio outside the ±25 % band is flagged in the table, and only those: the
    // quickstart's tip lag parts from theory by several times at its static and 4 Hz points.
    let outside: usize = results
        .iter()
        .flat_map(|r| r["channels"].as_array().expect("channels").iter())
        .filter_map(|c| c["ratio"].as_f64())
        .filter(|r| !(1.0 / 1.25..=1.25).contains(r))
        .count();
    assert!(outside >= 2, "the quickstart's tip lag ratios");
    assert_eq!(index.matches("class=\"outside\"").count(), outside);
    let ratio_svg = std::fs::read_to_string(out.join("point_ratio.svg")).expect("svg");
    assert!(ratio_svg.contains("outside the band") && ratio_svg.contains("+25 %"));
    // The control limits read as a table of limits, not one line of JSON.
    assert!(index.contains("<table class=\"limits\">") && !index.contains("{&quot;"));

    // The time-history CSV holds the 4 s record window: 1024 samples at 256 Hz.
    let th = std::fs::read_to_string(out.join("point02_time.csv")).expect("csv");
    assert_eq!(th.lines().count(), 1 + 1024);
    assert!(th.starts_with("time_s,root_displacement_m test,root_displacement_m theory"));
}

#[test]
fn report_refuses_bad_input_with_exit_2() {
    let d = dir();
    let missing = gustrig(&["report", s(&d.join("nope.mcap")), "--out", s(&d.join("r0"))]);
    assert_eq!(missing.status.code(), Some(2));
    let bytes = std::fs::read(quickstart()).expect("read");
    let cut = d.join("report-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let o = gustrig(&["report", s(&cut), "--out", s(&d.join("r1"))]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("recover"),
        "should point at `gustrig recover`: {err}"
    );
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"definitely not mcap").expect("write");
    assert_eq!(
        gustrig(&["report", s(&junk), "--out", s(&d.join("r2"))])
            .status
            .code(),
        Some(2)
    );
}

fn recovered_count(o: &Output) -> u64 {
    let out = String::from_utf8_lossy(&o.stdout);
    out.split_whitespace()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count in {out:?}"))
}

#[test]
fn recover_truncated_sessions() {
    let bytes = std::fs::read(quickstart()).expect("read");
    let total: u64 = point_results(quickstart()).len() as u64; // also proves it reads
    assert!(total > 0);
    let original = gustrig_telemetry::read_summary(quickstart())
        .expect("summary")
        .messages;
    let d = dir();
    let mut last = 0;
    for quarter in 1..=4 {
        let n = bytes.len() * quarter / 4;
        let cut = d.join(format!("cut{quarter}.mcap"));
        let fixed = d.join(format!("fixed{quarter}.mcap"));
        std::fs::write(&cut, &bytes[..n]).expect("write");
        let o = gustrig(&["recover", s(&cut), "-o", s(&fixed)]);
        let want = if quarter == 4 { 0 } else { 3 };
        assert_eq!(
            o.status.code(),
            Some(want),
            "cut at {quarter}/4: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let got = recovered_count(&o);
        assert!(got > last, "cut at {quarter}/4 recovered {got}");
        last = got;
        let info = gustrig(&["mcap", "info", s(&fixed)]);
        assert!(
            info.status.success(),
            "{}",
            String::from_utf8_lossy(&info.stderr)
        );
        assert!(String::from_utf8_lossy(&info.stdout).contains(&format!("{got} messages")));
        // A recovered file is a complete session: the report accepts it.
        let report = d.join(format!("report-{quarter}"));
        let r = gustrig(&["report", s(&fixed), "--out", s(&report)]);
        assert!(
            r.status.success(),
            "report of the file recovered from {quarter}/4: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(report.join("index.html").is_file());
        if quarter == 4 {
            assert_eq!(got, original);
        }
    }
}

#[test]
fn recover_of_nothing_is_exit_1_and_of_garbage_exit_2() {
    let d = dir();
    let bytes = std::fs::read(small_session()).expect("read");
    let head = d.join("head-only.mcap");
    std::fs::write(&head, &bytes[..64]).expect("write");
    let o = gustrig(&["recover", s(&head), "-o", s(&d.join("head-fixed.mcap"))]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!d.join("head-fixed.mcap").exists());
    let junk = d.join("garbage.mcap");
    std::fs::write(&junk, b"garbage").expect("write");
    let o = gustrig(&["recover", s(&junk), "-o", s(&d.join("garbage-fixed.mcap"))]);
    assert_eq!(o.status.code(), Some(2));
}

fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut x = seed;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    }
}

/// Starts of the top-level records (opcode u8, length u64 LE), read by hand so the test does
/// not trust the code under test.
fn record_starts(bytes: &[u8]) -> Vec<usize> {
    let mut v = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        v.push(pos);
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        pos += 9 + len as usize;
    }
    v
}

/// In process (a process per offset would take minutes): every byte offset up to the first
/// chunk and within 256 bytes of every record boundary, and every 61st byte elsewhere; a
/// chunk's interior behaves alike at every cut, and the telemetry crate's own test cuts a
/// tiny session at literally every offset. Typed results only; a longer prefix never
/// recovers less; a cut before the data end is never reported lossless.
#[test]
fn every_truncation_of_a_small_session_is_handled() {
    let bytes = std::fs::read(small_session()).expect("read");
    let starts = record_starts(&bytes);
    let first_chunk = starts
        .iter()
        .copied()
        .find(|&p| bytes[p] == 0x06)
        .expect("a chunk");
    let data_end = starts
        .iter()
        .copied()
        .find(|&p| bytes[p] == 0x0F)
        .expect("data end");
    let near_boundary = |n: usize| starts.iter().any(|&p| n.abs_diff(p) <= 256);
    let mut last = 0;
    let mut tried = 0;
    for n in 0..=bytes.len() {
        if n > first_chunk && !near_boundary(n) && n % 61 != 0 {
            continue;
        }
        tried += 1;
        let r = gustrig_telemetry::recover_bytes(
            &bytes[..n],
            "in",
            "out",
            std::io::Cursor::new(Vec::new()),
        );
        match r {
            Ok((r, _)) => {
                assert!(r.messages_recovered >= last, "cut at {n}");
                last = r.messages_recovered;
                if n <= data_end {
                    assert!(
                        r.lossy(),
                        "cut at {n} before the data end reported lossless"
                    );
                }
            }
            Err(gustrig_telemetry::TelemetryError::NotMcap { .. }) => assert!(n < 8),
            Err(gustrig_telemetry::TelemetryError::NothingRecovered { .. }) => {
                assert_eq!(last, 0, "cut at {n}")
            }
            Err(e) => panic!("cut at {n}: {e}"),
        }
    }
    assert!(tried > first_chunk, "{tried} cuts");
    assert!(last > 0);
}

fn assert_clean_exit(o: &Output, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        matches!(o.status.code(), Some(0..=3)) && !err.contains("panicked"),
        "{what}: exit {:?}: {err}",
        o.status.code()
    );
}

/// Through the binary: cuts at and around every record boundary region plus random points,
/// and random byte corruption, all end with an exit code in 0..=3.
#[test]
fn recover_cli_never_panics_on_cut_or_corrupted_small_sessions() {
    let bytes = std::fs::read(small_session()).expect("read");
    let d = dir();
    let input = d.join("fuzz-in.mcap");
    let output = d.join("fuzz-out.mcap");
    let mut rnd = xorshift(0x2545_F491_4F6C_DD1D);
    let mut cuts: Vec<usize> = (0..40)
        .map(|_| (rnd() % bytes.len() as u64) as usize)
        .collect();
    cuts.extend([0, 1, 7, 8, 9, 16, 17, bytes.len() - 1, bytes.len()]);
    for n in cuts {
        std::fs::write(&input, &bytes[..n]).expect("write");
        let o = gustrig(&["recover", s(&input), "-o", s(&output)]);
        assert_clean_exit(&o, &format!("cut at {n}"));
    }
    for i in 0..40 {
        let mut b = bytes.clone();
        for _ in 0..=(i % 4) {
            let at = (rnd() % b.len() as u64) as usize;
            b[at] ^= 1 << (rnd() % 8);
        }
        std::fs::write(&input, &b).expect("write");
        let o = gustrig(&["recover", s(&input), "-o", s(&output)]);
        assert_clean_exit(&o, &format!("flip set {i}"));
        let o = gustrig(&["report", s(&input), "--out", s(&d.join("fuzz-report"))]);
        assert_clean_exit(&o, &format!("report on flip set {i}"));
    }
}
