//! The DAQ node (README "DAQ node (0x10)"): six channels sampled at SYNC
//! reception through the transducer chain
//! truth → analogue anti-alias low-pass (stepped exactly per plant step) → calibration → noise →
//! amplifier full scale → ADC counts (the frame scaling).

use gustrig_config::{RigConfig, SensorChannel, SensorKind};
use gustrig_frames::{ChannelStatus, DaqSampleA, DaqSampleB};

use crate::filter::{Gauss, LowPass2};
use crate::plant::Truth;

/// Frame slots in wire order: A carries 0..3, B carries 3..6.
const SLOTS: [&str; 6] = [
    "root_displacement",
    "midspan_flap_accel",
    "tip_flap_accel",
    "tip_lag_accel",
    "body_flap_accel",
    "gust_angle",
];
const GUST_SLOT: usize = 5;

/// Per-sample fault overrides for one channel.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ChannelFaults {
    pub stuck: bool,
    pub saturate: bool,
    /// Extra noise rms in the channel's unit.
    pub extra_noise: f64,
}

#[derive(Debug, Clone)]
struct Channel {
    cfg: Option<SensorChannel>,
    filter: LowPass2,
    stuck_at: Option<f64>,
}

impl Channel {
    fn truth(slot: usize, t: &Truth) -> f64 {
        match slot {
            0 => t.outputs.root_displacement_m,
            1 => t.outputs.midspan_flap_accel_mps2,
            2 => t.outputs.tip_flap_accel_mps2,
            3 => t.outputs.tip_lag_accel_mps2,
            4 => t.outputs.body_flap_accel_mps2,
            _ => t.gust_angle_rad,
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Daq {
    channels: Vec<Channel>,
    noise: Gauss,
}

impl Daq {
    pub fn new(cfg: &RigConfig, plant_rate_hz: f64, seed: u64) -> Self {
        let channels = SLOTS
            .iter()
            .enumerate()
            .map(|(slot, name)| {
                // The gust probe is found by kind so it may carry any name.
                let c = if slot == GUST_SLOT {
                    cfg.sensors
                        .channel
                        .iter()
                        .find(|c| c.kind == SensorKind::GustProbe)
                } else {
                    cfg.channel(name)
                };
                Channel {
                    filter: LowPass2::new(c.map_or(0.0, |c| c.anti_alias_hz), plant_rate_hz),
                    cfg: c.cloned(),
                    stuck_at: None,
                }
            })
            .collect();
        Self {
            channels,
            noise: Gauss::new(seed),
        }
    }

    /// Config name of the sensor in each slot, for fault targeting.
    pub fn channel_name(&self, slot: usize) -> Option<&str> {
        self.channels
            .get(slot)
            .and_then(|c| c.cfg.as_ref())
            .map(|c| c.name.as_str())
    }

    pub const SLOT_COUNT: usize = SLOTS.len();

    /// Runs the anti-alias filters on one plant step of truth.
    pub fn filter_step(&mut self, t: &Truth) {
        for (slot, ch) in self.channels.iter_mut().enumerate() {
            ch.filter.step(Channel::truth(slot, t));
        }
    }

    pub fn filtered(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.channels[i].filter.output())
    }

    /// After a reboot the filters restart cold.
    pub fn reboot(&mut self, plant_rate_hz: f64) {
        for ch in &mut self.channels {
            ch.filter = LowPass2::new(
                ch.cfg.as_ref().map_or(0.0, |c| c.anti_alias_hz),
                plant_rate_hz,
            );
            ch.stuck_at = None;
        }
    }

    fn read(&mut self, slot: usize, f: ChannelFaults) -> (f64, ChannelStatus) {
        // One draw per channel per sample, fitted or not, so faults and
        // missing channels never shift the other channels' noise.
        let z = self.noise.next();
        let ch = &mut self.channels[slot];
        let Some(cfg) = &ch.cfg else {
            // Not fitted: 0 counts and flagged, except the optional gust
            // probe whose absence is signalled by `gust_probe_present`.
            let status = ChannelStatus {
                saturated: false,
                fault: slot != GUST_SLOT,
            };
            return (0.0, status);
        };
        let mut status = ChannelStatus::default();
        // The node sends the transducer's reading; the controller applies
        // calibrated = scale * raw + offset to get back to physics.
        let raw = (ch.filter.output() - cfg.offset) / cfg.scale;
        let sigma = (cfg.noise_rms * cfg.noise_rms + f.extra_noise * f.extra_noise).sqrt();
        let mut v = raw + sigma * z;
        if f.stuck {
            v = *ch.stuck_at.get_or_insert(v);
            // The node's self-test sees the flat line.
            status.fault = true;
        } else {
            ch.stuck_at = None;
        }
        if f.saturate {
            v = cfg.full_scale;
        }
        if v.abs() >= cfg.full_scale {
            v = v.clamp(-cfg.full_scale, cfg.full_scale);
            status.saturated = true;
        }
        (v, status)
    }

    /// Samples all six channels for one SYNC.
    pub fn sample(
        &mut self,
        sync_counter: u8,
        faults: &[ChannelFaults; 6],
    ) -> (DaqSampleA, DaqSampleB) {
        let r: Vec<(f64, ChannelStatus)> =
            (0..SLOTS.len()).map(|s| self.read(s, faults[s])).collect();
        let a = DaqSampleA {
            sync_counter,
            root_displacement_m: r[0].0,
            root_displacement_status: r[0].1,
            midspan_flap_accel_mps2: r[1].0,
            midspan_flap_accel_status: r[1].1,
            tip_flap_accel_mps2: r[2].0,
            tip_flap_accel_status: r[2].1,
        };
        let present = self.channels[GUST_SLOT].cfg.is_some();
        let b = DaqSampleB {
            sync_counter,
            tip_lag_accel_mps2: r[3].0,
            tip_lag_accel_status: r[3].1,
            body_flap_accel_mps2: r[4].0,
            body_flap_accel_status: r[4].1,
            gust_angle_rad: r[5].0,
            gust_angle_status: r[5].1,
            gust_probe_present: present,
        };
        (a, b)
    }
}
