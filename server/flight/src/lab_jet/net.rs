//! The lab's "true jet": a one-layer LSTM (input 2, hidden 80) and a linear 80 → 1 read from the
//! lab's checkpoint, called once per jet per physics step with a sequence of length 1 and a
//! fresh zero hidden and cell state (lab-mpc-reference §4.3). With h₀ = c₀ = 0 the recurrent
//! weights and the forget gate drop out, so one call is the memoryless map
//! Ṫ = σ_T·(w_fc · σ(o) ⊙ tanh(σ(i) ⊙ tanh(g)) + b_fc) of the normalised (thrust, throttle):
//! a first-order jet Ṫ = φ(T, u).
//!
//! Weights are float32 in the checkpoint; the forward pass runs in f64 on their exact values
//! (PyTorch runs it in float32, which differs by ≈ 1e-7 relative; f64 keeps flights
//! bit-reproducible across machines and matches the NumPy reference of the tests to 1e-12).

use std::path::Path;

use super::checkpoint::{Checkpoint, CheckpointError};

/// Hidden size of the lab's LSTM.
pub const HIDDEN: usize = 80;
const GATES: usize = 4 * HIDDEN;

/// Why the static map or its inverse has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StaticMapError {
    #[error("jet network: no steady thrust for throttle {throttle_pct} % in 0–{max_n} N")]
    NoThrust { throttle_pct: f64, max_n: f64 },
    #[error(
        "jet network: steady thrust {thrust_n} N needs a throttle outside 0–100 % \
         (the network holds {min_n:.1}–{max_n:.1} N)"
    )]
    NoThrottle {
        thrust_n: f64,
        min_n: f64,
        max_n: f64,
    },
}

/// The network's weights and normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct LabJetNet {
    /// Input weights per gate row (PyTorch order i, f, g, o), columns (thrust, throttle).
    w_ih: Box<[[f64; 2]; GATES]>,
    /// b_ih + b_hh per gate row.
    bias: Box<[f64; GATES]>,
    fc_w: [f64; HIDDEN],
    fc_b: f64,
    pub thrust_mean_n: f64,
    pub thrust_std_n: f64,
    pub throttle_mean_pct: f64,
    pub throttle_std_pct: f64,
}

/// Upper end (N) of the bracket the static map is searched in.
const STATIC_SEARCH_MAX_N: f64 = 400.0;

impl LabJetNet {
    /// Reads the lab's checkpoint (`model_state_dict` with `lstm.*_l0` and `fc.*`, `metadata`
    /// with the four normalisation constants), checking every tensor's shape.
    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        let ck = Checkpoint::read(path, Some("model_state_dict"), Some("metadata"))?;
        let w_ih = ck.tensor("lstm.weight_ih_l0", &[GATES, 2])?;
        // Unused with a zero hidden state, but a checkpoint without it is not the lab's network.
        ck.tensor("lstm.weight_hh_l0", &[GATES, HIDDEN])?;
        let b_ih = ck.tensor("lstm.bias_ih_l0", &[GATES])?;
        let b_hh = ck.tensor("lstm.bias_hh_l0", &[GATES])?;
        let fc_w = ck.tensor("fc.weight", &[1, HIDDEN])?;
        let fc_b = ck.tensor("fc.bias", &[1])?;
        let mut w = Box::new([[0.0; 2]; GATES]);
        let mut bias = Box::new([0.0; GATES]);
        for r in 0..GATES {
            w[r] = [w_ih.data[2 * r], w_ih.data[2 * r + 1]];
            bias[r] = b_ih.data[r] + b_hh.data[r];
        }
        let mut fc = [0.0; HIDDEN];
        fc.copy_from_slice(&fc_w.data);
        let net = Self {
            w_ih: w,
            bias,
            fc_w: fc,
            fc_b: fc_b.data[0],
            thrust_mean_n: ck.number("thrust_mean")?,
            thrust_std_n: ck.number("thrust_std")?,
            throttle_mean_pct: ck.number("throttle_mean")?,
            throttle_std_pct: ck.number("throttle_std")?,
        };
        for (key, v) in [
            ("thrust_std", net.thrust_std_n),
            ("throttle_std", net.throttle_std_pct),
        ] {
            if v <= 0.0 {
                return Err(CheckpointError::Metadata {
                    path: path.to_path_buf(),
                    key: key.into(),
                    message: format!("{v} must be positive"),
                });
            }
        }
        Ok(net)
    }

    /// Thrust rate Ṫ (N/s) at thrust `thrust_n` and throttle `throttle_pct` (one network call).
    pub fn rate_n_per_s(&self, thrust_n: f64, throttle_pct: f64) -> f64 {
        let x0 = (thrust_n - self.thrust_mean_n) / self.thrust_std_n;
        let x1 = (throttle_pct - self.throttle_mean_pct) / self.throttle_std_pct;
        let pre = |r: usize| self.w_ih[r][0] * x0 + self.w_ih[r][1] * x1 + self.bias[r];
        let mut out = self.fc_b;
        for j in 0..HIDDEN {
            let i = sigmoid(pre(j));
            let g = pre(2 * HIDDEN + j).tanh();
            let o = sigmoid(pre(3 * HIDDEN + j));
            out += self.fc_w[j] * o * (i * g).tanh();
        }
        self.thrust_std_n * out
    }

    /// Steady thrust (N) at a throttle (clamped to 0–100 %): the root of φ(T, u) = 0 where Ṫ
    /// changes sign from + to − (bisection on 0–400 N).
    pub fn static_thrust(&self, throttle_pct: f64) -> Result<f64, StaticMapError> {
        let u = throttle_pct.clamp(0.0, 100.0);
        let f = |t: f64| self.rate_n_per_s(t, u);
        let none = StaticMapError::NoThrust {
            throttle_pct: u,
            max_n: STATIC_SEARCH_MAX_N,
        };
        if !(f(0.0) > 0.0 && f(STATIC_SEARCH_MAX_N) < 0.0) {
            return Err(none);
        }
        Ok(bisect(f, 0.0, STATIC_SEARCH_MAX_N))
    }

    /// Throttle (%) that holds `thrust_n` steady (φ(T, u) = 0, bisection on 0–100 %).
    pub fn static_throttle(&self, thrust_n: f64) -> Result<f64, StaticMapError> {
        let f = |u: f64| -self.rate_n_per_s(thrust_n, u);
        if !(f(0.0) > 0.0 && f(100.0) < 0.0) {
            return Err(StaticMapError::NoThrottle {
                thrust_n,
                min_n: self.static_thrust(0.0).unwrap_or(f64::NAN),
                max_n: self.static_thrust(100.0).unwrap_or(f64::NAN),
            });
        }
        Ok(bisect(f, 0.0, 100.0))
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Root of `f` on [lo, hi] with f(lo) > 0 > f(hi), to the last bit of the bracket.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
