//! `/controller/signals`: one `gustrig.Signals` protobuf message per tick with a named field
//! for every quantity an engineer plots: each sensor channel's measured value, the
//! prediction, the residual and the sample's age, the drive command and status, the tunnel,
//! the supervisor's state and the point. Foxglove plots `/controller/signals.
//! tip_flap_accel_mps2.measured` against `.predicted` straight from the file. Absent values
//! are absent (proto2 `optional`: no sample yet, no prediction), never a sentinel number.
//!
//! The blocks stay the lossless record replay reads; these values are f32 (the predictions'
//! own precision; measured values to 1e-7 relative) and only for looking at. The descriptor
//! is built from the same channel list the encoder walks, so the two cannot drift.

use crate::wire;

/// The schema's full name (package `gustrig`).
pub const SCHEMA_NAME: &str = "gustrig.Signals";

/// One sensor channel at one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelSample {
    /// The latest sample in the channel's unit; None before its first sample.
    pub measured: Option<f64>,
    /// The predictor's value; None without a prediction for this channel or tick.
    pub predicted: Option<f64>,
    /// measured − predicted; None unless both are there.
    pub residual: Option<f64>,
    /// Ticks since the sample was taken (0: this tick's); None before the first sample.
    pub age_ticks: Option<u32>,
    /// The transducer reported saturation.
    pub saturated: bool,
    /// The channel's fault flag.
    pub fault: bool,
}

/// One tick in plottable form.
#[derive(Debug, Clone, Copy)]
pub struct Signals<'a> {
    pub tick: u64,
    pub state: &'a str,
    pub phase: &'a str,
    pub segment: u32,
    pub recording: bool,
    /// The latched trip, as a sentence; None when none.
    pub trip: Option<&'a str>,
    /// In the order of the channel names the descriptor was built with.
    pub channels: &'a [ChannelSample],
    pub airspeed_mps: f64,
    pub target_airspeed_mps: f64,
    pub drive_speed_rev_per_s: f64,
    pub cylinder_angle_rad: f64,
    pub gust_frequency_hz: f64,
    /// DRIVE_STATUS state code (DBC).
    pub drive_state: u8,
    pub cmd_enable: bool,
    pub cmd_quick_stop: bool,
    pub cmd_speed_rev_per_s: f64,
    /// The prediction arrived after its tick was logged (real clock); None without one.
    pub prediction_late: Option<bool>,
}

// Field numbers of `Signals`; channels take CHANNEL_BASE + index.
const F_TICK: u32 = 1;
// 2 is kept free: session time is the log time less the session's start, or tick × period.
const F_STATE: u32 = 3;
const F_PHASE: u32 = 4;
const F_SEGMENT: u32 = 5;
const F_RECORDING: u32 = 6;
const F_TRIP: u32 = 7;
const F_AIRSPEED: u32 = 8;
const F_TARGET_AIRSPEED: u32 = 9;
const F_DRIVE_SPEED: u32 = 10;
const F_CYLINDER: u32 = 11;
const F_GUST_FREQ: u32 = 12;
const F_DRIVE_STATE: u32 = 13;
const F_CMD_ENABLE: u32 = 14;
const F_CMD_QUICK_STOP: u32 = 15;
const F_CMD_SPEED: u32 = 16;
// 17 is kept free (an early draft's fed gust angle, now the gust channel's `predicted`).
const F_PRED_LATE: u32 = 18;
const CHANNEL_BASE: u32 = 32;

/// Significant bits kept of measured and predicted values: 14, a relative step of 6e-5 of the
/// reading, about a 16-bit transducer's least significant bit at full scale (finer below
/// it). The mantissa's low bits are noise below what the sensors resolve and were most of
/// the topic's compressed size (EXPERIMENTS.md: 152 MB/h at full f32, 118 MB/h so).
const VALUE_BITS: u32 = 14;
/// Of residuals: 11 (5e-4 of the residual itself), for a curve on a plot.
const RESIDUAL_BITS: u32 = 11;

/// `x` as f32 rounded to `bits` significant bits (round half up on the magnitude; infinities
/// and NaN pass through).
fn rounded(x: f64, bits: u32) -> f32 {
    let f = x as f32;
    if !f.is_finite() || bits >= 24 {
        return f;
    }
    let drop = 24 - bits;
    let b = f.to_bits();
    let sign = b & 0x8000_0000;
    let mag = ((b & 0x7FFF_FFFF) + (1 << (drop - 1))) >> drop << drop;
    let r = f32::from_bits(sign | mag);
    // A carry into the exponent past the largest finite value stays at that value.
    if r.is_finite() { r } else { f }
}

/// The tick a `gustrig.Signals` message is of; None for bytes that are not one (or lack it).
pub fn tick_of(message: &[u8]) -> Option<u64> {
    let mut r = wire::Reader::new(message, 0);
    while let Ok(Some((field, value, _))) = r.next_field() {
        if let (F_TICK, wire::Value::Varint(t)) = (field, value) {
            return Some(t);
        }
    }
    None
}

/// Appends the message for `t` to `out`.
pub fn encode(t: &Signals<'_>, out: &mut Vec<u8>) {
    wire::put_present_uint(out, F_TICK, t.tick);
    wire::put_bytes(out, F_STATE, t.state.as_bytes());
    wire::put_bytes(out, F_PHASE, t.phase.as_bytes());
    wire::put_present_uint(out, F_SEGMENT, u64::from(t.segment));
    wire::put_present_uint(out, F_RECORDING, u64::from(t.recording));
    if let Some(trip) = t.trip {
        wire::put_bytes(out, F_TRIP, trip.as_bytes());
    }
    wire::put_float(out, F_AIRSPEED, rounded(t.airspeed_mps, VALUE_BITS));
    wire::put_float(
        out,
        F_TARGET_AIRSPEED,
        rounded(t.target_airspeed_mps, VALUE_BITS),
    );
    wire::put_float(
        out,
        F_DRIVE_SPEED,
        rounded(t.drive_speed_rev_per_s, VALUE_BITS),
    );
    wire::put_float(out, F_CYLINDER, rounded(t.cylinder_angle_rad, VALUE_BITS));
    wire::put_float(out, F_GUST_FREQ, rounded(t.gust_frequency_hz, VALUE_BITS));
    wire::put_present_uint(out, F_DRIVE_STATE, u64::from(t.drive_state));
    wire::put_present_uint(out, F_CMD_ENABLE, u64::from(t.cmd_enable));
    wire::put_present_uint(out, F_CMD_QUICK_STOP, u64::from(t.cmd_quick_stop));
    wire::put_float(out, F_CMD_SPEED, rounded(t.cmd_speed_rev_per_s, VALUE_BITS));
    if let Some(l) = t.prediction_late {
        wire::put_present_uint(out, F_PRED_LATE, u64::from(l));
    }
    let mut c = Vec::with_capacity(40);
    for (i, ch) in t.channels.iter().enumerate() {
        c.clear();
        for (field, v, bits) in [
            (1, ch.measured, VALUE_BITS),
            (2, ch.predicted, VALUE_BITS),
            (3, ch.residual, RESIDUAL_BITS),
        ] {
            if let Some(v) = v {
                wire::put_float(&mut c, field, rounded(v, bits));
            }
        }
        if let Some(a) = ch.age_ticks {
            wire::put_present_uint(&mut c, 4, u64::from(a));
        }
        wire::put_present_uint(&mut c, 5, u64::from(ch.saturated));
        wire::put_present_uint(&mut c, 6, u64::from(ch.fault));
        wire::put_bytes(out, CHANNEL_BASE + i as u32, &c);
    }
}

/// The `FileDescriptorSet` of `gustrig.Signals` with one `Channel` field per name, as the
/// MCAP schema carries it (proto2, so `optional` fields have presence):
///
/// ```proto
/// syntax = "proto2";
/// package gustrig;
/// message Channel { optional float measured = 1; optional float predicted = 2;
///   optional float residual = 3; optional uint32 age_ticks = 4; optional bool saturated = 5;
///   optional bool fault = 6; }
/// message Signals { optional uint64 tick = 1; optional string state = 3; optional string phase = 4; optional uint32 segment = 5;
///   optional bool recording = 6; optional string trip = 7; optional float airspeed_mps = 8;
///   optional float target_airspeed_mps = 9; optional float drive_speed_rev_per_s = 10;
///   optional float cylinder_angle_rad = 11; optional float gust_frequency_hz = 12;
///   optional uint32 drive_state = 13; optional bool cmd_enable = 14;
///   optional bool cmd_quick_stop = 15; optional float cmd_speed_rev_per_s = 16;
///   optional bool prediction_late = 18;
///   optional Channel <name> = 32 + i; ... }
/// ```
pub fn descriptor_set(channel_names: &[&str]) -> Vec<u8> {
    const FLOAT: u64 = 2;
    const UINT64: u64 = 4;
    const BOOL: u64 = 8;
    const STRING: u64 = 9;
    const MESSAGE: u64 = 11;
    const UINT32: u64 = 13;
    const OPTIONAL: u64 = 1;
    // Every field is proto2 `optional`: presence is what "absent" means here.
    let field = |name: &str, number: u32, ty: u64, type_name: Option<&str>| {
        wire::descriptor_field(name, u64::from(number), OPTIONAL, ty, type_name)
    };
    let message = wire::descriptor_message;
    let channel = message(
        "Channel",
        &[
            field("measured", 1, FLOAT, None),
            field("predicted", 2, FLOAT, None),
            field("residual", 3, FLOAT, None),
            field("age_ticks", 4, UINT32, None),
            field("saturated", 5, BOOL, None),
            field("fault", 6, BOOL, None),
        ],
    );
    let mut fields = vec![
        field("tick", F_TICK, UINT64, None),
        field("state", F_STATE, STRING, None),
        field("phase", F_PHASE, STRING, None),
        field("segment", F_SEGMENT, UINT32, None),
        field("recording", F_RECORDING, BOOL, None),
        field("trip", F_TRIP, STRING, None),
        field("airspeed_mps", F_AIRSPEED, FLOAT, None),
        field("target_airspeed_mps", F_TARGET_AIRSPEED, FLOAT, None),
        field("drive_speed_rev_per_s", F_DRIVE_SPEED, FLOAT, None),
        field("cylinder_angle_rad", F_CYLINDER, FLOAT, None),
        field("gust_frequency_hz", F_GUST_FREQ, FLOAT, None),
        field("drive_state", F_DRIVE_STATE, UINT32, None),
        field("cmd_enable", F_CMD_ENABLE, BOOL, None),
        field("cmd_quick_stop", F_CMD_QUICK_STOP, BOOL, None),
        field("cmd_speed_rev_per_s", F_CMD_SPEED, FLOAT, None),
        field("prediction_late", F_PRED_LATE, BOOL, None),
    ];
    for (i, name) in channel_names.iter().enumerate() {
        fields.push(field(
            name,
            CHANNEL_BASE + i as u32,
            MESSAGE,
            Some(".gustrig.Channel"),
        ));
    }
    let signals = message("Signals", &fields);
    let mut file = Vec::new();
    wire::put_bytes(&mut file, 1, b"gustrig/signals.proto");
    wire::put_bytes(&mut file, 2, b"gustrig");
    wire::put_bytes(&mut file, 4, &channel);
    wire::put_bytes(&mut file, 4, &signals);
    wire::put_bytes(&mut file, 12, b"proto2");
    let mut set = Vec::new();
    wire::put_bytes(&mut set, 1, &file);
    set
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{Reader, Value};

    fn sample() -> Vec<u8> {
        let channels = [
            ChannelSample {
                measured: Some(1.5e-3),
                predicted: Some(1.25e-3),
                residual: Some(0.25e-3),
                age_ticks: Some(0),
                saturated: false,
                fault: false,
            },
            ChannelSample::default(),
        ];
        let t = Signals {
            tick: 7,
            state: "running",
            phase: "record",
            segment: 0,
            recording: true,
            trip: None,
            channels: &channels,
            airspeed_mps: 18.5,
            target_airspeed_mps: 18.5,
            drive_speed_rev_per_s: 2.0,
            cylinder_angle_rad: 0.5,
            gust_frequency_hz: 4.0,
            drive_state: 0,
            cmd_enable: true,
            cmd_quick_stop: false,
            cmd_speed_rev_per_s: 2.0,
            prediction_late: None,
        };
        let mut out = Vec::new();
        encode(&t, &mut out);
        out
    }

    #[test]
    fn the_tick_reads_back_and_other_bytes_have_none() {
        assert_eq!(tick_of(&sample()), Some(7));
        assert_eq!(tick_of(b""), None);
        assert_eq!(tick_of(&[0xFF; 12]), None, "not a message");
        // A message whose tick is not its first field.
        let mut m = Vec::new();
        wire::put_bytes(&mut m, F_STATE, b"running");
        wire::put_present_uint(&mut m, F_TICK, 300);
        assert_eq!(tick_of(&m), Some(300));
    }

    #[test]
    fn zeros_are_present_and_absent_values_absent() {
        let bytes = sample();
        let mut r = Reader::new(&bytes, 0);
        let mut fields = Vec::new();
        let mut channels = Vec::new();
        while let Some((f, v, _)) = r.next_field().expect("field") {
            if let Value::Len(b) = v
                && f >= CHANNEL_BASE
            {
                let mut cr = Reader::new(b, 0);
                let mut cf = Vec::new();
                while let Some((f, _, _)) = cr.next_field().expect("channel field") {
                    cf.push(f);
                }
                channels.push(cf);
            }
            fields.push(f);
        }
        // Segment 0 and drive state 0 are written (presence), the trip, the gust angle and
        // the late flag are not.
        assert!(fields.contains(&F_SEGMENT) && fields.contains(&F_DRIVE_STATE));
        assert!(!fields.contains(&F_TRIP));
        assert!(!fields.contains(&F_PRED_LATE));
        assert_eq!(channels, vec![vec![1, 2, 3, 4, 5, 6], vec![5, 6]]);
    }

    #[test]
    fn rounding_keeps_the_significant_bits_asked_for() {
        for x in [1.0, -2.5e-4, 0.123_456_789, 9.87e3, -1.0e-30, 0.0] {
            let r = f64::from(rounded(x, VALUE_BITS));
            assert!(
                (r - x).abs() <= x.abs() * 1.01 * 2f64.powi(-(VALUE_BITS as i32)),
                "{x} -> {r}"
            );
            let low = (1u32 << (24 - VALUE_BITS)) - 1;
            assert_eq!(rounded(x, VALUE_BITS).to_bits() & low, 0, "{x}");
        }
        assert_eq!(rounded(0.3, 24), 0.3f32);
        assert!(rounded(f64::NAN, 13).is_nan());
        assert_eq!(rounded(f64::INFINITY, 13), f32::INFINITY);
        assert_eq!(rounded(f64::from(f32::MAX), 13), f32::MAX);
    }

    #[test]
    fn the_descriptor_names_every_channel() {
        let d = descriptor_set(&["root_displacement_m", "tip_flap_accel_mps2"]);
        let text = String::from_utf8_lossy(&d);
        for name in [
            "Signals",
            "Channel",
            "root_displacement_m",
            "tip_flap_accel_mps2",
            "proto2",
        ] {
            assert!(text.contains(name), "{name}");
        }
    }
}
