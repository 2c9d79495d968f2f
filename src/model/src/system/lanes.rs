//! Several strips as one value, so that the strip arithmetic runs as packed SIMD without
//! relying on the loop vectoriser (which gives up on the strip loop: it cannot prove a dozen
//! work rows disjoint, and the loop spills to the stack as scalar code).
//!
//! Every operation is the lane-wise IEEE operation, in the order the expression is written,
//! so a lane gets the same bits as the scalar expression on its strip: the packed form changes
//! the instructions, not the numbers. No fused multiply-add is formed (Rust never contracts).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Strips per value: two doubles fill an SSE2 register, the x86-64 baseline, and the paper's
/// ten strips are five whole values.
pub(super) const LANES: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Lanes(pub(super) [f64; LANES]);

impl Lanes {
    #[inline(always)]
    pub(super) fn splat(v: f64) -> Self {
        Self([v; LANES])
    }

    /// Strips i.. of a row. Past the row's end the last strip is repeated: its lanes then
    /// compute a copy of a real strip, so any-or-all reductions over lanes are unchanged,
    /// and `store` drops them.
    #[inline(always)]
    pub(super) fn load(row: &[f64], i: usize) -> Self {
        match row.get(i..i + LANES) {
            Some(c) => Self(std::array::from_fn(|k| c[k])),
            None => {
                let last = row.len().saturating_sub(1);
                Self(std::array::from_fn(|k| row[(i + k).min(last)]))
            }
        }
    }

    /// Writes the lanes that are strips of the row.
    #[inline(always)]
    pub(super) fn store(self, row: &mut [f64], i: usize) {
        match row.get_mut(i..i + LANES) {
            Some(c) => c.copy_from_slice(&self.0),
            None => {
                for (k, v) in self.0.iter().enumerate() {
                    if let Some(r) = row.get_mut(i + k) {
                        *r = *v;
                    }
                }
            }
        }
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self(std::array::from_fn(|k| f(self.0[k], o.0[k])))
    }

    #[inline(always)]
    pub(super) fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self(std::array::from_fn(|k| f(self.0[k])))
    }

    /// `f64::max` per lane.
    #[inline(always)]
    pub(super) fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }

    /// Whether |lane| > limit in any lane.
    #[inline(always)]
    pub(super) fn any_abs_above(self, limit: f64) -> bool {
        self.0.iter().fold(false, |any, v| any | (v.abs() > limit))
    }

    /// Whether |lane| < limit in every lane.
    #[inline(always)]
    pub(super) fn all_abs_below(self, limit: f64) -> bool {
        self.0.iter().fold(true, |all, v| all & (v.abs() < limit))
    }
}

impl From<f64> for Lanes {
    #[inline(always)]
    fn from(v: f64) -> Self {
        Self::splat(v)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|v| -v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loads_past_the_end_repeat_the_last_strip_and_stores_drop_them() {
        let row = [1.0, 2.0, 3.0];
        assert_eq!(Lanes::load(&row, 0).0[..2], [1.0, 2.0]);
        let tail = Lanes::load(&row, 2);
        assert!(tail.0.iter().all(|&v| v == 3.0));
        let mut out = [0.0; 3];
        Lanes::splat(7.0).store(&mut out, 2);
        assert_eq!(out, [0.0, 0.0, 7.0]);
        Lanes::load(&row, 0).store(&mut out, 0);
        assert_eq!(out[..2], [1.0, 2.0]);
    }

    #[test]
    fn lanes_are_the_scalar_operations() {
        let a = Lanes(std::array::from_fn(|k| 0.3 + k as f64 * 1.7));
        let b = Lanes(std::array::from_fn(|k| -1.1 + k as f64 * 0.9));
        let r = (a * b - a / b + a).max(-b);
        for k in 0..LANES {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!(r.0[k].to_bits(), (x * y - x / y + x).max(-y).to_bits());
        }
        assert!(a.any_abs_above(1.0) && !a.any_abs_above(100.0));
        assert!(b.all_abs_below(2.0) && !b.all_abs_below(0.5));
    }
}
