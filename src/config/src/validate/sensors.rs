//! `[[sensors.channel]]` and the channels the model and the supervisor require.

use std::collections::BTreeSet;

use super::{Checker, LOOP_RATE_HZ, REQUIRED_CHANNELS, quoted};
use crate::schema::{RigConfig, SensorChannel};

impl RigConfig {
    pub(super) fn check_sensors(&self, c: &mut Checker) {
        let channels = &self.sensors.channel;
        let mut names = BTreeSet::new();
        for (i, ch) in channels.iter().enumerate() {
            let key = format!("sensors.channel[{i}]");
            if c.name(&format!("{key}.name"), &ch.name) && !names.insert(ch.name.as_str()) {
                c.push(
                    format!("{key}.name"),
                    quoted(&ch.name),
                    "a channel name used only once",
                );
            }
            check_channel(c, &key, ch);
        }
        for (name, kind) in REQUIRED_CHANNELS {
            match self.channel(name) {
                None => c.push(
                    "sensors.channel",
                    format!("(no channel named {name:?})"),
                    format!(
                        "a [[sensors.channel]] named {name:?} of kind {:?}",
                        kind.as_str()
                    ),
                ),
                Some(ch) if ch.kind != kind => {
                    let i = channels.iter().position(|x| x.name == name).unwrap_or(0);
                    c.push(
                        format!("sensors.channel[{i}].kind"),
                        quoted(ch.kind.as_str()),
                        format!("{:?} for the channel {name:?}", kind.as_str()),
                    );
                }
                Some(_) => {}
            }
        }
    }

    /// The first channel with that name.
    pub fn channel(&self, name: &str) -> Option<&SensorChannel> {
        self.sensors.channel.iter().find(|ch| ch.name == name)
    }
}

fn check_channel(c: &mut Checker, key: &str, ch: &SensorChannel) {
    let k = |field: &str| format!("{key}.{field}");
    c.range(
        &k("station"),
        ch.station,
        0.0,
        1.0,
        "a span fraction (root 0, tip 1)",
    );
    c.range(
        &k("chord_offset_m"),
        ch.chord_offset_m,
        -1.0,
        1.0,
        "an offset in metres",
    );
    let expected_unit = ch.kind.unit();
    if ch.unit != expected_unit {
        c.push(
            k("unit"),
            quoted(ch.unit.as_str()),
            format!(
                "{:?} for kind {:?}",
                expected_unit.as_str(),
                ch.kind.as_str()
            ),
        );
    }
    let unit = ch.unit.as_str();
    let fs_ok = c.positive(
        &k("full_scale"),
        ch.full_scale,
        1e6,
        &format!("a full scale in {unit}"),
    );
    if c.range(
        &k("noise_rms"),
        ch.noise_rms,
        0.0,
        1e6,
        &format!("a noise level in {unit}"),
    ) && fs_ok
        && ch.noise_rms >= ch.full_scale
    {
        c.push(
            k("noise_rms"),
            ch.noise_rms,
            format!("noise below the full scale ({})", ch.full_scale),
        );
    }
    if c.finite(&k("scale"), ch.scale) && ch.scale == 0.0 {
        c.push(k("scale"), ch.scale, "a non-zero calibration scale");
    }
    c.finite(&k("offset"), ch.offset);
    if ch.sample_rate_hz != LOOP_RATE_HZ {
        c.push(
            k("sample_rate_hz"),
            ch.sample_rate_hz,
            format!("{LOOP_RATE_HZ}: channels are sampled on the loop's SYNC"),
        );
    }
    let nyquist = f64::from(ch.sample_rate_hz) / 2.0;
    c.positive(
        &k("anti_alias_hz"),
        ch.anti_alias_hz,
        nyquist.max(f64::MIN_POSITIVE),
        "a filter corner in Hz up to Nyquist",
    );
}
