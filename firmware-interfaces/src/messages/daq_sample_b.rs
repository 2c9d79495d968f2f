//! DAQ_SAMPLE_B: tip lag and slender-body accelerometers and the optional
//! gust-angle probe, sampled at the same SYNC as DAQ_SAMPLE_A.
//!
//! Layout (Intel): byte 0 SYNC counter echo; bytes 1-2, 3-4, 5-6 the three
//! channels as i16 counts; byte 7 bits 0-5 saturated/fault per channel,
//! bit 6 gust probe fitted, bit 7 reserved.

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::messages::daq::{Channel, ChannelStatus};
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};

pub mod signals {
    use crate::messages::daq;
    use crate::signal::SignalDef;

    pub const SYNC_COUNTER: SignalDef = SignalDef::uint("sync_counter", 0, 8, 255.0);
    pub const TIP_LAG_ACCEL: SignalDef = daq::acceleration("tip_lag_accel", 8);
    /// Slender-body accelerometer.
    pub const BODY_FLAP_ACCEL: SignalDef = daq::acceleration("body_flap_accel", 24);
    pub const GUST_ANGLE: SignalDef = daq::angle("gust_angle", 40);
    pub const TIP_LAG_ACCEL_SATURATED: SignalDef = SignalDef::flag("tip_lag_accel_saturated", 56);
    pub const TIP_LAG_ACCEL_FAULT: SignalDef = SignalDef::flag("tip_lag_accel_fault", 57);
    pub const BODY_FLAP_ACCEL_SATURATED: SignalDef =
        SignalDef::flag("body_flap_accel_saturated", 58);
    pub const BODY_FLAP_ACCEL_FAULT: SignalDef = SignalDef::flag("body_flap_accel_fault", 59);
    pub const GUST_ANGLE_SATURATED: SignalDef = SignalDef::flag("gust_angle_saturated", 60);
    pub const GUST_ANGLE_FAULT: SignalDef = SignalDef::flag("gust_angle_fault", 61);
    /// 0 when no gust probe is fitted; the gust channel is then meaningless
    /// (sent as zero counts).
    pub const GUST_PROBE_PRESENT: SignalDef = SignalDef::flag("gust_probe_present", 62);
}

use signals as s;

pub const SIGNALS: &[SignalDef] = &[
    s::SYNC_COUNTER,
    s::TIP_LAG_ACCEL,
    s::BODY_FLAP_ACCEL,
    s::GUST_ANGLE,
    s::TIP_LAG_ACCEL_SATURATED,
    s::TIP_LAG_ACCEL_FAULT,
    s::BODY_FLAP_ACCEL_SATURATED,
    s::BODY_FLAP_ACCEL_FAULT,
    s::GUST_ANGLE_SATURATED,
    s::GUST_ANGLE_FAULT,
    s::GUST_PROBE_PRESENT,
];

pub const DEF: MessageDef = MessageDef {
    name: "DAQ_SAMPLE_B",
    id: id::DAQ_SAMPLE_B,
    dlc: 8,
    transmitter: "DAQ",
    timing: Timing::EverySync,
    signals: SIGNALS,
};

const LAG: Channel = Channel {
    value: s::TIP_LAG_ACCEL,
    saturated: s::TIP_LAG_ACCEL_SATURATED,
    fault: s::TIP_LAG_ACCEL_FAULT,
};
const BODY: Channel = Channel {
    value: s::BODY_FLAP_ACCEL,
    saturated: s::BODY_FLAP_ACCEL_SATURATED,
    fault: s::BODY_FLAP_ACCEL_FAULT,
};
const GUST: Channel = Channel {
    value: s::GUST_ANGLE,
    saturated: s::GUST_ANGLE_SATURATED,
    fault: s::GUST_ANGLE_FAULT,
};

/// Second DAQ frame of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DaqSampleB {
    /// Counter of the SYNC this sample was taken at.
    pub sync_counter: u8,
    pub tip_lag_accel_mps2: f64,
    pub tip_lag_accel_status: ChannelStatus,
    pub body_flap_accel_mps2: f64,
    pub body_flap_accel_status: ChannelStatus,
    /// Only meaningful when `gust_probe_present`; see [`Self::gust_angle_rad`].
    pub gust_angle_rad: f64,
    pub gust_angle_status: ChannelStatus,
    pub gust_probe_present: bool,
}

impl DaqSampleB {
    /// The gust angle when a probe is fitted and reports no problem.
    #[must_use]
    pub fn gust_angle(&self) -> Option<f64> {
        (self.gust_probe_present && self.gust_angle_status.is_ok()).then_some(self.gust_angle_rad)
    }

    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = self.header();
        LAG.write(&mut d, self.tip_lag_accel_mps2, self.tip_lag_accel_status)?;
        BODY.write(
            &mut d,
            self.body_flap_accel_mps2,
            self.body_flap_accel_status,
        )?;
        GUST.write(&mut d, self.gust_angle_rad, self.gust_angle_status)?;
        Ok(DEF.frame(d))
    }

    /// Never fails: see [`crate::DaqSampleA::encode_saturating`].
    #[must_use]
    pub fn encode_saturating(&self) -> RawFrame {
        let mut d = self.header();
        LAG.write_saturating(&mut d, self.tip_lag_accel_mps2, self.tip_lag_accel_status);
        BODY.write_saturating(
            &mut d,
            self.body_flap_accel_mps2,
            self.body_flap_accel_status,
        );
        GUST.write_saturating(&mut d, self.gust_angle_rad, self.gust_angle_status);
        DEF.frame(d)
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        let (tip_lag_accel_mps2, tip_lag_accel_status) = LAG.read(d);
        let (body_flap_accel_mps2, body_flap_accel_status) = BODY.read(d);
        let (gust_angle_rad, gust_angle_status) = GUST.read(d);
        Ok(Self {
            sync_counter: s::SYNC_COUNTER.read_u8(d),
            tip_lag_accel_mps2,
            tip_lag_accel_status,
            body_flap_accel_mps2,
            body_flap_accel_status,
            gust_angle_rad,
            gust_angle_status,
            gust_probe_present: s::GUST_PROBE_PRESENT.read_bool(d),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&s::SYNC_COUNTER, f64::from(self.sync_counter));
        LAG.visit(f, self.tip_lag_accel_mps2, self.tip_lag_accel_status);
        BODY.visit(f, self.body_flap_accel_mps2, self.body_flap_accel_status);
        GUST.visit(f, self.gust_angle_rad, self.gust_angle_status);
        f(
            &s::GUST_PROBE_PRESENT,
            f64::from(u8::from(self.gust_probe_present)),
        );
    }

    fn header(&self) -> [u8; 8] {
        let mut d = [0u8; 8];
        s::SYNC_COUNTER.write_raw(&mut d, i64::from(self.sync_counter));
        s::GUST_PROBE_PRESENT.write_bool(&mut d, self.gust_probe_present);
        d
    }
}
