//! Runs one case of a study with the model alone and reduces it to the numbers the outputs
//! need. A case reads only the spec and the rig's resolved parameters, never another case,
//! so cases can run in any order, on any thread or machine, and give the same bits.

use gustrig_model::signal::{amplitude_at, averaged_psd, detrend_mean, dominant_frequency_hz, rms};
use gustrig_model::{
    Flow, GustCalibration, GustInput, GustSignal, Model, ModelParams, SpanDistribution,
    flutter_sweep, natural_modes, static_equilibrium,
};
use serde::{Deserialize, Serialize};

use super::spec::{Case, Harmonic, NormalShape, Spec, Study, Sweep};
use crate::{OUTPUT_RATE_HZ, channel_values};

/// One value per sensor channel, in the order of `simulate::CHANNELS`.
pub type Channels = [f64; 6];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum CaseResult {
    Modes {
        frequency_hz: Vec<f64>,
        kind: Vec<String>,
    },
    Static {
        root_displacement_m: f64,
        tip_twist_rad: f64,
        tip_flap_m: f64,
        tip_lag_m: f64,
    },
    Flutter {
        flutter_speed_mps: Option<f64>,
        flutter_frequency_hz: Option<f64>,
        flutter_mode_kind: Option<String>,
        divergence_speed_mps: Option<f64>,
    },
    Harmonic(HarmonicResult),
    Sweep(SweepResult),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HarmonicResult {
    /// The calibrated gust harmonics this dwell used.
    pub a1_rad: f64,
    pub a2_rad: f64,
    /// RMS about the record mean (the paper's RMS is of the oscillation about the static state).
    pub rms: Channels,
    /// Spectral lines at the gust frequency and at twice it (paper Figs. 11, 14).
    pub line_1f: Channels,
    pub line_2f: Channels,
    pub dominant_hz: Channels,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepResult {
    /// Mean over the recorded periods of the RMS over one sweep period (paper Fig. 26).
    pub rms_per_period: Channels,
    /// PSD per channel averaged over the recorded periods (bins k / period_s Hz, k = 0..).
    pub psd: Vec<Vec<f64>>,
    /// The last recorded sweep period per channel, starting at a sweep start.
    pub last_period: Vec<Vec<f64>>,
}

/// What every case starts from: the rig's parameters at its default support and the gust
/// generator calibration.
#[derive(Debug, Clone)]
pub struct Context {
    pub base: ModelParams,
    pub calibration: GustCalibration,
}

/// Steps per output sample: the model's dt against the rig's 256 Hz.
pub fn decimation(p: &ModelParams) -> usize {
    (1.0 / (OUTPUT_RATE_HZ * p.dt_s)).round().max(1.0) as usize
}

pub fn run(spec: &Spec, ctx: &Context, case: &Case) -> Result<CaseResult, String> {
    let err = |e: gustrig_model::ModelError| e.to_string();
    let at_kr = |kr_n_per_m: f64| {
        let mut p = ctx.base.clone();
        p.root.kr_n_per_m = kr_n_per_m;
        p
    };
    let result = match (*case, &spec.study) {
        (Case::Modes { kr_n_per_m }, _) => {
            let modes = natural_modes(&at_kr(kr_n_per_m)).map_err(err)?;
            CaseResult::Modes {
                frequency_hz: modes.iter().map(|m| m.frequency_hz).collect(),
                kind: modes.iter().map(|m| m.kind.as_str().to_string()).collect(),
            }
        }
        (
            Case::Static {
                kr_n_per_m,
                theta0_deg,
            },
            Study::StaticVsKr(s),
        ) => {
            let flow = Flow {
                airspeed_mps: s.airspeed_mps,
                theta0_rad: theta0_deg.to_radians(),
            };
            let m = Model::new(at_kr(kr_n_per_m), flow, GustInput::none()).map_err(err)?;
            let o = static_equilibrium(&m).map_err(err)?.outputs;
            CaseResult::Static {
                root_displacement_m: o.root_displacement_m,
                tip_twist_rad: o.tip_twist_rad,
                tip_flap_m: o.tip_flap_m,
                tip_lag_m: o.tip_lag_m,
            }
        }
        (
            Case::Flutter {
                kr_n_per_m,
                theta0_deg,
            },
            Study::FlutterVsKr(s),
        ) => {
            let r = flutter_sweep(
                &at_kr(kr_n_per_m),
                theta0_deg.to_radians(),
                s.u_min_mps,
                s.u_max_mps,
                s.du_mps,
            )
            .map_err(err)?;
            CaseResult::Flutter {
                flutter_speed_mps: r.flutter_speed_mps,
                flutter_frequency_hz: r.flutter_frequency_hz,
                flutter_mode_kind: r.flutter_mode_kind.map(|k| k.as_str().to_string()),
                divergence_speed_mps: r.divergence_speed_mps,
            }
        }
        (
            Case::Harmonic {
                frequency_hz,
                linear_structure,
                shape,
            },
            study,
        ) => {
            let (h, shapes): (&Harmonic, &[NormalShape]) = match study {
                Study::HarmonicFrf(h) | Study::Nonlinearity(h) => (h, &[]),
                Study::GustDistribution(d) => (&d.harmonic, &d.shapes),
                _ => return Err(mismatch(case, study)),
            };
            let mut p = at_kr(h.kr_n_per_m);
            if linear_structure {
                p.nonlinear_structure = false;
            }
            let distribution = match shape.checked_sub(1).map(|i| shapes.get(i)) {
                None => SpanDistribution::Uniform,
                Some(Some(s)) => SpanDistribution::Normal {
                    center: s.center,
                    sigma: s.sigma,
                },
                Some(None) => return Err(format!("gust shape {shape} is not in the study")),
            };
            CaseResult::Harmonic(harmonic(ctx, p, h, frequency_hz, distribution).map_err(err)?)
        }
        (Case::Sweep { kr_n_per_m }, Study::SweepPsd(s) | Study::RmsVsKr(s)) => {
            CaseResult::Sweep(sweep(at_kr(kr_n_per_m), s).map_err(err)?)
        }
        (_, study) => return Err(mismatch(case, study)),
    };
    check_finite(&result)?;
    Ok(result)
}

fn mismatch(case: &Case, study: &Study) -> String {
    format!(
        "case {} does not belong to a {} study",
        case.label(),
        study.kind()
    )
}

/// Records `n` samples of every channel at the output rate.
fn record(
    m: &mut Model,
    steps_per_sample: usize,
    n: usize,
) -> Result<[Vec<f64>; 6], gustrig_model::ModelError> {
    let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(n));
    for _ in 0..n {
        for _ in 0..steps_per_sample {
            m.step()?;
        }
        for (col, v) in out.iter_mut().zip(channel_values(&m.outputs())) {
            col.push(v);
        }
    }
    Ok(out)
}

fn harmonic(
    ctx: &Context,
    p: ModelParams,
    h: &Harmonic,
    frequency_hz: f64,
    distribution: SpanDistribution,
) -> Result<HarmonicResult, gustrig_model::ModelError> {
    let (a1_rad, a2_rad) = ctx.calibration.amplitudes_rad(h.airspeed_mps, frequency_hz);
    let gust = GustInput {
        signal: GustSignal::Harmonic {
            frequency_hz,
            a1_rad,
            a2_rad,
            phase2_rad: 0.0,
        },
        distribution,
        convection_delay_s: 0.0,
    };
    let flow = Flow {
        airspeed_mps: h.airspeed_mps,
        theta0_rad: h.theta0_deg.to_radians(),
    };
    let steps = decimation(&p);
    let mut m = Model::new(p, flow, gust)?;
    // Settling needs no outputs; `advance_to` skips the output evaluation per sample.
    m.advance_to(h.settle_s)?;
    let n = ((h.record_s * OUTPUT_RATE_HZ).round() as usize).max(2);
    let cols = record(&mut m, steps, n)?;
    let per = |f: &dyn Fn(&[f64]) -> f64| -> Channels { std::array::from_fn(|c| f(&cols[c])) };
    Ok(HarmonicResult {
        a1_rad,
        a2_rad,
        rms: per(&|x| rms(&detrend_mean(x))),
        line_1f: per(&|x| amplitude_at(x, OUTPUT_RATE_HZ, frequency_hz)),
        line_2f: per(&|x| amplitude_at(x, OUTPUT_RATE_HZ, 2.0 * frequency_hz)),
        dominant_hz: per(&|x| dominant_frequency_hz(x, OUTPUT_RATE_HZ)),
    })
}

/// Samples in one sweep period at the output rate (the paper: 1024 for T = 4 s).
pub fn period_samples(s: &Sweep) -> usize {
    ((s.period_s * OUTPUT_RATE_HZ).round() as usize).max(2)
}

fn sweep(p: ModelParams, s: &Sweep) -> Result<SweepResult, gustrig_model::ModelError> {
    let gust = GustInput::uniform(GustSignal::Sweep {
        f1_hz: s.f1_hz,
        f2_hz: s.f2_hz,
        period_s: s.period_s,
        envelope_rad: s.envelope_rad,
    });
    let flow = Flow {
        airspeed_mps: s.airspeed_mps,
        theta0_rad: s.theta0_deg.to_radians(),
    };
    let steps = decimation(&p);
    let mut m = Model::new(p, flow, gust)?;
    m.advance_to(s.settle_periods as f64 * s.period_s)?;
    let seg = period_samples(s);
    let cols = record(&mut m, steps, seg * s.record_periods.max(1))?;
    let rms_per_period = std::array::from_fn(|c| {
        let periods: Vec<f64> = cols[c]
            .chunks_exact(seg)
            .map(|x| rms(&detrend_mean(x)))
            .collect();
        periods.iter().sum::<f64>() / periods.len().max(1) as f64
    });
    Ok(SweepResult {
        rms_per_period,
        psd: cols
            .iter()
            .map(|x| averaged_psd(x, OUTPUT_RATE_HZ, seg).1)
            .collect(),
        last_period: cols.iter().map(|x| x[x.len() - seg..].to_vec()).collect(),
    })
}

/// JSON has no NaN: a non-finite number would not survive the shard file, and it means the
/// case went wrong anyway.
fn check_finite(r: &CaseResult) -> Result<(), String> {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let ok = match r {
        CaseResult::Modes { frequency_hz, .. } => all(frequency_hz),
        CaseResult::Static {
            root_displacement_m,
            tip_twist_rad,
            tip_flap_m,
            tip_lag_m,
        } => all(&[
            *root_displacement_m,
            *tip_twist_rad,
            *tip_flap_m,
            *tip_lag_m,
        ]),
        CaseResult::Flutter {
            flutter_speed_mps,
            flutter_frequency_hz,
            divergence_speed_mps,
            ..
        } => [
            flutter_speed_mps,
            flutter_frequency_hz,
            divergence_speed_mps,
        ]
        .iter()
        .all(|v| v.is_none_or(f64::is_finite)),
        CaseResult::Harmonic(h) => {
            all(&[h.a1_rad, h.a2_rad])
                && all(&h.rms)
                && all(&h.line_1f)
                && all(&h.line_2f)
                && all(&h.dominant_hz)
        }
        CaseResult::Sweep(s) => {
            all(&s.rms_per_period)
                && s.psd.iter().all(|v| all(v))
                && s.last_period.iter().all(|v| all(v))
        }
    };
    if ok {
        Ok(())
    } else {
        Err("the case produced a non-finite number".into())
    }
}
