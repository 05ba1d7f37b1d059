//! The sparse map T from one stage's variables y_k to the next stage's live variables, and its two
//! products in the backward elimination (riccati.rs): X = P T and the lower triangle of Tᵀ X.
//!
//! The map is stored by column of y_k; consecutive columns with the same rows (in the same order)
//! form a run of up to four columns (within one 4-block) that share every load of the dense factor. Each entry of a
//! product column is one sum over that column's terms in their stored order, even-numbered and
//! odd-numbered terms in two partial sums added at the end — whatever the run, the block width
//! or the build (portable or AVX2, no fused multiply-add), so all of them give the same bits.
//!
//! X is needed only where Tᵀ X reads it: column a of X only at the rows of the columns of T up to
//! a's 4-block (the lower triangle of Tᵀ X). The stage maps are sparse (a state of x_k reaches few
//! states of x_{k+1}), so the earlier columns of X need few rows: per 4-block of columns the map
//! keeps which 4-blocks of rows are needed ([`StageMap::needed`]), and X = P T and its transpose
//! compute and move only those.
//!
//! The offsets into the dense factors (row · leading dimension) are computed and checked once per
//! analysis ([`StageMap::finish`]); the products check the factors' lengths once per call and then
//! read without bounds checks.

/// Marks a map entry whose value is the identity (a held input carried to the next stage).
pub(super) const IDENTITY: u32 = u32::MAX;

/// Consecutive columns col … col + cols − 1 (cols ≤ 4, in one 4-block) with the same `len` rows; column g's
/// terms are at t0 + g·len.
#[derive(Debug, Clone, Copy)]
struct Run {
    col: u32,
    cols: u32,
    t0: u32,
    len: u32,
}

/// One stage's map, by column of y_k.
#[derive(Debug, Clone, Default)]
pub(super) struct StageMap {
    /// Column starts (ny + 1).
    pub colptr: Vec<u32>,
    /// Row in the live variables of stage k+1 per entry.
    pub rows: Vec<u32>,
    /// The entries whose value comes from `a_eq.nzval` (negated): (entry, position in nzval). The
    /// others are identities, whose value 1 is set once, when they are pushed.
    source: Vec<(u32, u32)>,
    /// The entries' values of the current solve ([`StageMap::set_values`]).
    pub values: Vec<f64>,
    /// One past the largest position in `source` (the length `a_eq.nzval` must at least have).
    source_end: usize,
    /// row · ld1 (into P of stage k+1) and row · ldy (into Xᵀ) per entry.
    off_p: Vec<u32>,
    off_xt: Vec<u32>,
    runs: Vec<Run>,
    /// Per 4-block of columns of y_k: the 4-blocks of rows of X that Tᵀ X reads in those columns
    /// (bit b for rows 4b … 4b + 3), and the number of distinct rows read.
    needed: Vec<u64>,
    needed_rows: Vec<u32>,
    /// Sizes the offsets were made for: live variables of stage k+1 and variables of stage k.
    n1: usize,
    ny: usize,
}

/// Rounds up to a multiple of 4.
fn pad4(n: usize) -> usize {
    (n + 3) & !3
}

impl StageMap {
    /// Empty storage for up to `entries` entries over up to `cols` columns.
    pub fn with_capacity(entries: usize, cols: usize) -> Self {
        Self {
            colptr: Vec::with_capacity(cols + 1),
            rows: Vec::with_capacity(entries),
            source: Vec::with_capacity(entries),
            values: Vec::with_capacity(entries),
            off_p: Vec::with_capacity(entries),
            off_xt: Vec::with_capacity(entries),
            runs: Vec::with_capacity(cols),
            needed: Vec::with_capacity(cols.div_ceil(4)),
            needed_rows: Vec::with_capacity(cols.div_ceil(4)),
            source_end: 0,
            n1: 0,
            ny: 0,
        }
    }

    /// Starts a new analysis (no allocation).
    pub fn clear(&mut self) {
        self.colptr.clear();
        self.rows.clear();
        self.source.clear();
        self.values.clear();
        self.off_p.clear();
        self.off_xt.clear();
        self.runs.clear();
        self.needed.clear();
        self.needed_rows.clear();
        self.source_end = 0;
    }

    /// Starts the next column.
    pub fn start_column(&mut self) {
        self.colptr.push(self.rows.len() as u32);
    }

    /// Appends an entry to the current column.
    pub fn push(&mut self, row: u32, source: u32) {
        if source == IDENTITY {
            self.values.push(1.0);
        } else {
            self.source.push((self.rows.len() as u32, source));
            self.source_end = self.source_end.max(source as usize + 1);
            self.values.push(0.0);
        }
        self.rows.push(row);
    }

    /// Closes the last column and prepares the products for n1 live variables at stage k+1 and
    /// ny variables at stage k. Panics if a row is out of range (a defect of the analysis): the
    /// products' unchecked reads rely on every row being below n1.
    pub fn finish(&mut self, n1: usize, ny: usize) {
        self.colptr.push(self.rows.len() as u32);
        assert_eq!(self.colptr.len(), ny + 1, "one column per variable");
        assert!(
            self.rows.iter().all(|&r| (r as usize) < n1),
            "map row out of range"
        );
        let (ld1, ldy) = (pad4(n1), pad4(ny));
        assert!(ld1 / 4 <= 64, "row blocks of X fit a u64 mask");
        self.n1 = n1;
        self.ny = ny;
        self.off_p.extend(self.rows.iter().map(|&r| r * ld1 as u32));
        self.off_xt
            .extend(self.rows.iter().map(|&r| r * ldy as u32));
        let col = |c: usize| self.colptr[c] as usize..self.colptr[c + 1] as usize;
        let mut c = 0;
        while c < ny {
            // Only within a 4-block, so that every column of Tᵀ X in a run starts at one row.
            let mut cols = 1;
            while c + cols < ny
                && (c + cols) % 4 != 0
                && self.rows[col(c)] == self.rows[col(c + cols)]
            {
                cols += 1;
            }
            self.runs.push(Run {
                col: c as u32,
                cols: cols as u32,
                t0: self.colptr[c],
                len: col(c).len() as u32,
            });
            c += cols;
        }
        // Column a of X is read by Tᵀ X at the rows of every column of T in a 4-block up to a's
        // (the lower triangle from each column's 4-block): a union growing block by block.
        // Rows below ld1 ≤ 256 (asserted above): a 256-bit set of the rows read.
        let (mut blocks, mut rows) = (0u64, [0u64; 4]);
        for cb in 0..ldy / 4 {
            for c in 4 * cb..(4 * cb + 4).min(ny) {
                for &r in &self.rows[col(c)] {
                    blocks |= 1 << (r / 4);
                    rows[r as usize / 64] |= 1 << (r % 64);
                }
            }
            self.needed.push(blocks);
            self.needed_rows
                .push(rows.iter().map(|w| w.count_ones()).sum());
        }
    }

    /// Per 4-block of columns of X: which 4-blocks of its rows are computed (bit b: rows 4b …
    /// 4b + 3); every row Tᵀ X reads in those columns is in them.
    pub fn needed(&self) -> &[u64] {
        &self.needed
    }

    /// The distinct rows of X that Tᵀ X reads in column c.
    pub fn needed_rows(&self, c: usize) -> usize {
        self.needed_rows[c / 4] as usize
    }

    /// The entries' values from the problem's A_eq values (stored negated) for this solve.
    pub fn set_values(&mut self, a_nz: &[f64]) {
        assert!(
            a_nz.len() >= self.source_end,
            "A_eq values shorter than the map's pattern"
        );
        for &(entry, src) in &self.source {
            // SAFETY: every entry was pushed with its value (entry < values.len()), and every
            // source position is below source_end ≤ a_nz.len() (asserted above).
            unsafe {
                *self.values.get_unchecked_mut(entry as usize) = -*a_nz.get_unchecked(src as usize);
            }
        }
    }

    /// m = Tᵀ p1 over the ny columns (p1: the linear term of stage k+1, at least n1 values),
    /// each entry one sum over its column's terms in order.
    #[inline(always)]
    pub fn transpose_times_vec(&self, p1: &[f64], m: &mut [f64]) {
        assert!(p1.len() >= self.n1 && m.len() >= self.ny && self.colptr.len() == self.ny + 1);
        for (a, out) in m[..self.ny].iter_mut().enumerate() {
            // SAFETY: a + 1 < colptr.len() (asserted above), the column's terms lie in rows and
            // values (`finish`), and every row is below n1 ≤ p1.len() (`finish`'s assertion).
            unsafe {
                let (t0, t1) = (
                    *self.colptr.get_unchecked(a) as usize,
                    *self.colptr.get_unchecked(a + 1) as usize,
                );
                let mut acc = 0.0;
                for t in t0..t1 {
                    let r = *self.rows.get_unchecked(t) as usize;
                    acc += *self.values.get_unchecked(t) * *p1.get_unchecked(r);
                }
                *out = acc;
            }
        }
    }

    /// Columns 0 … ny − 1 of X = P T (ld1 × ny, leading dimension ld1 = pad4(n1)), for P of
    /// stage k+1 (ld1 × ld1, full symmetric, padding zero), in the 4-blocks of rows
    /// [`Self::needed`] names for each column's 4-block (the other entries are left as they are).
    #[inline(always)]
    pub fn times_p<const AVX: bool>(&self, p1: &[f64], x: &mut [f64]) {
        let ld1 = pad4(self.n1);
        assert!(p1.len() >= ld1 * ld1 && x.len() >= ld1 * self.ny);
        for run in &self.runs {
            let mut blocks = self.needed[run.col as usize / 4];
            while blocks != 0 {
                // The next stretch of consecutive needed 4-blocks.
                let first = blocks.trailing_zeros() as usize;
                let stretch = (!(blocks >> first)).trailing_zeros() as usize;
                blocks &= !(((1u64 << stretch) - 1) << first);
                let (start, end) = (4 * first, 4 * (first + stretch));
                // SAFETY: every offset is row · ld1 with row < n1 (`finish`) and end ≤ ld1 (the
                // mask has only blocks below ld1 / 4), so the values from offset + start to
                // offset + end lie in p1; the destination columns are below ny.
                unsafe { self.run::<AVX>(run, &self.off_p, p1, x, ld1, start, end) };
            }
        }
    }

    /// The lower triangle of M = Tᵀ X (ldy × ldy, ldy = pad4(ny)), each column from its 4-block,
    /// from xt = Xᵀ (ldy × ld1).
    #[inline(always)]
    pub fn transpose_times<const AVX: bool>(&self, xt: &[f64], mm: &mut [f64]) {
        let (ld1, ldy) = (pad4(self.n1), pad4(self.ny));
        assert!(xt.len() >= ldy * ld1 && mm.len() >= ldy * ldy);
        for run in &self.runs {
            let start = run.col as usize & !3;
            // SAFETY: every offset is row · ldy with row < n1 ≤ ld1, so the ldy − start values
            // from offset + start lie in xt; the destination columns are below ny ≤ ldy.
            unsafe { self.run::<AVX>(run, &self.off_xt, xt, mm, ldy, start, ldy) };
        }
    }

    /// dst[(col + g)·ld + start + i] = Σ_t value_{g,t} · src[off_t + start + i] for i < end − start
    /// (start and end multiples of 4).
    ///
    /// # Safety
    /// For every offset of the run's terms, off + end ≤ src.len(); end ≤ ld; (col + cols)·ld ≤
    /// dst.len(); AVX only where the processor has AVX2.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn run<const AVX: bool>(
        &self,
        run: &Run,
        offs: &[u32],
        src: &[f64],
        dst: &mut [f64],
        ld: usize,
        start: usize,
        end: usize,
    ) {
        let (t0, len, col) = (run.t0 as usize, run.len as usize, run.col as usize);
        debug_assert!(t0 + run.cols as usize * len <= self.values.len() && end <= ld);
        // SAFETY (every unchecked access and call): a run's columns are consecutive with `len`
        // terms each from t0 (`finish`), so its terms lie in `offs` and `values` (one entry per
        // term); the destination columns lie in dst by the caller's contract, and every call
        // covers whole 4-blocks of the end − start rows from start.
        let offs = unsafe { offs.get_unchecked(t0..t0 + len) };
        let values = &self.values;
        let dst = dst.as_mut_ptr();
        let rows = end - start;
        macro_rules! strip {
            ($g:literal, $b:literal, $done:expr) => {{
                let vals: [&[f64]; $g] = std::array::from_fn(|g| unsafe {
                    values.get_unchecked(t0 + g * len..t0 + (g + 1) * len)
                });
                let cols: [*mut f64; $g] =
                    std::array::from_fn(|g| unsafe { dst.add((col + g) * ld + start) });
                unsafe { strip::<AVX, $g, $b>(vals, offs, src, cols, start, rows, $done) }
            }};
        }
        match run.cols {
            1 => {
                let done = strip!(1, 4, 0);
                match (rows - done) / 4 {
                    3 => strip!(1, 3, done),
                    2 => strip!(1, 2, done),
                    1 => strip!(1, 1, done),
                    _ => done,
                };
            }
            2 => {
                let done = strip!(2, 2, 0);
                strip!(2, 1, done);
            }
            3 => {
                strip!(3, 1, 0);
            }
            _ => {
                strip!(4, 1, 0);
            }
        }
    }
}

/// [`StageMap::run`] for G columns (each from its pointer at row `start`), B 4-blocks at a time
/// from row start + done while whole B-blocks remain; returns the rows done.
///
/// # Safety
/// For every offset, off + start + rows ≤ src.len(); each column pointer is valid for `rows`
/// writes; AVX only where the processor has AVX2.
#[inline(always)]
unsafe fn strip<const AVX: bool, const G: usize, const B: usize>(
    vals: [&[f64]; G],
    offs: &[u32],
    src: &[f64],
    cols: [*mut f64; G],
    start: usize,
    rows: usize,
    mut done: usize,
) -> usize {
    while rows - done >= 4 * B {
        // SAFETY: done + 4·B ≤ rows, within each column's `rows` values.
        let out = cols.map(|c| unsafe { c.add(done) });
        // SAFETY: the caller's contract.
        unsafe { kernel::<AVX, G, B>(vals, offs, src, start + done, out) };
        done += 4 * B;
    }
    done
}

/// B 4-blocks from row `at` of G columns sharing the term offsets `offs`, column g's values in
/// vals[g]: even and odd terms in two partial sums each, in order, added at the end.
///
/// # Safety
/// off + at + 4·B ≤ src.len() for every offset; each out pointer is valid for 4·B writes; AVX
/// only where the processor has AVX2.
#[inline(always)]
unsafe fn kernel<const AVX: bool, const G: usize, const B: usize>(
    vals: [&[f64]; G],
    offs: &[u32],
    src: &[f64],
    at: usize,
    out: [*mut f64; G],
) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: as this function's.
        unsafe { avx2::kernel::<G, B>(vals, offs, src, at, out) };
        return;
    }
    let mut even = [[[0.0f64; 4]; B]; G];
    let mut odd = [[[0.0f64; 4]; B]; G];
    let len = offs.len();
    let mut j = 0;
    // SAFETY (both calls): j < len (the loop conditions) and the caller's contract.
    while j + 1 < len {
        unsafe { add_term(&mut even, vals, offs, src, at, j) };
        unsafe { add_term(&mut odd, vals, offs, src, at, j + 1) };
        j += 2;
    }
    if j < len {
        unsafe { add_term(&mut even, vals, offs, src, at, j) };
    }
    for g in 0..G {
        for b in 0..B {
            for l in 0..4 {
                // SAFETY: out[g] is valid for 4·B writes.
                unsafe { *out[g].add(4 * b + l) = even[g][b][l] + odd[g][b][l] };
            }
        }
    }
}

/// acc[g][b] += vals[g][j] · src[offs[j] + at + 4b ..][..4] (a multiply, then an add). A
/// function rather than a closure, which would be compiled on its own and called per term.
///
/// # Safety
/// j < offs.len() = vals[g].len(); off + at + 4·B ≤ src.len() for every offset.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // acc and vals indexed in lockstep
unsafe fn add_term<const G: usize, const B: usize>(
    acc: &mut [[[f64; 4]; B]; G],
    vals: [&[f64]; G],
    offs: &[u32],
    src: &[f64],
    at: usize,
    j: usize,
) {
    let base = unsafe { *offs.get_unchecked(j) } as usize + at;
    for b in 0..B {
        let s = unsafe { src.get_unchecked(base + 4 * b..base + 4 * b + 4) };
        let [s0, s1, s2, s3] = [s[0], s[1], s[2], s[3]];
        for g in 0..G {
            let c = unsafe { *vals[g].get_unchecked(j) };
            let a = &mut acc[g][b];
            *a = [a[0] + c * s0, a[1] + c * s1, a[2] + c * s2, a[3] + c * s3];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{_mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd};
    use std::arch::x86_64::{_mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd};

    /// acc[g][b] += vals[g][j] · src[offs[j] + at + 4b ..][..4]. A macro: a target-feature
    /// function cannot be forced inline.
    macro_rules! add_term {
        ($acc:expr, $vals:expr, $offs:expr, $src:expr, $at:expr, $j:expr) => {{
            let j: usize = $j;
            // SAFETY: j < offs.len() = vals[g].len() and base + 4·B ≤ src.len() (the caller's
            // contract).
            let base = unsafe { *$offs.get_unchecked(j) } as usize + $at;
            for b in 0..B {
                let s = unsafe { _mm256_loadu_pd($src.as_ptr().add(base + 4 * b)) };
                for g in 0..G {
                    let c = _mm256_set1_pd(unsafe { *$vals[g].get_unchecked(j) });
                    $acc[g][b] = _mm256_add_pd($acc[g][b], _mm256_mul_pd(c, s));
                }
            }
        }};
    }

    /// [`super::kernel`] 4 lanes at a time: the same products and sums in the same order.
    ///
    /// # Safety
    /// As [`super::kernel`]'s.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn kernel<const G: usize, const B: usize>(
        vals: [&[f64]; G],
        offs: &[u32],
        src: &[f64],
        at: usize,
        out: [*mut f64; G],
    ) {
        let mut even = [[_mm256_setzero_pd(); B]; G];
        let mut odd = [[_mm256_setzero_pd(); B]; G];
        let len = offs.len();
        let mut j = 0;
        while j + 1 < len {
            add_term!(even, vals, offs, src, at, j);
            add_term!(odd, vals, offs, src, at, j + 1);
            j += 2;
        }
        if j < len {
            add_term!(even, vals, offs, src, at, j);
        }
        for g in 0..G {
            for b in 0..B {
                // SAFETY: out[g] is valid for 4·B writes.
                unsafe {
                    _mm256_storeu_pd(out[g].add(4 * b), _mm256_add_pd(even[g][b], odd[g][b]))
                };
            }
        }
    }
}
