//! The iceoryx2 bus: two participants in this process, and (re-executing
//! this test binary) one in a child process.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use gustrig_frames::RawFrame;
use gustrig_rig::can::ipc_bus::{IpcBus, RigPresence};
use gustrig_rig::{BackendState, CanBackend, CanError, TimestampedFrame};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Services are global to the machine: every test gets its own bus.
fn unique_bus(tag: &str) -> String {
    format!(
        "test-{tag}-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

fn quiet() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Fatal);
}

fn recv_within(bus: &mut IpcBus, timeout: Duration) -> Option<TimestampedFrame> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Some(f) = bus.try_recv().expect("receive") {
            return Some(f);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    None
}

#[test]
fn frames_pass_both_ways_and_not_back_to_the_sender() {
    quiet();
    let name = unique_bus("pair");
    let mut a = IpcBus::open_active(&name).expect("a");
    let mut b = IpcBus::open_active(&name).expect("b");
    assert_ne!(a.sender_id(), b.sender_id());

    let sync = RawFrame::new(0x080, &[1]).expect("valid");
    a.advance_to(3_906_250);
    a.send(&sync).expect("send");
    let got = recv_within(&mut b, Duration::from_secs(2)).expect("b receives");
    assert_eq!(got.frame, sync);
    assert_eq!(got.timestamp_ns, 3_906_250);
    assert_eq!(a.try_recv().expect("receive"), None);

    let status = RawFrame::new(0x190, &[1, 2, 3, 4, 5, 6, 7, 8]).expect("valid");
    b.send(&status).expect("send");
    let got = recv_within(&mut a, Duration::from_secs(2)).expect("a receives");
    assert_eq!(got.frame, status);
    assert_eq!(b.try_recv().expect("receive"), None);
}

#[test]
fn inactive_participant_refuses_to_send() {
    quiet();
    let name = unique_bus("inactive");
    let mut a = IpcBus::new(&name).expect("node");
    let f = RawFrame::new(0x220, &[0; 4]).expect("valid");
    assert!(matches!(a.send(&f), Err(CanError::NotActive { .. })));
    a.configure().expect("configure");
    assert_eq!(a.state(), BackendState::Inactive);
    assert!(matches!(a.send(&f), Err(CanError::NotActive { .. })));
    a.activate().expect("activate");
    a.send(&f).expect("send");
}

#[test]
fn rig_presence_is_exclusive_and_visible() {
    quiet();
    let name = unique_bus("rig");
    let err = RigPresence::check(&name).expect_err("no rig yet");
    assert!(matches!(&err, CanError::NoVirtualRig { bus } if *bus == name));
    assert!(err.to_string().contains("gustrig sim-rig"));

    let rig = RigPresence::claim(&name).expect("first rig");
    RigPresence::check(&name).expect("rig visible");
    let second = RigPresence::claim(&name).expect_err("second rig refused");
    assert!(matches!(second, CanError::VirtualRigAlreadyRunning { .. }));
    assert!(second.to_string().contains(&name));

    drop(rig);
    assert!(matches!(
        RigPresence::check(&name),
        Err(CanError::NoVirtualRig { .. })
    ));
    RigPresence::claim(&name).expect("the next rig may start");
}

const CHILD_ENV: &str = "GUSTRIG_IPC_ECHO_BUS";
const QUIT_ID: u16 = 0x7FF;

/// Runs only inside the child process: a tiny "virtual rig" that claims the
/// bus and answers every frame with id + 1.
#[test]
fn ipc_echo_child() {
    let Ok(name) = std::env::var(CHILD_ENV) else {
        return;
    };
    quiet();
    let _rig = RigPresence::claim(&name).expect("claim");
    let mut bus = IpcBus::open_active(&name).expect("bus");
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        match bus.try_recv().expect("receive") {
            Some(f) if f.frame.id() == QUIT_ID => return,
            Some(f) => {
                let reply = RawFrame::new(f.frame.id() + 1, f.frame.data()).expect("valid");
                bus.advance_to(f.timestamp_ns + 1);
                bus.send(&reply).expect("send");
            }
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
}

#[test]
fn frames_cross_a_process_boundary() {
    quiet();
    let name = unique_bus("proc");
    let exe = std::env::current_exe().expect("test binary path");
    let mut child = std::process::Command::new(exe)
        .args([
            "--exact",
            "ipc_echo_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &name)
        .spawn()
        .expect("spawn child");

    let deadline = Instant::now() + Duration::from_secs(10);
    while RigPresence::check(&name).is_err() {
        assert!(Instant::now() < deadline, "child rig never came up");
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut bus = IpcBus::open_active(&name).expect("bus");
    // The child opens its bus just after claiming presence; resend until the
    // first echo shows it is listening.
    let probe = RawFrame::new(0x100, &[0xAA]).expect("valid");
    let mut first = None;
    while first.is_none() {
        assert!(Instant::now() < deadline, "no echo from the child");
        bus.send(&probe).expect("send");
        first = recv_within(&mut bus, Duration::from_millis(50));
    }
    while recv_within(&mut bus, Duration::from_millis(50)).is_some() {}

    for i in 0..20u8 {
        let f = RawFrame::new(0x200, &[i]).expect("valid");
        bus.advance_to(u64::from(i) * 1_000);
        bus.send(&f).expect("send");
        let echo = recv_within(&mut bus, Duration::from_secs(2)).expect("echo");
        assert_eq!(echo.frame.id(), 0x201);
        assert_eq!(echo.frame.data(), &[i]);
        assert_eq!(echo.timestamp_ns, u64::from(i) * 1_000 + 1);
    }
    bus.send(&RawFrame::new(QUIT_ID, &[]).expect("valid"))
        .expect("send");
    let status = child.wait().expect("child exits");
    assert!(status.success());
}
