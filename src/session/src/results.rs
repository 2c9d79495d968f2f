//! Per-segment results: measured and predicted RMS per channel over the record window, and
//! their ratio, as reported at the end of each test point.

use gustrig_control::TickRecord;
use gustrig_control::predictor::{PREDICTED_CHANNELS, Prediction};
use gustrig_control::record::CHANNELS;
use serde::Serialize;

#[derive(Debug, Clone, Default)]
struct Acc {
    n: u64,
    sum: [f64; PREDICTED_CHANNELS],
    sum2: [f64; PREDICTED_CHANNELS],
    psum: [f64; PREDICTED_CHANNELS],
    psum2: [f64; PREDICTED_CHANNELS],
}

impl Acc {
    fn add(&mut self, m: &[f64], p: &[f64; PREDICTED_CHANNELS]) {
        self.n += 1;
        for i in 0..PREDICTED_CHANNELS {
            self.sum[i] += m[i];
            self.sum2[i] += m[i] * m[i];
            self.psum[i] += p[i];
            self.psum2[i] += p[i] * p[i];
        }
    }
    /// RMS about the record mean (the oscillation, as in the paper).
    fn rms(n: u64, s: f64, s2: f64) -> f64 {
        if n == 0 {
            return 0.0;
        }
        let nf = n as f64;
        (s2 / nf - (s / nf).powi(2)).max(0.0).sqrt()
    }
}

#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct ChannelResult {
    /// The channel's name, unit-suffixed as in the rig file (e.g. `tip_flap_accel_mps2`).
    pub channel: &'static str,
    /// RMS about the record's mean, in the channel's unit.
    pub measured_rms: f64,
    pub predicted_rms: f64,
    /// measured_rms / predicted_rms; null where the prediction's RMS is zero.
    pub ratio: Option<f64>,
}

/// One `/controller/point_results` message: a plan point's RMS over its record, measured and
/// predicted, per channel (SI units).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct PointResult {
    pub segment: u32,
    pub label: String,
    /// Ticks in the record.
    pub samples: u64,
    pub gust_frequency_hz: f64,
    pub airspeed_mps: f64,
    pub channels: Vec<ChannelResult>,
}

#[derive(Debug, Default)]
pub struct Results {
    current: Option<(u32, Acc, f64, f64)>,
    pub done: Vec<PointResult>,
}

impl Results {
    pub fn on_tick(&mut self, rec: &TickRecord, pred: Option<&Prediction>) {
        if !rec.recording {
            return;
        }
        let p = pred
            .map(|p| p.predicted)
            .unwrap_or([0.0; PREDICTED_CHANNELS]);
        let e = self
            .current
            .get_or_insert((rec.segment, Acc::default(), 0.0, 0.0));
        e.1.add(&rec.values[..PREDICTED_CHANNELS], &p);
        e.2 += rec.gust_frequency_hz;
        e.3 += rec.airspeed_mps;
    }

    pub fn finish_segment(&mut self, segment: u32, label: &str) -> Option<&PointResult> {
        let (seg, acc, fsum, usum) = self.current.take()?;
        if seg != segment {
            return None;
        }
        let n = acc.n.max(1) as f64;
        let channels = (0..PREDICTED_CHANNELS)
            .map(|i| {
                let m = Acc::rms(acc.n, acc.sum[i], acc.sum2[i]);
                let p = Acc::rms(acc.n, acc.psum[i], acc.psum2[i]);
                ChannelResult {
                    channel: CHANNELS[i],
                    measured_rms: m,
                    predicted_rms: p,
                    ratio: (p > 0.0).then(|| m / p),
                }
            })
            .collect();
        self.done.push(PointResult {
            segment,
            label: label.to_string(),
            samples: acc.n,
            gust_frequency_hz: fsum / n,
            airspeed_mps: usum / n,
            channels,
        });
        self.done.last()
    }

    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{:<34} {:>8} | {:>22} | {:>22} | {:>22} | {:>22}\n",
            "point",
            "f_gust",
            "root_disp_m meas/pred",
            "mid_accel meas/pred",
            "tip_accel meas/pred",
            "lag_accel meas/pred"
        ));
        for r in &self.done {
            s.push_str(&format!("{:<34} {:>8.3}", r.label, r.gust_frequency_hz));
            for c in r.channels.iter().take(4) {
                s.push_str(&format!(
                    " | {:>10.3e}/{:<11.3e}",
                    c.measured_rms, c.predicted_rms
                ));
            }
            s.push('\n');
        }
        s
    }
}
