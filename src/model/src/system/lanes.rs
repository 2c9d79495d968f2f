//! Several strips as one value, so that the strip arithmetic runs as packed SIMD without
//! relying on the loop vectoriser (which gives up on the strip loop: it cannot prove a dozen
//! work rows disjoint, and the loop spills to the stack as scalar code).
//!
//! Every operation is the lane-wise IEEE operation, in the order the expression is written,
//! so a lane gets the same bits as the scalar expression on its strip: the packed form changes
//! the instructions, not the numbers. No fused multiply-add is formed (Rust never contracts).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// L strips as one value: two fill an SSE2 register (the x86-64 baseline; the paper's ten
/// strips are five whole values), four an AVX2 one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Lanes<const L: usize>(pub(super) [f64; L]);

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    pub(super) fn splat(v: f64) -> Self {
        Self([v; L])
    }

    /// Strips i.. of a row. Past the slice's end its last value is repeated; callers pass
    /// rows that run on past the strips, so that the load is whole, and count only the
    /// strips' lanes in reductions (`store` drops the rest).
    #[inline(always)]
    pub(super) fn load(row: &[f64], i: usize) -> Self {
        let mut v = [0.0; L];
        match row.get(i..i + L) {
            Some(c) => v.copy_from_slice(c),
            None => {
                let last = row.len().saturating_sub(1);
                for k in 0..L {
                    v[k] = row[(i + k).min(last)];
                }
            }
        }
        Self(v)
    }

    /// Writes the lanes that are strips of the row.
    #[inline(always)]
    pub(super) fn store(self, row: &mut [f64], i: usize) {
        match row.get_mut(i..i + L) {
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

    /// `f64::max` per lane.
    #[inline(always)]
    pub(super) fn max(mut self, o: Self) -> Self {
        for k in 0..L {
            self.0[k] = self.0[k].max(o.0[k]);
        }
        self
    }

    /// |lane| in the first `lanes` lanes, 0 in the rest.
    #[inline(always)]
    pub(super) fn abs_first(mut self, lanes: usize) -> Self {
        for k in 0..L {
            self.0[k] = if k < lanes { self.0[k].abs() } else { 0.0 };
        }
        self
    }

    /// The largest lane by `f64::max` (a NaN lane counts only if all are NaN).
    #[inline(always)]
    pub(super) fn max_lane(self) -> f64 {
        let mut m = self.0[0];
        for k in 1..L {
            m = m.max(self.0[k]);
        }
        m
    }

    /// Whether |lane| > limit in any of the first `lanes` lanes (the strips; lanes past the
    /// last strip compute from whatever follows the rows and must not count).
    #[inline(always)]
    pub(super) fn any_abs_above(self, limit: f64, lanes: usize) -> bool {
        let mut any = false;
        for k in 0..L.min(lanes) {
            any |= self.0[k].abs() > limit;
        }
        any
    }

    /// Whether |lane| < limit in each of the first `lanes` lanes.
    #[inline(always)]
    pub(super) fn all_abs_below(self, limit: f64, lanes: usize) -> bool {
        let mut all = true;
        for k in 0..L.min(lanes) {
            all &= self.0[k].abs() < limit;
        }
        all
    }
}

impl<const L: usize> From<f64> for Lanes<L> {
    #[inline(always)]
    fn from(v: f64) -> Self {
        Self::splat(v)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $f(mut self, o: Lanes<L>) -> Lanes<L> {
                // Plain index loops: no closure or `array::from_fn` that could stay an
                // out-of-line call (one per operation) inside the AVX2 instance.
                for k in 0..L {
                    self.0[k] $op o.0[k];
                }
                self
            }
        }
    };
}
lane_op!(Add, add, +=);
lane_op!(Sub, sub, -=);
lane_op!(Mul, mul, *=);
lane_op!(Div, div, /=);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Lanes<L>;
    #[inline(always)]
    fn neg(mut self) -> Lanes<L> {
        for k in 0..L {
            self.0[k] = -self.0[k];
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loads_past_the_end_repeat_the_last_strip_and_stores_drop_them() {
        let row = [1.0, 2.0, 3.0];
        assert_eq!(Lanes::<2>::load(&row, 0).0, [1.0, 2.0]);
        assert_eq!(Lanes::<2>::load(&row, 2).0, [3.0, 3.0]);
        assert_eq!(Lanes::<4>::load(&row, 0).0, [1.0, 2.0, 3.0, 3.0]);
        let mut out = [0.0; 3];
        Lanes::<2>::splat(7.0).store(&mut out, 2);
        assert_eq!(out, [0.0, 0.0, 7.0]);
        Lanes::<4>::load(&row, 0).store(&mut out, 0);
        assert_eq!(out, row);
    }

    fn scalar_operations<const L: usize>() {
        let a = Lanes::<L>(std::array::from_fn(|k| 0.3 + k as f64 * 1.7));
        let b = Lanes::<L>(std::array::from_fn(|k| -1.1 + k as f64 * 0.9));
        let r = (a * b - a / b + a).max(-b);
        for k in 0..L {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!(r.0[k].to_bits(), (x * y - x / y + x).max(-y).to_bits());
        }
        assert!(a.any_abs_above(1.0, L) && !a.any_abs_above(100.0, L));
        assert!(b.all_abs_below(2.0 + L as f64, L) && !b.all_abs_below(0.5, L));
        // Only the first lanes count.
        assert!(!a.any_abs_above(1.0, 1) && a.all_abs_below(1.0, 1));
        assert_eq!(b.abs_first(1).0[0], 1.1);
        assert!(b.abs_first(1).0[1..].iter().all(|&v| v == 0.0));
        assert_eq!(a.max_lane(), a.0[L - 1]);
    }

    #[test]
    fn lanes_are_the_scalar_operations() {
        scalar_operations::<2>();
        scalar_operations::<4>();
    }
}
