//! Semantics of the deterministic virtual bus.

use gustrig_frames::RawFrame;
use gustrig_rig::can::virtual_bus::{BusConfig, LinkConfig, LogEvent, VirtualBus, VirtualPort};
use gustrig_rig::{BackendState, BusEvent, BusState, CanBackend, CanError};

fn frame(id: u16, n: u32) -> RawFrame {
    RawFrame::new(id, &n.to_le_bytes()).expect("valid frame")
}

fn counter(f: &RawFrame) -> u32 {
    let d = f.padded_data();
    u32::from_le_bytes([d[0], d[1], d[2], d[3]])
}

fn bus_with(link: LinkConfig, seed: u64) -> VirtualBus {
    VirtualBus::new(BusConfig {
        seed,
        link,
        rx_queue_capacity: 100_000,
        log: true,
    })
}

fn drain(port: &mut VirtualPort) -> Vec<(u64, RawFrame)> {
    let mut out = Vec::new();
    while let Some(f) = port.try_recv().expect("active port") {
        out.push((f.timestamp_ns, f.frame));
    }
    out
}

#[test]
fn every_port_but_the_sender_receives() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut a = bus.attach_active("a");
    let mut b = bus.attach_active("b");
    let mut c = bus.attach_active("c");
    a.send(&frame(0x80, 1)).expect("send");
    assert!(drain(&mut a).is_empty());
    assert_eq!(drain(&mut b), vec![(0, frame(0x80, 1))]);
    assert_eq!(drain(&mut c), vec![(0, frame(0x80, 1))]);
}

#[test]
fn fifo_per_sender_at_equal_latency() {
    let link = LinkConfig {
        latency_ns: 100_000,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 1);
    let mut a = bus.attach_active("a");
    let mut b = bus.attach_active("b");
    let mut rx = bus.attach_active("rx");
    for i in 0..50 {
        bus.advance_to(u64::from(i) * 1_000);
        a.send(&frame(0x190, i)).expect("send");
        b.send(&frame(0x1A0, i)).expect("send");
    }
    bus.advance_to(1_000_000);
    let got = drain(&mut rx);
    assert_eq!(got.len(), 100);
    for id in [0x190, 0x1A0] {
        let seq: Vec<u32> = got
            .iter()
            .filter(|(_, f)| f.id() == id)
            .map(|(_, f)| counter(f))
            .collect();
        assert_eq!(seq, (0..50).collect::<Vec<_>>());
    }
    // Same delivery time: send order breaks the tie.
    assert_eq!(got[0].1.id(), 0x190);
    assert_eq!(got[1].1.id(), 0x1A0);
}

#[test]
fn latency_is_exact() {
    let link = LinkConfig {
        latency_ns: 250_000,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 0);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    bus.advance_to(1_000_000);
    tx.send(&frame(0x80, 7)).expect("send");
    bus.advance_to(1_249_999);
    assert_eq!(rx.try_recv().expect("active"), None);
    assert_eq!(bus.next_delivery_ns(), Some(1_250_000));
    bus.advance_to(1_250_000);
    let got = rx.try_recv().expect("active").expect("delivered");
    assert_eq!(got.timestamp_ns, 1_250_000);
    assert_eq!(got.frame, frame(0x80, 7));
}

#[test]
fn timestamps_do_not_depend_on_the_step_size() {
    let link = LinkConfig {
        latency_ns: 1_234,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 0);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    tx.send(&frame(0x80, 0)).expect("send");
    bus.advance_to(10_000_000);
    assert_eq!(
        rx.try_recv().expect("active").map(|f| f.timestamp_ns),
        Some(1_234)
    );
}

#[test]
fn total_loss_delivers_nothing() {
    let link = LinkConfig {
        loss: 1.0,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 3);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    for i in 0..1_000 {
        tx.send(&frame(0x80, i))
            .expect("a lost frame is still a successful send");
    }
    bus.advance_to(u64::MAX);
    assert!(drain(&mut rx).is_empty());
    let lost = bus
        .log()
        .iter()
        .filter(|e| e.event == LogEvent::Lost)
        .count();
    assert_eq!(lost, 1_000);
}

#[test]
fn partial_loss_is_binomial() {
    let (n, p) = (10_000u32, 0.3f64);
    let link = LinkConfig {
        loss: p,
        ..LinkConfig::IDEAL
    };
    for seed in [1, 2, 3, 0xDEAD_BEEF] {
        let bus = bus_with(link, seed);
        let mut tx = bus.attach_active("tx");
        let mut rx = bus.attach_active("rx");
        for i in 0..n {
            tx.send(&frame(0x80, i)).expect("send");
        }
        let received = drain(&mut rx).len() as f64;
        let mean = f64::from(n) * (1.0 - p);
        let sigma = (f64::from(n) * p * (1.0 - p)).sqrt();
        assert!(
            (received - mean).abs() < 5.0 * sigma,
            "seed {seed}: {received} received, expected {mean} ± {}",
            5.0 * sigma
        );
    }
}

#[test]
fn duplication_delivers_copies() {
    let link = LinkConfig {
        duplication: 1.0,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 5);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    for i in 0..10 {
        tx.send(&frame(0x80, i)).expect("send");
    }
    let got: Vec<u32> = drain(&mut rx).iter().map(|(_, f)| counter(f)).collect();
    let expected: Vec<u32> = (0..10).flat_map(|i| [i, i]).collect();
    assert_eq!(got, expected);

    let half = LinkConfig {
        duplication: 0.5,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(half, 6);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    for i in 0..10_000 {
        tx.send(&frame(0x80, i)).expect("send");
    }
    let extra = drain(&mut rx).len() as f64 - 10_000.0;
    assert!((extra - 5_000.0).abs() < 5.0 * 50.0, "{extra} duplicates");
}

#[test]
fn reordering_stays_within_the_window() {
    let (latency, window) = (100_000u64, 500_000u64);
    let link = LinkConfig {
        latency_ns: latency,
        reorder_window_ns: window,
        duplication: 0.1,
        ..LinkConfig::IDEAL
    };
    let bus = bus_with(link, 11);
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    let period = 50_000u64;
    for i in 0..2_000u32 {
        bus.advance_to(u64::from(i) * period);
        tx.send(&frame(0x80, i)).expect("send");
    }
    bus.advance_to(u64::MAX);
    let got = drain(&mut rx);
    assert!(got.len() >= 2_000);
    let mut overtaken = 0;
    let mut max_seen = 0;
    for (t, f) in &got {
        let sent = u64::from(counter(f)) * period;
        assert!(
            *t >= sent + latency && *t <= sent + latency + window,
            "frame {f:?} at {t}"
        );
        if counter(f) < max_seen {
            overtaken += 1;
        }
        max_seen = max_seen.max(counter(f));
    }
    // The window spans ten send periods, so reordering must actually occur.
    assert!(overtaken > 100, "only {overtaken} frames were overtaken");
    // Delivered in timestamp order.
    assert!(got.windows(2).all(|w| w[0].0 <= w[1].0));
}

fn run_scenario(seed: u64) -> Vec<gustrig_rig::can::virtual_bus::LogEntry> {
    let link = LinkConfig {
        latency_ns: 50_000,
        loss: 0.05,
        duplication: 0.05,
        reorder_window_ns: 200_000,
    };
    let bus = bus_with(link, seed);
    let mut ctrl = bus.attach_active("controller");
    let mut daq = bus.attach_active("daq");
    for tick in 0..500u32 {
        bus.advance_to(u64::from(tick) * 3_906_250);
        ctrl.send(&frame(0x80, tick)).expect("send");
        while let Some(f) = daq.try_recv().expect("active") {
            daq.send(&frame(0x190, counter(&f.frame))).expect("send");
        }
        drain(&mut ctrl);
    }
    bus.log()
}

#[test]
fn same_seed_same_log_different_seed_different_log() {
    let a = run_scenario(42);
    let b = run_scenario(42);
    let c = run_scenario(43);
    assert!(a.len() > 1_000);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn per_sender_link_overrides_the_bus_default() {
    let bus = bus_with(LinkConfig::IDEAL, 0);
    let mut fast = bus.attach_active("fast");
    let mut slow = bus.attach_active("slow");
    let mut rx = bus.attach_active("rx");
    bus.set_sender_link(
        slow.id(),
        LinkConfig {
            latency_ns: 1_000,
            ..LinkConfig::IDEAL
        },
    );
    slow.send(&frame(0x1A0, 0)).expect("send");
    fast.send(&frame(0x190, 0)).expect("send");
    bus.advance_to(1_000);
    let ids: Vec<u16> = drain(&mut rx).iter().map(|(_, f)| f.id()).collect();
    assert_eq!(ids, vec![0x190, 0x1A0]);
}

#[test]
fn only_an_active_port_sends() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut port = bus.attach("drive-cmd");
    let mut rx = bus.attach_active("drive");
    let cmd = frame(0x220, 1);
    assert_eq!(port.state(), BackendState::Unconfigured);
    assert!(matches!(
        port.send(&cmd),
        Err(CanError::NotActive {
            state: BackendState::Unconfigured
        })
    ));
    assert!(port.try_recv().is_err());
    port.configure().expect("configure");
    assert!(matches!(
        port.send(&cmd),
        Err(CanError::NotActive {
            state: BackendState::Inactive
        })
    ));
    assert_eq!(port.try_recv().expect("inactive reads nothing"), None);
    assert!(port.configure().is_err());
    port.activate().expect("activate");
    port.send(&cmd).expect("active sends");
    port.deactivate().expect("deactivate");
    assert!(port.send(&cmd).is_err());
    assert_eq!(drain(&mut rx).len(), 1);
}

#[test]
fn inactive_port_discards_traffic() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    rx.deactivate().expect("deactivate");
    tx.send(&frame(0x80, 1)).expect("send");
    rx.activate().expect("activate");
    assert_eq!(rx.try_recv().expect("active"), None);
    tx.send(&frame(0x80, 2)).expect("send");
    assert_eq!(drain(&mut rx), vec![(0, frame(0x80, 2))]);
}

#[test]
fn bus_off_until_restarted() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut ctrl = bus.attach_active("controller");
    let mut drive = bus.attach_active("drive");
    bus.inject_bus_off(ctrl.id());
    assert_eq!(ctrl.poll_events(), Some(BusEvent::BusOff));
    assert_eq!(ctrl.poll_events(), None);
    assert_eq!(ctrl.bus_state(), BusState::BusOff);
    assert!(matches!(ctrl.send(&frame(0x220, 1)), Err(CanError::BusOff)));
    // Off the bus: hears nothing either.
    drive.send(&frame(0x1A0, 1)).expect("send");
    assert_eq!(ctrl.try_recv().expect("still active"), None);
    assert!(drain(&mut drive).is_empty());

    bus.restart(ctrl.id());
    assert_eq!(ctrl.poll_events(), Some(BusEvent::Restarted));
    assert_eq!(ctrl.bus_state(), BusState::ErrorActive);
    ctrl.send(&frame(0x220, 2)).expect("send after restart");
    assert_eq!(drain(&mut drive), vec![(0, frame(0x220, 2))]);
}

#[test]
fn injected_error_states_are_reported() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut port = bus.attach_active("p");
    bus.inject_event(port.id(), BusEvent::ErrorWarning);
    assert_eq!(port.bus_state(), BusState::ErrorWarning);
    bus.inject_event(port.id(), BusEvent::ErrorPassive);
    assert_eq!(port.bus_state(), BusState::ErrorPassive);
    // Error-passive still sends.
    port.send(&frame(0x80, 0)).expect("send");
    assert_eq!(port.poll_events(), Some(BusEvent::ErrorWarning));
    assert_eq!(port.poll_events(), Some(BusEvent::ErrorPassive));
    port.restart().expect("restart");
    assert_eq!(port.bus_state(), BusState::ErrorActive);
}

#[test]
fn full_rx_queue_reports_overflow() {
    let bus = VirtualBus::new(BusConfig {
        rx_queue_capacity: 4,
        ..BusConfig::default()
    });
    let mut tx = bus.attach_active("tx");
    let mut rx = bus.attach_active("rx");
    for i in 0..6 {
        tx.send(&frame(0x80, i)).expect("send");
    }
    assert_eq!(rx.pending(), 4);
    assert_eq!(
        rx.poll_events(),
        Some(BusEvent::ControllerProblem(
            gustrig_rig::ControllerProblem::RxOverflow
        ))
    );
}

#[test]
fn dropped_port_stops_listening() {
    let bus = VirtualBus::new(BusConfig::default());
    let mut tx = bus.attach_active("tx");
    let rx = bus.attach_active("rx");
    drop(rx);
    tx.send(&frame(0x80, 1)).expect("send");
    let late = bus.attach_active("late");
    assert_eq!(late.pending(), 0);
    assert_eq!(bus.port_name(late.id()).as_deref(), Some("late"));
}
