//! Pieces shared by the two DAQ sample frames: per-channel status bits and
//! the scalings of the transducer channels.

use crate::error::EncodeError;
use crate::messages::SignalVisitor;
use crate::signal::SignalDef;

/// Status bits the DAQ node sends with every channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChannelStatus {
    /// The ADC (or the conditioning amplifier) hit full scale during the
    /// sample; the value is a bound, not a measurement.
    pub saturated: bool,
    /// The node's self-test flags the sensor (open circuit, excitation lost);
    /// the value must not be used.
    pub fault: bool,
}

impl ChannelStatus {
    #[must_use]
    pub const fn is_ok(self) -> bool {
        !self.saturated && !self.fault
    }
}

/// Displacement transducer counts: 2 µm each, ±65.5 mm full scale.
pub(crate) const fn displacement(name: &'static str, start_bit: u8) -> SignalDef {
    i16_signal(name, start_bit, 2e-6, "m")
}

/// Accelerometer counts: 0.005 m/s² each, ±163.8 m/s² full scale.
pub(crate) const fn acceleration(name: &'static str, start_bit: u8) -> SignalDef {
    i16_signal(name, start_bit, 0.005, "m/s^2")
}

/// Gust-angle probe counts: 10 µrad each, ±0.328 rad full scale.
pub(crate) const fn angle(name: &'static str, start_bit: u8) -> SignalDef {
    i16_signal(name, start_bit, 1e-5, "rad")
}

const fn i16_signal(
    name: &'static str,
    start_bit: u8,
    factor: f64,
    unit: &'static str,
) -> SignalDef {
    SignalDef {
        name,
        start_bit,
        bit_len: 16,
        little_endian: true,
        signed: true,
        factor,
        offset: 0.0,
        min: -32768.0 * factor,
        max: 32767.0 * factor,
        unit,
    }
}

/// A measured value together with its two status bits.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Channel {
    pub value: SignalDef,
    pub saturated: SignalDef,
    pub fault: SignalDef,
}

impl Channel {
    pub fn write(
        &self,
        d: &mut [u8; 8],
        value: f64,
        status: ChannelStatus,
    ) -> Result<(), EncodeError> {
        self.value.write_physical(d, value)?;
        self.write_status(d, status);
        Ok(())
    }

    /// Clamps to full scale and reports that as saturation, which is what
    /// the ADC itself would have done; a NaN is reported as a fault.
    pub fn write_saturating(&self, d: &mut [u8; 8], value: f64, mut status: ChannelStatus) {
        let (raw, clipped) = self.value.physical_to_raw_saturating(value);
        self.value.write_raw(d, raw);
        status.saturated |= clipped;
        status.fault |= value.is_nan();
        self.write_status(d, status);
    }

    fn write_status(&self, d: &mut [u8; 8], status: ChannelStatus) {
        self.saturated.write_bool(d, status.saturated);
        self.fault.write_bool(d, status.fault);
    }

    pub fn read(&self, d: &[u8; 8]) -> (f64, ChannelStatus) {
        (
            self.value.read_physical(d),
            ChannelStatus {
                saturated: self.saturated.read_bool(d),
                fault: self.fault.read_bool(d),
            },
        )
    }

    pub fn visit(&self, f: SignalVisitor<'_>, value: f64, status: ChannelStatus) {
        f(&self.value, value);
        f(&self.saturated, f64::from(u8::from(status.saturated)));
        f(&self.fault, f64::from(u8::from(status.fault)));
    }
}
