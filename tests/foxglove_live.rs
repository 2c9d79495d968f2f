//! `gustrig run --foxglove`: a real-clock run against a `gustrig sim-rig` process serves its
//! channels over Foxglove's WebSocket protocol (foxglove.sdk.v1) while it runs. One
//! client subscribes to the signals and the Log panel's topic and reads them; a second
//! subscribes to every channel and never reads again. The reader must see the run live, on
//! the Unix epoch, and the stalled client must cost the session log nothing: every tick's
//! signals message is in the file. Timing here is noisy, so the run uses the shipped rig with
//! timing limits no scheduling stall reaches (`common::spawn_relaxed_sim_rig`): it must end
//! complete, and a stalled client cannot excuse a trip.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

mod common;
use common::{real_clock_run, scratch, spawn_gustrig, spawn_relaxed_sim_rig};

// The binary's server module itself, for the in-process backlog test below.
#[allow(dead_code)]
#[path = "../src/cli/foxglove_live.rs"]
mod foxglove_live;

const PLAN: &str = "[plan]\nname = \"live\"\nairspeed_tolerance_mps = 0.6\n[[point]]\nkind = \"harmonic\"\nairspeed_mps = 18.5\nfrequencies_hz = [12.5]\nsettle_s = 1.0\nrecord_s = 10.0\n";

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A client; `recv_buffer` shrinks its socket's receive buffer, so that a client which stops
/// reading stalls the server's sends within some kilobytes instead of megabytes of kernel
/// buffers.
async fn connect(addr: &str, recv_buffer: Option<u32>) -> Socket {
    let mut req = format!("ws://{addr}")
        .into_client_request()
        .expect("request");
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let sock = tokio::net::TcpSocket::new_v4().expect("socket");
    if let Some(b) = recv_buffer {
        sock.set_recv_buffer_size(b).expect("SO_RCVBUF");
    }
    let tcp = sock
        .connect(addr.parse().expect("socket address"))
        .await
        .expect("connect to the live server");
    let (ws, resp) =
        tokio_tungstenite::client_async(req, tokio_tungstenite::MaybeTlsStream::Plain(tcp))
            .await
            .expect("WebSocket handshake");
    assert_eq!(
        resp.headers()
            .get("sec-websocket-protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );
    ws
}

/// Reads until the server has advertised `want`; returns every advertised topic's channel id.
async fn advertised(ws: &mut Socket, want: &[&str]) -> BTreeMap<String, u64> {
    let mut topics = BTreeMap::new();
    while !want.iter().all(|t| topics.contains_key(*t)) {
        let msg = tokio::time::timeout(Duration::from_secs(30), ws.next())
            .await
            .expect("advertise within 30 s")
            .expect("open")
            .expect("frame");
        if let Message::Text(t) = msg {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).expect("json");
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().expect("channels") {
                    let topic = c["topic"].as_str().expect("topic").to_string();
                    topics.insert(topic, c["id"].as_u64().expect("id"));
                }
            }
        }
    }
    topics
}

async fn subscribe(ws: &mut Socket, subs: &[(u64, u64)]) {
    let list: Vec<serde_json::Value> = subs
        .iter()
        .map(|(id, ch)| serde_json::json!({"id": id, "channelId": ch}))
        .collect();
    let m = serde_json::json!({"op": "subscribe", "subscriptions": list});
    ws.send(Message::Text(m.to_string().into()))
        .await
        .expect("subscribe");
}

#[derive(Debug, Default)]
struct Seen {
    signals_times: Vec<u64>,
    log_lines: Vec<String>,
    stalled_signals: u64,
    states: Vec<String>,
}

#[test]
fn a_foxglove_client_watches_a_real_clock_run_and_a_stalled_one_costs_the_log_nothing() {
    let dir = scratch("foxglove");
    let bus = format!("fox-{}", std::process::id());
    let (mut rig, rig_s) = spawn_relaxed_sim_rig(&dir, &bus, "90");
    let rig_s = rig_s.as_str();
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, PLAN).expect("plan");
    let out = dir.join("live.mcap");
    let mut args = real_clock_run(plan.to_str().expect("utf8"), &bus);
    args.extend([
        "--rig",
        rig_s,
        "--no-flutter-check",
        "--no-live",
        "--foxglove",
        "127.0.0.1:0",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let mut run = spawn_gustrig(&args, Stdio::null());
    // stderr carries the server's address first, then the run's messages.
    let (tx, rx) = mpsc::channel::<String>();
    let stderr = run.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut early = Vec::new();
    let addr = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("no server address on stderr: {early:?}"));
        if let Some(rest) = line.strip_prefix("foxglove: serving the run live on ws://") {
            break rest.split_whitespace().next().expect("addr").to_string();
        }
        early.push(line);
    };
    assert!(
        addr.starts_with("127.0.0.1:"),
        "loopback by default: {addr}"
    );

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let seen = rt.block_on(async {
        let mut a = connect(&addr, None).await;
        let mut b = connect(&addr, Some(4096)).await;
        let ta = advertised(
            &mut a,
            &["/controller/signals", "/controller/log", "/monitor/status"],
        )
        .await;
        subscribe(
            &mut a,
            &[
                (1, ta["/controller/signals"]),
                (2, ta["/controller/log"]),
                (3, ta["/monitor/status"]),
            ],
        )
        .await;
        // The stalled client takes everything and then never reads again; `b` stays open
        // until the run has ended.
        let tb = advertised(&mut b, &["/controller/signals", "/can/rx"]).await;
        let b_signals = tb["/controller/signals"];
        let all: Vec<(u64, u64)> = tb
            .values()
            .enumerate()
            .map(|(i, c)| (i as u64 + 1, *c))
            .collect();
        let b_signals_sub = all
            .iter()
            .find(|(_, c)| *c == b_signals)
            .map(|(s, _)| *s as u32)
            .expect("subscribed");
        subscribe(&mut b, &all).await;
        let mut seen = Seen::default();
        // Until the server goes away with the process (or two minutes).
        while let Ok(Some(Ok(msg))) = tokio::time::timeout(Duration::from_secs(120), a.next()).await
        {
            let Message::Binary(bytes) = msg else {
                continue;
            };
            // MessageData: op 1, subscription id (u32), log time (u64), payload.
            assert_eq!(bytes[0], 1, "message data opcode");
            let sub = u32::from_le_bytes(bytes[1..5].try_into().expect("sub id"));
            let t = u64::from_le_bytes(bytes[5..13].try_into().expect("log time"));
            match sub {
                1 => seen.signals_times.push(t),
                2 => {
                    let v: serde_json::Value =
                        serde_json::from_slice(&bytes[13..]).expect("foxglove.Log json");
                    seen.log_lines
                        .push(v["message"].as_str().expect("message").to_string());
                }
                3 => {
                    let v: serde_json::Value =
                        serde_json::from_slice(&bytes[13..]).expect("status json");
                    seen.states
                        .push(v["state"].as_str().expect("state").to_string());
                    assert!(v["channels"].as_array().is_some_and(|c| !c.is_empty()));
                }
                s => panic!("subscription {s} was never made"),
            }
        }
        // What the stalled client still gets once it reads again: the rest was dropped from
        // its own backlog.
        while let Ok(Some(Ok(msg))) = tokio::time::timeout(Duration::from_secs(5), b.next()).await {
            if let Message::Binary(bytes) = msg
                && bytes.len() >= 5
                && u32::from_le_bytes(bytes[1..5].try_into().expect("sub id")) == b_signals_sub
            {
                seen.stalled_signals += 1;
            }
        }
        seen
    });
    let status = run.wait().expect("run exit");
    let _ = reader.join();
    let rest: Vec<String> = rx.try_iter().collect();
    let _ = Command::new("kill")
        .args(["-INT", &rig.id().to_string()])
        .status();
    let _ = rig.wait();
    assert_eq!(status.code(), Some(0), "run exit {status:?}: {rest:?}");

    // Live: a second and more of ticks, on the Unix epoch (after 2020), in order.
    let n = seen.signals_times.len();
    assert!(n >= 256, "{n} signals messages seen live");
    assert!(seen.signals_times[0] > 1_577_836_800_000_000_000);
    assert!(
        seen.signals_times.windows(2).all(|w| w[0] < w[1]),
        "live log times increase"
    );
    assert!(
        seen.log_lines.iter().any(|l| !l.is_empty()),
        "the Log panel's lines: {:?}",
        seen.log_lines
    );
    // The monitor's view, live beside the file's channels (about 32 Hz).
    assert!(
        seen.states.len() > 32,
        "{} status messages",
        seen.states.len()
    );
    assert!(
        seen.states.iter().any(|s| !s.is_empty()),
        "{:?}",
        seen.states
    );
    // The stalled client cost the file nothing: a signals message for every tick logged.
    let summary = gustrig_telemetry::read_summary(&out).expect("session");
    let count = |topic: &str| {
        summary
            .channels
            .iter()
            .find(|c| c.topic == topic)
            .map_or(0, |c| c.messages)
    };
    let ticks = gustrig_session::read_session(&out)
        .expect("records")
        .topic("/controller/tick")
        .len() as u64;
    assert!(ticks > 256, "{ticks} ticks");
    assert_eq!(count("/controller/signals"), ticks, "{rest:?}");
    // Over these 12 s the kernel's socket buffers hold what the stalled client missed; that
    // its backlog is dropped once they fill is `foxglove_live`'s unit test in the binary.
    eprintln!(
        "live: reader {n} signals, stalled client {} of {ticks}",
        seen.stalled_signals
    );
    // The reader saw the file's messages at the file's log times: a contiguous stretch.
    let file = gustrig_telemetry::read_messages(&out).expect("messages");
    let times: Vec<u64> = file
        .topic("/controller/signals")
        .iter()
        .map(|m| m.0)
        .collect();
    let first = times
        .iter()
        .position(|t| *t == seen.signals_times[0])
        .expect("the first live message is in the file");
    assert_eq!(&times[first..first + n], seen.signals_times.as_slice());
}

/// The server in process, fed through the tap as the session writer feeds it: 48 MB in 6000
/// messages, far more than the kernel's buffers and the server's 1024-message backlog hold. A
/// client that stops reading must not hold up `publish` (the logger) nor the other client,
/// which gets the last message; the stalled client loses part of its own backlog.
#[test]
fn a_client_that_stops_reading_loses_its_own_backlog_only() {
    use gustrig_telemetry::{LiveChannel, Topic};
    let addr = foxglove_live::parse_addr("127.0.0.1:0").expect("addr");
    let (server, mut tap) = foxglove_live::start(addr).expect("server");
    tap.advertise(&LiveChannel {
        topic: Topic::Signals,
        message_encoding: "json",
        schema_name: "test".into(),
        schema_encoding: "jsonschema",
        schema_data: b"{}".to_vec(),
    });
    let addr = server.addr.to_string();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    const N: u64 = 6000;
    let (a_last, b_count, published) = rt.block_on(async {
        let mut a = connect(&addr, None).await;
        let mut b = connect(&addr, Some(4096)).await;
        let ch = advertised(&mut a, &["/controller/signals"]).await["/controller/signals"];
        advertised(&mut b, &["/controller/signals"]).await;
        subscribe(&mut a, &[(1, ch)]).await;
        subscribe(&mut b, &[(1, ch)]).await;
        // Let the subscriptions land before the flood.
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (done_tx, done_rx) = mpsc::channel();
        std::thread::spawn(move || {
            let payload = vec![b' '; 8192];
            for i in 0..N {
                tap.publish(Topic::Signals, i, &payload);
            }
            let _ = done_tx.send(N);
        });
        let mut last = None;
        while last != Some(N - 1) {
            match tokio::time::timeout(Duration::from_secs(60), a.next()).await {
                Ok(Some(Ok(Message::Binary(bytes)))) => {
                    last = Some(u64::from_le_bytes(bytes[5..13].try_into().expect("time")));
                }
                Ok(Some(Ok(_))) => {}
                other => panic!("reader stopped at {last:?}: {other:?}"),
            }
        }
        let published = done_rx
            .recv_timeout(Duration::from_secs(60))
            .expect("publish never blocks on a stalled client");
        let mut b_count = 0u64;
        while let Ok(Some(Ok(msg))) = tokio::time::timeout(Duration::from_secs(2), b.next()).await {
            if matches!(msg, Message::Binary(_)) {
                b_count += 1;
            }
        }
        (last, b_count, published)
    });
    assert_eq!(published, N);
    assert_eq!(
        a_last,
        Some(N - 1),
        "the reading client got the last message"
    );
    assert!(
        b_count < N,
        "the stalled client dropped part of its backlog ({b_count} of {N} kept)"
    );
    assert!(b_count > 0, "it was subscribed and got the first messages");
}
