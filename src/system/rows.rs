//! Samples of a vector signal, one row per sample: the states, inputs or
//! outputs of a flight, held in one allocation.

/// Rows of `width` values each, row major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Rows {
    width: usize,
    data: Vec<f64>,
}

impl Rows {
    /// No rows, each of `width` values.
    pub fn new(width: usize) -> Self {
        Rows { width, data: Vec::new() }
    }

    /// No rows yet, room for `rows` of `width` values.
    pub fn with_capacity(width: usize, rows: usize) -> Self {
        Rows { width, data: Vec::with_capacity(width * rows) }
    }

    /// The rows of `data` (row major), `width` values each; `None` where its
    /// length is not a whole number of rows.
    pub fn from_flat(width: usize, data: Vec<f64>) -> Option<Self> {
        let whole = if width == 0 { data.is_empty() } else { data.len().is_multiple_of(width) };
        whole.then_some(Rows { width, data })
    }

    /// The rows of `rows`, each `width` values long.
    pub fn from_rows<R: AsRef<[f64]>>(width: usize, rows: impl IntoIterator<Item = R>) -> Option<Self> {
        let mut out = Rows::new(width);
        for r in rows {
            let r = r.as_ref();
            if r.len() != width {
                return None;
            }
            out.data.extend_from_slice(r);
        }
        Some(out)
    }

    /// Values per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.width).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `k`.
    #[inline]
    pub fn row(&self, k: usize) -> &[f64] {
        &self.data[k * self.width..(k + 1) * self.width]
    }

    /// Row `k`, to change.
    #[inline]
    pub fn row_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.data[k * self.width..(k + 1) * self.width]
    }

    /// The first row, if any.
    pub fn first(&self) -> Option<&[f64]> {
        (!self.is_empty()).then(|| self.row(0))
    }

    /// The last row, if any.
    pub fn last(&self) -> Option<&[f64]> {
        (!self.is_empty()).then(|| self.row(self.len() - 1))
    }

    /// Append a row (its length must be the width).
    #[inline]
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.width);
        self.data.extend_from_slice(row);
    }

    /// Drop every row.
    pub fn clear(&mut self) {
        self.data.clear();
    }

    /// Make room for `rows` more rows.
    pub fn reserve(&mut self, rows: usize) {
        self.data.reserve(rows * self.width);
    }

    /// The rows in order.
    pub fn iter(&self) -> std::iter::Take<std::slice::ChunksExact<'_, f64>> {
        // (a zero width has no rows to give)
        self.data.chunks_exact(self.width.max(1)).take(self.len())
    }

    /// Column `j` as a series, one value per row.
    pub fn column(&self, j: usize) -> Vec<f64> {
        self.iter().map(|r| r[j]).collect()
    }

    /// The last `n` rows (all of them where there are fewer).
    pub fn tail(&self, n: usize) -> Rows {
        let keep = n.min(self.len());
        Rows { width: self.width, data: self.data[(self.len() - keep) * self.width..].to_vec() }
    }

    /// Every value, row major.
    pub fn as_flat(&self) -> &[f64] {
        &self.data
    }
}

impl<'a> IntoIterator for &'a Rows {
    type Item = &'a [f64];
    type IntoIter = std::iter::Take<std::slice::ChunksExact<'a, f64>>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_hold_their_values_in_order() {
        let r = Rows::from_rows(2, [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]).unwrap();
        assert_eq!((r.len(), r.width()), (3, 2));
        assert_eq!(r.row(1), &[3.0, 4.0]);
        assert_eq!(r.column(1), vec![2.0, 4.0, 6.0]);
        assert_eq!(r.iter().count(), 3);
        assert_eq!(r.last(), Some(&[5.0, 6.0][..]));
        assert!(Rows::from_rows(2, [vec![1.0]]).is_none());
        assert!(Rows::from_flat(2, vec![1.0, 2.0, 3.0]).is_none());
        let empty = Rows::new(0);
        assert_eq!((empty.len(), empty.iter().count()), (0, 0));
    }
}
