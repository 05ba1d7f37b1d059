//! Variation operators: SBX and polynomial mutation for real genes, uniform swap and
//! random reassignment for categorical genes.

use crate::space::{Gene, GeneValue, Genome, SearchSpace};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Parameters of the variation operators (a validated subset of the NSGA-II settings).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Variation {
    pub crossover_probability: f64,
    pub sbx_eta: f64,
    pub sbx_variable_probability: f64,
    pub sbx_swap_probability: f64,
    pub mutation_eta: f64,
    pub mutation_individual_probability: f64,
    pub mutation_probability: f64,
}

/// Parents closer than this in one variable are copied: SBX's spread is undefined there.
const SBX_MIN_GAP: f64 = 1e-14;

/// Bounded simulated binary crossover of one variable (Deb & Agrawal 1995, with the bound
/// handling of Deb's reference NSGA-II code); returns (child near the smaller parent, child
/// near the larger parent).
pub(crate) fn sbx_variable(a: f64, b: f64, low: f64, high: f64, eta: f64, u: f64) -> (f64, f64) {
    let (y1, y2) = if a <= b { (a, b) } else { (b, a) };
    let gap = y2 - y1;
    if gap <= SBX_MIN_GAP {
        return (y1, y2);
    }
    let exponent = 1.0 / (eta + 1.0);
    // The spread quantile is truncated so that children stay within the bounds with the
    // same total probability as the unbounded distribution would put there.
    let spread = |beta: f64| {
        let alpha = 2.0 - beta.powf(-(eta + 1.0));
        if u <= 1.0 / alpha {
            (u * alpha).powf(exponent)
        } else {
            (1.0 / (2.0 - u * alpha)).powf(exponent)
        }
    };
    let beta_low = 1.0 + 2.0 * (y1 - low) / gap;
    let beta_high = 1.0 + 2.0 * (high - y2) / gap;
    let c1 = 0.5 * ((y1 + y2) - spread(beta_low) * gap);
    let c2 = 0.5 * ((y1 + y2) + spread(beta_high) * gap);
    (c1.clamp(low, high), c2.clamp(low, high))
}

/// Bounded polynomial mutation of one variable (Deb's reference form) with uniform draw `u`.
pub(crate) fn polynomial_mutation(x: f64, low: f64, high: f64, eta: f64, u: f64) -> f64 {
    let range = high - low;
    let delta1 = (x - low) / range;
    let delta2 = (high - x) / range;
    let power = 1.0 / (eta + 1.0);
    let delta_q = if u < 0.5 {
        let base = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - delta1).powf(eta + 1.0);
        base.powf(power) - 1.0
    } else {
        let base = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - delta2).powf(eta + 1.0);
        1.0 - base.powf(power)
    };
    (x + delta_q * range).clamp(low, high)
}

/// Crossover of two parents into two children (copies when crossover does not fire).
pub(crate) fn crossover(
    space: &SearchSpace,
    p1: &Genome,
    p2: &Genome,
    v: &Variation,
    rng: &mut ChaCha8Rng,
) -> (Genome, Genome) {
    let mut c1 = p1.clone();
    let mut c2 = p2.clone();
    if !rng.random_bool(v.crossover_probability) {
        return (c1, c2);
    }
    for (i, gene) in space.genes.iter().enumerate() {
        match (*gene, p1.values[i], p2.values[i]) {
            (Gene::Real { low, high }, GeneValue::Real(a), GeneValue::Real(b)) => {
                if !rng.random_bool(v.sbx_variable_probability) {
                    continue;
                }
                let u: f64 = rng.random();
                let (lo, hi) = sbx_variable(a, b, low, high, v.sbx_eta, u);
                // Which child gets which offspring value is a fair coin per variable.
                let (x1, x2) = if rng.random_bool(v.sbx_swap_probability) {
                    (hi, lo)
                } else {
                    (lo, hi)
                };
                c1.values[i] = GeneValue::Real(x1);
                c2.values[i] = GeneValue::Real(x2);
            }
            // Uniform crossover: a category is exchanged (on a fair coin), never interpolated.
            (Gene::Categorical { .. }, a @ GeneValue::Category(_), b @ GeneValue::Category(_))
                if rng.random_bool(0.5) =>
            {
                c1.values[i] = b;
                c2.values[i] = a;
            }
            // Genomes are validated before variation, so kinds always match the space.
            _ => {}
        }
    }
    (c1, c2)
}

/// With the individual probability, mutates each gene independently with the per-gene probability.
pub(crate) fn mutate(
    space: &SearchSpace,
    genome: &mut Genome,
    v: &Variation,
    rng: &mut ChaCha8Rng,
) {
    if !rng.random_bool(v.mutation_individual_probability) {
        return;
    }
    for (i, gene) in space.genes.iter().enumerate() {
        if !rng.random_bool(v.mutation_probability) {
            continue;
        }
        match (*gene, &mut genome.values[i]) {
            (Gene::Real { low, high }, GeneValue::Real(x)) => {
                let u: f64 = rng.random();
                *x = polynomial_mutation(*x, low, high, v.mutation_eta, u);
            }
            (Gene::Categorical { choices }, GeneValue::Category(c)) if choices > 1 => {
                // A different level, uniformly: reassigning the same level would silently
                // lower the effective mutation rate by 1/choices.
                let r = rng.random_range(0..choices - 1);
                *c = if r >= *c { r + 1 } else { r };
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sbx_spread_matches_the_analytic_distribution() {
        // Far from the bounds, SBX's spread factor beta = |c2 - c1| / |p2 - p1| has density
        // 0.5 (eta+1) beta^eta on [0,1] and 0.5 (eta+1) / beta^(eta+2) beyond, so
        // E[beta] = 0.5 (eta+1) (1/(eta+2) + 1/eta) and E[beta^2] = 0.5 (eta+1) (1/(eta+3) + 1/(eta-1)).
        let eta = 15.0;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let (c1, c2) = sbx_variable(0.49, 0.51, 0.0, 1.0, eta, rng.random());
            let beta = (c2 - c1) / 0.02;
            s1 += beta;
            s2 += beta * beta;
        }
        let mean = s1 / n as f64;
        let second = s2 / n as f64;
        let mean_exact = 0.5 * (eta + 1.0) * (1.0 / (eta + 2.0) + 1.0 / eta);
        let second_exact = 0.5 * (eta + 1.0) * (1.0 / (eta + 3.0) + 1.0 / (eta - 1.0));
        // Standard deviation of beta is about 0.09, so the standard error is 2e-4: 5 SE.
        assert!(
            (mean - mean_exact).abs() < 1e-3,
            "E[beta] {mean} vs {mean_exact}"
        );
        assert!(
            (second - second_exact).abs() < 2e-3,
            "E[beta^2] {second} vs {second_exact}"
        );
    }

    #[test]
    fn sbx_children_respect_bounds_and_copy_equal_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10_000 {
            let (c1, c2) = sbx_variable(0.001, 0.999, 0.0, 1.0, 2.0, rng.random());
            assert!((0.0..=1.0).contains(&c1) && (0.0..=1.0).contains(&c2));
        }
        assert_eq!(sbx_variable(0.3, 0.3, 0.0, 1.0, 15.0, 0.9), (0.3, 0.3));
    }

    #[test]
    fn polynomial_mutation_mean_step_matches_analytic() {
        // At the middle of the range the perturbation delta (in range units) has density
        // 0.5 (eta+1) (1-|delta|)^eta (up to a 2^-21 bound correction), so E|delta| = 1/(eta+2).
        let eta = 20.0;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let mut s = 0.0;
        for _ in 0..n {
            let y = polynomial_mutation(0.5, 0.0, 1.0, eta, rng.random());
            assert!((0.0..=1.0).contains(&y));
            s += (y - 0.5).abs();
        }
        let mean = s / n as f64;
        // sd of |delta| is about 0.044, standard error 1e-4: tolerance 5 SE.
        assert!((mean - 1.0 / (eta + 2.0)).abs() < 5e-4, "E|delta| {mean}");
        assert_eq!(polynomial_mutation(1.0, 0.0, 1.0, eta, 0.99), 1.0);
        assert!(polynomial_mutation(0.0, 0.0, 1.0, eta, 0.0) >= 0.0);
    }
}
