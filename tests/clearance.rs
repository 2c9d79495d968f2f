//! Flutter clearance on the virtual rig. Live: the clearance plan steps up under the margin
//! rule and stops before the truth plant's flutter speed (`gustrig flutter --truth`) for three
//! truth settings, logs a `/clearance/step` per step that `gustrig clearance` tabulates, and
//! replays bit for bit with its verdicts. Offline: sweep points at fixed airspeeds give the
//! pair at every step, a margin that falls with dynamic pressure, and a prediction below the
//! truth's; a session without sweep steps is bad input naming what it lacks.

use serde_json::Value;

mod common;
use common::{gustrig, scratch};

fn json_of(o: &std::process::Output) -> Value {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

/// Fixed sweep steps at 20, 24, 28, 31 and 34 m/s (the offline analysis).
fn sweep_plan() -> String {
    let mut p = String::from("[plan]\nname = \"sweeps\"\nairspeed_tolerance_mps = 0.6\n");
    for u in [20.0, 24.0, 28.0, 31.0, 34.0] {
        p.push_str(&format!(
            "[[point]]\nkind = \"sweep\"\nairspeed_mps = {u}\nsupport = \"l-29.7cm\"\n\
             f1_hz = 15.0\nf2_hz = 38.0\nperiod_s = 4.0\nrepeats = 5\n"
        ));
    }
    p
}

#[test]
fn a_sweep_session_predicts_flutter_below_the_truth_and_the_margin_falls() {
    let dir = scratch("clearance");
    let out = dir.join("fc.mcap");
    let _ = std::fs::remove_file(&out);
    let plan = dir.join("sweeps.toml");
    std::fs::write(&plan, sweep_plan()).expect("plan");
    let o = gustrig(&[
        "run",
        "--plan",
        plan.to_str().expect("utf8"),
        "--no-flutter-check",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth = json_of(&gustrig(&[
        "flutter",
        "--rig",
        "rig-config/duke-hale.toml",
        "--support",
        "l-29.7cm",
        "--truth",
        "--json",
    ]));
    let model = json_of(&gustrig(&[
        "flutter",
        "--rig",
        "rig-config/duke-hale.toml",
        "--support",
        "l-29.7cm",
        "--json",
    ]));
    let u_truth = truth["flutter_speed_mps"].as_f64().expect("truth flutters");
    let u_model = model["flutter_speed_mps"].as_f64().expect("model flutters");
    assert!(
        (u_truth - u_model).abs() > 1.0,
        "the truth plant differs from the predictor's model: {u_truth} vs {u_model}"
    );
    let c = json_of(&gustrig(&[
        "clearance",
        out.to_str().expect("utf8"),
        "--truth",
        "--json",
    ]));
    let steps = c["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), 5, "{c}");
    let mut last_margin = f64::INFINITY;
    for s in steps {
        let modes = s["modes"].as_array().expect("modes");
        assert_eq!(modes.len(), 2, "{s}");
        for m in modes {
            let f = m["frequency_hz"].as_f64().expect("f");
            let z = m["damping_ratio"].as_f64().expect("zeta");
            let sz = m["damping_ratio_sigma"].as_f64().expect("sigma");
            assert!((23.0..32.0).contains(&f), "{s}");
            assert!(z > 0.0 && z < 0.2 && sz > 0.0 && sz < 0.05, "{s}");
        }
        let f = s["flutter_margin"].as_f64().expect("F");
        assert!(f > 0.0 && f < last_margin, "F falls with q: {s}");
        assert!(s["flutter_margin_sigma"].as_f64().expect("sigma") > 0.0);
        // The step's dynamic pressure is the rig's air density's q at its airspeed.
        let (q, u) = (
            s["dynamic_pressure_pa"].as_f64().expect("q"),
            s["airspeed_mps"].as_f64().expect("U"),
        );
        assert!(
            (q / (0.5 * 1.225 * u * u) - 1.0).abs() < 1e-9,
            "q {q} at {u} m/s"
        );
        last_margin = f;
    }
    let pred = c["predicted_flutter_speed_mps"]
        .as_f64()
        .expect("a prediction");
    let lower = c["predicted_flutter_speed_lower_mps"]
        .as_f64()
        .expect("a lower bound");
    let max_u = c["max_airspeed_mps"].as_f64().expect("max");
    assert!(lower < pred, "{c}");
    assert!(max_u < lower, "the steps stayed below the lower bound: {c}");
    assert!(
        pred < u_truth && pred > 0.8 * u_truth,
        "predicted {pred} m/s against the truth's {u_truth} m/s (safe side, within 20 %)"
    );
    assert_eq!(
        c["model_flutter_speed_mps"]
            .as_f64()
            .map(|u| (u - u_truth).abs() < 1e-9),
        Some(true),
        "--truth reports the truth plant's flutter speed"
    );
    assert!(c["stop_reason"].as_str().is_some());
    assert_eq!(c["source"], "offline");
    // The shipped truth carries the bi-beam's second mode between the pair: the band's
    // identification resolves it at the low steps, so only the structure with that mode
    // explains the data, and the updated model lands within 5 % of the truth, bound below.
    let further: Vec<&Value> = steps
        .iter()
        .flat_map(|s| s["extra_modes"].as_array().expect("extra_modes"))
        .collect();
    assert!(!further.is_empty(), "no further mode resolved: {c}");
    for m in &further {
        let f = m["frequency_hz"].as_f64().expect("f");
        let z = m["damping_ratio"].as_f64().expect("zeta");
        assert!(
            (26.8..28.0).contains(&f) && (0.01..0.035).contains(&z),
            "{m}"
        );
    }
    let update = &c["model_update"];
    assert_eq!(
        update["model"], "predictor with the bi-beam's second mode",
        "{update}"
    );
    let updated = update["flutter_speed_mps"].as_f64().expect("updated U_F");
    let updated_lower = update["flutter_speed_lower_mps"].as_f64().expect("bound");
    assert!(
        (updated / u_truth - 1.0).abs() < 0.05 && updated_lower < u_truth,
        "updated {updated} (lower {updated_lower}) m/s against the truth's {u_truth} m/s"
    );
    // The pair alone cannot tell the structures apart: the conservative choice is the one
    // without the mode, far below the truth.
    let pair_only = json_of(&gustrig(&[
        "clearance",
        out.to_str().expect("utf8"),
        "--truth",
        "--pair-only",
        "--json",
    ]));
    let p = pair_only["model_update"]["flutter_speed_mps"]
        .as_f64()
        .expect("pair-only update");
    assert!(
        p < updated - 2.0,
        "pair only {p} m/s, with the mode {updated} m/s"
    );
}

/// The shipped rig with some keys changed (`[truth]` or `[safety]`, each named once in the file).
fn rig_with(dir: &std::path::Path, tag: &str, truth: &[(&str, &str)]) -> std::path::PathBuf {
    let mut text = std::fs::read_to_string("rig-config/duke-hale.toml").expect("rig");
    for (k, v) in truth {
        let start = text
            .find(&format!("\n{k} = "))
            .expect("key in the rig file")
            + 1;
        let end = start + text[start..].find('\n').expect("line end");
        text.replace_range(start..end, &format!("{k} = {v}"));
    }
    let p = dir.join(format!("rig-{tag}.toml"));
    std::fs::write(&p, text).expect("write rig");
    p
}

#[test]
fn a_live_clearance_stops_before_the_truth_flutter_speed_for_three_truth_settings() {
    let dir = scratch("clearance-live");
    let cases: [(&str, &[(&str, &str)]); 3] = [
        ("shipped", &[]),
        (
            "soft",
            &[("gj_scale", "0.9"), ("second_bibeam_mode", "false")],
        ),
        (
            "light",
            &[("damping_scale", "0.5"), ("second_bibeam_mode", "false")],
        ),
    ];
    for (tag, truth) in cases {
        let rig = rig_with(&dir, tag, truth);
        let rig_s = rig.to_str().expect("utf8");
        let u_truth = json_of(&gustrig(&[
            "flutter",
            "--rig",
            rig_s,
            "--support",
            "l-29.7cm",
            "--truth",
            "--json",
        ]))["flutter_speed_mps"]
            .as_f64()
            .expect("the truth flutters");
        let out = dir.join(format!("{tag}.mcap"));
        let o = gustrig(&[
            "run",
            "--plan",
            "rig-config/plans/flutter-clearance.toml",
            "--rig",
            rig_s,
            "--out",
            out.to_str().expect("utf8"),
            "--force",
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout).to_string();
        let c = json_of(&gustrig(&[
            "clearance",
            out.to_str().expect("utf8"),
            "--truth",
            "--json",
        ]));
        assert_eq!(c["source"], "live", "{c}");
        let steps = c["steps"].as_array().expect("steps");
        assert!(steps.len() >= 4, "{tag}: {c}");
        let max_u = c["max_airspeed_mps"].as_f64().expect("max");
        // Safe, and not uselessly so: the 80 % at least, and below flutter.
        assert!(
            max_u < u_truth,
            "{tag}: stepped to {max_u} m/s, truth flutters at {u_truth}"
        );
        assert!(
            max_u > 0.8 * u_truth,
            "{tag}: only {max_u} of {u_truth} m/s: {c}"
        );
        let reason = c["stop_reason"].as_str().expect("reason");
        if o.status.success() {
            assert!(reason.starts_with("stop after step"), "{tag}: {reason}");
            assert!(stdout.contains("clearance"), "{tag}: {stdout}");
        } else {
            // The only other way a clearance may end: an interlock before flutter, latched.
            assert!(
                reason.contains("trip"),
                "{tag}: exit {:?}, {reason}",
                o.status.code()
            );
        }
        for (i, s) in steps.iter().enumerate() {
            assert_eq!(s["modes"].as_array().map(Vec::len), Some(2), "{tag}: {s}");
            assert!(
                s["flutter_margin"].as_f64().is_some_and(|f| f > 0.0),
                "{tag}: {s}"
            );
            let d = &s["decision"];
            assert!(d["reason"].as_str().is_some_and(|r| !r.is_empty()), "{s}");
            if i + 1 < steps.len() {
                // Each step went where the one before it decided.
                let next = d["next_airspeed_mps"].as_f64().expect("a next step");
                let u = steps[i + 1]["airspeed_mps"].as_f64().expect("u");
                assert!((u - next).abs() < 0.7, "{tag}: decided {next}, ran {u}");
            }
        }
        let model = c["model_flutter_speed_mps"].as_f64().expect("truth U_F");
        assert!(
            (model - u_truth).abs() < 1e-9,
            "--truth: {model} vs {u_truth}"
        );
        // The fourth estimate, the predictor's model updated to the measured modes: its bound
        // is below the truth's flutter speed; where the truth is the predictor's structure
        // (no bi-beam second mode) the bound is within the 5 % of it. The bound, not
        // the estimate: at gj 0.9 the torsion-like hump mode only grazes zero damping, and
        // whether the nominal parameters' hump reaches the onset level (38.8 m/s) or the next
        // mode's does (62.6 m/s) turns on 0.3 % of EI; the sigma points' minimum sees it.
        let u = &c["model_update"];
        let lower = u["flutter_speed_lower_mps"].as_f64().expect("bound");
        assert!(lower < u_truth, "{tag}: {u}");
        if tag != "shipped" {
            assert!(
                lower > 0.95 * u_truth,
                "{tag}: updated bound {lower} vs truth {u_truth}: {u}"
            );
        }
    }
}

#[test]
fn a_clearance_session_replays_bit_for_bit_with_its_verdicts() {
    let dir = scratch("clearance-replay");
    let out = dir.join("fc.mcap");
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/flutter-clearance.toml",
        "--out",
        out.to_str().expect("utf8"),
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = gustrig(&["replay", out.to_str().expect("utf8"), "--verify"]);
    assert!(
        v.status.success(),
        "{}{}",
        String::from_utf8_lossy(&v.stdout),
        String::from_utf8_lossy(&v.stderr)
    );
    // Without its verdicts the controller would wait at the first step: the logged verdicts
    // are what the replay fed it.
    let text = String::from_utf8_lossy(&v.stdout);
    assert!(text.contains("identical"), "{text}");
    // The report carries the flutter-test figures, each with its CSV, in the index.
    let rep = dir.join("report");
    let r = gustrig(&[
        "report",
        out.to_str().expect("utf8"),
        "--out",
        rep.to_str().expect("utf8"),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let index = std::fs::read_to_string(rep.join("index.html")).expect("index");
    for stem in ["flutter-damping", "flutter-margin", "flutter-estimates"] {
        for ext in ["png", "svg", "csv"] {
            assert!(rep.join(format!("{stem}.{ext}")).is_file(), "{stem}.{ext}");
        }
        assert!(
            index.contains(&format!("{stem}.svg")),
            "{stem} in the index"
        );
    }
    let margin_csv = std::fs::read_to_string(rep.join("flutter-margin.csv")).expect("csv");
    assert!(margin_csv.contains("# fit F(q)"), "{margin_csv}");
}

#[test]
fn a_session_without_sweep_steps_is_bad_input() {
    let o = gustrig(&["clearance", "tests/fixtures/session-v1.mcap"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no sweep point"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = gustrig(&[
        "clearance",
        "tests/fixtures/session-v1.mcap",
        "--band-low-hz",
        "40",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--band-low-hz"));
}

fn events_of(path: &std::path::Path) -> Vec<Value> {
    let s = gustrig_session::read_session(path).expect("session reads");
    s.topic("/controller/events")
        .iter()
        .map(|(_, d)| serde_json::from_slice(d).expect("event JSON"))
        .collect()
}

#[test]
fn low_damping_trips_and_disagreeing_estimates_ask_the_operator() {
    let dir = scratch("clearance-rules");
    // Every mode of the first step is under 0.02 damping in part: a trip, latched, exit 3.
    let rig = rig_with(&dir, "strict", &[("min_damping_ratio", "0.02")]);
    let out = dir.join("trip.mcap");
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/flutter-clearance.toml",
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--force",
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("measured damping below"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let c = json_of(&gustrig(&[
        "clearance",
        out.to_str().expect("utf8"),
        "--json",
    ]));
    assert_eq!(c["steps"].as_array().map(Vec::len), Some(1), "{c}");
    assert_eq!(c["steps"][0]["decision"]["action"], "trip");
    assert!(c["stop_reason"].as_str().expect("reason").contains("trip"));
    // Any disagreement asks: the virtual operator resumes each time and the clearance goes on.
    let rig = rig_with(&dir, "ask", &[("clearance_disagreement_factor", "1.0")]);
    let out = dir.join("ask.mcap");
    let o = gustrig(&[
        "run",
        "--plan",
        "rig-config/plans/flutter-clearance.toml",
        "--rig",
        rig.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev = events_of(&out);
    let asks = ev.iter().filter(|e| e["event"] == "clearance_ask").count();
    let resumes = ev.iter().filter(|e| e["operator"] == "Resume").count();
    assert!(asks >= 2, "asks {asks}");
    assert!(
        resumes >= asks,
        "each ask answered: {resumes} resumes for {asks} asks"
    );
    assert!(ev.iter().any(|e| e["event"] == "clearance_ended"));
}
