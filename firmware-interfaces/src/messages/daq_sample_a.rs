//! DAQ_SAMPLE_A: root displacement and the two flap accelerometers, sampled
//! at SYNC reception.
//!
//! Layout (Intel): byte 0 SYNC counter echo; bytes 1-2, 3-4, 5-6 the three
//! channels as i16 counts; byte 7 bits 0-5 saturated/fault per channel,
//! bits 6-7 reserved (sent 0, ignored on receipt).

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
    /// R30 root displacement transducer.
    pub const ROOT_DISPLACEMENT: SignalDef = daq::displacement("root_displacement", 8);
    pub const MIDSPAN_FLAP_ACCEL: SignalDef = daq::acceleration("midspan_flap_accel", 24);
    pub const TIP_FLAP_ACCEL: SignalDef = daq::acceleration("tip_flap_accel", 40);
    pub const ROOT_DISPLACEMENT_SATURATED: SignalDef =
        SignalDef::flag("root_displacement_saturated", 56);
    pub const ROOT_DISPLACEMENT_FAULT: SignalDef = SignalDef::flag("root_displacement_fault", 57);
    pub const MIDSPAN_FLAP_ACCEL_SATURATED: SignalDef =
        SignalDef::flag("midspan_flap_accel_saturated", 58);
    pub const MIDSPAN_FLAP_ACCEL_FAULT: SignalDef = SignalDef::flag("midspan_flap_accel_fault", 59);
    pub const TIP_FLAP_ACCEL_SATURATED: SignalDef = SignalDef::flag("tip_flap_accel_saturated", 60);
    pub const TIP_FLAP_ACCEL_FAULT: SignalDef = SignalDef::flag("tip_flap_accel_fault", 61);
}

use signals as s;

pub const SIGNALS: &[SignalDef] = &[
    s::SYNC_COUNTER,
    s::ROOT_DISPLACEMENT,
    s::MIDSPAN_FLAP_ACCEL,
    s::TIP_FLAP_ACCEL,
    s::ROOT_DISPLACEMENT_SATURATED,
    s::ROOT_DISPLACEMENT_FAULT,
    s::MIDSPAN_FLAP_ACCEL_SATURATED,
    s::MIDSPAN_FLAP_ACCEL_FAULT,
    s::TIP_FLAP_ACCEL_SATURATED,
    s::TIP_FLAP_ACCEL_FAULT,
];

pub const DEF: MessageDef = MessageDef {
    name: "DAQ_SAMPLE_A",
    id: id::DAQ_SAMPLE_A,
    dlc: 8,
    transmitter: "DAQ",
    timing: Timing::EverySync,
    signals: SIGNALS,
};

const ROOT: Channel = Channel {
    value: s::ROOT_DISPLACEMENT,
    saturated: s::ROOT_DISPLACEMENT_SATURATED,
    fault: s::ROOT_DISPLACEMENT_FAULT,
};
const MID: Channel = Channel {
    value: s::MIDSPAN_FLAP_ACCEL,
    saturated: s::MIDSPAN_FLAP_ACCEL_SATURATED,
    fault: s::MIDSPAN_FLAP_ACCEL_FAULT,
};
const TIP: Channel = Channel {
    value: s::TIP_FLAP_ACCEL,
    saturated: s::TIP_FLAP_ACCEL_SATURATED,
    fault: s::TIP_FLAP_ACCEL_FAULT,
};

/// First DAQ frame of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DaqSampleA {
    /// Counter of the SYNC this sample was taken at.
    pub sync_counter: u8,
    pub root_displacement_m: f64,
    pub root_displacement_status: ChannelStatus,
    pub midspan_flap_accel_mps2: f64,
    pub midspan_flap_accel_status: ChannelStatus,
    pub tip_flap_accel_mps2: f64,
    pub tip_flap_accel_status: ChannelStatus,
}

impl DaqSampleA {
    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = self.header();
        ROOT.write(
            &mut d,
            self.root_displacement_m,
            self.root_displacement_status,
        )?;
        MID.write(
            &mut d,
            self.midspan_flap_accel_mps2,
            self.midspan_flap_accel_status,
        )?;
        TIP.write(&mut d, self.tip_flap_accel_mps2, self.tip_flap_accel_status)?;
        Ok(DEF.frame(d))
    }

    /// Never fails: values beyond full scale are clamped and flagged
    /// saturated, NaN is sent as zero and flagged as a fault. For simulated
    /// DAQ nodes, which should behave like the real ADC.
    #[must_use]
    pub fn encode_saturating(&self) -> RawFrame {
        let mut d = self.header();
        ROOT.write_saturating(
            &mut d,
            self.root_displacement_m,
            self.root_displacement_status,
        );
        MID.write_saturating(
            &mut d,
            self.midspan_flap_accel_mps2,
            self.midspan_flap_accel_status,
        );
        TIP.write_saturating(&mut d, self.tip_flap_accel_mps2, self.tip_flap_accel_status);
        DEF.frame(d)
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        let (root_displacement_m, root_displacement_status) = ROOT.read(d);
        let (midspan_flap_accel_mps2, midspan_flap_accel_status) = MID.read(d);
        let (tip_flap_accel_mps2, tip_flap_accel_status) = TIP.read(d);
        Ok(Self {
            sync_counter: s::SYNC_COUNTER.read_u8(d),
            root_displacement_m,
            root_displacement_status,
            midspan_flap_accel_mps2,
            midspan_flap_accel_status,
            tip_flap_accel_mps2,
            tip_flap_accel_status,
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&s::SYNC_COUNTER, f64::from(self.sync_counter));
        ROOT.visit(f, self.root_displacement_m, self.root_displacement_status);
        MID.visit(
            f,
            self.midspan_flap_accel_mps2,
            self.midspan_flap_accel_status,
        );
        TIP.visit(f, self.tip_flap_accel_mps2, self.tip_flap_accel_status);
    }

    fn header(&self) -> [u8; 8] {
        let mut d = [0u8; 8];
        s::SYNC_COUNTER.write_raw(&mut d, i64::from(self.sync_counter));
        d
    }
}
