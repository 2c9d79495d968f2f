//! Reading numbers off computed curves the way one reads them off the paper's figures:
//! resonance peaks, trends, spreads; and the paper-vs-ours rows of the summary.

use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Vertex of the parabola through the grid maximum and its neighbours: the grid is
    /// 1 Hz by default, coarser than the peaks' separation from the grid points.
    pub frequency_hz: f64,
    pub grid_frequency_hz: f64,
    pub value: f64,
    /// A maximum at the first or last point of the grid: the true peak may lie outside.
    pub at_band_edge: bool,
}

/// Local maxima of y(x) (x ascending), largest first.
pub fn peaks(x: &[f64], y: &[f64]) -> Vec<Peak> {
    let n = x.len().min(y.len());
    let mut out = Vec::new();
    for i in 0..n {
        let left = i == 0 || y[i] > y[i - 1];
        let right = i + 1 == n || y[i] >= y[i + 1];
        if !(left && right) || n < 2 {
            continue;
        }
        let edge = i == 0 || i + 1 == n;
        let frequency_hz = if edge {
            x[i]
        } else {
            vertex([x[i - 1], x[i], x[i + 1]], [y[i - 1], y[i], y[i + 1]])
        };
        out.push(Peak {
            frequency_hz,
            grid_frequency_hz: x[i],
            value: y[i],
            at_band_edge: edge,
        });
    }
    out.sort_by(|a, b| b.value.total_cmp(&a.value));
    out
}

/// Abscissa of the vertex of the parabola through three points (any spacing), kept within
/// the outer two.
fn vertex(x: [f64; 3], y: [f64; 3]) -> f64 {
    let d = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2]);
    let a = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / d;
    let b =
        (x[2] * x[2] * (y[0] - y[1]) + x[1] * x[1] * (y[2] - y[0]) + x[0] * x[0] * (y[1] - y[2]))
            / d;
    if a.is_finite() && a < 0.0 {
        (-b / (2.0 * a)).clamp(x[0], x[2])
    } else {
        x[1]
    }
}

/// The largest peak inside [lo, hi] Hz.
pub fn largest_in(peaks: &[Peak], lo: f64, hi: f64) -> Option<Peak> {
    peaks
        .iter()
        .find(|p| p.frequency_hz >= lo && p.frequency_hz <= hi)
        .copied()
}

/// (max - min) / min of the values: "nearly constant" is a small spread.
pub fn spread(v: &[f64]) -> f64 {
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    if lo > 0.0 { (hi - lo) / lo } else { f64::NAN }
}

pub fn strictly_decreasing(v: &[f64]) -> bool {
    v.windows(2).all(|w| w[1] < w[0])
}

pub fn strictly_increasing(v: &[f64]) -> bool {
    v.windows(2).all(|w| w[1] > w[0])
}

/// Four significant digits for the summary's sentences (the CSV keeps every digit).
pub fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// `short` for an optional value.
pub fn short_opt(v: Option<f64>) -> String {
    v.map_or("none".into(), short)
}

/// One row of the summary's paper-vs-ours table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub quantity: String,
    pub unit: String,
    /// As the paper says it (a number, or a trend in words).
    pub paper: String,
    pub paper_value: Option<f64>,
    pub ours: String,
    pub ours_value: Option<f64>,
}

impl Comparison {
    pub fn number(quantity: &str, unit: &str, paper: f64, ours: Option<f64>) -> Self {
        Self {
            quantity: quantity.into(),
            unit: unit.into(),
            paper: format!("{paper} {unit}"),
            paper_value: Some(paper),
            ours: ours.map_or("not found".into(), |v| format!("{} {unit}", short(v))),
            ours_value: ours,
        }
    }

    /// A resonance read off a curve; a maximum at the end of the computed band says so.
    pub fn peak(quantity: &str, paper: f64, ours: Option<Peak>) -> Self {
        let mut c = Self::number(quantity, "Hz", paper, ours.map(|p| p.frequency_hz));
        if ours.is_some_and(|p| p.at_band_edge) {
            c.ours
                .push_str(" (at the band edge: the peak may lie outside the computed band)");
        }
        c
    }

    pub fn trend(quantity: &str, paper: &str, ours: String, ours_value: Option<f64>) -> Self {
        Self {
            quantity: quantity.into(),
            unit: String::new(),
            paper: paper.into(),
            paper_value: None,
            ours,
            ours_value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_vertex_and_edges() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y: Vec<f64> = x.iter().map(|v| -(v - 2.3f64).powi(2) + 10.0).collect();
        let p = peaks(&x, &y);
        assert_eq!(p.len(), 1);
        assert!((p[0].frequency_hz - 2.3).abs() < 1e-12 && !p[0].at_band_edge);
        let p = peaks(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]);
        assert!(p[0].at_band_edge && p[0].frequency_hz == 1.0);
        assert!(strictly_decreasing(&[3.0, 2.0, 1.0]) && !strictly_decreasing(&[1.0, 1.0]));
        assert!((spread(&[1.0, 1.1]) - 0.1).abs() < 1e-12);
    }
}
