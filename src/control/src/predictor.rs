//! The live predictor: the aeroelastic model fed with the measured airspeed and the gust
//! reconstructed from the drive's cylinder angle and the generator calibration, producing a
//! predicted value per sensor channel for every tick, and residuals (measured − predicted).
//!
//! It consumes TickRecords off the real-time thread; the loop never waits for it.

use gustrig_model::{
    Flow, GustCalibration, GustInput, GustSignal, Model, ModelError, ModelParams, SampledGust,
};
use serde::Serialize;

use crate::TickRecord;

/// Gust samples kept: the model's steps of 64 ticks at 2048 Hz, so that a run of missed
/// periods that long is still fed from its start.
const GUST_SAMPLES: usize = 64 * 8;

/// Model channels compared with the DAQ channels 0..5 (root, mid, tip, lag, body).
pub const PREDICTED_CHANNELS: usize = 5;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Prediction {
    pub tick: u64,
    pub predicted: [f64; PREDICTED_CHANNELS],
    pub residual: [f64; PREDICTED_CHANNELS],
    pub gust_angle_rad: f64,
    /// Set by the runner when this prediction arrived after its tick had been logged.
    pub late: bool,
}

#[derive(Debug, Clone)]
pub struct Predictor {
    model: Model,
    cal: GustCalibration,
    ratio: f64,
    last_angle: Option<f64>,
    unwrapped_rad: f64,
    airspeed_mps: f64,
    last_alpha: f64,
    /// When the last tick's samples were taken, s, and the calibrated amplitudes then.
    last_t: Option<f64>,
    amplitudes_rad: (f64, f64),
    /// The model configurations of the plan (support, root pitch), the one each segment runs
    /// at, and the one in force: a hardware change between points is followed by the model.
    configs: Vec<(ModelParams, f64)>,
    per_segment: Vec<usize>,
    current: usize,
}

impl Predictor {
    /// `params` are the predictor's model parameters for the planned support; `ratio` maps
    /// the cylinder angle to the gust phase (two gust cycles per revolution).
    pub fn new(
        params: ModelParams,
        cal: GustCalibration,
        ratio: f64,
        theta0_rad: f64,
    ) -> Result<Self, ModelError> {
        let gust = GustInput::uniform(GustSignal::Sampled(SampledGust::with_capacity(
            GUST_SAMPLES,
        )));
        let model = Model::new(
            params,
            Flow {
                airspeed_mps: 0.0,
                theta0_rad,
            },
            gust,
        )?;
        Ok(Self {
            model,
            cal,
            ratio,
            last_angle: None,
            unwrapped_rad: 0.0,
            airspeed_mps: 0.0,
            last_alpha: 0.0,
            last_t: None,
            amplitudes_rad: (0.0, 0.0),
            configs: Vec::new(),
            per_segment: Vec::new(),
            current: 0,
        })
    }

    /// The plan's configurations (`configs[0]` must be the one given to `new`) and, per
    /// segment, the index of the one it runs at.
    #[must_use]
    pub fn with_schedule(
        mut self,
        configs: Vec<(ModelParams, f64)>,
        per_segment: Vec<usize>,
    ) -> Self {
        self.configs = configs;
        self.per_segment = per_segment;
        self.current = 0;
        self
    }

    /// A hardware change (support, root pitch): the model starts again from the new
    /// configuration's static equilibrium at the current airspeed, at the same time.
    fn reconfigure(&mut self, k: usize) -> Result<(), ModelError> {
        let Some((params, theta0_rad)) = self.configs.get(k).cloned() else {
            return Ok(());
        };
        let t = self.model.time_s();
        let mut gust = SampledGust::with_capacity(GUST_SAMPLES);
        gust.push(t, self.last_alpha)?;
        let mut model = Model::new(
            params,
            Flow {
                airspeed_mps: self.airspeed_mps,
                theta0_rad,
            },
            GustInput::uniform(GustSignal::Sampled(gust)),
        )?;
        let eq = gustrig_model::static_equilibrium(&model)?;
        model.set_state(&eq.state)?;
        model.set_step_count(self.model.steps());
        self.model = model;
        self.current = k;
        Ok(())
    }

    /// Gust angle the generator makes at this tick: calibrated amplitudes at the measured
    /// airspeed and gust frequency, phase from the cylinder angle (paper Eq. 10, dphi = 0).
    /// The angle is reported in [0, 2 pi): it is unwrapped by the whole turns that make the
    /// advance closest to what the measured speed predicts over the time since the last
    /// sample, which is the shortest way round for consecutive ticks and stays right across
    /// missed periods. Returns the gust angle and the previous sample's unwrapped angle.
    fn gust_angle(&mut self, rec: &TickRecord, t: f64) -> (f64, f64) {
        let a = rec.cylinder_angle_rad;
        let before = self.unwrapped_rad;
        if let (Some(prev), Some(tp)) = (self.last_angle, self.last_t) {
            let expected = std::f64::consts::TAU * rec.drive_speed_rev_per_s.abs() * (t - tp);
            let d = a - prev;
            let turns = ((expected - d) / std::f64::consts::TAU).round();
            self.unwrapped_rad += if turns == 0.0 {
                d
            } else {
                d + std::f64::consts::TAU * turns
            };
        } else {
            self.unwrapped_rad = a;
        }
        self.last_angle = Some(a);
        let f = rec.drive_speed_rev_per_s.abs() * self.ratio;
        if f < 1e-3 {
            self.amplitudes_rad = (0.0, 0.0);
            return (0.0, before);
        }
        self.amplitudes_rad = self.cal.amplitudes_rad(rec.airspeed_mps, f);
        (self.alpha_at(self.unwrapped_rad), before)
    }

    fn alpha_at(&self, unwrapped_rad: f64) -> f64 {
        let (a1, a2) = self.amplitudes_rad;
        let phase = self.ratio * unwrapped_rad;
        a1 * phase.sin() + a2 * (2.0 * phase).sin()
    }

    /// Advances the model over one tick and returns the prediction aligned with it, the
    /// tick's samples taken at `rec.time_ns` (the virtual clock: tick × period).
    pub fn on_tick(&mut self, rec: &TickRecord) -> Result<Prediction, ModelError> {
        self.on_tick_at(rec, rec.time_ns)
    }

    /// As `on_tick`, with the tick's samples taken at `sample_time_ns` (the real clock: when
    /// the tick's SYNC went out). Missed periods and jitter then move the model's time with
    /// the cylinder's measured angle instead of shifting the gust's phase and frequency.
    pub fn on_tick_at(
        &mut self,
        rec: &TickRecord,
        sample_time_ns: u64,
    ) -> Result<Prediction, ModelError> {
        let t = sample_time_ns as f64 * 1e-9;
        if let Some(&k) = self.per_segment.get(rec.segment as usize)
            && k != self.current
        {
            self.reconfigure(k)?;
        }
        let (alpha, before) = self.gust_angle(rec, t);
        // Between two samples the cylinder turned at the speed it did, so the gust there is
        // the harmonic at the phase advancing linearly between the two angles, fed at the
        // model's own step: a chord between 256 Hz samples would lose sinc²(f / 256 Hz) of the
        // amplitude (3.1 % at 25 Hz, the wing's main resonance), against 0.05 % at the
        // model's 2048 Hz (as the virtual rig's truth plant is fed). Across missed periods
        // the same: the cylinder kept turning.
        if let Some(tp) = self.last_t {
            let after = self.unwrapped_rad;
            let dt = self.model.dt_s();
            let mut ti = tp + dt;
            while ti < t - 0.5 * dt {
                let u = before + (after - before) * (ti - tp) / (t - tp);
                let a = self.alpha_at(u);
                if let GustSignal::Sampled(s) = &mut self.model.gust_mut().signal {
                    s.push(ti, a)?;
                }
                ti += dt;
            }
        }
        self.last_t = Some(t);
        self.last_alpha = alpha;
        if let GustSignal::Sampled(s) = &mut self.model.gust_mut().signal {
            s.push(t, alpha)?;
        }
        if (rec.airspeed_mps - self.airspeed_mps).abs() > 0.05 {
            self.airspeed_mps = rec.airspeed_mps.max(0.0);
            let mut flow = self.model.flow();
            flow.airspeed_mps = self.airspeed_mps;
            self.model.set_flow(flow)?;
        }
        // One tick's steps normally; after missed periods, as many as the time that passed.
        while self.model.time_s() + 1e-12 < t {
            self.model.step()?;
        }
        let o = self.model.outputs();
        let predicted = [
            o.root_displacement_m,
            o.midspan_flap_accel_mps2,
            o.tip_flap_accel_mps2,
            o.tip_lag_accel_mps2,
            o.body_flap_accel_mps2,
        ];
        let mut residual = [0.0; PREDICTED_CHANNELS];
        for (i, r) in residual.iter_mut().enumerate() {
            let measured = rec.values.get(i).copied().unwrap_or(0.0);
            *r = measured - predicted[i];
        }
        Ok(Prediction {
            tick: rec.tick,
            predicted,
            residual,
            gust_angle_rad: alpha,
            late: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gustrig_model::gust::CalibrationCurve;

    /// The cylinder turning at 6.25 rev/s (12.5 Hz of gust at two cycles per turn), sampled
    /// at 256 Hz: between two ticks the model must see the harmonic itself, not the chord.
    #[test]
    fn between_ticks_the_model_sees_the_harmonic_not_a_chord() {
        let (a1, rev_per_s) = (0.02, 6.25);
        let cal = GustCalibration {
            curves: vec![CalibrationCurve {
                airspeed_mps: 18.5,
                frequency_hz: vec![0.0, 50.0],
                a1_rad: vec![a1, a1],
                a2_rad: vec![0.0, 0.0],
            }],
        };
        let mut p = Predictor::new(ModelParams::duke_hale(), cal, 2.0, 0.0).expect("predictor");
        let tick_ns = crate::step::TICK_NS;
        for k in 0..3u64 {
            let t = (k * tick_ns) as f64 * 1e-9;
            let rec = TickRecord {
                tick: k,
                time_ns: k * tick_ns,
                airspeed_mps: 18.5,
                drive_speed_rev_per_s: rev_per_s,
                cylinder_angle_rad: (std::f64::consts::TAU * rev_per_s * t)
                    .rem_euclid(std::f64::consts::TAU),
                ..TickRecord::default()
            };
            p.on_tick(&rec).expect("tick");
        }
        // Mid-way between ticks 1 and 2 the chord would sit below the sine by 1 - cos(π f T).
        let t = 1.5 * tick_ns as f64 * 1e-9;
        let exact = a1 * (2.0 * std::f64::consts::TAU * rev_per_s * t).sin();
        let GustSignal::Sampled(s) = &p.model.gust_mut().signal else {
            panic!("the predictor feeds samples");
        };
        let (fed, _) = s.eval(t);
        assert!(
            (fed - exact).abs() < 2e-4 * a1,
            "fed {fed} vs the harmonic {exact}"
        );
    }
}
