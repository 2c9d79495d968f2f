//! Turns the stream of tick records and predictions into the operator's [`LiveStatus`]:
//! one-second RMS per channel (measured and predicted), the current point, progress and ETA.
//! Runs on the run's consumer thread; the buffers are sized once.

use gustrig_control::predictor::Prediction;
use gustrig_control::{N_CHANNELS, Phase, SupervisorState, TestPlan, TickRecord};

use crate::live::LiveStatus;

/// One second at 256 Hz.
const WINDOW: usize = 256;

#[derive(Debug, Clone)]
struct Ring {
    buf: Vec<[f64; N_CHANNELS]>,
    next: usize,
    len: usize,
}

impl Ring {
    fn new() -> Self {
        Self {
            buf: vec![[0.0; N_CHANNELS]; WINDOW],
            next: 0,
            len: 0,
        }
    }

    fn push(&mut self, v: [f64; N_CHANNELS]) {
        self.buf[self.next] = v;
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
    }

    /// RMS about the window's mean, per channel; NaN where any sample is NaN or none exist.
    fn rms(&self) -> [f64; N_CHANNELS] {
        let mut out = [f64::NAN; N_CHANNELS];
        if self.len == 0 {
            return out;
        }
        let n = self.len as f64;
        for (c, o) in out.iter_mut().enumerate() {
            let vals = self.buf[..self.len].iter().map(|v| v[c]);
            let mean = vals.clone().sum::<f64>() / n;
            *o = (vals.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
        }
        out
    }
}

#[derive(Debug, Clone)]
pub struct LiveTracker {
    labels: Vec<String>,
    /// Nominal ticks of each segment and of all segments after it.
    nominal_ticks: Vec<u64>,
    remaining_after: Vec<u64>,
    total_ticks: u64,
    segment: Option<u32>,
    segment_start_tick: u64,
    measured: Ring,
    predicted: Ring,
    status: LiveStatus,
}

fn state_name(s: SupervisorState) -> String {
    format!("{s:?}")
}

fn phase_name(p: Phase) -> String {
    format!("{p:?}")
}

impl LiveTracker {
    #[must_use]
    pub fn new(plan: &TestPlan) -> Self {
        let nominal: Vec<u64> = plan
            .segments
            .iter()
            .map(|s| s.settle_ticks + s.record_ticks)
            .collect();
        let mut remaining_after = vec![0; nominal.len()];
        let mut acc = 0;
        for i in (0..nominal.len()).rev() {
            remaining_after[i] = acc;
            acc += nominal[i];
        }
        let status = LiveStatus {
            segments: u32::try_from(nominal.len()).unwrap_or(u32::MAX),
            ..LiveStatus::default()
        };
        Self {
            labels: plan.segments.iter().map(|s| s.label.clone()).collect(),
            nominal_ticks: nominal,
            remaining_after,
            total_ticks: acc,
            segment: None,
            segment_start_tick: 0,
            measured: Ring::new(),
            predicted: Ring::new(),
            status,
        }
    }

    pub fn on_tick(&mut self, rec: &TickRecord, pred: Option<&Prediction>) -> &LiveStatus {
        let s = &mut self.status;
        s.tick = rec.tick;
        s.time_ns = rec.time_ns;
        s.values = rec.values;
        s.airspeed_mps = rec.airspeed_mps;
        s.target_airspeed_mps = rec.target_airspeed_mps;
        s.gust_frequency_hz = rec.gust_frequency_hz;
        s.recording = u8::from(rec.recording);
        // A clearance holding on disagreeing estimates waits for the operator as a prompt does.
        s.prompt_waiting = u8::from(
            rec.phase == Phase::Prompt
                || (rec.phase == Phase::Verdict && rec.state == SupervisorState::Holding),
        );
        s.set_state(&state_name(rec.state));
        s.set_phase(&phase_name(rec.phase));
        match rec.trip {
            Some(t) => s.set_trip(&t.describe()),
            None => s.set_trip(""),
        }
        self.measured.push(rec.values);
        if let Some(p) = pred {
            let mut v = [f64::NAN; N_CHANNELS];
            v[..p.predicted.len()].copy_from_slice(&p.predicted);
            s.predicted = v;
            self.predicted.push(v);
        }
        s.rms_1s = self.measured.rms();
        s.predicted_rms_1s = self.predicted.rms();

        let running = matches!(
            rec.state,
            SupervisorState::Running | SupervisorState::Holding
        );
        if running && self.segment != Some(rec.segment) {
            self.segment = Some(rec.segment);
            self.segment_start_tick = rec.tick;
        }
        let i = rec.segment as usize;
        s.segment = rec.segment;
        s.set_label(self.labels.get(i).map_or("", String::as_str));
        let (done, left) = match (self.segment, self.nominal_ticks.get(i)) {
            (Some(_), Some(&nominal)) => {
                let in_seg = (rec.tick - self.segment_start_tick).min(nominal);
                let before = self.total_ticks - self.remaining_after[i] - nominal;
                (before + in_seg, self.remaining_after[i] + nominal - in_seg)
            }
            _ => (0, self.total_ticks),
        };
        if rec.state == SupervisorState::Complete {
            s.progress = 1.0;
            s.eta_s = 0.0;
        } else {
            s.progress = done as f64 / self.total_ticks.max(1) as f64;
            s.eta_s = left as f64 / 256.0;
        }
        &self.status
    }

    /// A clearance step was analysed: its estimates and decision go into the status.
    pub fn on_clearance(&mut self, o: &crate::clearance_live::StepOutcome) {
        let s = &mut self.status;
        let r = &o.report;
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        s.clearance_step = r.step;
        s.clearance_airspeed_mps = r.airspeed_mps;
        s.clearance_predicted_mps = nan(r.predicted_flutter_speed_mps);
        s.clearance_lower_mps = nan(r.predicted_flutter_speed_lower_mps);
        s.clearance_trend_mps = nan(r.damping_trend_flutter_speed_mps);
        s.clearance_model_mps = nan(r.model_flutter_speed_mps);
        s.clearance_limit_mps = nan(r.decision.speed_limit_mps);
        let u = r.model_update.as_ref();
        s.clearance_updated_mps = nan(u.and_then(|u| u.flutter_speed_mps));
        s.clearance_updated_lower_mps = nan(u.and_then(|u| u.flutter_speed_lower_mps));
        s.clearance_min_damping_ratio = r
            .modes
            .iter()
            .map(|m| m.damping_ratio)
            .fold(f64::NAN, f64::min);
        s.set_clearance_decision(&r.decision.reason);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_rms_is_about_the_mean() {
        let mut r = Ring::new();
        for i in 0..512 {
            let v = if i % 2 == 0 { 3.0 } else { 1.0 };
            r.push([v; N_CHANNELS]);
        }
        let rms = r.rms();
        assert!((rms[0] - 1.0).abs() < 1e-12, "{rms:?}");
    }
}
