//! The numbers Tang & Dowell state in the text (their figures are not tabulated), each with
//! where it is said, so every summary puts the paper's value beside ours.

/// The two supports of the harmonic and sweep tests (Table 2; the text rounds them to 22.7,
/// 22.76, 487.9, 487.97 and 488.97 N/m).
pub const SOFT_KR_N_PER_M: f64 = 22.7625;
pub const STIFF_KR_N_PER_M: f64 = 487.925;

/// Section IV.A / Fig. 4: the kr-independent frequencies of the natural-frequency plot.
pub const FLAP3_HZ: f64 = 24.7;
pub const LAG1_HZ: f64 = 15.7;
pub const TORSION1_HZ: f64 = 30.5;
/// Fig. 9 text: the small measured FFT peak at kr = 22.7 N/m, "the second flap natural frequency".
pub const FLAP2_SOFT_HZ: f64 = 3.73;

/// Section V.A: "suspended rigid body oscillation frequencies of 1.06 Hz and 6.5 Hz".
pub const ROOT_PEAK_SOFT_HZ: f64 = 1.06;
pub const ROOT_PEAK_STIFF_HZ: f64 = 6.5;
/// Fig. 15 text: the smaller root peak at kr = 488.97 (sic) N/m, near the wing's first flap mode.
pub const ROOT_SECOND_PEAK_STIFF_HZ: f64 = 3.0;
/// Fig. 10 text: the main mid-span and tip flap acceleration resonance.
pub const FLAP_ACCEL_RESONANCE_HZ: f64 = 25.0;
/// Fig. 13a text: the two main lag resonances of the theory (the test: 6.8 and 13.5 Hz).
pub const LAG_PEAKS_HZ: [f64; 2] = [8.0, 16.0];
/// Fig. 13b text: the main tip twist resonance.
pub const TWIST_RESONANCE_HZ: f64 = 30.5;

/// Section V.B, Fig. 20: the root PSD of the sweep at 25 m/s, kr = 22.7 N/m.
pub const SWEEP_ROOT_PSD_SOFT_HZ: f64 = 1.5;
/// Section V.B, Figs. 21, 22, 24, 25: mid-span and tip PSD maxima, nearly independent of kr.
pub const SWEEP_FLAP_PSD_HZ: f64 = 25.0;

/// Whether a study's support is one the paper talks about (the text's roundings are within
/// 0.5 % of Table 2).
pub fn is_near(kr_n_per_m: f64, paper_kr: f64) -> bool {
    (kr_n_per_m - paper_kr).abs() <= 0.01 * paper_kr
}
