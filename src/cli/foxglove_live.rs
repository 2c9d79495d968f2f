//! `gustrig run --foxglove [ADDR:PORT]`: the run's channels, as the session file declares
//! them, served live over Foxglove's WebSocket protocol (the `foxglove` crate's server), so a
//! researcher watches measured against predicted in Foxglove or Lichtblick while the tunnel
//! runs. The server lives on the SDK's own runtime and the messages come from the logger
//! (a thread on the virtual clock, a task on the real-clock shell), never from the loop
//! thread. Each client has a bounded backlog that drops its oldest messages: a viewer that
//! stops reading loses its own data, never the file's, and never slows the loop or the log.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::{Context as _, anyhow};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use gustrig_session::StatusObserver;
use gustrig_session::live::LiveStatus;
use gustrig_telemetry::{LiveChannel, LiveTap, Topic};

/// Loopback only, Foxglove's default port: the app's "Open connection" finds it as is.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages a client may fall behind by before its oldest are dropped: some 2 s of the
/// real-clock run's traffic (256 signals and 4 blocks per second, plus events).
const BACKLOG_MESSAGES: usize = 1024;

/// The running server; dropping it leaves the server to end with the process.
#[derive(Debug)]
pub struct LiveServer {
    _handle: WebSocketServerHandle,
    ctx: Arc<Context>,
    pub addr: SocketAddr,
}

/// The topic of the monitor's view, live only (a file has the records it is derived from).
pub const STATUS_TOPIC: &str = "/monitor/status";

impl LiveServer {
    /// The real-clock shell's status, as `gustrig monitor --once --json` prints it, on
    /// [`STATUS_TOPIC`] (JSON, `schema`), stamped when published (some milliseconds after
    /// the tick it describes, which the message's `tick` and `time_s` name).
    pub fn status_observer(
        &self,
        schema: &'static str,
        to_json: fn(&LiveStatus) -> Vec<u8>,
    ) -> anyhow::Result<StatusObserver> {
        let ch = self
            .ctx
            .channel_builder(STATUS_TOPIC)
            .message_encoding("json")
            .schema(Schema::new(
                "gustrig.MonitorStatus",
                "jsonschema",
                schema.as_bytes(),
            ))
            .build_raw()
            .with_context(|| format!("{STATUS_TOPIC}: the channel could not be made"))?;
        Ok(StatusObserver(Box::new(move |s: &LiveStatus| {
            ch.log(&to_json(s));
        })))
    }
}

#[derive(Debug)]
struct Tap {
    ctx: Arc<Context>,
    channels: BTreeMap<Topic, Arc<RawChannel>>,
}

impl LiveTap for Tap {
    fn advertise(&mut self, c: &LiveChannel) {
        let built = self
            .ctx
            .channel_builder(c.topic.name())
            .message_encoding(c.message_encoding)
            .schema(Schema::new(
                c.schema_name.clone(),
                c.schema_encoding,
                c.schema_data.clone(),
            ))
            .build_raw();
        match built {
            Ok(ch) => {
                self.channels.insert(c.topic, ch);
            }
            // The file is what matters: a channel the viewer cannot have is said, not fatal.
            Err(e) => eprintln!("foxglove: {} is not served live: {e}", c.topic.name()),
        }
    }

    fn publish(&mut self, topic: Topic, log_time_unix_ns: u64, data: &[u8]) {
        if let Some(ch) = self.channels.get(&topic) {
            ch.log_with_meta(
                data,
                PartialMetadata {
                    log_time: Some(log_time_unix_ns),
                },
            );
        }
    }
}

/// `ADDR:PORT` as given to `--foxglove` (port 0: any free port, printed at the start).
pub fn parse_addr(s: &str) -> anyhow::Result<SocketAddr> {
    let s = s.trim();
    let v = match s.strip_prefix("localhost:") {
        Some(port) => format!("127.0.0.1:{port}"),
        None => s.to_string(),
    };
    v.parse().map_err(|_| {
        anyhow!("--foxglove {s:?}: expected ADDR:PORT, an IP address and a port such as {DEFAULT_ADDR} (0.0.0.0:8765 serves every interface)")
    })
}

/// The running server and the tap the session writer feeds it through.
pub type Started = (LiveServer, Box<dyn LiveTap>);

/// Starts the server and the tap the session writer feeds it through.
pub fn start(addr: SocketAddr) -> anyhow::Result<Started> {
    let ctx = Context::new();
    let handle = ctx
        .websocket_server()
        .name(concat!("gustrig ", env!("CARGO_PKG_VERSION")))
        .bind(addr.ip().to_string(), addr.port())
        .message_backlog_size(BACKLOG_MESSAGES)
        .start_blocking()
        .with_context(|| format!("--foxglove {addr}: the WebSocket server did not start"))?;
    let bound = SocketAddr::new(addr.ip(), handle.port());
    let tap = Tap {
        ctx: ctx.clone(),
        channels: BTreeMap::new(),
    };
    Ok((
        LiveServer {
            _handle: handle,
            ctx,
            addr: bound,
        },
        Box::new(tap),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_or_say_what_is_expected() {
        assert_eq!(
            parse_addr(DEFAULT_ADDR).ok(),
            Some(SocketAddr::from(([127, 0, 0, 1], 8765)))
        );
        assert_eq!(
            parse_addr("localhost:0").ok(),
            Some(SocketAddr::from(([127, 0, 0, 1], 0)))
        );
        let e = parse_addr("8765").expect_err("no host").to_string();
        assert!(e.contains("expected ADDR:PORT"), "{e}");
        assert!(parse_addr("127.0.0.1:99999").is_err());
    }
}
