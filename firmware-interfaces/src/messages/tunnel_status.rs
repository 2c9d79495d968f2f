//! TUNNEL_STATUS: tunnel air data, answering every 16th SYNC.
//!
//! Layout (Intel): bytes 0-1 airspeed, 2-3 dynamic pressure, 4-5 static
//! pressure (offset 40 kPa), then 11 bits of temperature (offset 223.15 K),
//! one air-data fault bit and 4 bits of SYNC block. The full SYNC counter
//! does not fit, but it is always a multiple of 16 here, so its top nibble
//! identifies it.

use crate::error::{DecodeError, EncodeError};
use crate::ids::id;
use crate::messages::SignalVisitor;
use crate::raw::RawFrame;
use crate::signal::SignalDef;
use crate::table::{MessageDef, Timing};
use crate::timing::TUNNEL_SYNC_DIVIDER;

pub mod signals {
    use crate::signal::SignalDef;

    const fn unsigned(
        name: &'static str,
        start_bit: u8,
        bit_len: u8,
        factor: f64,
        offset: f64,
        unit: &'static str,
    ) -> SignalDef {
        SignalDef {
            name,
            start_bit,
            bit_len,
            little_endian: true,
            signed: false,
            factor,
            offset,
            min: offset,
            max: offset + factor * ((1u32 << bit_len) - 1) as f64,
            unit,
        }
    }

    /// 0..655.35 m/s in 0.01 m/s.
    pub const AIRSPEED: SignalDef = unsigned("airspeed", 0, 16, 0.01, 0.0, "m/s");
    /// 0..6553.5 Pa in 0.1 Pa (covers 100 m/s at sea level).
    pub const DYNAMIC_PRESSURE: SignalDef = unsigned("dynamic_pressure", 16, 16, 0.1, 0.0, "Pa");
    /// 40 000..105 535 Pa in 1 Pa.
    pub const STATIC_PRESSURE: SignalDef = unsigned("static_pressure", 32, 16, 1.0, 40_000.0, "Pa");
    /// 223.15..427.85 K (−50..154.7 °C) in 0.1 K.
    pub const TEMPERATURE: SignalDef = unsigned("temperature", 48, 11, 0.1, 223.15, "K");
    /// Any air-data sensor failed its self-test; values must not be used.
    pub const AIRDATA_FAULT: SignalDef = SignalDef::flag("airdata_fault", 59);
    /// SYNC counter of the answered SYNC divided by 16.
    pub const SYNC_BLOCK: SignalDef = SignalDef::uint("sync_block", 60, 4, 15.0);
}

use signals as s;

pub const SIGNALS: &[SignalDef] = &[
    s::AIRSPEED,
    s::DYNAMIC_PRESSURE,
    s::STATIC_PRESSURE,
    s::TEMPERATURE,
    s::AIRDATA_FAULT,
    s::SYNC_BLOCK,
];

pub const DEF: MessageDef = MessageDef {
    name: "TUNNEL_STATUS",
    id: id::TUNNEL_STATUS,
    dlc: 8,
    transmitter: "TUNNEL",
    timing: Timing::EveryNthSync(TUNNEL_SYNC_DIVIDER as u16),
    signals: SIGNALS,
};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TunnelStatus {
    pub airspeed_mps: f64,
    pub dynamic_pressure_pa: f64,
    pub static_pressure_pa: f64,
    pub temperature_k: f64,
    pub airdata_fault: bool,
    /// 0..=15; see [`Self::sync_counter`].
    pub sync_block: u8,
}

impl TunnelStatus {
    /// The SYNC counter this frame answers.
    #[must_use]
    pub const fn sync_counter(&self) -> u8 {
        (self.sync_block & 0x0F) * TUNNEL_SYNC_DIVIDER
    }

    /// The `sync_block` for an answered SYNC counter.
    #[must_use]
    pub const fn sync_block_for(sync_counter: u8) -> u8 {
        sync_counter / TUNNEL_SYNC_DIVIDER
    }

    pub fn encode(&self) -> Result<RawFrame, EncodeError> {
        let mut d = [0u8; 8];
        s::AIRSPEED.write_physical(&mut d, self.airspeed_mps)?;
        s::DYNAMIC_PRESSURE.write_physical(&mut d, self.dynamic_pressure_pa)?;
        s::STATIC_PRESSURE.write_physical(&mut d, self.static_pressure_pa)?;
        s::TEMPERATURE.write_physical(&mut d, self.temperature_k)?;
        s::AIRDATA_FAULT.write_bool(&mut d, self.airdata_fault);
        s::SYNC_BLOCK.write_physical(&mut d, f64::from(self.sync_block))?;
        Ok(DEF.frame(d))
    }

    pub fn decode(frame: &RawFrame) -> Result<Self, DecodeError> {
        let d = DEF.accept(frame)?;
        Ok(Self {
            airspeed_mps: s::AIRSPEED.read_physical(d),
            dynamic_pressure_pa: s::DYNAMIC_PRESSURE.read_physical(d),
            static_pressure_pa: s::STATIC_PRESSURE.read_physical(d),
            temperature_k: s::TEMPERATURE.read_physical(d),
            airdata_fault: s::AIRDATA_FAULT.read_bool(d),
            sync_block: s::SYNC_BLOCK.read_u8(d),
        })
    }

    pub fn visit_signals(&self, f: SignalVisitor<'_>) {
        f(&s::AIRSPEED, self.airspeed_mps);
        f(&s::DYNAMIC_PRESSURE, self.dynamic_pressure_pa);
        f(&s::STATIC_PRESSURE, self.static_pressure_pa);
        f(&s::TEMPERATURE, self.temperature_k);
        f(&s::AIRDATA_FAULT, f64::from(u8::from(self.airdata_fault)));
        f(&s::SYNC_BLOCK, f64::from(self.sync_block));
    }
}
