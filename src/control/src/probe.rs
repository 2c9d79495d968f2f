//! Which gust-probe samples a calibration may use, one rule for `calibrate gust` and the
//! report's calibration check: the probe's sample answers the same SYNC as the cylinder
//! angle it is fitted against (a late frame is another angle's), and only the dwell's own
//! frequency counts (the ramp onto it is another gust).

use crate::record::TickRecord;

/// The gust probe's channel in [`TickRecord::values`] (`record::CHANNELS` order).
pub const PROBE_CHANNEL: usize = 5;

/// A dwell's gust frequency may wander this far (relative) and its samples still count.
pub const DWELL_FREQUENCY_TOLERANCE: f64 = 0.02;

/// One probe sample against the cylinder's angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeSample {
    pub cylinder_angle_rad: f64,
    pub probe_rad: f64,
    pub airspeed_mps: f64,
    pub gust_frequency_hz: f64,
}

impl ProbeSample {
    /// The recording tick's probe sample, when it is fresh (at most one tick old) and both
    /// angles are numbers, with a turning cylinder.
    pub fn of(r: &TickRecord) -> Option<Self> {
        let probe_rad = r.values[PROBE_CHANNEL];
        (r.recording
            && r.gust_frequency_hz > 0.0
            && r.sample_age_ticks[PROBE_CHANNEL] <= 1
            && probe_rad.is_finite()
            && r.cylinder_angle_rad.is_finite())
        .then_some(Self {
            cylinder_angle_rad: r.cylinder_angle_rad,
            probe_rad,
            airspeed_mps: r.airspeed_mps,
            gust_frequency_hz: r.gust_frequency_hz,
        })
    }

    /// Whether the sample was taken at the dwell's frequency.
    pub fn at_dwell(&self, dwell_hz: f64) -> bool {
        (self.gust_frequency_hz - dwell_hz).abs() <= DWELL_FREQUENCY_TOLERANCE * dwell_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> TickRecord {
        let mut values = [0.0; crate::record::N_CHANNELS];
        values[PROBE_CHANNEL] = 0.02;
        let mut sample_age_ticks = [0; crate::record::N_CHANNELS];
        sample_age_ticks[PROBE_CHANNEL] = 1;
        TickRecord {
            recording: true,
            gust_frequency_hz: 12.5,
            cylinder_angle_rad: 1.0,
            airspeed_mps: 18.5,
            values,
            sample_age_ticks,
            ..TickRecord::default()
        }
    }

    #[test]
    fn fresh_samples_at_the_dwell_count_and_stale_or_off_dwell_ones_do_not() {
        let s = ProbeSample::of(&record()).expect("a fresh sample");
        assert_eq!(s.probe_rad, 0.02);
        assert!(s.at_dwell(12.5) && s.at_dwell(12.5 * 1.019));
        assert!(!s.at_dwell(12.5 * 1.03));
        let mut stale = record();
        stale.sample_age_ticks[PROBE_CHANNEL] = 2;
        assert!(ProbeSample::of(&stale).is_none());
        let mut idle = record();
        idle.recording = false;
        assert!(ProbeSample::of(&idle).is_none());
        let mut still = record();
        still.gust_frequency_hz = 0.0;
        assert!(ProbeSample::of(&still).is_none());
        let mut lost = record();
        lost.values[PROBE_CHANNEL] = f64::NAN;
        assert!(ProbeSample::of(&lost).is_none());
    }
}
