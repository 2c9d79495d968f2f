//! `gustrig can decode` (candump log → physical values) and `gustrig can dump` (record a
//! candump log from a SocketCAN interface).

use std::io::{BufReader, BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use clap::Subcommand;
use gustrig_frames::{Frame, RawFrame};
use gustrig_rig::can::candump::{LogReader, LogRecord, write_record};
use gustrig_rig::can::socketcan_backend::SocketCanBackend;
use gustrig_rig::can::{CanBackend, MonotonicClock};

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Subcommand)]
pub enum CanCommand {
    /// Print a candump log (can-utils format) with every signal decoded to physical units.
    Decode {
        file: PathBuf,
        /// One JSON object per frame instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Record a candump log from a SocketCAN interface (e.g. can0, vcan0).
    Dump {
        #[arg(long)]
        iface: String,
        #[arg(long, value_name = "FILE.log")]
        out: PathBuf,
        /// Stop after this many seconds (default: until interrupted).
        #[arg(long = "duration-s")]
        duration_s: Option<f64>,
    },
}

pub fn run(c: CanCommand) -> CmdResult {
    match c {
        CanCommand::Decode { file, json } => decode(file, json),
        CanCommand::Dump {
            iface,
            out,
            duration_s,
        } => dump(&iface, out, duration_s),
    }
}

/// (signal name, physical value, unit) of every signal of a frame.
type Signals = Vec<(String, f64, String)>;

fn describe(frame: &RawFrame) -> Result<(String, Signals), String> {
    let f = Frame::decode(frame).map_err(|e| e.to_string())?;
    let mut signals = Vec::new();
    f.visit_signals(&mut |def, value| {
        signals.push((def.name.to_string(), value, def.unit.to_string()));
    });
    Ok((f.def().name.to_string(), signals))
}

fn decode(file: PathBuf, json: bool) -> CmdResult {
    let f = std::fs::File::open(&file)
        .with_context(|| format!("opening {}", file.display()))
        .map_err(bad_input)?;
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let (mut ok, mut bad) = (0usize, 0usize);
    for (i, item) in LogReader::new(BufReader::new(f)).enumerate() {
        let rec: LogRecord = match item {
            Ok(r) => r,
            Err(e) => {
                bad += 1;
                eprintln!("{}: {e}", file.display());
                continue;
            }
        };
        let hex: String = rec
            .frame
            .data()
            .iter()
            .map(|b| format!("{b:02X}"))
            .collect();
        let t = rec.timestamp_ns as f64 * 1e-9;
        match describe(&rec.frame) {
            Ok((name, signals)) => {
                ok += 1;
                let line = if json {
                    let sig: serde_json::Map<String, serde_json::Value> = signals
                        .iter()
                        .map(|(n, v, _)| (n.clone(), serde_json::json!(v)))
                        .collect();
                    serde_json::json!({
                        "time_s": t, "iface": rec.iface, "id": rec.frame.id(),
                        "data": hex, "message": name, "signals": sig,
                    })
                    .to_string()
                } else {
                    let s: Vec<String> = signals
                        .iter()
                        .map(|(n, v, u)| {
                            if u.is_empty() {
                                format!("{n}={v}")
                            } else {
                                format!("{n}={v} {u}")
                            }
                        })
                        .collect();
                    format!(
                        "({t:.6}) {} {:03X}#{hex}  {name}: {}",
                        rec.iface,
                        rec.frame.id(),
                        s.join(", ")
                    )
                };
                writeln!(out, "{line}").map_err(runtime)?;
            }
            Err(e) => {
                bad += 1;
                eprintln!(
                    "{}: line {}: {:03X}#{hex}: {e}",
                    file.display(),
                    i + 1,
                    rec.frame.id()
                );
            }
        }
    }
    out.flush().map_err(runtime)?;
    if bad > 0 {
        return Err(bad_input(anyhow!(
            "{}: {bad} of {} lines could not be decoded (the other {ok} were printed)",
            file.display(),
            ok + bad
        )));
    }
    Ok(())
}

fn dump(iface: &str, out: PathBuf, duration_s: Option<f64>) -> CmdResult {
    if let Some(d) = duration_s
        && !(d.is_finite() && d > 0.0)
    {
        return Err(bad_input(anyhow!(
            "--duration-s {d}: expected a positive duration"
        )));
    }
    let clock = MonotonicClock::new();
    let mut bus = SocketCanBackend::open(iface, clock).map_err(runtime)?;
    bus.activate().map_err(runtime)?;
    let file = std::fs::File::create(&out)
        .with_context(|| format!("creating {}", out.display()))
        .map_err(bad_input)?;
    let mut w = BufWriter::new(file);
    let start = Instant::now();
    let epoch_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut last_flush = Instant::now();
    let mut n = 0u64;
    loop {
        if duration_s.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            break;
        }
        match bus.try_recv().map_err(runtime)? {
            Some(f) => {
                let rec = LogRecord {
                    timestamp_ns: epoch_ns + f.timestamp_ns,
                    iface: iface.to_string(),
                    frame: f.frame,
                };
                write_record(&mut w, &rec).map_err(runtime)?;
                n += 1;
            }
            None => std::thread::sleep(Duration::from_micros(200)),
        }
        while let Some(ev) = bus.poll_events() {
            eprintln!("{iface}: bus event {ev:?}");
        }
        // Flush often so an interrupted capture keeps all but the last fraction of a second.
        if last_flush.elapsed() > Duration::from_millis(200) {
            w.flush().map_err(runtime)?;
            last_flush = Instant::now();
        }
    }
    w.flush().map_err(runtime)?;
    eprintln!("recorded {n} frames from {iface} to {}", out.display());
    Ok(())
}
