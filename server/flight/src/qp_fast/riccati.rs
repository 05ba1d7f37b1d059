//! The equality-constrained kernel: with some input components fixed, solve the multistage QP
//! exactly by a Riccati-type backward elimination and a forward sweep.
//!
//! Written around a base point z̄ (fixed inputs at their values, free inputs 0, states simulated
//! from x_0), the problem in δ = z − z̄ has homogeneous dynamics δx_{k+1} = A_k δx_k + B_k δu,
//! δx_0 = 0, and the cost ½ δᵀPδ + ∇f(z̄)ᵀδ. At stage k the cost-to-go is a dense quadratic over
//! the *live* variables only: the components of δx_k that some free input can reach (the others
//! are identically 0 — e.g. all of x_0, α_g, and the thrusts before the first free throttle) and
//! the free inputs decided earlier that are still needed (held inputs such as Δs_11 over the tail,
//! or v_j until v_{j+1}, to which its rate cost ties it). Each backward step substitutes the
//! dynamics (a sparse map T from this stage's variables to the next stage's live ones), adds the
//! stage cost and eliminates the inputs decided at that stage by a Cholesky factorisation (a Schur
//! complement): the Riccati recursion, on the multi-rate input structure.
//!
//! Dense blocks are column-major with leading dimensions padded to a multiple of 4 (padding kept
//! at zero), so every inner loop runs over whole 4-wide blocks. The same code is compiled a second
//! time with AVX2 enabled and chosen at run time, with explicit 4-wide arithmetic in the term
//! accumulations and the Schur complement's 4 × 4 tiles and register shuffles in the transposes;
//! it uses no fused multiply-add and keeps the order of every sum, so both builds give
//! bit-identical results.

// The dense kernels index several arrays in lockstep; index loops read clearer there.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use super::layout::Structure;
use super::stage_map::{IDENTITY, StageMap};
use crate::qp::lru::Lru;

const NONE: u32 = u32::MAX;

/// Fixed sets whose analysis is kept (the MPC alternates between a pinned and a free first throttle).
const SYMBOLIC_CACHE: usize = 3;

/// Rounds up to a multiple of 4.
fn pad4(n: usize) -> usize {
    (n + 3) & !3
}

/// The analysis of one fixed set: live variables per knot and the maps' sparsity.
#[derive(Debug, Clone)]
struct Symbolic {
    fixed: Vec<bool>,
    /// Which state components are live, per knot (k·nx + s).
    live_state: Vec<bool>,
    /// Position in y_k of a live state (k·nx + s) or input component (k·nu + u), else NONE.
    pos_state: Vec<u32>,
    pos_input: Vec<u32>,
    /// Per knot: live states, then live earlier-decided inputs, then inputs decided here.
    states: Vec<Vec<u16>>,
    alive: Vec<Vec<u16>>,
    born: Vec<Vec<u16>>,
    maps: Vec<StageMap>,
    /// Per knot: where each stage-cost entry goes (position in the knot's dense cost matrix, the
    /// lower triangle) and where its value is (position in `p_upper.nzval`), in the order added.
    cost_at: Vec<Vec<(u32, u32)>>,
    /// Multiply-adds of one numeric solve on this analysis ([`Symbolic::multiply_adds`]).
    cost: [u64; 2],
}

/// What the kernel did since its counters were last reset (reported in `qp::SolveProfile`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct KernelCounters {
    pub symbolic_builds: u32,
    pub multiply_adds: u64,
    pub live_multiply_adds: u64,
    pub symbolic_ns: u64,
    pub factor_ns: u64,
    pub sweep_ns: u64,
}

/// Preallocated buffers of the kernel; sized once from the all-free structure (the largest).
pub(crate) struct Kernel {
    nx: usize,
    stages: usize,
    nu: usize,
    /// Analyses of recent fixed sets (all slots preallocated; rebuilt in place).
    symbolic: Lru<Symbolic>,
    /// Scratch for building the maps: (column, order, row, source).
    scratch: Vec<(u32, u32, u32, u32)>,
    /// Cost-to-go per knot: Hessian (padded column-major, full symmetric) and linear term.
    p: Vec<Vec<f64>>,
    pv: Vec<Vec<f64>>,
    /// Per stage: Cholesky factor of the eliminated block, KT = M_ξu L⁻ᵀ, kk = L⁻¹ m_u, 1 / L_jj.
    chol: Vec<Vec<f64>>,
    kt: Vec<Vec<f64>>,
    kk: Vec<Vec<f64>>,
    inv_diag: Vec<Vec<f64>>,
    x: Vec<f64>,
    xt: Vec<f64>,
    mm: Vec<f64>,
    mv: Vec<f64>,
    xi: Vec<f64>,
    w: Vec<f64>,
    terms: Vec<(f64, u32)>,
    /// Use the AVX2 build when the processor has it.
    allow_avx2: bool,
    /// Counts and times of the solves since the owner last reset them.
    pub(crate) counters: KernelCounters,
}

/// Reasons the kernel cannot produce a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KernelFailure {
    /// An eliminated block was not positive definite (or not finite).
    NotPositiveDefinite,
}

impl Symbolic {
    /// Empty storage with room for the all-free analysis of `s`.
    fn with_capacity(s: &Structure) -> Self {
        let (nx, stages, nu) = (s.nx, s.stages, s.nu);
        let maps = (0..stages)
            .map(|i| StageMap::with_capacity(s.a[i].len() + s.b[i].len() + nu, nx + nu))
            .collect();
        Self {
            fixed: vec![false; nu],
            live_state: vec![false; (stages + 1) * nx],
            pos_state: vec![NONE; (stages + 1) * nx],
            pos_input: vec![NONE; (stages + 1) * nu],
            states: vec![Vec::with_capacity(nx); stages + 1],
            alive: vec![Vec::with_capacity(nu); stages + 1],
            born: vec![Vec::with_capacity(nu); stages + 1],
            maps,
            cost_at: (0..=stages)
                .map(|k| Vec::with_capacity(s.q[k].len() + s.r.get(k).map_or(0, Vec::len)))
                .collect(),
            cost: [0; 2],
        }
    }

    /// Number of live variables at knot k.
    fn live(&self, k: usize) -> usize {
        self.states[k].len() + self.alive[k].len()
    }

    /// Analyses the inputs not `fixed` (no allocation: every list fits its capacity).
    fn build(&mut self, s: &Structure, fixed: &[bool], scratch: &mut Vec<(u32, u32, u32, u32)>) {
        let (nx, nu, stages) = (s.nx, s.nu, s.stages);
        self.fixed.copy_from_slice(fixed);
        self.live_state.fill(false);
        for i in 0..stages {
            let (now, next) = self.live_state.split_at_mut((i + 1) * nx);
            let now = &now[i * nx..];
            for e in &s.a[i] {
                if now[e.col as usize] {
                    next[e.row as usize] = true;
                }
            }
            for e in &s.b[i] {
                if !fixed[e.col as usize] {
                    next[e.row as usize] = true;
                }
            }
        }
        self.pos_state.fill(NONE);
        self.pos_input.fill(NONE);
        for k in 0..=stages {
            let states = &mut self.states[k];
            let alive = &mut self.alive[k];
            let born = &mut self.born[k];
            states.clear();
            alive.clear();
            born.clear();
            for st in 0..nx {
                if self.live_state[k * nx + st] {
                    self.pos_state[k * nx + st] = states.len() as u32;
                    states.push(st as u16);
                }
            }
            for u in 0..nu {
                if !fixed[u] && s.alive(u, k) {
                    self.pos_input[k * nu + u] = (states.len() + alive.len()) as u32;
                    alive.push(u as u16);
                }
            }
            if k < stages {
                for u in 0..nu {
                    if !fixed[u] && s.born(u, k) {
                        self.pos_input[k * nu + u] =
                            (states.len() + alive.len() + born.len()) as u32;
                        born.push(u as u16);
                    }
                }
            }
        }
        for i in 0..stages {
            scratch.clear();
            let mut push = |col: u32, row: u32, src: u32| {
                let order = scratch.len() as u32;
                scratch.push((col, order, row, src));
            };
            for e in &s.a[i] {
                let row = self.pos_state[(i + 1) * nx + e.row as usize];
                let col = self.pos_state[i * nx + e.col as usize];
                if row != NONE && col != NONE {
                    push(col, row, e.pos);
                }
            }
            for e in &s.b[i] {
                let u = e.col as usize;
                let row = self.pos_state[(i + 1) * nx + e.row as usize];
                if !fixed[u] && row != NONE {
                    push(self.pos_input[i * nu + u], row, e.pos);
                }
            }
            for &u in &self.alive[i + 1] {
                let u = u as usize;
                push(
                    self.pos_input[i * nu + u],
                    self.pos_input[(i + 1) * nu + u],
                    IDENTITY,
                );
            }
            // (column, order) keys are unique, so the unstable (allocation-free) sort is exact.
            scratch.sort_unstable_by_key(|&(col, order, _, _)| (col, order));
            let ny = self.live(i) + self.born[i].len();
            let n1 = self.live(i + 1);
            let map = &mut self.maps[i];
            map.clear();
            let mut next = 0;
            for col in 0..ny as u32 {
                map.start_column();
                while next < scratch.len() && scratch[next].0 == col {
                    map.push(scratch[next].2, scratch[next].3);
                    next += 1;
                }
            }
            map.finish(n1, ny);
        }
        // The stage costs: x_k's own block (the terminal knot's over its live states only), then
        // the couplings of the inputs decided at k.
        for k in 0..=stages {
            let ld = if k < stages {
                pad4(self.live(k) + self.born[k].len())
            } else {
                pad4(self.states[k].len())
            };
            let list = &mut self.cost_at[k];
            list.clear();
            let mut add = |pa: u32, pb: u32, at: u32| {
                let (hi, lo) = (pa.max(pb) as usize, pa.min(pb) as usize);
                list.push(((lo * ld + hi) as u32, at));
            };
            let pos = &self.pos_state[k * nx..(k + 1) * nx];
            for e in &s.q[k] {
                let (pr, pc) = (pos[e.row as usize], pos[e.col as usize]);
                if pr != NONE && pc != NONE {
                    add(pr, pc, e.pos);
                }
            }
            if k < stages {
                let pos_in = &self.pos_input[k * nu..(k + 1) * nu];
                for e in &s.r[k] {
                    let (ua, ub) = (e.row as usize, e.col as usize);
                    if !fixed[ua] && !fixed[ub] {
                        add(pos_in[ua], pos_in[ub], e.pos);
                    }
                }
            }
        }
        self.cost = self.multiply_adds(s);
    }

    /// Multiply-adds (and plain multiplies) of one numeric solve on this analysis, read off the
    /// loops of `Kernel::numeric` and `eliminate`: [as the loops run them, over whole 4-blocks
    /// with their zero padding; on the live entries only]. Square roots and divisions (one of
    /// each per eliminated variable) are not counted.
    fn multiply_adds(&self, s: &Structure) -> [u64; 2] {
        let (mut run, mut live) = (0usize, 0usize);
        for i in 0..s.stages {
            let (n, m) = (self.live(i), self.born[i].len());
            let ld = pad4(n);
            let ny = n + m;
            let ldy = pad4(ny);
            let map = &self.maps[i];
            for c in 0..ny {
                let terms = (map.colptr[c + 1] - map.colptr[c]) as usize;
                // Column c of X = P T (the rows Tᵀ X reads, in the needed 4-blocks as run), of the
                // lower triangle of M = Tᵀ X (from c's 4-block), of m.
                let x_rows = 4 * map.needed()[c / 4].count_ones() as usize;
                run += terms * (x_rows + (ldy - (c & !3)) + 1);
                live += terms * (map.needed_rows(c) + (ny - c) + 1);
            }
            let mut both = 0;
            for j in 0..m {
                // Cholesky column j; KT column j's scaling; kk_j; then the forward sweep's w_j
                // and its back substitution.
                both += j * (m - j) + n + (j + 1) + n + (m - j);
                // KT column j: j earlier columns combined.
                run += j * ld;
                live += j * n;
            }
            for c in 0..ld {
                // Schur complement column c, in whole 4 × 4 tiles from its 4-block (live:
                // rows c…n of the n columns).
                run += m * (ld - (c & !3));
                if c < n {
                    live += m * (n - c);
                }
            }
            // Its linear term, and the forward sweep's dynamics.
            both += m * n + s.a[i].len() + s.b[i].len();
            run += both;
            live += both;
        }
        [run as u64, live as u64]
    }
}

impl Kernel {
    /// Buffers for `s`, sized for every input free.
    pub fn new(s: &Structure, allow_avx2: bool) -> Self {
        let (nx, stages, nu) = (s.nx, s.stages, s.nu);
        let max_entries = (0..stages)
            .map(|i| s.a[i].len() + s.b[i].len() + nu)
            .max()
            .unwrap_or(0);
        let mut scratch = Vec::with_capacity(max_entries);
        // Sizes with all inputs free bound every other case (live sets only shrink).
        let mut all = Symbolic::with_capacity(s);
        all.build(s, &vec![false; nu], &mut scratch);
        let ymax = (0..=stages)
            .map(|i| pad4(all.live(i) + all.born[i].len()))
            .max()
            .unwrap_or(0);
        let mmax = (0..=stages).map(|i| all.born[i].len()).max().unwrap_or(0);
        let mut k = Self {
            nx,
            stages,
            nu,
            symbolic: Lru::new(SYMBOLIC_CACHE),
            scratch,
            p: Vec::new(),
            pv: Vec::new(),
            chol: Vec::new(),
            kt: Vec::new(),
            kk: Vec::new(),
            inv_diag: Vec::new(),
            x: vec![0.0; ymax * ymax],
            xt: vec![0.0; ymax * ymax],
            mm: vec![0.0; ymax * ymax],
            mv: vec![0.0; ymax],
            xi: vec![0.0; ymax],
            w: vec![0.0; mmax],
            terms: Vec::with_capacity(mmax),
            allow_avx2,
            counters: KernelCounters::default(),
        };
        for i in 0..=stages {
            let ld = pad4(all.live(i));
            let m = all.born[i].len();
            k.p.push(vec![0.0; ld * ld]);
            k.pv.push(vec![0.0; ld]);
            k.chol.push(vec![0.0; m * m]);
            k.kt.push(vec![0.0; ld * m]);
            k.kk.push(vec![0.0; m]);
            k.inv_diag.push(vec![0.0; m]);
        }
        k.symbolic.insert(all);
        for _ in 1..SYMBOLIC_CACHE {
            let mut spare = Symbolic::with_capacity(s);
            spare.build(s, &vec![false; nu], &mut k.scratch);
            k.symbolic.insert(spare);
        }
        k
    }

    /// The cached analysis of `fixed`, building it over the least recently used entry if needed.
    fn analysis(&mut self, s: &Structure, fixed: &[bool]) -> usize {
        if let Some(i) = self.symbolic.find(|sym| sym.fixed == fixed) {
            return i;
        }
        let started = Instant::now();
        let oldest = self
            .symbolic
            .reuse_oldest()
            .expect("the kernel preallocates every slot");
        self.symbolic
            .get_mut(oldest)
            .build(s, fixed, &mut self.scratch);
        self.counters.symbolic_builds += 1;
        self.counters.symbolic_ns += started.elapsed().as_nanos() as u64;
        oldest
    }

    /// Solves for δ given the base point's gradient `grad` (length n) and the problem values;
    /// writes δ of every variable into `delta` (fixed inputs get 0).
    pub fn solve(
        &mut self,
        s: &Structure,
        fixed: &[bool],
        p_nz: &[f64],
        a_nz: &[f64],
        grad: &[f64],
        delta: &mut [f64],
    ) -> Result<(), KernelFailure> {
        let idx = self.analysis(s, fixed);
        let started = Instant::now();
        let mut sym = std::mem::replace(self.symbolic.get_mut(idx), Symbolic::empty());
        for map in &mut sym.maps {
            map.set_values(a_nz);
        }
        let result = self.numeric_dispatch(&sym, s, p_nz, a_nz, grad, delta, started);
        if result.is_ok() {
            self.counters.multiply_adds += sym.cost[0];
            self.counters.live_multiply_adds += sym.cost[1];
        }
        *self.symbolic.get_mut(idx) = sym;
        result
    }

    #[allow(clippy::too_many_arguments)]
    fn numeric_dispatch(
        &mut self,
        sym: &Symbolic,
        s: &Structure,
        p_nz: &[f64],
        a_nz: &[f64],
        grad: &[f64],
        delta: &mut [f64],
        started: Instant,
    ) -> Result<(), KernelFailure> {
        #[cfg(target_arch = "x86_64")]
        if self.allow_avx2 && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2 (checked just above).
            return unsafe { self.numeric_avx2(sym, s, p_nz, a_nz, grad, delta, started) };
        }
        self.numeric::<false>(sym, s, p_nz, a_nz, grad, delta, started)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn numeric_avx2(
        &mut self,
        sym: &Symbolic,
        s: &Structure,
        p_nz: &[f64],
        a_nz: &[f64],
        grad: &[f64],
        delta: &mut [f64],
        started: Instant,
    ) -> Result<(), KernelFailure> {
        self.numeric::<true>(sym, s, p_nz, a_nz, grad, delta, started)
    }

    /// Backward elimination and forward sweep with the maps' values in place; AVX only from
    /// [`Self::numeric_avx2`] (explicit 4-wide arithmetic in the term accumulations). The
    /// factorisation's time counts from `started` (the maps' values were set from there).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn numeric<const AVX: bool>(
        &mut self,
        sym: &Symbolic,
        s: &Structure,
        p_nz: &[f64],
        a_nz: &[f64],
        grad: &[f64],
        delta: &mut [f64],
        started: Instant,
    ) -> Result<(), KernelFailure> {
        let (nx, sv, nu) = (self.nx, s.sv, self.nu);
        let big_n = self.stages;
        // The forward sweep reads both without bounds checks.
        assert!(a_nz.len() == s.a_entries() && delta.len() == s.n);

        // Terminal cost-to-go: the cost of x_N over its live states.
        {
            let n_end = sym.states[big_n].len();
            let ld = pad4(n_end);
            let p = &mut self.p[big_n][..ld * ld];
            p.fill(0.0);
            let pv = &mut self.pv[big_n][..ld];
            pv.fill(0.0);
            for (j, &st) in sym.states[big_n].iter().enumerate() {
                pv[j] = grad[big_n * nx + st as usize];
            }
            add_stage_cost(&sym.cost_at[big_n], p_nz, p);
            mirror::<AVX>(p, n_end, ld);
        }

        for i in (0..big_n).rev() {
            let n1 = sym.live(i + 1);
            let ld1 = pad4(n1);
            let n = sym.live(i);
            let ny = n + sym.born[i].len();
            let ldy = pad4(ny);
            let (p_now, p_next) = self.p.split_at_mut(i + 1);
            let p1 = &p_next[0][..ld1 * ld1];
            let (pv_now, pv_next) = self.pv.split_at_mut(i + 1);
            let pv1 = &pv_next[0][..ld1];
            let map = &sym.maps[i];

            // X = P T (ld1 × ldy, columns past ny zero), XT = Xᵀ: both only in the 4 × 4 tiles
            // Tᵀ X reads (the others keep what an earlier stage left there, never read).
            let x = &mut self.x[..ld1 * ldy];
            map.times_p::<AVX>(p1, x);
            x[ny * ld1..].fill(0.0);
            let xt = &mut self.xt[..ldy * ld1];
            transpose::<AVX>(x, ld1, ldy, map.needed(), xt);

            // M = Tᵀ X (lower triangle, from each column's 4-block) and m = Tᵀ p.
            let mm = &mut self.mm[..ldy * ldy];
            let mv = &mut self.mv[..ldy];
            map.transpose_times::<AVX>(xt, mm);
            map.transpose_times_vec(pv1, mv);

            // Stage cost: x_i's own block, the inputs decided here and their couplings.
            add_stage_cost(&sym.cost_at[i], p_nz, mm);
            for (j, &st) in sym.states[i].iter().enumerate() {
                mv[j] += grad[i * nx + st as usize];
            }
            let pos_in = &sym.pos_input[i * nu..(i + 1) * nu];
            for &u in &sym.born[i] {
                let u = u as usize;
                mv[pos_in[u] as usize] += grad[sv + u];
            }

            eliminate::<AVX>(
                mm,
                ldy,
                ny,
                n,
                mv,
                Elimination {
                    chol: &mut self.chol[i],
                    kt: &mut self.kt[i],
                    kk: &mut self.kk[i],
                    inv_diag: &mut self.inv_diag[i],
                    p: &mut p_now[i],
                    pv: &mut pv_now[i],
                },
                &mut self.terms,
            )?;
        }

        let factored = Instant::now();
        self.counters.factor_ns += (factored - started).as_nanos() as u64;

        // Forward sweep.
        delta.fill(0.0);
        for i in 0..big_n {
            let ns = sym.states[i].len();
            let n = sym.live(i);
            let ld = pad4(n);
            let m = sym.born[i].len();
            let xi = &mut self.xi[..n];
            for (j, &st) in sym.states[i].iter().enumerate() {
                xi[j] = delta[i * nx + st as usize];
            }
            for (j, &u) in sym.alive[i].iter().enumerate() {
                xi[ns + j] = delta[sv + u as usize];
            }
            if m > 0 {
                let w = &mut self.w[..m];
                let kt = &self.kt[i];
                let chol = &self.chol[i];
                for j in 0..m {
                    w[j] = self.kk[i][j] + dot4(&kt[j * ld..j * ld + n], xi);
                }
                // Lᵀ u = −w.
                let inv = &self.inv_diag[i];
                for j in (0..m).rev() {
                    let mut v = -w[j];
                    for k in j + 1..m {
                        v -= chol[j * m + k] * w[k];
                    }
                    w[j] = v * inv[j];
                }
                for (j, &u) in sym.born[i].iter().enumerate() {
                    delta[sv + u as usize] = w[j];
                }
            }
            // δx_{i+1} = A_i δx_i + B_i δu (entries stored negated), row by row with each row's
            // sum in a register: the terms of x_{i+1} are x_i's and the inputs', never its own.
            let (rowptr, terms) = (&s.dynamics_rowptr[i], &s.dynamics[i]);
            for r in 0..nx {
                let mut acc = 0.0;
                for &(pos, z) in &terms[rowptr[r] as usize..rowptr[r + 1] as usize] {
                    // SAFETY: pos is a position in A_eq's pattern and z a variable (`recognise`);
                    // a_nz has the pattern's length and delta one value per variable (asserted
                    // at the top of this function).
                    let (a, d) = unsafe {
                        (
                            *a_nz.get_unchecked(pos as usize),
                            *delta.get_unchecked(z as usize),
                        )
                    };
                    acc -= a * d;
                }
                delta[(i + 1) * nx + r] = acc;
            }
        }
        self.counters.sweep_ns += factored.elapsed().as_nanos() as u64;
        Ok(())
    }
}

impl Symbolic {
    /// A placeholder while an entry is lent out (no allocation).
    fn empty() -> Self {
        Self {
            fixed: Vec::new(),
            live_state: Vec::new(),
            pos_state: Vec::new(),
            pos_input: Vec::new(),
            states: Vec::new(),
            alive: Vec::new(),
            born: Vec::new(),
            maps: Vec::new(),
            cost_at: Vec::new(),
            cost: [0; 2],
        }
    }
}

/// Where one stage's elimination writes its results.
struct Elimination<'a> {
    chol: &'a mut [f64],
    kt: &'a mut [f64],
    kk: &'a mut [f64],
    inv_diag: &'a mut [f64],
    p: &'a mut [f64],
    pv: &'a mut [f64],
}

/// dst[b] (+)= Σ_(c, r) c · src[r·stride + start + b] over whole 4-blocks of `dst` (added to
/// dst when ACC, else overwriting it), the terms accumulated in order so that the rounding is the
/// same whatever the vector width. Up to four 4-blocks are carried at once so that the additions
/// do not wait on each other.
#[inline(always)]
fn combine4<const AVX: bool, const ACC: bool>(
    dst: &mut [f64],
    terms: &[(f64, u32)],
    src: &[f64],
    stride: usize,
    start: usize,
) {
    let mut done = 0;
    let len = dst.len();
    while len - done >= 16 {
        blocks::<AVX, 4, ACC>(&mut dst[done..done + 16], terms, src, stride, start + done);
        done += 16;
    }
    let rest = &mut dst[done..];
    match rest.len() / 4 {
        3 => blocks::<AVX, 3, ACC>(rest, terms, src, stride, start + done),
        2 => blocks::<AVX, 2, ACC>(rest, terms, src, stride, start + done),
        1 => blocks::<AVX, 1, ACC>(rest, terms, src, stride, start + done),
        _ => {}
    }
}

/// `combine_blocks`, in explicit AVX2 arithmetic when AVX (the compiler keeps the portable
/// version's accumulators in scalar registers: a multiply-add chain per lane).
#[inline(always)]
fn blocks<const AVX: bool, const B: usize, const ACC: bool>(
    dst: &mut [f64],
    terms: &[(f64, u32)],
    src: &[f64],
    stride: usize,
    off: usize,
) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: AVX is true only inside `Kernel::numeric_avx2`, which runs after the processor
        // was found to support AVX2.
        unsafe { avx2::combine_blocks::<B, ACC>(dst, terms, src, stride, off) };
        return;
    }
    combine_blocks::<B, ACC>(dst, terms, src, stride, off)
}

/// `combine4` on exactly B 4-blocks; even and odd terms go to separate partial sums (added at
/// the end) so that two chains of additions run side by side.
#[inline(always)]
fn combine_blocks<const B: usize, const ACC: bool>(
    dst: &mut [f64],
    terms: &[(f64, u32)],
    src: &[f64],
    stride: usize,
    off: usize,
) {
    let mut even = [[0.0f64; 4]; B];
    let mut odd = [[0.0f64; 4]; B];
    let mut pairs = terms.chunks_exact(2);
    for pair in &mut pairs {
        add_term(&mut even, pair[0].0, pair[0].1, src, stride, off);
        add_term(&mut odd, pair[1].0, pair[1].1, src, stride, off);
    }
    if let [(c, r)] = pairs.remainder() {
        add_term(&mut even, *c, *r, src, stride, off);
    }
    for b in 0..B {
        let out = &mut dst[4 * b..4 * b + 4];
        for l in 0..4 {
            let sum = even[b][l] + odd[b][l];
            out[l] = if ACC { out[l] + sum } else { sum };
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{__m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd};
    use std::arch::x86_64::{_mm256_blend_pd, _mm256_permute2f128_pd, _mm256_sub_pd};
    use std::arch::x86_64::{_mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd};
    use std::arch::x86_64::{_mm256_unpackhi_pd, _mm256_unpacklo_pd};

    /// The 4 values of `a` from `at`, unchecked: each function using it asserts once, up front,
    /// that all its accesses lie in its slices (a check per access was half of the transposes'
    /// instructions).
    macro_rules! load4 {
        ($a:expr, $at:expr) => {{
            let (a, at): (&[f64], usize) = (&$a, $at);
            debug_assert!(at + 4 <= a.len());
            // SAFETY: at + 4 ≤ a.len() (the calling function's up-front assertion).
            unsafe { _mm256_loadu_pd(a.as_ptr().add(at)) }
        }};
    }

    /// Stores 4 values into `a` from `at`, unchecked as [`load4`].
    macro_rules! store4 {
        ($a:expr, $at:expr, $v:expr) => {{
            let v: __m256d = $v;
            let (a, at): (&mut [f64], usize) = (&mut *$a, $at);
            debug_assert!(at + 4 <= a.len());
            // SAFETY: at + 4 ≤ a.len() (the calling function's up-front assertion).
            unsafe { _mm256_storeu_pd(a.as_mut_ptr().add(at), v) }
        }};
    }

    /// The transpose of a 4 × 4 tile held as 4 columns.
    macro_rules! transpose_tile {
        ($t:expr) => {{
            let t: [__m256d; 4] = $t;
            let lo01 = _mm256_unpacklo_pd(t[0], t[1]);
            let hi01 = _mm256_unpackhi_pd(t[0], t[1]);
            let lo23 = _mm256_unpacklo_pd(t[2], t[3]);
            let hi23 = _mm256_unpackhi_pd(t[2], t[3]);
            [
                _mm256_permute2f128_pd::<0x20>(lo01, lo23),
                _mm256_permute2f128_pd::<0x20>(hi01, hi23),
                _mm256_permute2f128_pd::<0x31>(lo01, lo23),
                _mm256_permute2f128_pd::<0x31>(hi01, hi23),
            ]
        }};
    }

    /// The 4 columns c0… of rows r0… of a column-major matrix with leading dimension ld.
    macro_rules! load_tile {
        ($a:expr, $ld:expr, $r0:expr, $c0:expr) => {{
            let (ld, r0, c0) = ($ld, $r0, $c0);
            [
                load4!($a, c0 * ld + r0),
                load4!($a, (c0 + 1) * ld + r0),
                load4!($a, (c0 + 2) * ld + r0),
                load4!($a, (c0 + 3) * ld + r0),
            ]
        }};
    }

    /// Writes the transpose of tile `t` at rows r0…, columns c0… (leading dimension ld).
    macro_rules! store_tile_transposed {
        ($a:expr, $ld:expr, $r0:expr, $c0:expr, $t:expr) => {{
            let (ld, r0, c0) = ($ld, $r0, $c0);
            let t = transpose_tile!($t);
            for (r, v) in t.into_iter().enumerate() {
                store4!($a, (c0 + r) * ld + r0, v);
            }
        }};
    }

    /// [`super::transpose4`] by 4 × 4 register transposes.
    #[target_feature(enable = "avx2")]
    pub(super) fn transpose4(x: &[f64], rows: usize, cols: usize, tiles: &[u64], xt: &mut [f64]) {
        // Every tile (row block below rows / 4, column block below cols / 4) lies in x and xt.
        assert!(rows.is_multiple_of(4) && cols.is_multiple_of(4) && tiles.len() >= cols / 4);
        assert!(x.len() >= rows * cols && xt.len() >= rows * cols);
        for cb in 0..cols / 4 {
            let mut blocks = tiles[cb] & super::row_blocks(rows);
            while blocks != 0 {
                let rb = blocks.trailing_zeros() as usize;
                blocks &= blocks - 1;
                let tile = load_tile!(x, rows, 4 * rb, 4 * cb);
                store_tile_transposed!(xt, cols, 4 * cb, 4 * rb, tile);
            }
        }
    }

    /// [`super::mirror_lower`] by 4 × 4 register transposes; a diagonal tile takes its upper
    /// part from its own transpose.
    #[target_feature(enable = "avx2")]
    pub(super) fn mirror_lower(p: &mut [f64], n: usize, ld: usize) {
        let tiles = n.div_ceil(4);
        // Every tile of the first 4·tiles rows and columns lies in p.
        assert!(4 * tiles <= ld && p.len() >= 4 * tiles * ld);
        for cb in 0..tiles {
            let c0 = 4 * cb;
            let d = load_tile!(p, ld, c0, c0);
            let t = transpose_tile!(d);
            store4!(p, (c0 + 1) * ld + c0, _mm256_blend_pd::<0b0001>(d[1], t[1]));
            store4!(p, (c0 + 2) * ld + c0, _mm256_blend_pd::<0b0011>(d[2], t[2]));
            store4!(p, (c0 + 3) * ld + c0, _mm256_blend_pd::<0b0111>(d[3], t[3]));
            for rb in cb + 1..tiles {
                let tile = load_tile!(p, ld, 4 * rb, c0);
                store_tile_transposed!(p, ld, c0, 4 * rb, tile);
            }
        }
    }

    /// acc[q] −= kt_row[c0 + q] · kt_row[r0..r0 + 4] for q = 0…3.
    macro_rules! sub_products {
        ($acc:expr, $kt:expr, $row:expr, $c0:expr, $r0:expr) => {{
            let row: usize = $row;
            let s = load4!($kt, row + $r0);
            for (q, a) in $acc.iter_mut().enumerate() {
                debug_assert!(row + $c0 + q < $kt.len());
                // SAFETY: row + c0 + 4 ≤ kt.len() (`schur_tiles`' up-front assertion).
                let kq = unsafe { *$kt.get_unchecked(row + $c0 + q) };
                *a = _mm256_sub_pd(*a, _mm256_mul_pd(_mm256_set1_pd(kq), s));
            }
        }};
    }

    /// [`super::schur_tiles`] 4 lanes at a time: the same products and sums in the same order
    /// (a multiply, then a subtraction; no fused multiply-add), so bit-identical to it.
    #[target_feature(enable = "avx2")]
    pub(super) fn schur_tiles(
        mm: &[f64],
        ldm: usize,
        n: usize,
        m: usize,
        kt: &[f64],
        p: &mut [f64],
    ) {
        let ld = super::pad4(n);
        // KT's m columns of ld rows, M's full 4-blocks of rows below n in the ld columns, and
        // P's ld × ld lie in their slices.
        assert!(kt.len() >= m * ld && p.len() >= ld * ld);
        assert!(ld == 0 || mm.len() >= (ld - 1) * ldm + n);
        for cb in 0..ld / 4 {
            let c0 = 4 * cb;
            for rb in cb..ld / 4 {
                let r0 = 4 * rb;
                let mut even = [_mm256_setzero_pd(); 4];
                let mut odd = [_mm256_setzero_pd(); 4];
                let mut j = 0;
                while j + 1 < m {
                    sub_products!(even, kt, j * ld, c0, r0);
                    sub_products!(odd, kt, (j + 1) * ld, c0, r0);
                    j += 2;
                }
                if j < m {
                    sub_products!(even, kt, j * ld, c0, r0);
                }
                for q in 0..4 {
                    let c = c0 + q;
                    let base = if r0 + 4 <= n {
                        load4!(mm, c * ldm + r0)
                    } else {
                        let mut b = [0.0; 4];
                        for (l, v) in b.iter_mut().enumerate().take(n.saturating_sub(r0)) {
                            *v = mm[c * ldm + r0 + l];
                        }
                        load4!(b, 0)
                    };
                    store4!(
                        p,
                        c * ld + r0,
                        _mm256_add_pd(base, _mm256_add_pd(even[q], odd[q]))
                    );
                }
            }
        }
    }

    /// acc += c · src[r·stride + off ..][..4B], 4 lanes at a time. A macro: a target-feature
    /// function cannot be forced inline, and as a call per term it cost more than it saved.
    macro_rules! add_term {
        ($acc:expr, $c:expr, $r:expr, $src:expr, $stride:expr, $off:expr) => {{
            let base = $r as usize * $stride + $off;
            let s = &$src[base..base + 4 * B];
            let c = _mm256_set1_pd($c);
            for (b, a) in $acc.iter_mut().enumerate() {
                // SAFETY: s holds 4·B values, so the 4 from 4·b are in bounds.
                let v = unsafe { _mm256_loadu_pd(s.as_ptr().add(4 * b)) };
                *a = _mm256_add_pd(*a, _mm256_mul_pd(c, v));
            }
        }};
    }

    /// [`super::combine_blocks`] 4 lanes at a time: the same products and sums in the same order
    /// (a multiply, then an add; no fused multiply-add), so bit-identical to it.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn combine_blocks<const B: usize, const ACC: bool>(
        dst: &mut [f64],
        terms: &[(f64, u32)],
        src: &[f64],
        stride: usize,
        off: usize,
    ) {
        let mut even = [_mm256_setzero_pd(); B];
        let mut odd = [_mm256_setzero_pd(); B];
        let mut pairs = terms.chunks_exact(2);
        for pair in &mut pairs {
            add_term!(even, pair[0].0, pair[0].1, src, stride, off);
            add_term!(odd, pair[1].0, pair[1].1, src, stride, off);
        }
        if let [(c, r)] = pairs.remainder() {
            add_term!(even, *c, *r, src, stride, off);
        }
        let out = &mut dst[..4 * B];
        for b in 0..B {
            let sum = _mm256_add_pd(even[b], odd[b]);
            let p = out[4 * b..4 * b + 4].as_mut_ptr();
            // SAFETY: p points at 4 values of `out`.
            unsafe {
                let v = if ACC {
                    _mm256_add_pd(_mm256_loadu_pd(p), sum)
                } else {
                    sum
                };
                _mm256_storeu_pd(p, v);
            }
        }
    }
}

/// acc += c · src[r·stride + off ..][..4B]. A function rather than a closure: a closure is compiled
/// on its own, without the caller's AVX2 target feature, and was called per term with the
/// accumulators spilled to memory (≈ 20 % of a flight's time before this was a function).
#[inline(always)]
fn add_term<const B: usize>(
    acc: &mut [[f64; 4]; B],
    c: f64,
    r: u32,
    src: &[f64],
    stride: usize,
    off: usize,
) {
    let base = r as usize * stride + off;
    // Whole 4-blocks without per-element bounds checks; a multiply, then an add (no fused
    // multiply-add), the rounding of `avx2::combine_blocks`.
    for (a, s) in acc.iter_mut().zip(src[base..base + 4 * B].chunks_exact(4)) {
        let [s0, s1, s2, s3] = [s[0], s[1], s[2], s[3]];
        *a = [a[0] + c * s0, a[1] + c * s1, a[2] + c * s2, a[3] + c * s3];
    }
}

/// `transpose4`, in AVX2 shuffles when AVX (data movement only: the same values either way).
#[inline(always)]
fn transpose<const AVX: bool>(x: &[f64], rows: usize, cols: usize, tiles: &[u64], xt: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: AVX is true only inside `Kernel::numeric_avx2` (see `blocks`).
        unsafe { avx2::transpose4(x, rows, cols, tiles, xt) };
        return;
    }
    transpose4(x, rows, cols, tiles, xt)
}

/// The mask of the 4-blocks of `rows` rows (bit b for rows 4b … 4b + 3).
#[inline(always)]
fn row_blocks(rows: usize) -> u64 {
    match rows / 4 {
        64.. => u64::MAX,
        b => (1u64 << b) - 1,
    }
}

/// `mirror_lower`, in AVX2 shuffles when AVX (data movement only).
#[inline(always)]
fn mirror<const AVX: bool>(p: &mut [f64], n: usize, ld: usize) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: AVX is true only inside `Kernel::numeric_avx2` (see `blocks`).
        unsafe { avx2::mirror_lower(p, n, ld) };
        return;
    }
    mirror_lower(p, n, ld)
}

/// `schur_tiles`, in explicit AVX2 arithmetic when AVX (the same products and sums).
#[inline(always)]
fn schur<const AVX: bool>(mm: &[f64], ldm: usize, n: usize, m: usize, kt: &[f64], p: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: AVX is true only inside `Kernel::numeric_avx2` (see `blocks`).
        unsafe { avx2::schur_tiles(mm, ldm, n, m, kt, p) };
        return;
    }
    schur_tiles(mm, ldm, n, m, kt, p)
}

/// The Schur complement's lower triangle from each column's 4-block, P_rc = M_rc − Σ_j KT_jr KT_jc
/// for the n × n block (leading dimension ld = pad4(n); rows past n start from 0, not from M),
/// in 4 × 4 tiles: each tile keeps its 16 sums (split by the parity of j, added at the end) in
/// registers while KT's rows stream past, so each KT block is loaded once per tile rather than
/// once per column. Per entry the order of the sum is fixed — even-j and odd-j partial sums, each
/// in increasing j from 0, then M + (even + odd) — and the AVX2 build keeps it.
#[inline(always)]
fn schur_tiles(mm: &[f64], ldm: usize, n: usize, m: usize, kt: &[f64], p: &mut [f64]) {
    let ld = pad4(n);
    for cb in 0..ld / 4 {
        let c0 = 4 * cb;
        for rb in cb..ld / 4 {
            let r0 = 4 * rb;
            let mut even = [[0.0f64; 4]; 4];
            let mut odd = [[0.0f64; 4]; 4];
            let mut j = 0;
            while j + 1 < m {
                sub_products(&mut even, &kt[j * ld..(j + 1) * ld], c0, r0);
                sub_products(&mut odd, &kt[(j + 1) * ld..(j + 2) * ld], c0, r0);
                j += 2;
            }
            if j < m {
                sub_products(&mut even, &kt[j * ld..(j + 1) * ld], c0, r0);
            }
            for q in 0..4 {
                let c = c0 + q;
                for l in 0..4 {
                    let r = r0 + l;
                    let base = if r < n { mm[c * ldm + r] } else { 0.0 };
                    p[c * ld + r] = base + (even[q][l] + odd[q][l]);
                }
            }
        }
    }
}

/// acc[q][l] −= kt_row[c0 + q] · kt_row[r0 + l] (a multiply, then a subtraction).
#[inline(always)]
fn sub_products(acc: &mut [[f64; 4]; 4], kt_row: &[f64], c0: usize, r0: usize) {
    let s = &kt_row[r0..r0 + 4];
    let [s0, s1, s2, s3] = [s[0], s[1], s[2], s[3]];
    for (a, &k) in acc.iter_mut().zip(&kt_row[c0..c0 + 4]) {
        *a = [a[0] - k * s0, a[1] - k * s1, a[2] - k * s2, a[3] - k * s3];
    }
}

/// xt (cols × rows, both multiples of 4) = xᵀ for x rows × cols, in 4×4 tiles: per 4-block
/// cb of columns of x, the tiles of the row blocks set in tiles[cb] (the others left as they are).
#[inline(always)]
fn transpose4(x: &[f64], rows: usize, cols: usize, tiles: &[u64], xt: &mut [f64]) {
    for cb in 0..cols / 4 {
        let mut blocks = tiles[cb] & row_blocks(rows);
        while blocks != 0 {
            let rb = blocks.trailing_zeros() as usize;
            blocks &= blocks - 1;
            let tile = load_tile(x, rows, 4 * rb, 4 * cb);
            store_tile_transposed(xt, cols, 4 * cb, 4 * rb, &tile);
        }
    }
}

/// The 4 columns c0… of rows r0… of a column-major matrix with leading dimension ld.
#[inline(always)]
fn load_tile(a: &[f64], ld: usize, r0: usize, c0: usize) -> [[f64; 4]; 4] {
    let mut t = [[0.0; 4]; 4];
    for (c, col) in t.iter_mut().enumerate() {
        let at = (c0 + c) * ld + r0;
        col.copy_from_slice(&a[at..at + 4]);
    }
    t
}

/// Writes the transpose of `t` (4 columns) at rows r0…, columns c0… (leading dimension ld).
#[inline(always)]
fn store_tile_transposed(a: &mut [f64], ld: usize, r0: usize, c0: usize, t: &[[f64; 4]; 4]) {
    // Element by element: gathering a row into a temporary array first made the compiler build it
    // on the stack with scalar stores and reload it as one vector, a store-forwarding stall on
    // every row (≈ 15 % of a flight's time).
    for r in 0..4 {
        let at = (c0 + r) * ld + r0;
        let row = &mut a[at..at + 4];
        for (c, v) in row.iter_mut().enumerate() {
            *v = t[c][r];
        }
    }
}

/// Adds a knot's stage-cost entries (`Symbolic::cost_at`) to its dense cost matrix.
#[inline(always)]
fn add_stage_cost(entries: &[(u32, u32)], p_nz: &[f64], mm: &mut [f64]) {
    for &(at, pos) in entries {
        mm[at as usize] += p_nz[pos as usize];
    }
}

/// Copies the lower triangle of the n × n block of `p` (leading dimension ld, a multiple of 4)
/// onto its upper one, tile by tile.
#[inline(always)]
fn mirror_lower(p: &mut [f64], n: usize, ld: usize) {
    let tiles = n.div_ceil(4);
    for cb in 0..tiles {
        let c0 = 4 * cb;
        let mut diag = load_tile(p, ld, c0, c0);
        for c in 0..4 {
            for r in c + 1..4 {
                diag[r][c] = diag[c][r];
            }
        }
        for (c, col) in diag.iter().enumerate() {
            let at = (c0 + c) * ld + c0;
            p[at..at + 4].copy_from_slice(col);
        }
        for rb in cb + 1..tiles {
            let tile = load_tile(p, ld, 4 * rb, c0);
            store_tile_transposed(p, ld, c0, 4 * rb, &tile);
        }
    }
}

/// Σ a_i b_i in 4 interleaved partial sums added in a fixed order (same result for any build).
#[inline(always)]
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[l] += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Eliminates the last ny − n variables of ½ yᵀMy + mᵀy (M: lower triangle, leading dimension
/// ldm): Cholesky L of their block, KT = M_ξu L⁻ᵀ, kk = L⁻¹ m_u, and the Schur complement P
/// (full symmetric, leading dimension pad4(n), padding zero) with linear term pv.
#[inline(always)]
fn eliminate<const AVX: bool>(
    mm: &[f64],
    ldm: usize,
    ny: usize,
    n: usize,
    mv: &[f64],
    out: Elimination,
    terms: &mut Vec<(f64, u32)>,
) -> Result<(), KernelFailure> {
    let Elimination {
        chol,
        kt,
        kk,
        inv_diag,
        p,
        pv,
    } = out;
    let m = ny - n;
    let ld = pad4(n);
    // The Cholesky step, KT's copy of the eliminated columns and kk read and write without a
    // bounds check per access: every index below lies in its slice by these.
    assert!(ny <= ldm && mm.len() >= ldm * ny && mv.len() >= ny);
    assert!(chol.len() >= m * m && inv_diag.len() >= m && kk.len() >= m && kt.len() >= m * ld);
    macro_rules! at {
        ($a:expr, $i:expr) => {{
            let i: usize = $i;
            debug_assert!(i < $a.len());
            // SAFETY: i < len (the assertions above).
            unsafe { *$a.get_unchecked(i) }
        }};
    }
    // Cholesky of the eliminated block (lower, column-major m × m), reciprocal pivots in `w`.
    for j in 0..m {
        let mut d = at!(mm, (n + j) * ldm + n + j);
        for k in 0..j {
            let c = at!(chol, k * m + j);
            d -= c * c;
        }
        if !(d > 0.0 && d.is_finite()) {
            return Err(KernelFailure::NotPositiveDefinite);
        }
        let ljj = d.sqrt();
        let inv = 1.0 / ljj;
        chol[j * m + j] = ljj;
        inv_diag[j] = inv;
        for i in j + 1..m {
            let mut v = at!(mm, (n + j) * ldm + n + i);
            for k in 0..j {
                v -= at!(chol, k * m + i) * at!(chol, k * m + j);
            }
            // SAFETY: j·m + i < m·m ≤ chol.len() (asserted above).
            unsafe { *chol.get_unchecked_mut(j * m + i) = v * inv };
        }
    }
    for j in 0..m {
        let (done, rest) = kt.split_at_mut(j * ld);
        let col = &mut rest[..ld];
        for (c, v) in col[..n].iter_mut().enumerate() {
            *v = at!(mm, c * ldm + n + j);
        }
        col[n..].fill(0.0);
        terms.clear();
        for k in 0..j {
            terms.push((-at!(chol, k * m + j), k as u32));
        }
        combine4::<AVX, true>(col, terms, done, ld, 0);
        let inv = inv_diag[j];
        for v in col[..n].iter_mut() {
            *v *= inv;
        }
    }
    for j in 0..m {
        let mut v = mv[n + j];
        for k in 0..j {
            v -= at!(chol, k * m + j) * at!(kk, k);
        }
        kk[j] = v * inv_diag[j];
    }
    let p = &mut p[..ld * ld];
    schur::<AVX>(mm, ldm, n, m, kt, p);
    p[n * ld..].fill(0.0);
    mirror::<AVX>(p, n, ld);
    let pv = &mut pv[..ld];
    pv[..n].copy_from_slice(&mv[..n]);
    pv[n..].fill(0.0);
    for j in 0..m {
        let f = -kk[j];
        for (o, k) in pv[..n].iter_mut().zip(&kt[j * ld..j * ld + n]) {
            *o += f * k;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{CscMatrix, QpProblem};
    use crate::qp_fast::layout::{InputGroup, StageLayout};

    /// Two states, two stages: a 2-input group decided at stage 0, a 1-input group at stage 1,
    /// dense A and B.
    fn problem() -> (Structure, QpProblem) {
        let layout = StageLayout {
            nx: 2,
            stages: 2,
            groups: vec![
                InputGroup { column: 6, size: 2 },
                InputGroup { column: 8, size: 1 },
            ],
            stage_groups: vec![vec![0], vec![1]],
        };
        let mut a = vec![(0, 0, 1.0), (1, 1, 1.0)];
        for k in 0..2 {
            let row = 2 * (k + 1);
            for r in 0..2 {
                a.push((row + r, row + r, 1.0));
                for c in 0..2 {
                    a.push((row + r, 2 * k + c, -0.5));
                }
                for u in if k == 0 { 6..8 } else { 8..9 } {
                    a.push((row + r, u, -1.0));
                }
            }
        }
        let p: Vec<_> = (2..9).map(|i| (i, i, 1.0)).collect();
        let problem = QpProblem::new(
            CscMatrix::from_triplets(9, 9, &p).unwrap(),
            CscMatrix::from_triplets(6, 9, &a).unwrap(),
        );
        (Structure::recognise(&layout, &problem).unwrap(), problem)
    }

    fn cost(s: &Structure, fixed: &[bool]) -> [u64; 2] {
        let mut sym = Symbolic::with_capacity(s);
        sym.build(s, fixed, &mut Vec::new());
        sym.cost
    }

    #[test]
    fn multiply_adds_are_counted_from_the_stage_sizes() {
        let (s, _) = problem();
        // Counted by hand from the loops. Stage 1 (2 live states, 1 input decided): X = P T
        // 3 columns × 2 terms × 4 rows, M 3 × 2 × 4, m 6; Cholesky 0, KT scaling 2, kk 1,
        // Schur complement one 4 × 4 tile, linear term 2; sweep: w 2, back substitution 1,
        // dynamics 4 + 2 — 84 as run. Stage 0 (nothing live, 2 inputs decided): X 2 × 2 × 4, M 2 × 2 × 4,
        // m 4; Cholesky 1, kk 3, back substitution 3, dynamics 4 + 4 — 51. Live entries only:
        // X 12, M 2·3 + 2·2 + 2·1 = 12, Schur complement 2 + 1 (stage 1); X 8, M 6 (stage 0).
        assert_eq!(cost(&s, &[false; 3]), [84 + 51, 47 + 33]);
        // All inputs fixed: only the sweep's dynamics (4 + 4 and 4 + 2 entries) remain.
        assert_eq!(cost(&s, &[true; 3]), [14, 14]);
    }

    #[test]
    fn the_counters_add_up_solves_and_symbolic_builds() {
        let (s, problem) = problem();
        let mut kernel = Kernel::new(&s, true);
        let grad = vec![1.0; 9];
        let mut delta = vec![0.0; 9];
        let p_nz = &problem.p_upper.nzval;
        let a_nz = &problem.a_eq.nzval;
        let mut solve = |k: &mut Kernel, fixed: &[bool]| {
            k.solve(&s, fixed, p_nz, a_nz, &grad, &mut delta).unwrap();
        };
        // The all-free analysis is built with the kernel: no symbolic build counted.
        solve(&mut kernel, &[false; 3]);
        assert_eq!(kernel.counters.symbolic_builds, 0);
        assert_eq!(kernel.counters.multiply_adds, 135);
        assert_eq!(kernel.counters.live_multiply_adds, 80);
        let one_fixed = [false, false, true];
        solve(&mut kernel, &one_fixed);
        solve(&mut kernel, &one_fixed);
        assert_eq!(kernel.counters.symbolic_builds, 1, "the second is cached");
        let [run, live] = cost(&s, &one_fixed);
        assert_eq!(kernel.counters.multiply_adds, 135 + 2 * run);
        assert_eq!(kernel.counters.live_multiply_adds, 80 + 2 * live);
        assert!(run < 135 && live < 80, "fixing an input removes work");
    }

    /// Values in [−1, 1) with a few exact zeros and negative zeros (signs of zero must match too).
    fn values(rng: &mut rand_chacha::ChaCha8Rng, len: usize) -> Vec<f64> {
        use rand::RngExt;
        (0..len)
            .map(|_| match rng.random_range(0..10) {
                0 => 0.0,
                1 => -0.0,
                _ => rng.random_range(-1.0..1.0),
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The Schur complement as one term list per column, the formulation the tiles replace.
    fn schur_by_columns(mm: &[f64], ldm: usize, n: usize, m: usize, kt: &[f64], p: &mut [f64]) {
        let ld = pad4(n);
        for c in 0..n {
            let start = c & !3;
            let col = &mut p[c * ld + start..(c + 1) * ld];
            col[..n - start].copy_from_slice(&mm[c * ldm + start..c * ldm + n]);
            col[n - start..].fill(0.0);
            let terms: Vec<_> = (0..m).map(|j| (-kt[j * ld + c], j as u32)).collect();
            combine4::<false, true>(col, &terms, kt, ld, start);
        }
    }

    #[test]
    fn the_map_products_agree_bit_for_bit_with_one_sum_per_column_and_across_builds() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let avx = cfg!(target_arch = "x86_64") && std::arch::is_x86_feature_detected!("avx2");
        let cases = [
            (1, 1),
            (3, 5),
            (4, 8),
            (18, 26),
            (27, 39),
            (40, 44),
            (13, 3),
        ];
        // Rows anywhere, or banded as the MPC's maps (column c reaching rows below c + 3 only,
        // so that the early columns of X need few rows).
        for ((n1, ny), banded) in cases.into_iter().flat_map(|c| [(c, false), (c, true)]) {
            let (ld1, ldy) = (pad4(n1), pad4(ny));
            let a_nz = values(&mut rng, 50);
            let mut map = StageMap::with_capacity(8 * ny, ny);
            let mut rows: Vec<u32> = Vec::new();
            for c in 0..ny {
                // A third of the columns repeat the previous one's rows (runs of two).
                if rng.random_range(0..3) != 0 {
                    let len = rng.random_range(0..=8);
                    let below = if banded { n1.min(c + 3) } else { n1 } as u32;
                    rows = (0..len).map(|_| rng.random_range(0..below)).collect();
                }
                map.start_column();
                for &r in &rows {
                    let src = match rng.random_range(0..4) {
                        0 => IDENTITY,
                        _ => rng.random_range(0..50),
                    };
                    map.push(r, src);
                }
            }
            map.finish(n1, ny);
            map.set_values(&a_nz);
            let terms = |c: usize| -> Vec<(f64, u32)> {
                let t = map.colptr[c] as usize..map.colptr[c + 1] as usize;
                map.values[t.clone()]
                    .iter()
                    .zip(&map.rows[t])
                    .map(|(&v, &r)| (v, r))
                    .collect()
            };
            let p1 = values(&mut rng, ld1 * ld1);
            let xt = values(&mut rng, ldy * ld1);
            let mut want_x = vec![f64::NAN; ld1 * ldy];
            let mut want_m = vec![f64::NAN; ldy * ldy];
            for c in 0..ny {
                let x = &mut want_x[c * ld1..(c + 1) * ld1];
                combine4::<false, false>(x, &terms(c), &p1, ld1, 0);
                let start = c & !3;
                let m = &mut want_m[c * ldy + start..(c + 1) * ldy];
                combine4::<false, false>(m, &terms(c), &xt, ldy, start);
            }
            let written = |m: &[f64]| {
                (0..ny)
                    .flat_map(|c| (c & !3..ldy).map(move |r| m[c * ldy + r].to_bits()))
                    .collect::<Vec<_>>()
            };
            // The entries of X that Tᵀ X reads: column a at the rows of every column of T in a
            // 4-block up to a's.
            let read_x = |x: &[f64]| {
                let mut read = Vec::new();
                for a in 0..ny {
                    let mut rows: Vec<usize> = (0..(a | 3).min(ny - 1) + 1)
                        .flat_map(|c| {
                            map.rows[map.colptr[c] as usize..map.colptr[c + 1] as usize].iter()
                        })
                        .map(|&r| r as usize)
                        .collect();
                    rows.sort_unstable();
                    rows.dedup();
                    assert_eq!(rows.len(), map.needed_rows(a), "rows read in column {a}");
                    read.extend(rows.into_iter().map(|r| x[a * ld1 + r].to_bits()));
                }
                read
            };
            // Tᵀ X from the whole of X (every tile transposed) as the reference of the chain.
            let mut full_xt = vec![0.0; ldy * ld1];
            let mut padded = want_x.clone();
            padded[ny * ld1..].fill(0.0);
            transpose4(&padded, ld1, ldy, &vec![u64::MAX; ldy / 4], &mut full_xt);
            let mut want_chain = vec![f64::NAN; ldy * ldy];
            map.transpose_times::<false>(&full_xt, &mut want_chain);
            for simd in [false, true] {
                if simd && !avx {
                    continue;
                }
                let mut x = vec![f64::NAN; ld1 * ldy];
                let mut m = vec![f64::NAN; ldy * ldy];
                let mut chain_xt = vec![f64::NAN; ldy * ld1];
                let mut chain = vec![f64::NAN; ldy * ldy];
                if simd {
                    map.times_p::<true>(&p1, &mut x);
                    map.transpose_times::<true>(&xt, &mut m);
                } else {
                    map.times_p::<false>(&p1, &mut x);
                    map.transpose_times::<false>(&xt, &mut m);
                }
                let what = format!("n1 {n1}, ny {ny}, banded {banded}, AVX2 {simd}");
                assert_eq!(read_x(&x), read_x(&want_x), "X, {what}");
                assert_eq!(written(&m), written(&want_m), "M, {what}");
                // The chain as `numeric` runs it: X only in the needed tiles (NaN elsewhere), its
                // transpose only there, then Tᵀ X — which must read no NaN.
                x[ny * ld1..].fill(0.0);
                if simd {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: the processor has AVX2 (checked above).
                    unsafe {
                        avx2::transpose4(&x, ld1, ldy, map.needed(), &mut chain_xt)
                    };
                    map.transpose_times::<true>(&chain_xt, &mut chain);
                } else {
                    transpose4(&x, ld1, ldy, map.needed(), &mut chain_xt);
                    map.transpose_times::<false>(&chain_xt, &mut chain);
                }
                assert_eq!(written(&chain), written(&want_chain), "Tᵀ X, {what}");
            }
            if banded && ny >= 26 {
                let computed: u32 = map.needed().iter().map(|b| b.count_ones()).sum();
                assert!(
                    (computed as usize) < (ld1 / 4) * (ldy / 4),
                    "a banded map needs fewer tiles of X than all (n1 {n1}, ny {ny})"
                );
            }
        }
    }

    #[test]
    fn the_tiled_kernels_agree_bit_for_bit_with_the_column_ones_and_across_builds() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
        let avx = cfg!(target_arch = "x86_64") && std::arch::is_x86_feature_detected!("avx2");
        for n in [0, 1, 3, 4, 5, 18, 26, 30, 38] {
            for m in [0, 1, 2, 5, 8, 12] {
                let (ld, ny) = (pad4(n), n + m);
                let ldm = pad4(ny);
                let mm = values(&mut rng, ldm * ldm);
                // KT with its padding rows zero, as `eliminate` leaves it.
                let mut kt = values(&mut rng, ld * m.max(1));
                for j in 0..m {
                    kt[j * ld + n..(j + 1) * ld].fill(0.0);
                }
                let mut want = vec![f64::NAN; ld * ld];
                schur_by_columns(&mm, ldm, n, m, &kt, &mut want);
                let mut got = vec![f64::NAN; ld * ld];
                schur_tiles(&mm, ldm, n, m, &kt, &mut got);
                // The tiles also fill the upper part of diagonal tiles and the padding
                // columns; compare what the column formulation writes.
                let written = |p: &[f64]| {
                    (0..n)
                        .flat_map(|c| (c & !3..ld).map(move |r| (c, r)))
                        .map(|(c, r)| p[c * ld + r].to_bits())
                        .collect::<Vec<_>>()
                };
                assert_eq!(written(&got), written(&want), "n {n}, m {m}");
                mirror_lower(&mut got[..], n, ld);
                #[cfg(target_arch = "x86_64")]
                if avx {
                    let mut simd = vec![f64::NAN; ld * ld];
                    // SAFETY: the processor has AVX2 (checked above).
                    unsafe { avx2::schur_tiles(&mm, ldm, n, m, &kt, &mut simd) };
                    unsafe { avx2::mirror_lower(&mut simd, n, ld) };
                    assert_eq!(bits(&simd), bits(&got), "AVX2 build, n {n}, m {m}");
                }
            }
        }
        for (rows, cols) in [(4, 4), (8, 12), (40, 44), (28, 8)] {
            let x = values(&mut rng, rows * cols);
            let mut xt = vec![0.0; rows * cols];
            let all = vec![u64::MAX; cols / 4];
            transpose4(&x, rows, cols, &all, &mut xt);
            for r in 0..rows {
                for c in 0..cols {
                    assert_eq!(xt[r * cols + c].to_bits(), x[c * rows + r].to_bits());
                }
            }
            #[cfg(target_arch = "x86_64")]
            if avx {
                let mut simd = vec![0.0; rows * cols];
                // SAFETY: the processor has AVX2 (checked above).
                unsafe { avx2::transpose4(&x, rows, cols, &all, &mut simd) };
                assert_eq!(bits(&simd), bits(&xt), "AVX2 transpose {rows} × {cols}");
            }
        }
    }
}
