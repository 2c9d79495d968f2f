//! Prints a deterministic set of frames, one JSON object per line, with the
//! physical values the Rust decoder reads from them:
//!
//! `{"id":400,"name":"DAQ_SAMPLE_A","data":"0a…","signals":{"sync_counter":10,…}}`
//!
//! `tools/cantools_crosscheck.py` decodes the same bytes with cantools and
//! compares. JSON is formatted by hand to keep the crate free of serde.

use std::f64::consts::TAU;
use std::fmt::Write as _;

use gustrig_frames::{
    ChannelStatus, DaqSampleA, DaqSampleB, DriveCommand, DriveFaults, DriveState, DriveStatus,
    EmergencyStop, Frame, Heartbeat, MESSAGES, NmtState, NodeId, RawFrame, StopReason, SyncTick,
    TunnelSetpoint, TunnelStatus,
};

/// Small xorshift so the vectors are the same on every run and platform.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Hand-picked frames: full scale, zero, the angle wrap, every enum code.
fn typed_vectors() -> Vec<Frame> {
    let fault = ChannelStatus {
        saturated: false,
        fault: true,
    };
    let sat = ChannelStatus {
        saturated: true,
        fault: false,
    };
    let mut v = vec![
        Frame::Sync(SyncTick { sync_counter: 0 }),
        Frame::Sync(SyncTick { sync_counter: 255 }),
        Frame::DaqSampleA(DaqSampleA {
            sync_counter: 7,
            root_displacement_m: 0.012_345,
            root_displacement_status: ChannelStatus::default(),
            midspan_flap_accel_mps2: -163.84,
            midspan_flap_accel_status: sat,
            tip_flap_accel_mps2: 163.835,
            tip_flap_accel_status: fault,
        }),
        Frame::DaqSampleB(DaqSampleB {
            sync_counter: 8,
            tip_lag_accel_mps2: 9.81,
            tip_lag_accel_status: ChannelStatus::default(),
            body_flap_accel_mps2: -0.005,
            body_flap_accel_status: sat,
            gust_angle_rad: -0.032_768,
            gust_angle_status: fault,
            gust_probe_present: true,
        }),
        Frame::DriveCommand(DriveCommand {
            enable: true,
            quick_stop: false,
            speed_setpoint_rev_per_s: 12.5,
            command_counter: 200,
        }),
        Frame::DriveCommand(DriveCommand {
            enable: false,
            quick_stop: true,
            speed_setpoint_rev_per_s: 65.535,
            command_counter: 0,
        }),
        Frame::DriveStatus(DriveStatus {
            speed_rev_per_s: -0.004,
            cylinder_angle_rad: TAU * 65535.0 / 65536.0,
            state: DriveState::Running,
            faults: DriveFaults {
                overspeed: true,
                overcurrent: false,
                heartbeat_lost: true,
                encoder: false,
            },
            command_counter_ack: 199,
            sync_counter: 9,
        }),
        Frame::TunnelStatus(TunnelStatus {
            airspeed_mps: 35.27,
            dynamic_pressure_pa: 761.9,
            static_pressure_pa: 101_325.0,
            temperature_k: 293.15,
            airdata_fault: false,
            sync_block: 15,
        }),
        Frame::TunnelSetpoint(TunnelSetpoint {
            airspeed_setpoint_mps: 35.27,
            regulate: true,
            setpoint_counter: 1,
        }),
        Frame::TunnelSetpoint(TunnelSetpoint {
            airspeed_setpoint_mps: 655.35,
            regulate: false,
            setpoint_counter: 255,
        }),
        Frame::TunnelSetpoint(TunnelSetpoint {
            airspeed_setpoint_mps: 0.0,
            regulate: true,
            setpoint_counter: 0,
        }),
        Frame::EmergencyStop(EmergencyStop {
            source_node: 0x20,
            reason: StopReason::HeartbeatLost,
        }),
    ];
    for state in DriveState::ALL {
        v.push(Frame::DriveStatus(DriveStatus {
            state,
            ..DriveStatus::default()
        }));
    }
    for node in NodeId::ALL {
        for state in NmtState::ALL {
            v.push(Frame::Heartbeat(Heartbeat { node, state }));
        }
    }
    v
}

/// Random payloads for every message, with enum fields folded onto defined
/// codes so that most of them decode (cantools has no notion of "invalid").
fn random_vectors(rng: &mut Rng, per_message: usize) -> Vec<RawFrame> {
    let mut out = Vec::new();
    for m in MESSAGES {
        for _ in 0..per_message {
            let mut data = rng.next().to_le_bytes();
            for sig in m.signals {
                let raw = sig.read_raw(&data);
                let fixed = match sig.name {
                    "drive_state" => raw % DriveState::ALL.len() as i64,
                    "nmt_state" => NmtState::ALL[raw as usize % NmtState::ALL.len()] as i64,
                    _ => continue,
                };
                sig.write_raw(&mut data, fixed);
            }
            let raw = RawFrame::new(m.id, &data[..usize::from(m.dlc)]).expect("table frame");
            out.push(raw);
        }
    }
    out
}

fn json_line(raw: &RawFrame, frame: &Frame) -> String {
    let mut hex = String::new();
    for b in raw.data() {
        write!(hex, "{b:02x}").expect("writing to a String cannot fail");
    }
    let mut signals = String::new();
    frame.visit_signals(&mut |sig, value| {
        if !signals.is_empty() {
            signals.push(',');
        }
        // `{}` on f64 prints the shortest round-trip decimal, never an
        // exponent, so the output is valid JSON and loses nothing.
        write!(signals, "\"{}\":{}", sig.name, value).expect("writing to a String cannot fail");
    });
    format!(
        "{{\"id\":{},\"name\":\"{}\",\"data\":\"{hex}\",\"signals\":{{{signals}}}}}",
        raw.id(),
        frame.def().name
    )
}

fn main() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut lines = Vec::new();
    for frame in typed_vectors() {
        let raw = frame.encode().expect("hand-picked vectors are in range");
        // Print what the decoder reads back, not what was asked for: the
        // point is to compare decoders, and encoding rounds to whole counts.
        let decoded = Frame::decode(&raw).expect("own frames decode");
        lines.push(json_line(&raw, &decoded));
    }
    for raw in random_vectors(&mut rng, 40) {
        if let Ok(frame) = Frame::decode(&raw) {
            lines.push(json_line(&raw, &frame));
        }
    }
    for line in lines {
        println!("{line}");
    }
}
