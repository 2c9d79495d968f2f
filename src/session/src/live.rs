//! Live telemetry of a real-clock run on iceoryx2, and the operator's request channel.
//!
//! Services under `gustrig/live/<name>/`:
//! - `status`: one [`LiveStatus`] at 32 Hz (history 1, so a monitor that attaches late sees the
//!   latest at once);
//! - `events`: one [`LiveEvent`] per supervisor event, trip, prompt and operator command;
//! - `operator`: request–response, [`OperatorRequest`] → [`OperatorReply`].
//!
//! The run's consumer thread owns the publishing side ([`LiveServer`]); the loop thread only
//! reads the command the server left in an atomic, so a monitor attaching, detaching or
//! hammering requests never touches the loop. Payloads are fixed-size `repr(C)` with stable
//! type names, since the monitor is another process.

use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{publish_subscribe, request_response};

use gustrig_control::{N_CHANNELS, OperatorCommand};

use crate::error::SessionError;

/// Fixed text in shared memory: NUL-padded UTF-8, cut at a character boundary.
fn put_text<const N: usize>(out: &mut [u8; N], s: &str) {
    *out = [0; N];
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&s.as_bytes()[..end]);
}

#[must_use]
pub fn text_of(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// The run as an operator sees it: state, point, progress, per-channel value, RMS and
/// prediction. SI units; NaN where a value does not exist (no prediction yet).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("gustrig::LiveStatus")]
pub struct LiveStatus {
    pub tick: u64,
    pub time_ns: u64,
    pub values: [f64; N_CHANNELS],
    /// Over the last second, about the mean.
    pub rms_1s: [f64; N_CHANNELS],
    pub predicted: [f64; N_CHANNELS],
    pub predicted_rms_1s: [f64; N_CHANNELS],
    pub airspeed_mps: f64,
    pub target_airspeed_mps: f64,
    pub gust_frequency_hz: f64,
    /// Share of the plan's nominal duration done, 0..1.
    pub progress: f64,
    /// Nominal time left (waits for airspeed and prompts come on top).
    pub eta_s: f64,
    pub segment: u32,
    pub segments: u32,
    pub recording: u8,
    pub prompt_waiting: u8,
    pub reserved: [u8; 6],
    pub state: [u8; 16],
    pub phase: [u8; 16],
    pub label: [u8; 64],
    /// Empty unless tripped.
    pub trip: [u8; 96],
    /// The live flutter clearance's latest step (u32::MAX: none yet) and its flutter
    /// speed estimates (m/s, NaN where none): the margin fit and its lower bound, the damping
    /// trend, the model; the speed limit (lower bound / clearance margin) and the decision.
    pub clearance_step: u32,
    pub clearance_reserved: u32,
    pub clearance_airspeed_mps: f64,
    pub clearance_predicted_mps: f64,
    pub clearance_lower_mps: f64,
    pub clearance_trend_mps: f64,
    pub clearance_model_mps: f64,
    pub clearance_limit_mps: f64,
    pub clearance_min_damping_ratio: f64,
    /// The model updated to the measured modes (fourth estimate) and its lower bound.
    pub clearance_updated_mps: f64,
    pub clearance_updated_lower_mps: f64,
    pub clearance_decision: [u8; 128],
}

impl Default for LiveStatus {
    fn default() -> Self {
        Self {
            tick: 0,
            time_ns: 0,
            values: [f64::NAN; N_CHANNELS],
            rms_1s: [f64::NAN; N_CHANNELS],
            predicted: [f64::NAN; N_CHANNELS],
            predicted_rms_1s: [f64::NAN; N_CHANNELS],
            airspeed_mps: f64::NAN,
            target_airspeed_mps: f64::NAN,
            gust_frequency_hz: 0.0,
            progress: 0.0,
            eta_s: f64::NAN,
            segment: 0,
            segments: 0,
            recording: 0,
            prompt_waiting: 0,
            reserved: [0; 6],
            state: [0; 16],
            phase: [0; 16],
            label: [0; 64],
            trip: [0; 96],
            clearance_step: u32::MAX,
            clearance_reserved: 0,
            clearance_airspeed_mps: f64::NAN,
            clearance_predicted_mps: f64::NAN,
            clearance_lower_mps: f64::NAN,
            clearance_trend_mps: f64::NAN,
            clearance_model_mps: f64::NAN,
            clearance_limit_mps: f64::NAN,
            clearance_min_damping_ratio: f64::NAN,
            clearance_updated_mps: f64::NAN,
            clearance_updated_lower_mps: f64::NAN,
            clearance_decision: [0; 128],
        }
    }
}

impl LiveStatus {
    pub fn set_state(&mut self, s: &str) {
        put_text(&mut self.state, s);
    }
    pub fn set_phase(&mut self, s: &str) {
        put_text(&mut self.phase, s);
    }
    pub fn set_clearance_decision(&mut self, s: &str) {
        put_text(&mut self.clearance_decision, s);
    }
    pub fn set_label(&mut self, s: &str) {
        put_text(&mut self.label, s);
    }
    pub fn set_trip(&mut self, s: &str) {
        put_text(&mut self.trip, s);
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("gustrig::LiveEvent")]
pub struct LiveEvent {
    pub tick: u64,
    pub text: [u8; 152],
}

impl LiveEvent {
    #[must_use]
    pub fn new(tick: u64, text: &str) -> Self {
        let mut e = Self {
            tick,
            text: [0; 152],
        };
        put_text(&mut e.text, text);
        e
    }
}

/// 1 pause, 2 resume, 3 abort.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("gustrig::OperatorRequest")]
pub struct OperatorRequest {
    pub command: u8,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("gustrig::OperatorReply")]
pub struct OperatorReply {
    /// 1 when the command was handed to the loop.
    pub accepted: u8,
    pub state: [u8; 16],
}

/// The wire code of an operator command (None for commands a monitor may not send).
#[must_use]
pub fn command_code(c: OperatorCommand) -> Option<u8> {
    match c {
        OperatorCommand::Pause => Some(1),
        OperatorCommand::Resume => Some(2),
        OperatorCommand::Abort => Some(3),
        OperatorCommand::Rearm => Some(4),
        OperatorCommand::None | OperatorCommand::Start => None,
    }
}

#[must_use]
pub fn command_of(code: u8) -> Option<OperatorCommand> {
    match code {
        1 => Some(OperatorCommand::Pause),
        2 => Some(OperatorCommand::Resume),
        3 => Some(OperatorCommand::Abort),
        4 => Some(OperatorCommand::Rearm),
        _ => None,
    }
}

/// Monitors a run supports at once.
const MAX_MONITORS: usize = 8;

fn live_error(name: &str, op: &'static str, detail: impl std::fmt::Debug) -> SessionError {
    SessionError::Live {
        name: name.to_owned(),
        op,
        detail: format!("{detail:?}"),
    }
}

fn service(name: &str, leaf: &str) -> Result<ServiceName, SessionError> {
    ServiceName::new(&format!("gustrig/live/{name}/{leaf}"))
        .map_err(|e| live_error(name, "name the service", e))
}

fn node(name: &str) -> Result<Node<ipc::Service>, SessionError> {
    NodeBuilder::new()
        // The application owns SIGINT (Ctrl-C is an operator abort).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| live_error(name, "create an iceoryx2 node", e))
}

type StatusService = publish_subscribe::PortFactory<ipc::Service, LiveStatus, ()>;
type EventService = publish_subscribe::PortFactory<ipc::Service, LiveEvent, ()>;
type OperatorService =
    request_response::PortFactory<ipc::Service, OperatorRequest, (), OperatorReply, ()>;

fn status_service(n: &Node<ipc::Service>, name: &str) -> Result<StatusService, SessionError> {
    n.service_builder(&service(name, "status")?)
        .publish_subscribe::<LiveStatus>()
        .max_publishers(1)
        .max_subscribers(MAX_MONITORS)
        .history_size(1)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(|e| live_error(name, "open the status service", e))
}

fn event_service(n: &Node<ipc::Service>, name: &str) -> Result<EventService, SessionError> {
    n.service_builder(&service(name, "events")?)
        .publish_subscribe::<LiveEvent>()
        .max_publishers(1)
        .max_subscribers(MAX_MONITORS)
        .history_size(16)
        .subscriber_max_buffer_size(64)
        .open_or_create()
        .map_err(|e| live_error(name, "open the event service", e))
}

fn operator_service(n: &Node<ipc::Service>, name: &str) -> Result<OperatorService, SessionError> {
    n.service_builder(&service(name, "operator")?)
        .request_response::<OperatorRequest, OperatorReply>()
        .max_servers(1)
        .max_clients(MAX_MONITORS)
        .open_or_create()
        .map_err(|e| live_error(name, "open the operator service", e))
}

/// The run's side: publishes status and events, answers operator requests.
pub struct LiveServer {
    name: String,
    _node: Node<ipc::Service>,
    _services: (StatusService, EventService, OperatorService),
    status: Publisher<ipc::Service, LiveStatus, ()>,
    events: Publisher<ipc::Service, LiveEvent, ()>,
    server: Server<ipc::Service, OperatorRequest, (), OperatorReply, ()>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl LiveServer {
    /// Fails clearly when another run already publishes under `name`.
    pub fn open(name: &str) -> Result<Self, SessionError> {
        let n = node(name)?;
        let (s, e, o) = (
            status_service(&n, name)?,
            event_service(&n, name)?,
            operator_service(&n, name)?,
        );
        let taken = |what: &'static str| {
            move |err: &dyn std::fmt::Debug| {
                live_error(
                    name,
                    what,
                    format!("{err:?}: is another gustrig run publishing under this name?"),
                )
            }
        };
        let status = s
            .publisher_builder()
            .create()
            .map_err(|err| taken("publish the status")(&err))?;
        let events = e
            .publisher_builder()
            .create()
            .map_err(|err| taken("publish the events")(&err))?;
        let server = o
            .server_builder()
            .create()
            .map_err(|err| taken("serve operator requests")(&err))?;
        Ok(Self {
            name: name.to_owned(),
            _node: n,
            _services: (s, e, o),
            status,
            events,
            server,
        })
    }

    /// A lost sample (no monitor attached, or a slow one) is not an error of the run.
    pub fn publish_status(&self, s: &LiveStatus) {
        let _ = self.status.send_copy(*s);
    }

    pub fn publish_event(&self, tick: u64, text: &str) {
        let _ = self.events.send_copy(LiveEvent::new(tick, text));
    }

    /// The next valid operator command, answered; unknown codes are answered as refused.
    pub fn poll_request(&self, state: &str) -> Option<OperatorCommand> {
        while let Ok(Some(req)) = self.server.receive() {
            let cmd = command_of(req.command);
            let mut reply = OperatorReply {
                accepted: u8::from(cmd.is_some()),
                state: [0; 16],
            };
            put_text(&mut reply.state, state);
            let _ = req.send_copy(reply);
            if cmd.is_some() {
                return cmd;
            }
        }
        None
    }
}

/// The monitor's side.
pub struct LiveClient {
    name: String,
    _node: Node<ipc::Service>,
    _services: (StatusService, EventService, OperatorService),
    status: Subscriber<ipc::Service, LiveStatus, ()>,
    events: Subscriber<ipc::Service, LiveEvent, ()>,
    client: Client<ipc::Service, OperatorRequest, (), OperatorReply, ()>,
}

impl std::fmt::Debug for LiveClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveClient")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl LiveClient {
    /// Attaches to the run publishing under `name`; a clear error when there is none.
    pub fn attach(name: &str) -> Result<Self, SessionError> {
        let n = node(name)?;
        let absent = |_: &dyn std::fmt::Debug| {
            SessionError::Live {
            name: name.to_owned(),
            op: "attach",
            detail: "no gustrig run is publishing under this name (start one with `gustrig run --clock real --live-name NAME`)".into(),
        }
        };
        let s = n
            .service_builder(&service(name, "status")?)
            .publish_subscribe::<LiveStatus>()
            .open()
            .map_err(|e| absent(&e))?;
        let e = event_service(&n, name)?;
        let o = operator_service(&n, name)?;
        let status = s
            .subscriber_builder()
            .create()
            .map_err(|err| live_error(name, "subscribe to the status", err))?;
        let events = e
            .subscriber_builder()
            .create()
            .map_err(|err| live_error(name, "subscribe to the events", err))?;
        let client = o
            .client_builder()
            .create()
            .map_err(|err| live_error(name, "create an operator client", err))?;
        Ok(Self {
            name: name.to_owned(),
            _node: n,
            _services: (s, e, o),
            status,
            events,
            client,
        })
    }

    /// The newest status received since the last call.
    pub fn latest_status(&self) -> Result<Option<LiveStatus>, SessionError> {
        let mut last = None;
        loop {
            match self.status.receive() {
                Ok(Some(s)) => last = Some(*s),
                Ok(None) => return Ok(last),
                Err(e) => return Err(live_error(&self.name, "receive the status", e)),
            }
        }
    }

    /// Waits (polling, up to `timeout`) for the first status: a run publishes at 32 Hz.
    pub fn wait_status(&self, timeout: std::time::Duration) -> Result<LiveStatus, SessionError> {
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = self.latest_status()? {
                return Ok(s);
            }
            if start.elapsed() > timeout {
                return Err(SessionError::Live {
                    name: self.name.clone(),
                    op: "receive a status",
                    detail: format!("nothing within {} ms", timeout.as_millis()),
                });
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    pub fn events(&self) -> Result<Vec<LiveEvent>, SessionError> {
        let mut out = Vec::new();
        loop {
            match self.events.receive() {
                Ok(Some(e)) => out.push(*e),
                Ok(None) => return Ok(out),
                Err(e) => return Err(live_error(&self.name, "receive the events", e)),
            }
        }
    }

    /// Sends a command and waits (polling, up to `timeout`) for the run's answer.
    pub fn request(
        &self,
        command: OperatorCommand,
        timeout: std::time::Duration,
    ) -> Result<OperatorReply, SessionError> {
        let code = command_code(command).ok_or_else(|| SessionError::Live {
            name: self.name.clone(),
            op: "send a command",
            detail: format!("{command:?} cannot be sent by a monitor"),
        })?;
        let pending = self
            .client
            .send_copy(OperatorRequest { command: code })
            .map_err(|e| live_error(&self.name, "send the request", e))?;
        let start = std::time::Instant::now();
        while start.elapsed() < timeout {
            match pending.receive() {
                Ok(Some(r)) => return Ok(*r),
                Ok(None) => std::thread::sleep(std::time::Duration::from_millis(5)),
                Err(e) => return Err(live_error(&self.name, "receive the reply", e)),
            }
        }
        Err(SessionError::Live {
            name: self.name.clone(),
            op: "wait for the reply",
            detail: format!("no answer within {} ms", timeout.as_millis()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_fields_are_nul_padded_and_cut_on_char_boundaries() {
        let mut s = LiveStatus::default();
        s.set_label("harmonic 12.5 Hz at 18.5 m/s");
        assert_eq!(text_of(&s.label), "harmonic 12.5 Hz at 18.5 m/s");
        let long = "é".repeat(40);
        s.set_label(&long);
        let got = text_of(&s.label);
        assert!(got.len() <= 64 && long.starts_with(&got), "{got}");
        for c in [
            OperatorCommand::Pause,
            OperatorCommand::Resume,
            OperatorCommand::Abort,
            OperatorCommand::Rearm,
        ] {
            assert_eq!(command_code(c).and_then(command_of), Some(c));
        }
        assert_eq!(command_of(9), None);
    }

    /// A server and a client in one process: status with history, events, and a command
    /// answered. Unique names per test run, so parallel runs do not meet.
    #[test]
    fn status_events_and_requests_cross_the_services() {
        let name = format!("test-{}", std::process::id());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let server_name = name.clone();
        // Ports are not Send: the server lives and dies on its own thread, as in a run.
        let handle = std::thread::spawn(move || {
            let server = LiveServer::open(&server_name).expect("server");
            let second = LiveServer::open(&server_name);
            let mut st = LiveStatus {
                tick: 42,
                ..LiveStatus::default()
            };
            st.set_state("Running");
            server.publish_status(&st);
            server.publish_event(42, "segment 1 finished");
            ready_tx.send(second.is_err()).expect("ready");
            let mut cmd = None;
            for _ in 0..1000 {
                // As a run does, at its own rate: a new subscriber is served on the next send.
                server.publish_status(&st);
                cmd = server.poll_request("Running");
                if cmd.is_some() {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            cmd
        });
        let one_publisher = ready_rx.recv().expect("server ready");
        assert!(one_publisher, "a second run under the same name is refused");
        let client = LiveClient::attach(&name).expect("client");
        let got = client
            .wait_status(std::time::Duration::from_secs(5))
            .expect("a status");
        assert_eq!(got.tick, 42);
        assert_eq!(text_of(&got.state), "Running");
        let reply = client
            .request(OperatorCommand::Pause, std::time::Duration::from_secs(5))
            .expect("reply");
        assert_eq!(reply.accepted, 1);
        assert_eq!(
            handle.join().expect("server thread"),
            Some(OperatorCommand::Pause)
        );
        assert!(LiveClient::attach(&format!("{name}-absent")).is_err());
    }
}
