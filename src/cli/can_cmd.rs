//! `gustrig can decode` (candump log → physical values) and `gustrig can dump` (record a
//! candump log from a SocketCAN interface).

use std::io::{BufReader, BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use clap::Subcommand;
use gustrig_frames::{Frame, RawFrame};
use gustrig_rig::can::candump::{
    CandumpErrorKind, Direction, LogReader, LogRecord, ReadLogError, write_record,
};
use gustrig_rig::can::socketcan_backend::SocketCanBackend;
use gustrig_rig::can::{CanBackend, MonotonicClock};

use crate::exit::{CmdResult, bad_input, runtime};

#[derive(Debug, Subcommand)]
pub enum CanCommand {
    /// Print a candump log (can-utils format) with every signal decoded to physical units.
    /// Frames this bus does not carry (29-bit, remote, FD) and ids not in the DBC are
    /// counted and skipped with a warning; malformed lines make the exit status 2.
    Decode {
        /// The log, or `-` for standard input.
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

/// Warnings printed in full before only the summary counts them.
const MAX_WARNINGS: usize = 20;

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

/// Frames a log may hold that this bus does not carry: counted and reported, not fatal (a
/// log from a shared bus or a converter holds them).
fn foreign_frame(kind: &CandumpErrorKind) -> Option<&'static str> {
    match kind {
        CandumpErrorKind::ExtendedId { .. } => Some("extended (29-bit) id"),
        CandumpErrorKind::RemoteFrame => Some("remote frame"),
        CandumpErrorKind::CanFd => Some("CAN FD frame"),
        CandumpErrorKind::Dlc8Suffix => Some("len8 DLC suffix"),
        _ => None,
    }
}

fn decode(file: PathBuf, json: bool) -> CmdResult {
    let name = file.display().to_string();
    // `-` is standard input, as for can-utils' own tools.
    let input: Box<dyn std::io::BufRead> = if name == "-" {
        Box::new(BufReader::new(std::io::stdin()))
    } else {
        let f = std::fs::File::open(&file)
            .with_context(|| format!("opening {name}"))
            .map_err(bad_input)?;
        Box::new(BufReader::new(f))
    };
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let (mut ok, mut malformed) = (0usize, 0usize);
    let mut skipped: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let mut warned = 0usize;
    let mut warn = |what: String| {
        // The first few in full; the summary counts them all.
        if warned < MAX_WARNINGS {
            eprintln!("{name}: warning: {what}");
        }
        warned += 1;
    };
    for item in LogReader::new(input) {
        let rec: LogRecord = match item {
            Ok(r) => r,
            Err(ReadLogError::Parse(e)) => {
                if let Some(what) = foreign_frame(&e.kind) {
                    *skipped.entry(what).or_default() += 1;
                    warn(format!("{e}: skipped"));
                } else {
                    malformed += 1;
                    eprintln!("{name}: {e}");
                }
                continue;
            }
            Err(e) => {
                out.flush().map_err(runtime)?;
                return Err(bad_input(anyhow!("{name}: {e}")));
            }
        };
        let hex = gustrig_frames::hex::Hex(rec.frame.data()).to_string();
        let t = rec.timestamp_ns as f64 * 1e-9;
        let dir = match rec.direction {
            Some(Direction::Received) => Some("rx"),
            Some(Direction::Transmitted) => Some("tx"),
            None => None,
        };
        match describe(&rec.frame) {
            Ok((msg, signals)) => {
                ok += 1;
                let line = if json {
                    let sig: serde_json::Map<String, serde_json::Value> = signals
                        .iter()
                        .map(|(n, v, _)| (n.clone(), serde_json::json!(v)))
                        .collect();
                    serde_json::json!({
                        "time_s": t, "iface": rec.iface, "id": rec.frame.id(),
                        "data": hex, "message": msg, "signals": sig, "direction": dir,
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
                        "({t:.6}) {} {:03X}#{hex}{}  {msg}: {}",
                        rec.iface,
                        rec.frame.id(),
                        dir.map(|d| format!(" {d}")).unwrap_or_default(),
                        s.join(", ")
                    )
                };
                writeln!(out, "{line}").map_err(runtime)?;
            }
            Err(e) => {
                *skipped.entry("frame not in the rig's DBC").or_default() += 1;
                warn(format!(
                    "{:03X}#{hex} at {t:.6} s: {e}: skipped",
                    rec.frame.id()
                ));
            }
        }
    }
    out.flush().map_err(runtime)?;
    if !skipped.is_empty() {
        let parts: Vec<String> = skipped.iter().map(|(k, n)| format!("{n} {k}")).collect();
        eprintln!(
            "{name}: {ok} frames decoded; skipped {} ({})",
            skipped.values().sum::<usize>(),
            parts.join(", ")
        );
    }
    if malformed > 0 {
        return Err(bad_input(anyhow!(
            "{name}: {malformed} malformed lines (the other {ok} frames were printed)"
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
                    direction: None,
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
