//! The predictor's aeroelastic model as the clearance's [`ModalModel`]: the linearised roots
//! about the static equilibrium at a step's airspeed, and the flutter speed, with the wing's
//! uncertain parameters scaled. Which parameters: the ones the virtual rig's truth plant and a
//! real wing differ in most (torsion and flap bending stiffness, structural damping); the
//! support's kr is measured by its own static test, and the gust scale cancels in an FRF.

use gustrig_clearance::{DampingCurve, ModalModel};
use gustrig_model::linear::{Root, linear_roots};
use gustrig_model::params::BibeamSecondMode;
use gustrig_model::{Flow, ModelParams, flutter_sweep};

/// Oscillatory roots within this distance of the clearance band are offered to the match.
const BAND_MARGIN_HZ: f64 = 4.0;
/// Aerodynamic-lag and stall states (ζ ≈ 0.57 in attached flow) are far more damped than any
/// structural mode of the band.
const MAX_DAMPING: f64 = 0.3;
/// The damping curve starts where the caller asks (the onset is read from the band's least
/// damped root at each speed, so no root needs tracking from low speed), not below this.
const SWEEP_FROM_MPS: f64 = 5.0;
/// Speed step of the updated model's flutter search (m/s); the crossing is bisected.
const SWEEP_STEP_MPS: f64 = 1.0;

/// The model of one clearance point (support and root pitch fixed).
#[derive(Debug, Clone)]
pub struct PredictorFlutterModel {
    base: ModelParams,
    theta0_rad: f64,
    band_hz: (f64, f64),
    max_airspeed_mps: f64,
}

impl PredictorFlutterModel {
    pub fn new(
        base: ModelParams,
        theta0_rad: f64,
        band_hz: (f64, f64),
        max_airspeed_mps: f64,
    ) -> Self {
        Self {
            base,
            theta0_rad,
            band_hz,
            max_airspeed_mps,
        }
    }

    /// The same model with the bi-beam support's second mode (its frequency and modal mass
    /// from the support's geometry in the rig file), which the predictor, like the paper,
    /// leaves out; near 27 Hz at l = 29.7 cm it sits between the flutter pair and can take part
    /// in the instability.
    pub fn with_support_second_mode(&self, m: BibeamSecondMode) -> Self {
        let mut s = self.clone();
        s.base.root.second_mode = Some(m);
        s
    }

    /// A root the match and the damping curve consider: a structural mode near the band.
    fn in_band(&self, r: &Root) -> bool {
        let (lo, hi) = (
            self.band_hz.0 - BAND_MARGIN_HZ,
            self.band_hz.1 + BAND_MARGIN_HZ,
        );
        r.frequency_hz >= lo && r.frequency_hz <= hi && r.damping_ratio < MAX_DAMPING
    }

    fn params(&self, theta: &[f64]) -> ModelParams {
        let mut p = self.base.clone();
        let s = |k: usize| theta.get(k).copied().unwrap_or(0.0).exp();
        p.wing.gj_n_m2 *= s(0);
        p.wing.ei_flap_n_m2 *= s(1);
        p.wing.damping_ratio_flap *= s(2);
        p.wing.damping_ratio_lag *= s(2);
        p.wing.damping_ratio_torsion *= s(2);
        p
    }
}

impl ModalModel for PredictorFlutterModel {
    fn name(&self) -> String {
        match self.base.root.second_mode {
            None => "predictor".into(),
            Some(_) => "predictor with the bi-beam's second mode".into(),
        }
    }

    fn parameter_names(&self) -> Vec<String> {
        [
            "wing.gj_n_m2",
            "wing.ei_flap_n_m2",
            "wing.damping_ratio_flap/lag/torsion",
        ]
        .map(String::from)
        .to_vec()
    }

    fn modes(&self, theta: &[f64], airspeed_mps: f64) -> Result<Vec<(f64, f64)>, String> {
        let flow = Flow {
            airspeed_mps,
            theta0_rad: self.theta0_rad,
        };
        let (ev, _, _) =
            linear_roots(&self.params(theta), flow, None).map_err(|e| e.to_string())?;
        Ok(ev
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| Root::from_lambda(*l))
            .filter(|r| self.in_band(r))
            .map(|r| (r.frequency_hz, r.damping_ratio))
            .collect())
    }

    fn damping_curve(
        &self,
        theta: &[f64],
        from_mps: f64,
        to_mps: f64,
    ) -> Result<DampingCurve, String> {
        let from = from_mps.clamp(SWEEP_FROM_MPS, self.max_airspeed_mps - SWEEP_STEP_MPS);
        let to = to_mps.clamp(from + SWEEP_STEP_MPS, self.max_airspeed_mps);
        let r = flutter_sweep(
            &self.params(theta),
            self.theta0_rad,
            from,
            to,
            SWEEP_STEP_MPS,
        )
        .map_err(|e| e.to_string())?;
        let least_damped = |p: &gustrig_model::linear::TrackedPoint,
                            near: &dyn Fn(&Root) -> bool| {
            p.roots
                .iter()
                .filter(|x| near(x))
                .map(|x| x.damping_ratio)
                .fold(f64::INFINITY, f64::min)
        };
        let curve = |near: &dyn Fn(&Root) -> bool| {
            r.sweep
                .iter()
                .map(|p| (p.airspeed_mps, least_damped(p, near)))
                .filter(|(_, z)| z.is_finite())
                .collect()
        };
        // A step trips on the modes it identifies, inside the band proper; the structural
        // mode just below it (16 Hz, lightly damped at half the damping) is never measured.
        let (lo, hi) = self.band_hz;
        Ok(DampingCurve {
            points: curve(&|x| self.in_band(x)),
            band_points: curve(&|x| {
                self.in_band(x) && x.frequency_hz >= lo && x.frequency_hz <= hi
            }),
            crossing_mps: r.flutter_speed_mps,
        })
    }
}
