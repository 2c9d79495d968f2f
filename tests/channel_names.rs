//! One name per channel everywhere: the rig file's sensor channels, the DBC's DAQ value
//! signals and the session's channels (the same name with its SI unit appended) agree, so
//! an engineer reading a candump decode, a rig file, the monitor and a Foxglove plot sees the
//! same channel under the same name.

use gustrig_config::RigConfig;
use gustrig_control::CHANNELS;

/// The session channel's name without its unit suffix.
fn base(channel: &str) -> &str {
    ["_mps2", "_rad", "_m"]
        .iter()
        .find_map(|u| channel.strip_suffix(u))
        .unwrap_or(channel)
}

/// The DAQ messages' value signals (not their flags, counters or presence bits), in order.
fn dbc_daq_values() -> Vec<String> {
    let text = std::fs::read_to_string("firmware-interfaces/gustrig.dbc").expect("dbc");
    let mut out = Vec::new();
    let mut in_daq = false;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("BO_ ") {
            in_daq = rest.contains("DAQ_SAMPLE_");
            continue;
        }
        let Some(sig) = line.trim().strip_prefix("SG_ ") else {
            continue;
        };
        let name = sig.split_whitespace().next().unwrap_or_default();
        let flag = ["_saturated", "_fault", "_present"]
            .iter()
            .any(|s| name.ends_with(s));
        if in_daq && !flag && name != "sync_counter" {
            out.push(name.to_string());
        }
    }
    out
}

#[test]
fn the_rig_file_the_dbc_and_the_session_name_each_channel_alike() {
    let cfg = RigConfig::load(std::path::Path::new("rig-config/duke-hale.toml")).expect("rig");
    let session: Vec<&str> = CHANNELS.iter().map(|c| base(c)).collect();
    let rig: Vec<&str> = cfg
        .sensors
        .channel
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    let dbc = dbc_daq_values();
    assert_eq!(dbc, session, "DBC DAQ signals vs session channels");
    let mut rig_sorted = rig.clone();
    rig_sorted.sort_unstable();
    let mut session_sorted = session.clone();
    session_sorted.sort_unstable();
    assert_eq!(
        rig_sorted, session_sorted,
        "rig file channels vs session channels"
    );
    // The session's names carry their unit as the rig file states it.
    for c in &cfg.sensors.channel {
        let full = CHANNELS
            .iter()
            .find(|s| base(s) == c.name)
            .expect("a session channel");
        let suffix = &full[c.name.len()..];
        let unit = match suffix {
            "_mps2" => "m/s^2",
            "_rad" => "rad",
            "_m" => "m",
            other => panic!("{full}: unit suffix {other}"),
        };
        assert_eq!(c.unit.as_str(), unit, "{}: rig unit vs name {full}", c.name);
    }
}
