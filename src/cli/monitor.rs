//! `gustrig monitor`: the operator's live view of a real-clock run, in another process. It
//! attaches to the run's iceoryx2 services and detaches without the run noticing; commands
//! (pause, resume, abort) go over the run's request channel and are answered.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use anyhow::anyhow;
use clap::{Args, ValueEnum};
use gustrig_control::{CHANNELS, OperatorCommand};
use gustrig_session::live::{LiveClient, LiveStatus, text_of};
use serde_json::json;

use crate::exit::{CmdResult, runtime};

#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum SendArg {
    Pause,
    Resume,
    Abort,
    /// After a trip: re-run the pre-arm checks; the trip clears and the interrupted point
    /// restarts only if they pass.
    Rearm,
}

impl SendArg {
    fn command(self) -> OperatorCommand {
        match self {
            Self::Pause => OperatorCommand::Pause,
            Self::Resume => OperatorCommand::Resume,
            Self::Abort => OperatorCommand::Abort,
            Self::Rearm => OperatorCommand::Rearm,
        }
    }
}

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// The run's --live-name.
    #[arg(long, default_value = "gustrig")]
    pub name: String,
    /// Print one status and exit.
    #[arg(long)]
    pub once: bool,
    /// With --once: one JSON object (units in field names; null where there is no value).
    #[arg(long)]
    pub json: bool,
    /// Send one operator command, print the run's answer and exit.
    #[arg(long, value_enum)]
    pub send: Option<SendArg>,
    /// How long to wait for the run's first status or answer.
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() { json!(v) } else { json!(null) }
}

fn status_json(s: &LiveStatus) -> serde_json::Value {
    let channels: Vec<_> = CHANNELS
        .iter()
        .enumerate()
        .map(|(i, name)| {
            json!({
                "name": name,
                "value": finite(s.values[i]),
                "rms_1s": finite(s.rms_1s[i]),
                "predicted": finite(s.predicted[i]),
                "predicted_rms_1s": finite(s.predicted_rms_1s[i]),
            })
        })
        .collect();
    json!({
        "tick": s.tick,
        "time_s": s.time_ns as f64 * 1e-9,
        "state": text_of(&s.state),
        "phase": text_of(&s.phase),
        "point": s.segment + 1,
        "points": s.segments,
        "label": text_of(&s.label),
        "progress_fraction": finite(s.progress),
        "eta_s": finite(s.eta_s),
        "airspeed_mps": finite(s.airspeed_mps),
        "target_airspeed_mps": finite(s.target_airspeed_mps),
        "gust_frequency_hz": finite(s.gust_frequency_hz),
        "recording": s.recording != 0,
        "prompt_waiting": s.prompt_waiting != 0,
        "trip": text_of(&s.trip),
        "channels": channels,
        "clearance": clearance_json(s),
    })
}

/// [`status_json`] as bytes, for the live Foxglove view's `/monitor/status`.
pub fn status_json_bytes(s: &LiveStatus) -> Vec<u8> {
    status_json(s).to_string().into_bytes()
}

/// The JSON schema of [`status_json`]; `tests` below checks a status against it.
pub const STATUS_SCHEMA: &str = r#"{"type":"object","description":"the run as gustrig monitor shows it: state, point, progress, per-channel value, 1 s RMS and prediction (SI; null where a value does not exist)","additionalProperties":false,"properties":{"tick":{"type":"integer"},"time_s":{"type":"number","description":"tick time since the run's start"},"state":{"type":"string"},"phase":{"type":"string"},"point":{"type":"integer"},"points":{"type":"integer"},"label":{"type":"string"},"progress_fraction":{"type":["number","null"]},"eta_s":{"type":["number","null"]},"airspeed_mps":{"type":["number","null"]},"target_airspeed_mps":{"type":["number","null"]},"gust_frequency_hz":{"type":["number","null"]},"recording":{"type":"boolean"},"prompt_waiting":{"type":"boolean"},"trip":{"type":"string","description":"empty unless tripped"},"channels":{"type":"array","items":{"type":"object","additionalProperties":false,"properties":{"name":{"type":"string","description":"the rig's channel name, ending in its SI unit"},"value":{"type":["number","null"]},"rms_1s":{"type":["number","null"]},"predicted":{"type":["number","null"]},"predicted_rms_1s":{"type":["number","null"]}},"required":["name","value","rms_1s","predicted","predicted_rms_1s"]}},"clearance":{"type":["object","null"],"additionalProperties":false,"description":"the live flutter clearance's latest analysed step","properties":{"step":{"type":"integer"},"airspeed_mps":{"type":["number","null"]},"predicted_flutter_speed_mps":{"type":["number","null"]},"predicted_flutter_speed_lower_mps":{"type":["number","null"]},"damping_trend_flutter_speed_mps":{"type":["number","null"]},"model_flutter_speed_mps":{"type":["number","null"]},"updated_model_flutter_speed_mps":{"type":["number","null"]},"updated_model_flutter_speed_lower_mps":{"type":["number","null"]},"speed_limit_mps":{"type":["number","null"]},"min_damping_ratio":{"type":["number","null"]},"decision":{"type":"string"}},"required":["step","airspeed_mps","predicted_flutter_speed_mps","predicted_flutter_speed_lower_mps","damping_trend_flutter_speed_mps","model_flutter_speed_mps","updated_model_flutter_speed_mps","updated_model_flutter_speed_lower_mps","speed_limit_mps","min_damping_ratio","decision"]}},"required":["tick","time_s","state","phase","point","points","label","progress_fraction","eta_s","airspeed_mps","target_airspeed_mps","gust_frequency_hz","recording","prompt_waiting","trip","channels","clearance"]}"#;

/// The live flutter clearance's latest step (null before the first one is analysed).
fn clearance_json(s: &LiveStatus) -> serde_json::Value {
    if s.clearance_step == u32::MAX {
        return serde_json::Value::Null;
    }
    json!({
        "step": s.clearance_step,
        "airspeed_mps": finite(s.clearance_airspeed_mps),
        "predicted_flutter_speed_mps": finite(s.clearance_predicted_mps),
        "predicted_flutter_speed_lower_mps": finite(s.clearance_lower_mps),
        "damping_trend_flutter_speed_mps": finite(s.clearance_trend_mps),
        "model_flutter_speed_mps": finite(s.clearance_model_mps),
        "updated_model_flutter_speed_mps": finite(s.clearance_updated_mps),
        "updated_model_flutter_speed_lower_mps": finite(s.clearance_updated_lower_mps),
        "speed_limit_mps": finite(s.clearance_limit_mps),
        "min_damping_ratio": finite(s.clearance_min_damping_ratio),
        "decision": text_of(&s.clearance_decision),
    })
}

/// The SI unit a channel's name ends in (`_m`, `_mps2`, `_rad`), as printed.
fn unit_of(channel: &str) -> &'static str {
    match channel.rsplit('_').next() {
        Some("m") => "m",
        Some("mps2") => "m/s²",
        Some("rad") => "rad",
        Some("mps") => "m/s",
        _ => "",
    }
}

/// Engineering notation with an SI prefix and four significant digits (`-1.234 mm`,
/// `12.35 m/s²`), right-aligned in 12 columns: an operator reads magnitudes, not exponents.
fn fmt_value(v: f64, unit: &str) -> String {
    if !v.is_finite() {
        return format!("{:>12}", "-");
    }
    if v == 0.0 {
        return format!("{:>12}", format!("0 {unit}"));
    }
    const PREFIXES: [(i32, &str); 9] = [
        (-12, "p"),
        (-9, "n"),
        (-6, "µ"),
        (-3, "m"),
        (0, ""),
        (3, "k"),
        (6, "M"),
        (9, "G"),
        (12, "T"),
    ];
    let exp3 = ((v.abs().log10() / 3.0).floor() as i32 * 3).clamp(-12, 12);
    let mut mantissa = v / 10f64.powi(exp3);
    let mut exp3 = exp3;
    // 999.96 rounds to 1000.0 at four digits: show it as 1.000 of the next prefix.
    if mantissa.abs() >= 999.95 && exp3 < 12 {
        mantissa /= 1000.0;
        exp3 += 3;
    }
    let prefix = PREFIXES
        .iter()
        .find(|(e, _)| *e == exp3)
        .map_or("", |(_, p)| p);
    let decimals = match mantissa.abs() {
        m if m >= 100.0 => 1,
        m if m >= 10.0 => 2,
        _ => 3,
    };
    format!("{:>12}", format!("{mantissa:.decimals$} {prefix}{unit}"))
}

fn render(s: &LiveStatus, events: &[String]) -> String {
    let mut out = String::new();
    let eta = if s.eta_s.is_finite() {
        format!("{}:{:02}", (s.eta_s / 60.0) as u64, (s.eta_s % 60.0) as u64)
    } else {
        "-".into()
    };
    out.push_str(&format!(
        "gustrig monitor  t = {:.1} s  state {}  phase {}{}\n",
        s.time_ns as f64 * 1e-9,
        text_of(&s.state),
        text_of(&s.phase),
        if s.recording != 0 {
            "  [recording]"
        } else {
            ""
        }
    ));
    let width = 40usize;
    let done = ((s.progress.clamp(0.0, 1.0)) * width as f64) as usize;
    out.push_str(&format!(
        "point {}/{}  {}\n[{}{}] {:5.1} %  ETA {eta}\n",
        s.segment + 1,
        s.segments,
        text_of(&s.label),
        "#".repeat(done),
        ".".repeat(width - done),
        100.0 * s.progress,
    ));
    out.push_str(&format!(
        "airspeed {:.2} m/s (target {:.2})  gust {:.2} Hz\n\n",
        s.airspeed_mps, s.target_airspeed_mps, s.gust_frequency_hz
    ));
    out.push_str(&format!(
        "{:<26}{:>12}{:>12}{:>12}{:>12}\n",
        "channel", "value", "rms 1 s", "predicted", "pred rms"
    ));
    for (i, name) in CHANNELS.iter().enumerate() {
        out.push_str(&format!(
            "{name:<26}{}{}{}{}\n",
            fmt_value(s.values[i], unit_of(name)),
            fmt_value(s.rms_1s[i], unit_of(name)),
            fmt_value(s.predicted[i], unit_of(name)),
            fmt_value(s.predicted_rms_1s[i], unit_of(name))
        ));
    }
    if s.clearance_step != u32::MAX {
        let mps = |v: f64| {
            if v.is_finite() {
                format!("{v:.2} m/s")
            } else {
                "none".into()
            }
        };
        out.push_str(&format!(
            "\nflutter clearance, step {} at {}: lowest damping ratio {}\n  flutter speed: \
             margin fit {} (lower bound {}), damping trend {}, model {}, updated model {} \
             (lower bound {}); limit {}\n  {}\n",
            s.clearance_step,
            mps(s.clearance_airspeed_mps),
            if s.clearance_min_damping_ratio.is_finite() {
                format!("{:.4}", s.clearance_min_damping_ratio)
            } else {
                "-".into()
            },
            mps(s.clearance_predicted_mps),
            mps(s.clearance_lower_mps),
            mps(s.clearance_trend_mps),
            mps(s.clearance_model_mps),
            mps(s.clearance_updated_mps),
            mps(s.clearance_updated_lower_mps),
            mps(s.clearance_limit_mps),
            text_of(&s.clearance_decision)
        ));
    }
    let trip = text_of(&s.trip);
    if !trip.is_empty() {
        out.push_str(&format!("\nTRIPPED: {trip}\n"));
    }
    out.push_str("\nrecent events:\n");
    for e in events {
        out.push_str(&format!("  {e}\n"));
    }
    out.push_str(
        "\ncommands: p + Enter pause, r + Enter resume, a + Enter abort, rearm + Enter \
         re-arm after a trip; Ctrl-C detaches\n",
    );
    out
}

pub fn run(a: MonitorArgs) -> CmdResult {
    if !(a.timeout_s.is_finite() && a.timeout_s > 0.0) {
        return Err(crate::exit::bad_input(anyhow!(
            "--timeout-s {}: expected a positive number of seconds",
            a.timeout_s
        )));
    }
    let timeout = Duration::from_secs_f64(a.timeout_s);
    let client = LiveClient::attach(&a.name).map_err(runtime)?;
    if let Some(cmd) = a.send {
        let reply = client.request(cmd.command(), timeout).map_err(runtime)?;
        let state = text_of(&reply.state);
        if reply.accepted == 1 {
            let name = format!("{cmd:?}").to_lowercase();
            println!("{name} accepted (state {state})");
            return Ok(());
        }
        return Err(runtime(anyhow!(
            "{} refused by the run (state {state})",
            format!("{cmd:?}").to_lowercase()
        )));
    }
    if a.once {
        let s = client.wait_status(timeout).map_err(runtime)?;
        if a.json {
            println!("{}", status_json(&s));
        } else {
            print!("{}", render(&s, &[]));
        }
        return Ok(());
    }
    watch(&client, timeout)
}

/// The live view until the run ends or goes quiet; line commands on stdin.
fn watch(client: &LiveClient, timeout: Duration) -> CmdResult {
    let (cmd_tx, cmd_rx) = std::sync::mpsc::channel::<OperatorCommand>();
    if std::io::stdin().is_terminal() {
        std::thread::spawn(move || {
            let mut line = String::new();
            while matches!(std::io::stdin().read_line(&mut line), Ok(n) if n > 0) {
                let c = match line.trim() {
                    "p" => Some(OperatorCommand::Pause),
                    "r" => Some(OperatorCommand::Resume),
                    "a" => Some(OperatorCommand::Abort),
                    "rearm" => Some(OperatorCommand::Rearm),
                    _ => None,
                };
                if let Some(c) = c
                    && cmd_tx.send(c).is_err()
                {
                    return;
                }
                line.clear();
            }
        });
    }
    let mut last: Option<LiveStatus> = None;
    let mut last_seen = Instant::now();
    let mut events: Vec<String> = Vec::new();
    let tty = std::io::stdout().is_terminal();
    loop {
        if let Some(s) = client.latest_status().map_err(runtime)? {
            last = Some(s);
            last_seen = Instant::now();
        }
        for e in client.events().map_err(runtime)? {
            events.push(format!(
                "t = {:.2} s  {}",
                e.tick as f64 / 256.0,
                text_of(&e.text)
            ));
        }
        let keep = events.len().saturating_sub(8);
        events.drain(..keep);
        while let Ok(c) = cmd_rx.try_recv() {
            let note = match client.request(c, timeout) {
                Ok(r) if r.accepted == 1 => format!("{c:?} accepted"),
                Ok(_) => format!("{c:?} refused"),
                Err(e) => format!("{c:?}: {e}"),
            };
            events.push(note);
        }
        if let Some(s) = &last {
            let view = render(s, &events);
            let mut out = std::io::stdout().lock();
            if tty {
                let _ = write!(out, "\x1b[2J\x1b[H");
            }
            let _ = write!(out, "{view}");
            let _ = out.flush();
            let state = text_of(&s.state);
            if matches!(state.as_str(), "Complete" | "Latched") {
                println!("run ended: {state}");
                return Ok(());
            }
        }
        if last_seen.elapsed() > timeout {
            return Err(runtime(anyhow!(
                "no status for {:.1} s: the run ended or was stopped",
                timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_read_in_engineering_notation_with_their_unit() {
        let cases = [
            (-1.2346e-3, "m", "-1.235 mm"),
            (12.346, "m/s²", "12.35 m/s²"),
            (0.02051, "rad", "20.51 mrad"),
            (2.5e-7, "m", "250.0 nm"),
            (999.96, "m/s²", "1.000 km/s²"),
            (0.0, "m", "0 m"),
            (f64::NAN, "m", "-"),
        ];
        for (v, unit, want) in cases {
            assert_eq!(fmt_value(v, unit).trim(), want, "{v}");
            assert_eq!(fmt_value(v, unit).chars().count().max(12), 12, "{v}");
        }
        assert_eq!(unit_of("root_displacement_m"), "m");
        assert_eq!(unit_of("tip_flap_accel_mps2"), "m/s²");
        assert_eq!(unit_of("gust_angle_rad"), "rad");
        let mut status = LiveStatus::default();
        status.values[0] = -2.5e-4;
        status.values[1] = 3.25;
        let text = render(&status, &[]);
        assert!(
            text.contains("-250.0 µm") && text.contains("3.250 m/s²"),
            "{text}"
        );
        // No number in e-notation: a digit, an 'e', then a sign or a digit.
        let b = text.as_bytes();
        assert!(
            !b.windows(3).any(|w| w[0].is_ascii_digit()
                && w[1] == b'e'
                && (w[2] == b'-' || w[2] == b'+' || w[2].is_ascii_digit())),
            "{text}"
        );
    }

    /// Every key the status has is declared, every required key is there, and the types
    /// agree, for the status object, its channels and its clearance block.
    fn conforms(v: &serde_json::Value, schema: &serde_json::Value, at: &str) {
        let props = schema["properties"].as_object().expect("properties");
        let obj = v
            .as_object()
            .unwrap_or_else(|| panic!("{at}: not an object"));
        for k in obj.keys() {
            assert!(props.contains_key(k), "{at}.{k} is not in the schema");
        }
        for r in schema["required"].as_array().expect("required") {
            let r = r.as_str().expect("name");
            assert!(obj.contains_key(r), "{at}.{r} is required");
        }
        for (k, val) in obj {
            let p = &props[k];
            let types: Vec<&str> = match &p["type"] {
                serde_json::Value::String(t) => vec![t.as_str()],
                serde_json::Value::Array(ts) => ts.iter().filter_map(|t| t.as_str()).collect(),
                _ => panic!("{at}.{k}: no type"),
            };
            let ok = match val {
                serde_json::Value::Null => types.contains(&"null"),
                serde_json::Value::Bool(_) => types.contains(&"boolean"),
                serde_json::Value::Number(n) => {
                    types.contains(&"number") || (types.contains(&"integer") && n.is_u64())
                }
                serde_json::Value::String(_) => types.contains(&"string"),
                serde_json::Value::Array(items) => {
                    for (i, it) in items.iter().enumerate() {
                        conforms(it, &p["items"], &format!("{at}.{k}[{i}]"));
                    }
                    types.contains(&"array")
                }
                serde_json::Value::Object(_) => {
                    conforms(val, p, &format!("{at}.{k}"));
                    types.contains(&"object")
                }
            };
            assert!(ok, "{at}.{k} = {val} against {types:?}");
        }
    }

    #[test]
    fn the_live_status_matches_its_schema() {
        let schema: serde_json::Value = serde_json::from_str(STATUS_SCHEMA).expect("schema");
        let mut s = LiveStatus::default();
        conforms(&status_json(&s), &schema, "status");
        s.values[0] = 1e-3;
        s.clearance_step = 2;
        s.clearance_airspeed_mps = 26.0;
        s.set_clearance_decision("step");
        let bytes = status_json_bytes(&s);
        let v: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
        conforms(&v, &schema, "status");
        assert!(v["clearance"].is_object());
    }

    #[test]
    fn the_clearance_block_shows_only_once_a_step_is_analysed() {
        let mut s = LiveStatus::default();
        assert!(status_json(&s)["clearance"].is_null());
        assert!(!render(&s, &[]).contains("flutter clearance"));
        s.clearance_step = 3;
        s.clearance_airspeed_mps = 29.0;
        s.clearance_predicted_mps = 36.2;
        s.clearance_lower_mps = 35.0;
        s.clearance_model_mps = 38.87;
        s.clearance_limit_mps = 33.33;
        s.clearance_min_damping_ratio = 0.012;
        s.clearance_updated_mps = 38.1;
        s.clearance_updated_lower_mps = 37.4;
        s.set_clearance_decision("step shrunk to 1.20 m/s");
        let text = render(&s, &[]);
        assert!(
            text.contains("updated model 38.10 m/s (lower bound 37.40 m/s)"),
            "{text}"
        );
        assert_eq!(
            status_json(&s)["clearance"]["updated_model_flutter_speed_lower_mps"],
            serde_json::json!(37.4)
        );
        assert!(
            text.contains("flutter clearance, step 3 at 29.00 m/s"),
            "{text}"
        );
        assert!(
            text.contains("margin fit 36.20 m/s (lower bound 35.00 m/s)"),
            "{text}"
        );
        assert!(
            text.contains("damping trend none, model 38.87 m/s"),
            "{text}"
        );
        let j = status_json(&s);
        assert_eq!(j["clearance"]["step"], 3);
        assert_eq!(j["clearance"]["predicted_flutter_speed_lower_mps"], 35.0);
        assert!(j["clearance"]["damping_trend_flutter_speed_mps"].is_null());
        assert_eq!(j["clearance"]["decision"], "step shrunk to 1.20 m/s");
    }
}
