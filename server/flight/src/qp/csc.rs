//! Compressed sparse column matrices: the storage both QP backends and the MPC's problem share.

use super::QpError;

/// Compressed sparse column matrix, 0-based, row indices sorted within each column.
#[derive(Debug, Clone, PartialEq)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column start offsets into `rowval`/`nzval` (length ncols + 1).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry (zeros allowed and kept).
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// An `nrows × ncols` matrix with no stored entries.
    pub fn empty(nrows: usize, ncols: usize) -> CscMatrix {
        CscMatrix {
            nrows,
            ncols,
            colptr: vec![0; ncols + 1],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    /// Builds from (row, col, value) triplets; duplicates are summed, explicit zeros are kept as
    /// structural entries.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        entries: &[(usize, usize, f64)],
    ) -> Result<CscMatrix, QpError> {
        for &(r, c, _) in entries {
            if r >= nrows || c >= ncols {
                return Err(QpError::Structure {
                    field: "triplets",
                    message: format!("entry ({r}, {c}) outside a {nrows}×{ncols} matrix"),
                });
            }
        }
        let mut sorted: Vec<(usize, usize, f64)> = entries.to_vec();
        sorted.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0usize; ncols + 1];
        let mut rowval = Vec::with_capacity(sorted.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(sorted.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in sorted {
            if last == Some((r, c)) {
                *nzval.last_mut().expect("a previous entry exists") += v;
                continue;
            }
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = Some((r, c));
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        Ok(CscMatrix {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.rowval.len()
    }

    /// Position in `nzval` of entry (row, col), if it is stored.
    pub fn index_of(&self, row: usize, col: usize) -> Option<usize> {
        if col >= self.ncols {
            return None;
        }
        let (a, b) = (self.colptr[col], self.colptr[col + 1]);
        self.rowval[a..b].binary_search(&row).ok().map(|k| a + k)
    }

    /// True when both matrices have the same shape and stored positions.
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// Checks shape, ordering and finiteness; `field` names the matrix in errors.
    pub fn validate(&self, field: &'static str) -> Result<(), QpError> {
        let bad = |message: String| QpError::Structure { field, message };
        if self.colptr.len() != self.ncols + 1 {
            return Err(bad(format!(
                "colptr has {} entries for {} columns",
                self.colptr.len(),
                self.ncols
            )));
        }
        if self.colptr[0] != 0 || self.colptr[self.ncols] != self.rowval.len() {
            return Err(bad("colptr must start at 0 and end at nnz".into()));
        }
        if self.rowval.len() != self.nzval.len() {
            return Err(bad(format!(
                "{} row indices but {} values",
                self.rowval.len(),
                self.nzval.len()
            )));
        }
        for c in 0..self.ncols {
            let (a, b) = (self.colptr[c], self.colptr[c + 1]);
            if a > b {
                return Err(bad(format!("colptr decreases at column {c}")));
            }
            for k in a..b {
                if self.rowval[k] >= self.nrows {
                    return Err(bad(format!(
                        "row {} in column {c} outside {} rows",
                        self.rowval[k], self.nrows
                    )));
                }
                if k > a && self.rowval[k] <= self.rowval[k - 1] {
                    return Err(bad(format!("rows in column {c} not strictly increasing")));
                }
            }
        }
        if let Some(k) = self.nzval.iter().position(|v| !v.is_finite()) {
            return Err(QpError::NonFinite {
                field,
                index: k,
                value: self.nzval[k],
            });
        }
        Ok(())
    }

    /// y += A·x.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (span, xc) in self.colptr.windows(2).zip(x) {
            for k in span[0]..span[1] {
                y[self.rowval[k]] += self.nzval[k] * xc;
            }
        }
    }

    /// y += Aᵀ·x.
    pub fn tr_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (span, yc) in self.colptr.windows(2).zip(y.iter_mut()) {
            for k in span[0]..span[1] {
                *yc += self.nzval[k] * x[self.rowval[k]];
            }
        }
    }

    /// y += S·x for the symmetric S whose upper triangle this matrix stores.
    pub fn sym_upper_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                let r = self.rowval[k];
                y[r] += self.nzval[k] * x[c];
                if r != c {
                    y[c] += self.nzval[k] * x[r];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn csc_helpers() {
        let a =
            CscMatrix::from_triplets(3, 2, &[(2, 0, 1.0), (0, 0, 2.0), (1, 1, 0.0), (2, 0, 0.5)])
                .unwrap();
        assert_eq!(a.colptr, vec![0, 2, 3]);
        assert_eq!(a.rowval, vec![0, 2, 1]);
        assert_eq!(a.nzval, vec![2.0, 1.5, 0.0], "duplicates summed, zero kept");
        assert_eq!(a.index_of(2, 0), Some(1));
        assert_eq!(a.index_of(1, 0), None);
        assert_eq!(a.index_of(1, 1), Some(2));
        let mut y = vec![0.0; 3];
        a.mul_add(&[1.0, 2.0], &mut y);
        assert_eq!(y, vec![2.0, 0.0, 1.5]);
        let mut x = vec![0.0; 2];
        a.tr_mul_add(&[1.0, 1.0, 2.0], &mut x);
        assert_eq!(x, vec![5.0, 0.0]);
        assert!(CscMatrix::from_triplets(2, 2, &[(2, 0, 1.0)]).is_err());
        let mut bad = a.clone();
        bad.rowval.swap(0, 1);
        assert!(matches!(
            bad.validate("a"),
            Err(QpError::Structure { field: "a", .. })
        ));
    }
}
