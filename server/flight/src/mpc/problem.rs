//! The MPC's QP in the sparse (states-as-variables) formulation with a fixed sparsity pattern:
//! z = [x_0 … x_17 | Δs_0 … Δs_11 | v_0 … v_5]. Built once per flight; every tick only values change.

use nalgebra::SVector;

use crate::mpc::grid::{Grid, JOINT_INPUTS, KNOTS, THROTTLE_INPUTS};
use crate::mpc::model::{ContinuousModel, StateVector, idx};
use crate::mpc::weights::Weights;
use crate::qp::{CscMatrix, QpProblem};
use crate::sizes::{NS, NV, NX};

/// Offset of state x_k in z.
pub const fn x_offset(k: usize) -> usize {
    k * NX
}
/// Offset of joint increment Δs_j in z.
pub const fn ds_offset(j: usize) -> usize {
    (KNOTS + 1) * NX + j * NS
}
/// Offset of throttle input v_j in z.
pub const fn v_offset(j: usize) -> usize {
    (KNOTS + 1) * NX + JOINT_INPUTS * NS + j * NV
}
/// Number of QP variables.
pub const NZ: usize = v_offset(THROTTLE_INPUTS);
/// Number of equality rows (initial state + dynamics).
pub const NEQ: usize = (KNOTS + 1) * NX;

/// Entries of A that can be nonzero (the structure of `model::linearise`).
fn a_structure() -> Vec<(usize, usize)> {
    use idx::*;
    let mut e = Vec::new();
    let block = |e: &mut Vec<(usize, usize)>, r: usize, c: usize, nr: usize, nc: usize| {
        for i in 0..nr {
            for j in 0..nc {
                e.push((r + i, c + j));
            }
        }
    };
    block(&mut e, COM, LIN_MOM, 3, 3);
    block(&mut e, LIN_MOM, LIN_MOM, 3, 3);
    block(&mut e, LIN_MOM, THRUST, 3, 4);
    block(&mut e, LIN_MOM, ALPHA_G, 3, 1);
    block(&mut e, RPY, ANG_MOM, 3, 3);
    // Attitude → gravity and momentum directions.
    block(&mut e, LIN_MOM, RPY, 3, 3);
    block(&mut e, COM, RPY, 3, 3);
    block(&mut e, ANG_MOM, ANG_MOM, 3, 3);
    block(&mut e, ANG_MOM, THRUST, 3, 4);
    for i in 0..4 {
        e.push((THRUST + i, THRUST_RATE + i));
        e.push((THRUST_RATE + i, THRUST + i));
        e.push((THRUST_RATE + i, THRUST_RATE + i));
    }
    for k in 0..3 {
        e.push((COM_ERR + k, COM + k));
        e.push((RPY_ERR + k, RPY + k));
    }
    // The identity of I + Δt A on every diagonal entry not already listed.
    for d in 0..NX {
        if !e.contains(&(d, d)) {
            e.push((d, d));
        }
    }
    e.sort_unstable();
    e
}

/// Entries of B_s and B_v that can be nonzero.
fn bs_structure() -> Vec<(usize, usize)> {
    let mut e = Vec::new();
    for r in (idx::LIN_MOM..idx::LIN_MOM + 3).chain(idx::ANG_MOM..idx::ANG_MOM + 3) {
        for c in 0..NS {
            e.push((r, c));
        }
    }
    e
}

/// Bounds and references of one tick.
pub struct TickData<'a> {
    pub x0: &'a StateVector,
    /// State reference at each knot 1..=17.
    pub references: &'a [StateVector; KNOTS],
    /// Bounds of every joint increment: limits minus the accumulated command.
    pub ds_lo: &'a SVector<f64, NS>,
    pub ds_hi: &'a SVector<f64, NS>,
    /// Posture regularisation offset s_cmd − s_init.
    pub posture_offset: &'a SVector<f64, NS>,
    /// Previous throttle input (auxiliary v) per jet.
    pub v_prev: &'a SVector<f64, NV>,
    /// True on throttle ticks (v_0 free); otherwise v_0 is pinned to `v_prev`.
    pub throttle_free: bool,
    pub v_min: f64,
    pub v_max: f64,
}

/// The QP and where each model entry sits in it.
#[derive(Debug, Clone)]
pub struct MpcQp {
    pub grid: Grid,
    pub problem: QpProblem,
    q_diag: [f64; NX],
    a_entries: Vec<(usize, usize)>,
    bs_entries: Vec<(usize, usize)>,
    /// nzval positions: per step, A entries then B_s entries then B_v entries.
    positions: Vec<usize>,
    /// Per A entry: 1 on the diagonal (the identity of I + Δt A), else 0.
    a_identity: Vec<f64>,
    /// This tick's model entries in the order of one step's `positions`.
    model_entries: Vec<f64>,
    /// One step's stored values −(I + Δt A), −Δt B_s, −Δt B_v: the same for every step of the
    /// same Δt (the ten large steps), so computed once per distinct Δt.
    step_values: Vec<f64>,
}

impl MpcQp {
    /// Builds the QP pattern and the constant Hessian for a grid and weights.
    pub fn new(grid: Grid, weights: &Weights) -> Self {
        let a_entries = a_structure();
        let bs_entries = bs_structure();
        let mut a_trip = Vec::new();
        // x_0 = x̂
        for r in 0..NX {
            a_trip.push((r, x_offset(0) + r, 1.0));
        }
        for i in 0..KNOTS {
            let row = NX * (i + 1);
            for r in 0..NX {
                a_trip.push((row + r, x_offset(i + 1) + r, 1.0));
            }
            for &(r, c) in &a_entries {
                a_trip.push((row + r, x_offset(i) + c, 0.0));
            }
            let js = ds_offset(Grid::joint_input(i));
            for &(r, c) in &bs_entries {
                a_trip.push((row + r, js + c, 0.0));
            }
            let vs = v_offset(Grid::throttle_input(i));
            for j in 0..NV {
                a_trip.push((row + idx::THRUST_RATE + j, vs + j, 0.0));
            }
        }
        let a_eq = CscMatrix::from_triplets(NEQ, NZ, &a_trip).expect("MPC pattern is in range");
        let mut positions = Vec::new();
        for i in 0..KNOTS {
            let row = NX * (i + 1);
            for &(r, c) in &a_entries {
                positions.push(a_eq.index_of(row + r, x_offset(i) + c).expect("stored"));
            }
            let js = ds_offset(Grid::joint_input(i));
            for &(r, c) in &bs_entries {
                positions.push(a_eq.index_of(row + r, js + c).expect("stored"));
            }
            let vs = v_offset(Grid::throttle_input(i));
            for j in 0..NV {
                positions.push(
                    a_eq.index_of(row + idx::THRUST_RATE + j, vs + j)
                        .expect("stored"),
                );
            }
        }

        let mut q_diag = [0.0; NX];
        let put3 = |d: &mut [f64; NX], at: usize, w: [f64; 3]| d[at..at + 3].copy_from_slice(&w);
        put3(&mut q_diag, idx::COM, weights.com_position);
        put3(&mut q_diag, idx::LIN_MOM, weights.linear_momentum);
        put3(&mut q_diag, idx::RPY, weights.rpy);
        put3(&mut q_diag, idx::ANG_MOM, weights.angular_momentum);
        put3(&mut q_diag, idx::COM_ERR, weights.com_error);
        put3(&mut q_diag, idx::RPY_ERR, weights.rpy_error);
        let mut p_trip = Vec::new();
        for k in 0..=KNOTS {
            for (r, &w) in q_diag.iter().enumerate() {
                // x_0 is fixed by the initial-state equality and carries no weight.
                p_trip.push((
                    x_offset(k) + r,
                    x_offset(k) + r,
                    if k == 0 { 0.0 } else { w },
                ));
            }
        }
        for j in 0..JOINT_INPUTS {
            for c in 0..NS {
                let d = ds_offset(j) + c;
                p_trip.push((d, d, weights.joint_delta + weights.posture_regularisation));
            }
        }
        for j in 0..THROTTLE_INPUTS {
            for c in 0..NV {
                let d = v_offset(j) + c;
                // Rate penalty W (v_{j+1} − v_j)² on the chain, continuity on v_0.
                let neighbours = if j == 0 || j == THROTTLE_INPUTS - 1 {
                    1.0
                } else {
                    2.0
                };
                let mut diag = weights.throttle_rate * neighbours;
                if j == 0 {
                    diag += weights.initial_throttle;
                }
                p_trip.push((d, d, diag));
                if j + 1 < THROTTLE_INPUTS {
                    p_trip.push((d, v_offset(j + 1) + c, -weights.throttle_rate));
                }
            }
        }
        let p_upper =
            CscMatrix::from_triplets(NZ, NZ, &p_trip).expect("MPC Hessian pattern is in range");
        let a_identity = a_entries
            .iter()
            .map(|&(r, c)| if r == c { 1.0 } else { 0.0 })
            .collect();
        let per_step = a_entries.len() + bs_entries.len() + NV;
        Self {
            grid,
            problem: QpProblem::new(p_upper, a_eq),
            q_diag,
            a_entries,
            bs_entries,
            positions,
            a_identity,
            model_entries: vec![0.0; per_step],
            step_values: vec![0.0; per_step],
        }
    }

    /// Writes this tick's model, initial state, references and bounds into the QP (no allocation).
    pub fn update(&mut self, model: &ContinuousModel, tick: &TickData, weights: &Weights) {
        let p = &mut self.problem;
        let (n_a, n_b) = (self.a_entries.len(), self.bs_entries.len());
        let (a_vals, rest) = self.model_entries.split_at_mut(n_a);
        let (b_vals, v_vals) = rest.split_at_mut(n_b);
        for (v, &(r, c)) in a_vals.iter_mut().zip(&self.a_entries) {
            *v = model.a[(r, c)];
        }
        for (v, &(r, c)) in b_vals.iter_mut().zip(&self.bs_entries) {
            *v = model.b_joint[(r, c)];
        }
        for (j, v) in v_vals.iter_mut().enumerate() {
            *v = model.b_throttle[(idx::THRUST_RATE + j, j)];
        }
        let per_step = self.step_values.len();
        let mut values_dt = None;
        for (i, positions) in self.positions.chunks_exact(per_step).enumerate() {
            let dt = self.grid.dt_s[i];
            if values_dt != Some(dt.to_bits()) {
                values_dt = Some(dt.to_bits());
                let (a_out, rest_out) = self.step_values.split_at_mut(n_a);
                for ((out, &a), &identity) in a_out
                    .iter_mut()
                    .zip(&self.model_entries[..n_a])
                    .zip(&self.a_identity)
                {
                    *out = -(identity + dt * a);
                }
                for (out, &b) in rest_out.iter_mut().zip(&self.model_entries[n_a..]) {
                    *out = -dt * b;
                }
            }
            for (&at, &value) in positions.iter().zip(&self.step_values) {
                p.a_eq.nzval[at] = value;
            }
            let row = NX * (i + 1);
            for r in 0..NX {
                p.b_eq[row + r] = dt * model.c[r];
            }
        }
        p.b_eq[..NX].copy_from_slice(tick.x0.as_slice());

        for k in 1..=KNOTS {
            let r = &tick.references[k - 1];
            for s in 0..NX {
                p.q[x_offset(k) + s] = -self.q_diag[s] * r[s];
            }
        }
        for j in 0..JOINT_INPUTS {
            for c in 0..NS {
                let d = ds_offset(j) + c;
                p.q[d] = weights.posture_regularisation * tick.posture_offset[c];
                p.lo[d] = tick.ds_lo[c];
                p.hi[d] = tick.ds_hi[c];
            }
        }
        for j in 0..THROTTLE_INPUTS {
            for c in 0..NV {
                let d = v_offset(j) + c;
                p.q[d] = if j == 0 {
                    -weights.initial_throttle * tick.v_prev[c]
                } else {
                    0.0
                };
                if j == 0 && !tick.throttle_free {
                    p.lo[d] = tick.v_prev[c];
                    p.hi[d] = tick.v_prev[c];
                } else {
                    p.lo[d] = tick.v_min;
                    p.hi[d] = tick.v_max;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::weights::WeightMultipliers;

    #[test]
    fn update_stores_each_steps_entries_as_the_entry_by_entry_formula_bit_for_bit() {
        // The values are computed once per distinct Δt and scattered; every stored entry must be
        // the bits of −(I + Δt A) and −Δt B at its own step.
        let grid = Grid::new(0.005).unwrap();
        let weights = Weights::from_multipliers(&WeightMultipliers::default());
        let mut qp = MpcQp::new(grid.clone(), &weights);
        let mut model = ContinuousModel::zeros();
        let wobble = |k: usize| ((k as f64) * 0.7137).sin() * 10f64.powi((k % 7) as i32 - 3);
        for (k, x) in model.a.iter_mut().enumerate() {
            *x = wobble(k);
        }
        for (k, x) in model.b_joint.iter_mut().enumerate() {
            *x = wobble(k + 1000);
        }
        for (k, x) in model.b_throttle.iter_mut().enumerate() {
            *x = wobble(k + 2000);
        }
        // A negative zero: −(0 + Δt·(−0)) is −0 but −(1 + …) on the diagonal is not.
        model.a[(idx::COM, idx::LIN_MOM)] = -0.0;
        let zero_state = StateVector::zeros();
        let references = [StateVector::zeros(); KNOTS];
        let zero_s = SVector::<f64, NS>::zeros();
        let zero_v = SVector::<f64, NV>::zeros();
        let tick = TickData {
            x0: &zero_state,
            references: &references,
            ds_lo: &zero_s,
            ds_hi: &zero_s,
            posture_offset: &zero_s,
            v_prev: &zero_v,
            throttle_free: true,
            v_min: 0.0,
            v_max: 1.0,
        };
        qp.update(&model, &tick, &weights);
        let a_eq = &qp.problem.a_eq;
        let mut distinct_steps = 0;
        for i in 0..KNOTS {
            let dt = grid.dt_s[i];
            if i == 0 || dt != grid.dt_s[i - 1] {
                distinct_steps += 1;
            }
            let row = NX * (i + 1);
            let stored = |r: usize, c: usize| a_eq.nzval[a_eq.index_of(r, c).unwrap()].to_bits();
            for &(r, c) in &qp.a_entries {
                let identity = if r == c { 1.0 } else { 0.0 };
                let expected = -(identity + dt * model.a[(r, c)]);
                assert_eq!(stored(row + r, x_offset(i) + c), expected.to_bits());
            }
            let js = ds_offset(Grid::joint_input(i));
            for &(r, c) in &qp.bs_entries {
                let expected = -dt * model.b_joint[(r, c)];
                assert_eq!(stored(row + r, js + c), expected.to_bits());
            }
            let vs = v_offset(Grid::throttle_input(i));
            for j in 0..NV {
                let expected = -dt * model.b_throttle[(idx::THRUST_RATE + j, j)];
                assert_eq!(
                    stored(row + idx::THRUST_RATE + j, vs + j),
                    expected.to_bits()
                );
            }
        }
        // Seven fine steps of their own length and the ten large ones of one.
        assert_eq!(distinct_steps, 8);
        let com_lin = a_eq.nzval[a_eq.index_of(NX + idx::COM, idx::LIN_MOM).unwrap()];
        assert!(com_lin == 0.0 && com_lin.is_sign_negative());
    }
}
