//! What can be checked of the SocketCAN backend without an interface.

use gustrig_frames::RawFrame;
use gustrig_rig::can::MonotonicClock;
use gustrig_rig::can::socketcan_backend::{SocketCanBackend, from_socketcan, to_socketcan};
use gustrig_rig::{BackendState, CanBackend, CanError};

#[test]
fn opening_a_missing_interface_is_an_error_not_a_panic() {
    let err = SocketCanBackend::open("vcan-missing0", MonotonicClock::new())
        .expect_err("no such interface");
    match &err {
        CanError::Interface { name, .. } => assert_eq!(name, "vcan-missing0"),
        other => panic!("unexpected error {other:?}"),
    }
    assert!(err.to_string().contains("vcan-missing0"));
}

#[test]
fn unconfigured_backend_refuses_everything() {
    let mut b = SocketCanBackend::new("vcan-missing0", MonotonicClock::new());
    assert_eq!(b.state(), BackendState::Unconfigured);
    let f = RawFrame::new(0x220, &[0; 4]).expect("valid");
    assert!(matches!(b.send(&f), Err(CanError::NotActive { .. })));
    assert!(b.try_recv().is_err());
    assert!(b.activate().is_err());
    // A failed configure leaves it unconfigured and retryable.
    assert!(b.configure().is_err());
    assert_eq!(b.state(), BackendState::Unconfigured);
}

#[test]
fn conversion_round_trips_every_id() {
    for id in 0..=0x7FFu16 {
        let f = RawFrame::new(id, &[id as u8; 3]).expect("valid");
        assert_eq!(from_socketcan(&to_socketcan(&f)), Ok(f));
    }
}
