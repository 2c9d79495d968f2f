//! The right-hand side's data, for an independent implementation of the same equations
//! (`tools/model_numpy_reference.py`): the reference benchmark integrates them from these
//! numbers, so its cost per step and its trajectory compare with this crate's in one run.

use serde::Serialize;

use super::{Core, Model};
use crate::gust::GustSignal;
use crate::params::AeroParams;

/// Everything `rhs` reads, with the state it starts from. Mode values at the strips are
/// column-major (`strip_cols[mode * na + strip]`), matrices row-major.
#[derive(Debug, Clone, Serialize)]
pub struct RhsData {
    pub n: usize,
    pub nv: usize,
    pub nw: usize,
    pub na: usize,
    pub span_m: f64,
    pub chord_m: f64,
    pub semichord_m: f64,
    pub rho_kg_per_m3: f64,
    pub strip_weight: f64,
    pub strip_cols: Vec<f64>,
    pub tip_f: Vec<f64>,
    pub gust_w: Vec<f64>,
    pub gust_tip: f64,
    pub minv: Vec<f64>,
    pub kc: Vec<f64>,
    pub aero_on: bool,
    pub munk_volume_m3: f64,
    /// (lag, flap, torsion coordinate, kappa T_ijk).
    pub coupling: Vec<(usize, usize, usize, f64)>,
    pub aero: AeroParams,
    pub dt_s: f64,
    pub airspeed_mps: f64,
    pub theta0_rad: f64,
    /// The harmonic gust at the reference point (None: no gust); `gust_w` spreads it over
    /// the strips, `gust_tip` to the tip body.
    pub gust: Option<HarmonicGust>,
    pub convection_delay_s: f64,
    pub time_s: f64,
    pub x: Vec<f64>,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct HarmonicGust {
    pub frequency_hz: f64,
    pub a1_rad: f64,
    pub a2_rad: f64,
    pub phase2_rad: f64,
}

impl Model {
    /// The right-hand side's data and the current state; None unless the gust is a harmonic
    /// one or none (what the reference implements).
    pub fn rhs_data(&self) -> Option<RhsData> {
        let gust = match &self.gust.signal {
            GustSignal::None => None,
            GustSignal::Harmonic {
                frequency_hz,
                a1_rad,
                a2_rad,
                phase2_rad,
            } => Some(HarmonicGust {
                frequency_hz: *frequency_hz,
                a1_rad: *a1_rad,
                a2_rad: *a2_rad,
                phase2_rad: *phase2_rad,
            }),
            _ => return None,
        };
        let c: &Core = &self.core;
        Some(RhsData {
            n: c.n,
            nv: c.nv,
            nw: c.nw,
            na: c.na,
            span_m: c.span,
            chord_m: c.chord,
            semichord_m: c.semichord,
            rho_kg_per_m3: c.rho,
            strip_weight: c.strip_weight,
            strip_cols: c.strip_cols[..c.n * c.na].to_vec(),
            tip_f: c.tip_f.clone(),
            gust_w: c.gust_w[..c.na].to_vec(),
            gust_tip: c.gust_tip,
            minv: c.minv.row_major(),
            kc: c.kc.row_major(),
            aero_on: c.aero_on,
            munk_volume_m3: c.munk_volume_m3,
            coupling: c.coupling.clone(),
            aero: self.params.aero.clone(),
            dt_s: self.params.dt_s,
            airspeed_mps: self.flow.airspeed_mps,
            theta0_rad: self.flow.theta0_rad,
            gust,
            convection_delay_s: self.gust.convection_delay_s,
            time_s: self.time_s,
            x: self.x.clone(),
        })
    }
}
