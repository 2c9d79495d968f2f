//! Small dense matrices (the mass inverse, [K C], the modes at the strips) stored column by
//! column with the rows padded, so that a matrix-vector product runs with rows as lanes: every
//! operation vertical, none of the horizontal sums that end one dot product per row.
//!
//! Each lane reproduces `dot(row, y)`'s order exactly (four partial sums over the columns below
//! the last multiple of four, the rest in order, then (s0 + s2) + (s1 + s3) + rest), so a row
//! gets the same bits either way.

use super::lanes::Lanes;

/// Rows are padded to a multiple of this: any lane width up to it loads whole.
const ROW_PAD: usize = 4;

#[derive(Debug, Clone)]
pub(super) struct LaneMatrix {
    rows: usize,
    cols: usize,
    /// Rows rounded up to a multiple of `ROW_PAD`; the padding holds zeros.
    padded_rows: usize,
    /// Entry (r, c) at c * padded_rows + r.
    data: Vec<f64>,
}

impl LaneMatrix {
    pub(super) fn new(rows: usize, cols: usize, entry: impl Fn(usize, usize) -> f64) -> Self {
        let padded_rows = rows.div_ceil(ROW_PAD) * ROW_PAD;
        let mut data = vec![0.0; padded_rows * cols];
        for c in 0..cols {
            for r in 0..rows {
                data[c * padded_rows + r] = entry(r, c);
            }
        }
        Self {
            rows,
            cols,
            padded_rows,
            data,
        }
    }

    pub(super) fn set(&mut self, r: usize, c: usize, v: f64) {
        debug_assert!(r < self.rows && c < self.cols);
        self.data[c * self.padded_rows + r] = v;
    }

    /// The entries row by row (the layout `RhsData` exports).
    pub(super) fn row_major(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(self.rows * self.cols);
        for r in 0..self.rows {
            for c in 0..self.cols {
                v.push(self.data[c * self.padded_rows + r]);
            }
        }
        v
    }

    /// For rows r0..r0 + L, the dot product of each row's first `cols` entries with y, in
    /// `dot`'s order. Lanes past the last row hold the padding's zeros times y. `rows` is
    /// the matrix's row count as the caller knows it (a constant in the sized instances, so
    /// that every index here is checked at compile time).
    #[inline(always)]
    pub(super) fn dot_rows<const L: usize>(
        &self,
        rows: usize,
        r0: usize,
        cols: usize,
        y: &[f64],
    ) -> Lanes<L> {
        debug_assert_eq!(rows, self.rows);
        let pr = rows.div_ceil(ROW_PAD) * ROW_PAD;
        let data = &self.data[..pr * cols];
        let y = &y[..cols];
        let col = |c: usize| Lanes::<L>::load(&data[c * pr..(c + 1) * pr], r0);
        let z = Lanes::splat(0.0);
        let body = cols - cols % 4;
        let mut acc = [z; 4];
        for c4 in (0..body).step_by(4) {
            for k in 0..4 {
                acc[k] = acc[k] + col(c4 + k) * Lanes::splat(y[c4 + k]);
            }
        }
        let mut tail = z;
        for c in body..cols {
            tail = tail + col(c) * Lanes::splat(y[c]);
        }
        (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
    }
}

/// Dot product with four independent partial sums: a single running sum is one long chain
/// of dependent additions that neither pipelines nor vectorises. The order every row of
/// `LaneMatrix::dot_rows` reproduces.
#[inline(always)]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (a, b) = (&a[..len], &b[..len]);
    // The four partial sums as one packed value: the same operations lane by lane.
    let mut acc = Lanes::<4>::splat(0.0);
    let body = len - len % 4;
    for i in (0..body).step_by(4) {
        acc = acc + Lanes::load(a, i) * Lanes::load(b, i);
    }
    let mut tail = 0.0;
    for i in body..len {
        tail += a[i] * b[i];
    }
    let acc = acc.0;
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows_as_lanes_match_dot<const L: usize>(rows: usize, cols: usize) {
        let entry = |r: usize, c: usize| ((r * 31 + c * 17) as f64 * 0.37).sin() * 1e3;
        let y: Vec<f64> = (0..cols).map(|c| (c as f64 * 1.3).cos() * 1e-2).collect();
        let m = LaneMatrix::new(rows, cols, entry);
        for r0 in (0..rows).step_by(L) {
            let got = m.dot_rows::<L>(rows, r0, cols, &y);
            for k in 0..L.min(rows - r0) {
                let row: Vec<f64> = (0..cols).map(|c| entry(r0 + k, c)).collect();
                assert_eq!(
                    got.0[k].to_bits(),
                    dot(&row, &y).to_bits(),
                    "{rows}x{cols}, row {}",
                    r0 + k
                );
            }
        }
    }

    #[test]
    fn each_lane_has_the_bits_of_its_rows_dot_product() {
        for (rows, cols) in [(6, 6), (6, 12), (7, 14), (6, 10), (1, 3), (9, 5)] {
            rows_as_lanes_match_dot::<2>(rows, cols);
            rows_as_lanes_match_dot::<4>(rows, cols);
        }
    }

    #[test]
    fn row_major_and_set_round_trip() {
        let mut m = LaneMatrix::new(3, 2, |r, c| (10 * r + c) as f64);
        m.set(2, 1, -1.0);
        assert_eq!(m.row_major(), vec![0.0, 1.0, 10.0, 11.0, 20.0, -1.0]);
    }
}
