//! Parses `--gust KIND:key=value,...` into a gust signal, naming the offending key on error.

use std::collections::BTreeMap;

use anyhow::{Result, anyhow, bail};
use gustrig_model::{GustCalibration, GustSignal};

fn fields(spec: &str) -> Result<(String, BTreeMap<String, f64>)> {
    let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
    let mut map = BTreeMap::new();
    for item in rest.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) = item
            .split_once('=')
            .ok_or_else(|| anyhow!("--gust: `{item}` is not key=value"))?;
        let val: f64 = v
            .trim()
            .parse()
            .map_err(|_| anyhow!("--gust: {k} = `{v}`: expected a number"))?;
        if !val.is_finite() {
            bail!("--gust: {k} = {v}: expected a finite number");
        }
        if map.insert(k.trim().to_string(), val).is_some() {
            bail!("--gust: {k} given twice");
        }
    }
    Ok((kind.trim().to_string(), map))
}

fn take(map: &mut BTreeMap<String, f64>, key: &str, default: Option<f64>) -> Result<f64> {
    match map.remove(key) {
        Some(v) => Ok(v),
        None => default.ok_or_else(|| anyhow!("--gust: missing key {key}")),
    }
}

fn no_leftovers(kind: &str, map: &BTreeMap<String, f64>, allowed: &str) -> Result<()> {
    if let Some(k) = map.keys().next() {
        bail!("--gust {kind}: unknown key {k} (expected {allowed})");
    }
    Ok(())
}

/// `harmonic:f-hz=12.5,a1-deg=1.26,a2-deg=0.2[,phase2-deg=0]`,
/// `sweep:f1-hz=0,f2-hz=40,period-s=4,amp-deg=1` (or c0-deg..c4-deg per s^i for the envelope),
/// `calibrated:f-hz=12.5` (amplitudes from the rig's gust-generator calibration), `none`.
pub fn parse(spec: &str, cal: &GustCalibration, airspeed_mps: f64) -> Result<GustSignal> {
    let (kind, mut m) = fields(spec)?;
    let sig = match kind.as_str() {
        "none" => GustSignal::None,
        "harmonic" => {
            let f = take(&mut m, "f-hz", None)?;
            let a1 = take(&mut m, "a1-deg", None)?;
            let a2 = take(&mut m, "a2-deg", Some(0.0))?;
            let ph = take(&mut m, "phase2-deg", Some(0.0))?;
            no_leftovers("harmonic", &m, "f-hz, a1-deg, a2-deg, phase2-deg")?;
            GustSignal::Harmonic {
                frequency_hz: f,
                a1_rad: a1.to_radians(),
                a2_rad: a2.to_radians(),
                phase2_rad: ph.to_radians(),
            }
        }
        "calibrated" => {
            let f = take(&mut m, "f-hz", None)?;
            no_leftovers("calibrated", &m, "f-hz")?;
            GustSignal::calibrated_harmonic(cal, airspeed_mps, f)
        }
        "sweep" => {
            let f1 = take(&mut m, "f1-hz", Some(0.0))?;
            let f2 = take(&mut m, "f2-hz", Some(40.0))?;
            let period = take(&mut m, "period-s", Some(4.0))?;
            let amp = take(&mut m, "amp-deg", Some(0.0))?;
            let mut env = [amp.to_radians(), 0.0, 0.0, 0.0, 0.0];
            for (i, slot) in env.iter_mut().enumerate() {
                if let Some(c) = m.remove(&format!("c{i}-deg")) {
                    *slot = c.to_radians();
                }
            }
            no_leftovers(
                "sweep",
                &m,
                "f1-hz, f2-hz, period-s, amp-deg, c0-deg..c4-deg",
            )?;
            GustSignal::Sweep {
                f1_hz: f1,
                f2_hz: f2,
                period_s: period,
                envelope_rad: env,
            }
        }
        other => {
            bail!("--gust: unknown kind `{other}` (expected harmonic, sweep, calibrated or none)")
        }
    };
    sig.validate().map_err(|e| anyhow!("--gust: {e}"))?;
    Ok(sig)
}

/// Integration steps a period of the gust's highest component needs: RK4 at 1000 Hz with
/// dt = 1/2048 s (2 steps a period) gave an answer 16 % off and 2000 Hz one 370× off, with
/// exit 0.
pub const MIN_STEPS_PER_PERIOD: f64 = 20.0;

/// Refuses a gust the rig cannot make (fundamental above the generator's highest frequency)
/// or the integrator cannot resolve (its highest component, 2f for a harmonic with a second
/// harmonic, with fewer than [`MIN_STEPS_PER_PERIOD`] steps of `dt_s` a period).
pub fn check_frequencies(signal: &GustSignal, max_gust_hz: f64, dt_s: f64) -> Result<()> {
    let (fundamental, highest) = match signal {
        GustSignal::Harmonic {
            frequency_hz,
            a2_rad,
            ..
        } => (
            *frequency_hz,
            if *a2_rad != 0.0 {
                2.0 * frequency_hz
            } else {
                *frequency_hz
            },
        ),
        GustSignal::Sweep { f1_hz, f2_hz, .. } => {
            let f = f1_hz.max(*f2_hz);
            (f, f)
        }
        GustSignal::None | GustSignal::Sampled(_) => return Ok(()),
    };
    if fundamental > max_gust_hz {
        bail!(
            "--gust: {fundamental} Hz is above the gust generator's highest frequency \
             {max_gust_hz} Hz (gust_generator.frequency_ratio x max_speed_rev_per_s)"
        );
    }
    let resolved_hz = 1.0 / (MIN_STEPS_PER_PERIOD * dt_s);
    if highest > resolved_hz {
        bail!(
            "--gust: its {highest} Hz component has fewer than {MIN_STEPS_PER_PERIOD} steps of \
             integration.dt_s = {dt_s} s a period; expected at most {resolved_hz:.1} Hz"
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal() -> GustCalibration {
        GustCalibration {
            curves: vec![gustrig_model::gust::CalibrationCurve {
                airspeed_mps: 18.5,
                frequency_hz: vec![0.0, 40.0],
                a1_rad: vec![0.0, 0.04],
                a2_rad: vec![0.0, 0.004],
            }],
        }
    }

    #[test]
    fn parses_harmonic_and_names_bad_keys() {
        let g = parse("harmonic:f-hz=12.5,a1-deg=1.26,a2-deg=0.2", &cal(), 18.5).expect("ok");
        assert!(matches!(g, GustSignal::Harmonic { frequency_hz, .. } if frequency_hz == 12.5));
        let e = parse("harmonic:f-hz=12.5,a1-dg=1", &cal(), 18.5).expect_err("typo");
        assert!(
            e.to_string().contains("a1-deg") || e.to_string().contains("a1-dg"),
            "{e}"
        );
        let e = parse("harmonic:f-hz=abc,a1-deg=1", &cal(), 18.5).expect_err("nan");
        assert!(e.to_string().contains("f-hz"), "{e}");
        assert!(parse("square:f-hz=1", &cal(), 18.5).is_err());
        assert!(parse("harmonic:f-hz=inf,a1-deg=1", &cal(), 18.5).is_err());
    }

    #[test]
    fn frequencies_the_rig_or_the_integrator_cannot_make_are_refused() {
        let c = cal();
        let ok = parse("harmonic:f-hz=25,a1-deg=1,a2-deg=0.2", &c, 18.5).expect("parses");
        assert!(check_frequencies(&ok, 44.0, 1.0 / 2048.0).is_ok());
        let fast = parse("harmonic:f-hz=1000,a1-deg=1", &c, 18.5).expect("parses");
        let e = check_frequencies(&fast, 44.0, 1.0 / 2048.0).expect_err("refused");
        assert!(e.to_string().contains("highest frequency 44 Hz"), "{e}");
        // Within the drive but not the step: 2f = 120 Hz against 2048/20 = 102.4 Hz.
        let e = check_frequencies(
            &parse("harmonic:f-hz=60,a1-deg=1,a2-deg=0.1", &c, 18.5).expect("parses"),
            100.0,
            1.0 / 2048.0,
        )
        .expect_err("refused");
        assert!(e.to_string().contains("102.4 Hz"), "{e}");
        let sweep = parse("sweep:f1-hz=0,f2-hz=50,period-s=4,amp-deg=1", &c, 18.5).expect("p");
        assert!(check_frequencies(&sweep, 44.0, 1.0 / 2048.0).is_err());
        assert!(check_frequencies(&GustSignal::None, 44.0, 1.0 / 2048.0).is_ok());
    }

    #[test]
    fn calibrated_uses_the_curve() {
        let g = parse("calibrated:f-hz=20", &cal(), 18.5).expect("ok");
        match g {
            GustSignal::Harmonic { a1_rad, .. } => assert!((a1_rad - 0.02).abs() < 1e-12),
            _ => panic!("expected harmonic"),
        }
    }
}
