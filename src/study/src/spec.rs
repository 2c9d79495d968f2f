//! What a study is: every parameter that decides its result, the list of independent cases
//! those expand to, and the identity hash by which shards of one study recognise each other.
//!
//! The case list is a pure function of the spec, so a shard needs only the spec and its
//! index to know which cases are its own, and a merge can check coverage without the rig.

use serde::{Deserialize, Serialize};

/// Bumped whenever the meaning of a field or of the case order changes: shards written by
/// an older binary then refuse to merge with newer ones instead of mixing silently. (2: the
/// tip-body accelerometer joined the recorded channels.)
pub const FORMAT_VERSION: u32 = 2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub format_version: u32,
    pub rig: RigIdentity,
    pub study: Study,
}

/// The rig as the cases see it. Hashes of the resolved parameters rather than the file path
/// or text: the same rig on another machine (another path, other comments) is the same
/// study, a changed stiffness or calibration point is not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigIdentity {
    pub name: String,
    pub model_params_fnv1a: String,
    pub gust_calibration_fnv1a: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Study {
    FrequenciesVsKr(KrGrid),
    StaticVsKr(StaticSweep),
    FlutterVsKr(FlutterSweep),
    HarmonicFrf(Harmonic),
    Nonlinearity(Harmonic),
    GustDistribution(Distribution),
    SweepPsd(Sweep),
    RmsVsKr(Sweep),
}

impl Study {
    pub fn kind(&self) -> &'static str {
        match self {
            Study::FrequenciesVsKr(_) => "frequencies-vs-kr",
            Study::StaticVsKr(_) => "static-vs-kr",
            Study::FlutterVsKr(_) => "flutter-vs-kr",
            Study::HarmonicFrf(_) => "harmonic-frf",
            Study::Nonlinearity(_) => "nonlinearity",
            Study::GustDistribution(_) => "gust-distribution",
            Study::SweepPsd(_) => "sweep-psd",
            Study::RmsVsKr(_) => "rms-vs-kr",
        }
    }

    /// The paper's figures this study reproduces.
    pub fn figures(&self) -> &'static str {
        match self {
            Study::FrequenciesVsKr(_) => "Fig. 4",
            Study::StaticVsKr(_) => "Fig. 5",
            Study::FlutterVsKr(_) => "Fig. 6",
            Study::HarmonicFrf(_) => "Figs. 8, 10, 13 (kr = 22.7 N/m), 15, 17, 18 (kr = 487.9 N/m)",
            Study::Nonlinearity(_) => "Fig. 12",
            Study::GustDistribution(_) => "Figs. 27-30",
            Study::SweepPsd(_) => "Figs. 19-25",
            Study::RmsVsKr(_) => "Fig. 26",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KrGrid {
    pub kr_n_per_m: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticSweep {
    pub airspeed_mps: f64,
    pub theta0_deg: Vec<f64>,
    pub kr_n_per_m: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlutterSweep {
    pub theta0_deg: Vec<f64>,
    pub kr_n_per_m: Vec<f64>,
    pub u_min_mps: f64,
    pub u_max_mps: f64,
    pub du_mps: f64,
}

/// Harmonic gust dwells at one support and flow condition, amplitudes from the calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// The support's table name, or `kr=...` for a custom spring.
    pub support: String,
    pub kr_n_per_m: f64,
    pub airspeed_mps: f64,
    pub theta0_deg: f64,
    pub frequencies_hz: Vec<f64>,
    pub settle_s: f64,
    pub record_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub harmonic: Harmonic,
    /// Normal spanwise gust shapes compared with the uniform gust (always case shape 0).
    pub shapes: Vec<NormalShape>,
    /// The model normalises a shape on its strip grid (strip mean 1), so plotting the shapes
    /// as the cases saw them needs the strip count.
    pub strips: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalShape {
    /// Span fractions.
    pub center: f64,
    pub sigma: f64,
}

/// Repeated linear frequency sweeps (paper Eq. 11) at each support.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    pub kr_n_per_m: Vec<f64>,
    pub airspeed_mps: f64,
    pub theta0_deg: f64,
    pub f1_hz: f64,
    pub f2_hz: f64,
    pub period_s: f64,
    /// Quartic envelope c0..c4 (rad per s^i) fitted to the calibration at this speed.
    pub envelope_rad: [f64; 5],
    pub settle_periods: usize,
    pub record_periods: usize,
}

/// One independent computation of a study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Case {
    Modes {
        kr_n_per_m: f64,
    },
    Static {
        kr_n_per_m: f64,
        theta0_deg: f64,
    },
    Flutter {
        kr_n_per_m: f64,
        theta0_deg: f64,
    },
    Harmonic {
        frequency_hz: f64,
        linear_structure: bool,
        /// Index into `Distribution::shapes` plus one; 0 is the uniform gust.
        shape: usize,
    },
    Sweep {
        kr_n_per_m: f64,
    },
}

impl Case {
    pub fn label(&self) -> String {
        match *self {
            Case::Modes { kr_n_per_m } => format!("kr {kr_n_per_m} N/m"),
            Case::Static {
                kr_n_per_m,
                theta0_deg,
            }
            | Case::Flutter {
                kr_n_per_m,
                theta0_deg,
            } => format!("theta0 {theta0_deg} deg, kr {kr_n_per_m} N/m"),
            Case::Harmonic {
                frequency_hz,
                linear_structure,
                shape,
            } => {
                let structure = if linear_structure { ", linear" } else { "" };
                let gust = if shape > 0 {
                    format!(", shape {shape}")
                } else {
                    String::new()
                };
                format!("{frequency_hz} Hz{structure}{gust}")
            }
            Case::Sweep { kr_n_per_m } => format!("sweep, kr {kr_n_per_m} N/m"),
        }
    }
}

impl Spec {
    /// Cases in a fixed order; the index into this list is a case's identity. Parameters that
    /// vary fastest come last, so that `index % N` spreads every sweep across the shards.
    pub fn cases(&self) -> Vec<Case> {
        let grid = |theta0: &[f64], kr: &[f64], make: fn(f64, f64) -> Case| {
            theta0
                .iter()
                .flat_map(|&t| kr.iter().map(move |&k| make(k, t)))
                .collect::<Vec<_>>()
        };
        match &self.study {
            Study::FrequenciesVsKr(g) => g
                .kr_n_per_m
                .iter()
                .map(|&kr_n_per_m| Case::Modes { kr_n_per_m })
                .collect(),
            Study::StaticVsKr(s) => grid(&s.theta0_deg, &s.kr_n_per_m, |kr_n_per_m, theta0_deg| {
                Case::Static {
                    kr_n_per_m,
                    theta0_deg,
                }
            }),
            Study::FlutterVsKr(s) => {
                grid(&s.theta0_deg, &s.kr_n_per_m, |kr_n_per_m, theta0_deg| {
                    Case::Flutter {
                        kr_n_per_m,
                        theta0_deg,
                    }
                })
            }
            Study::HarmonicFrf(h) => harmonic_cases(h, &[false], 1),
            Study::Nonlinearity(h) => harmonic_cases(h, &[false, true], 1),
            Study::GustDistribution(d) => harmonic_cases(&d.harmonic, &[false], d.shapes.len() + 1),
            Study::SweepPsd(s) | Study::RmsVsKr(s) => s
                .kr_n_per_m
                .iter()
                .map(|&kr_n_per_m| Case::Sweep { kr_n_per_m })
                .collect(),
        }
    }

    /// FNV-1a (64 bit) of the spec's JSON: stable across machines and Rust versions, unlike
    /// the standard library's hasher.
    pub fn study_id(&self) -> String {
        let json = serde_json::to_string(self).unwrap_or_default();
        fnv1a_hex(json.as_bytes())
    }
}

fn harmonic_cases(h: &Harmonic, linear: &[bool], shapes: usize) -> Vec<Case> {
    let mut out = Vec::with_capacity(h.frequencies_hz.len() * linear.len() * shapes);
    for &frequency_hz in &h.frequencies_hz {
        for &linear_structure in linear {
            for shape in 0..shapes {
                out.push(Case::Harmonic {
                    frequency_hz,
                    linear_structure,
                    shape,
                });
            }
        }
    }
    out
}

pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(frequencies_hz: Vec<f64>) -> Spec {
        Spec {
            format_version: FORMAT_VERSION,
            rig: RigIdentity {
                name: "r".into(),
                model_params_fnv1a: "0".into(),
                gust_calibration_fnv1a: "0".into(),
            },
            study: Study::Nonlinearity(Harmonic {
                support: "s".into(),
                kr_n_per_m: 22.7625,
                airspeed_mps: 18.5,
                theta0_deg: 0.0,
                frequencies_hz,
                settle_s: 10.0,
                record_s: 4.0,
            }),
        }
    }

    #[test]
    fn cases_interleave_variants_and_identity_follows_parameters() {
        let s = spec(vec![1.0, 2.0]);
        let c = s.cases();
        assert_eq!(c.len(), 4);
        assert!(matches!(
            c[1],
            Case::Harmonic {
                linear_structure: true,
                ..
            }
        ));
        assert_eq!(s.study_id(), spec(vec![1.0, 2.0]).study_id());
        assert_ne!(s.study_id(), spec(vec![1.0, 2.5]).study_id());
        let back: Spec =
            serde_json::from_str(&serde_json::to_string(&s).expect("json")).expect("parse");
        assert_eq!(back, s);
    }

    #[test]
    fn fnv1a_reference_values() {
        assert_eq!(fnv1a_hex(b""), "cbf29ce484222325");
        assert_eq!(fnv1a_hex(b"a"), "af63dc4c8601ec8c");
    }
}
