//! Bus-load budget from the message table.
//!
//! Uses the worst-case classic-frame length so that the budget holds for any
//! payload, whatever its bit pattern does to stuffing.

use crate::table::MessageDef;
use crate::timing::{BITRATE_BPS, SYNC_RATE_HZ};

/// Bits on the wire for one classic 11-bit data frame with `dlc` bytes,
/// including worst-case stuff bits and the 3-bit interframe space:
/// 47 fixed bits + payload + one stuff bit per 4 bits of the 34 + 8·dlc
/// stuffable bits after the first.
#[must_use]
pub const fn frame_bits_worst_case(dlc: u8) -> u32 {
    let payload = 8 * dlc as u32;
    47 + payload + (34 + payload - 1) / 4
}

/// Worst-case bits per second that one message puts on the bus.
#[must_use]
pub fn message_bits_per_second(m: &MessageDef) -> f64 {
    f64::from(frame_bits_worst_case(m.dlc)) * m.timing.frames_per_second()
}

/// Worst-case share of the bit rate used by `messages`, 0..1.
#[must_use]
pub fn bus_load(messages: &[MessageDef]) -> f64 {
    let bits: f64 = messages.iter().map(message_bits_per_second).sum();
    bits / f64::from(BITRATE_BPS)
}

/// Worst-case bits of the messages sent in one SYNC period that carries
/// everything (every-SYNC traffic plus the tunnel frame); must fit well inside
/// the period so all answers arrive before the next SYNC.
#[must_use]
pub fn busiest_sync_period_bits(messages: &[MessageDef]) -> u32 {
    use crate::table::Timing;
    messages
        .iter()
        .filter(|m| matches!(m.timing, Timing::EverySync | Timing::EveryNthSync(_)))
        .map(|m| frame_bits_worst_case(m.dlc))
        .sum()
}

/// Bit times available in one SYNC period.
#[must_use]
pub const fn sync_period_bits() -> u32 {
    BITRATE_BPS / SYNC_RATE_HZ
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::MESSAGES;

    #[test]
    fn frame_lengths_match_formula() {
        assert_eq!(frame_bits_worst_case(0), 55);
        assert_eq!(frame_bits_worst_case(1), 65);
        assert_eq!(frame_bits_worst_case(2), 75);
        assert_eq!(frame_bits_worst_case(4), 95);
        assert_eq!(frame_bits_worst_case(8), 135);
    }

    // The README's budget table quotes these numbers.
    #[test]
    fn budget_stays_under_half_the_bus() {
        let total: f64 = MESSAGES.iter().map(message_bits_per_second).sum();
        assert!((total - 150_800.0).abs() < 1e-6, "total {total} bit/s");
        let load = bus_load(MESSAGES);
        assert!(load < 0.5, "bus load {load}");
        assert!((load - 0.1508).abs() < 1e-9);
    }

    #[test]
    fn one_sync_period_fits() {
        let bits = busiest_sync_period_bits(MESSAGES);
        assert_eq!(bits, 700);
        assert_eq!(sync_period_bits(), 3906);
        assert!(bits * 2 < sync_period_bits());
    }
}
