//! One test per error path, including the text a log would show.

use gustrig_frames::messages::{daq_sample_a, drive_status};
use gustrig_frames::{
    ChannelStatus, DaqSampleA, DaqSampleB, DecodeError, DriveCommand, DriveStatus, EmergencyStop,
    EncodeError, Frame, Heartbeat, MESSAGES, NmtState, NodeId, RawFrame, RawFrameError, StopReason,
    SyncTick, TunnelSetpoint, TunnelStatus, id,
};

fn frame(can_id: u16, data: &[u8]) -> RawFrame {
    RawFrame::new(can_id, data).expect("valid test frame")
}

#[test]
fn unknown_id() {
    let err = Frame::decode(&frame(0x123, &[0; 8])).expect_err("0x123 is unused");
    assert_eq!(err, DecodeError::UnknownId { id: 0x123 });
    assert_eq!(err.id(), 0x123);
    assert_eq!(err.to_string(), "unknown CAN id 0x123");
    // A heartbeat slot of a node that does not exist.
    assert_eq!(
        Frame::decode(&frame(0x705, &[5])),
        Err(DecodeError::UnknownId { id: 0x705 })
    );
    assert_eq!(
        Heartbeat::decode(&frame(0x080, &[5])),
        Err(DecodeError::UnknownId { id: 0x080 })
    );
}

#[test]
fn wrong_length_for_every_message() {
    for m in MESSAGES {
        for len in 0..=8u8 {
            if len == m.dlc {
                continue;
            }
            let raw = RawFrame::from_parts(m.id, len, [0; 8]).expect("valid");
            assert_eq!(
                Frame::decode(&raw),
                Err(DecodeError::WrongLength {
                    id: m.id,
                    expected: m.dlc,
                    got: len
                }),
                "{}",
                m.name
            );
        }
    }
    let err = SyncTick::decode(&frame(id::SYNC, &[])).expect_err("SYNC needs its counter");
    assert_eq!(
        err.to_string(),
        "CAN id 0x080: expected 1 data bytes, got 0"
    );
}

#[test]
fn typed_decoder_rejects_other_ids() {
    let sync = frame(id::SYNC, &[1]);
    assert_eq!(
        DaqSampleA::decode(&sync),
        Err(DecodeError::UnexpectedId {
            expected: id::DAQ_SAMPLE_A,
            got: id::SYNC
        })
    );
    assert!(DaqSampleB::decode(&sync).is_err());
    assert!(DriveCommand::decode(&sync).is_err());
    assert!(DriveStatus::decode(&sync).is_err());
    assert!(TunnelStatus::decode(&sync).is_err());
    assert!(TunnelSetpoint::decode(&sync).is_err());
    assert!(EmergencyStop::decode(&sync).is_err());
    assert!(SyncTick::decode(&frame(id::EMERGENCY_STOP, &[1, 1])).is_err());
}

#[test]
fn invalid_drive_state() {
    let mut data = [0u8; 8];
    data[4] = 5;
    let err = Frame::decode(&frame(id::DRIVE_STATUS, &data)).expect_err("state 5 is undefined");
    assert_eq!(
        err,
        DecodeError::InvalidValue {
            id: id::DRIVE_STATUS,
            signal: "drive_state",
            raw: 5
        }
    );
    assert_eq!(
        err.to_string(),
        "CAN id 0x1a0, signal `drive_state`: raw value 5 is not defined"
    );
}

#[test]
fn invalid_nmt_state() {
    assert_eq!(
        Frame::decode(&frame(id::HEARTBEAT_DRIVE, &[1])),
        Err(DecodeError::InvalidValue {
            id: id::HEARTBEAT_DRIVE,
            signal: "nmt_state",
            raw: 1
        })
    );
    assert_eq!(
        Frame::decode(&frame(id::HEARTBEAT_DAQ, &[127])),
        Ok(Frame::Heartbeat(Heartbeat {
            node: NodeId::Daq,
            state: NmtState::PreOperational
        }))
    );
}

#[test]
fn emergency_stop_accepts_unknown_reasons() {
    let stop = EmergencyStop::decode(&frame(id::EMERGENCY_STOP, &[0x20, 200])).expect("decodes");
    assert_eq!(stop.source_node, 0x20);
    assert_eq!(stop.reason, StopReason::Other(200));
    let err = Frame::decode(&frame(id::EMERGENCY_STOP, &[])).expect_err("too short");
    assert_eq!(
        err.id(),
        id::EMERGENCY_STOP,
        "receivers can still see it was a stop"
    );
}

#[test]
fn out_of_range_names_the_signal() {
    let over = DaqSampleA {
        tip_flap_accel_mps2: 200.0,
        ..DaqSampleA::default()
    };
    let err = over.encode().expect_err("200 m/s^2 exceeds full scale");
    let EncodeError::OutOfRange {
        signal, min, max, ..
    } = err
    else {
        panic!("wrong error {err:?}")
    };
    assert_eq!(signal, "tip_flap_accel");
    assert_eq!((min, max), (-163.84, 163.835));
    assert!(
        err.to_string()
            .starts_with("signal `tip_flap_accel`: 200 is outside")
    );

    let neg = DriveCommand {
        speed_setpoint_rev_per_s: -0.01,
        ..DriveCommand::default()
    };
    assert!(matches!(
        neg.encode(),
        Err(EncodeError::OutOfRange {
            signal: "speed_setpoint",
            ..
        })
    ));

    let cold = TunnelStatus {
        temperature_k: 200.0,
        static_pressure_pa: 101_325.0,
        ..TunnelStatus::default()
    };
    assert!(matches!(
        cold.encode(),
        Err(EncodeError::OutOfRange {
            signal: "temperature",
            ..
        })
    ));

    let block = TunnelStatus {
        temperature_k: 293.15,
        static_pressure_pa: 101_325.0,
        sync_block: 16,
        ..TunnelStatus::default()
    };
    assert!(matches!(
        block.encode(),
        Err(EncodeError::OutOfRange {
            signal: "sync_block",
            ..
        })
    ));
}

#[test]
fn tunnel_setpoint_errors() {
    // DLC 4 exactly: the 8-byte TUNNEL_STATUS layout or a truncated frame is refused.
    for len in [0usize, 3, 5, 8] {
        let err = Frame::decode(&frame(id::TUNNEL_SETPOINT, &[0; 8][..len]))
            .expect_err("only DLC 4 is a TUNNEL_SETPOINT");
        assert_eq!(
            err,
            DecodeError::WrongLength {
                id: id::TUNNEL_SETPOINT,
                expected: 4,
                got: len as u8
            }
        );
    }
    let err = TunnelSetpoint::decode(&frame(id::TUNNEL_SETPOINT, &[0; 3])).expect_err("short");
    assert_eq!(
        err.to_string(),
        "CAN id 0x230: expected 4 data bytes, got 3"
    );
    assert_eq!(
        TunnelSetpoint::decode(&frame(id::TUNNEL_STATUS, &[0; 8])),
        Err(DecodeError::UnexpectedId {
            expected: id::TUNNEL_SETPOINT,
            got: id::TUNNEL_STATUS
        })
    );

    // Reserved bits 17-23 are ignored on receipt.
    let m = TunnelSetpoint::decode(&frame(id::TUNNEL_SETPOINT, &[0xC7, 0x0D, 0xFF, 7]))
        .expect("reserved bits do not matter");
    assert_eq!(m.setpoint_counter, 7);
    assert!(m.regulate);
    assert!((m.airspeed_setpoint_mps - 35.27).abs() < 1e-9);

    // Out of range on encode: negative, past full scale, not finite.
    for bad in [-0.01, 655.36, 1000.0] {
        let sp = TunnelSetpoint {
            airspeed_setpoint_mps: bad,
            regulate: true,
            setpoint_counter: 1,
        };
        let err = sp.encode().expect_err("outside 0..655.35 m/s");
        let EncodeError::OutOfRange {
            signal, min, max, ..
        } = err
        else {
            panic!("wrong error {err:?}")
        };
        assert_eq!(signal, "airspeed_setpoint", "{bad}");
        assert_eq!((min, max), (0.0, 655.35));
    }
    let nan = TunnelSetpoint {
        airspeed_setpoint_mps: f64::NAN,
        ..TunnelSetpoint::default()
    };
    assert_eq!(
        nan.encode(),
        Err(EncodeError::NotFinite {
            signal: "airspeed_setpoint"
        })
    );
    // Full scale itself still encodes.
    let top = TunnelSetpoint {
        airspeed_setpoint_mps: 655.35,
        ..TunnelSetpoint::default()
    };
    assert_eq!(
        top.encode().expect("full scale").data(),
        &[0xFF, 0xFF, 0, 0]
    );
}

#[test]
fn half_an_lsb_past_full_scale_is_out_of_range() {
    let s = &daq_sample_a::signals::ROOT_DISPLACEMENT;
    assert_eq!(s.physical_to_raw(s.max), Ok(32767));
    assert_eq!(s.physical_to_raw(s.max + 0.4 * s.factor), Ok(32767));
    assert!(s.physical_to_raw(s.max + 0.6 * s.factor).is_err());
    assert_eq!(s.physical_to_raw(s.min), Ok(-32768));
    assert!(s.physical_to_raw(s.min - 0.6 * s.factor).is_err());
}

#[test]
fn not_finite() {
    let nan = DaqSampleB {
        body_flap_accel_mps2: f64::NAN,
        ..DaqSampleB::default()
    };
    let err = nan.encode().expect_err("NaN has no counts");
    assert_eq!(
        err,
        EncodeError::NotFinite {
            signal: "body_flap_accel"
        }
    );
    assert_eq!(
        err.to_string(),
        "signal `body_flap_accel`: value is not finite"
    );
    let inf = DriveStatus {
        speed_rev_per_s: f64::INFINITY,
        ..DriveStatus::default()
    };
    assert_eq!(
        inf.encode(),
        Err(EncodeError::NotFinite { signal: "speed" })
    );
}

#[test]
fn cylinder_angle_must_be_normalised() {
    let at = |a: f64| DriveStatus {
        cylinder_angle_rad: a,
        ..DriveStatus::default()
    };
    for bad in [-0.001, std::f64::consts::TAU, 7.0] {
        assert!(
            matches!(
                at(bad).encode(),
                Err(EncodeError::OutOfRange {
                    signal: "cylinder_angle",
                    ..
                })
            ),
            "{bad}"
        );
    }
    assert_eq!(
        at(f64::NAN).encode(),
        Err(EncodeError::NotFinite {
            signal: "cylinder_angle"
        })
    );
    // Just below 2π rounds to the same position as 0.
    let near = at(std::f64::consts::TAU - 1e-9)
        .encode()
        .expect("normalised");
    assert_eq!(near.data()[2..4], [0, 0]);
    let s = &drive_status::signals::CYLINDER_ANGLE;
    let last = at(s.max).encode().expect("last count");
    assert_eq!(last.data()[2..4], [0xFF, 0xFF]);
}

#[test]
fn saturating_encode_clamps_and_flags() {
    let m = DaqSampleA {
        root_displacement_m: 1.0,
        midspan_flap_accel_mps2: -1e6,
        tip_flap_accel_mps2: f64::NAN,
        ..DaqSampleA::default()
    };
    let back = DaqSampleA::decode(&m.encode_saturating()).expect("decodes");
    let s = &daq_sample_a::signals::ROOT_DISPLACEMENT;
    assert_eq!(back.root_displacement_m, s.max);
    assert_eq!(
        back.root_displacement_status,
        ChannelStatus {
            saturated: true,
            fault: false
        }
    );
    assert_eq!(back.midspan_flap_accel_mps2, -163.84);
    assert!(back.midspan_flap_accel_status.saturated);
    assert_eq!(back.tip_flap_accel_mps2, 0.0);
    assert!(back.tip_flap_accel_status.fault);
}

#[test]
fn raw_frame_errors() {
    let err = RawFrame::new(0x800, &[]).expect_err("extended id");
    assert_eq!(err, RawFrameError::IdOutOfRange { id: 0x800 });
    assert_eq!(
        err.to_string(),
        "CAN id 0x800 does not fit in 11 bits (max 0x7ff)"
    );
    let err = RawFrame::new(0x100, &[0; 9]).expect_err("too long");
    assert_eq!(
        err.to_string(),
        "9 data bytes exceed the classic CAN limit of 8"
    );
}

#[test]
fn errors_are_core_errors() {
    fn takes(_: &dyn core::error::Error) {}
    takes(&DecodeError::UnknownId { id: 1 });
    takes(&EncodeError::NotFinite { signal: "x" });
    takes(&RawFrameError::TooLong { len: 9 });
}
