//! ZDT benchmark problems (Zitzler, Deb & Thiele 2000) with their analytic Pareto fronts.

use crate::error::OptimizeError;
use crate::pareto::{Evaluation, non_dominated};
use crate::space::{Gene, Genome, SearchSpace};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Smallest f1 of ZDT6, 1 - exp(-4x) sin^6(6πx) minimised over x in [0, 1] (at x ≈ 0.0821).
pub const ZDT6_MIN_F1: f64 = 0.280_775_319_1;

/// The five continuous ZDT problems (two objectives, minimisation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Zdt {
    /// Convex front f2 = 1 - sqrt(f1).
    Zdt1,
    /// Concave front f2 = 1 - f1^2.
    Zdt2,
    /// Disconnected front (five pieces).
    Zdt3,
    /// Multimodal g (21^9 local fronts); front of ZDT1.
    Zdt4,
    /// Non-uniform density, biased f1; concave front on [ZDT6_MIN_F1, 1].
    Zdt6,
}

impl Zdt {
    /// All five problems.
    pub const ALL: [Zdt; 5] = [Zdt::Zdt1, Zdt::Zdt2, Zdt::Zdt3, Zdt::Zdt4, Zdt::Zdt6];

    /// Lower-case name ("zdt1", ...).
    pub fn name(self) -> &'static str {
        match self {
            Zdt::Zdt1 => "zdt1",
            Zdt::Zdt2 => "zdt2",
            Zdt::Zdt3 => "zdt3",
            Zdt::Zdt4 => "zdt4",
            Zdt::Zdt6 => "zdt6",
        }
    }

    /// Number of decision variables of the standard instance (30, or 10 for ZDT4 and ZDT6).
    pub fn n_variables(self) -> usize {
        match self {
            Zdt::Zdt4 | Zdt::Zdt6 => 10,
            _ => 30,
        }
    }

    /// Search space: x1 in [0, 1]; the others in [0, 1], or [-5, 5] for ZDT4.
    pub fn space(self) -> SearchSpace {
        let n = self.n_variables();
        match self {
            Zdt::Zdt4 => {
                let mut genes = vec![
                    Gene::Real {
                        low: -5.0,
                        high: 5.0
                    };
                    n
                ];
                genes[0] = Gene::Real {
                    low: 0.0,
                    high: 1.0,
                };
                SearchSpace::new(genes)
            }
            _ => SearchSpace::uniform_real(n, 0.0, 1.0),
        }
    }

    /// Objectives (f1, f2) of the decision vector `x`.
    pub fn objectives(self, x: &[f64]) -> Result<[f64; 2], OptimizeError> {
        let n = self.n_variables();
        if x.len() != n {
            return Err(OptimizeError::Length {
                what: "ZDT decision vector",
                expected: n,
                got: x.len(),
            });
        }
        let rest = &x[1..];
        let m = (n - 1) as f64;
        let f1 = match self {
            Zdt::Zdt6 => 1.0 - (-4.0 * x[0]).exp() * (6.0 * PI * x[0]).sin().powi(6),
            _ => x[0],
        };
        let g = match self {
            Zdt::Zdt4 => {
                1.0 + 10.0 * m
                    + rest
                        .iter()
                        .map(|v| v * v - 10.0 * (4.0 * PI * v).cos())
                        .sum::<f64>()
            }
            Zdt::Zdt6 => 1.0 + 9.0 * (rest.iter().sum::<f64>() / m).powf(0.25),
            _ => 1.0 + 9.0 * rest.iter().sum::<f64>() / m,
        };
        let r = f1 / g;
        let h = match self {
            Zdt::Zdt1 | Zdt::Zdt4 => 1.0 - r.sqrt(),
            Zdt::Zdt2 | Zdt::Zdt6 => 1.0 - r * r,
            Zdt::Zdt3 => 1.0 - r.sqrt() - r * (10.0 * PI * f1).sin(),
        };
        Ok([f1, g * h])
    }

    /// Evaluation of a genome of this problem's space.
    pub fn evaluate(self, genome: &Genome) -> Result<Evaluation, OptimizeError> {
        self.space().check_genome(genome, "ZDT genome", 0)?;
        let [f1, f2] = self.objectives(&genome.reals())?;
        Ok(Evaluation::feasible(vec![f1, f2]))
    }

    /// Analytic Pareto front (g = 1) sampled at `n_points` evenly spaced f1 values; for
    /// ZDT3 the curve is sampled 20 times denser over [0, 1] and only its non-dominated
    /// part kept, which yields the five disconnected pieces.
    pub fn pareto_front(self, n_points: usize) -> Vec<Vec<f64>> {
        let line = |low: f64, high: f64, n: usize| -> Vec<f64> {
            match n {
                0 => Vec::new(),
                1 => vec![low],
                _ => (0..n)
                    .map(|i| low + (high - low) * i as f64 / (n - 1) as f64)
                    .collect(),
            }
        };
        match self {
            Zdt::Zdt1 | Zdt::Zdt4 => line(0.0, 1.0, n_points)
                .into_iter()
                .map(|f1| vec![f1, 1.0 - f1.sqrt()])
                .collect(),
            Zdt::Zdt2 => line(0.0, 1.0, n_points)
                .into_iter()
                .map(|f1| vec![f1, 1.0 - f1 * f1])
                .collect(),
            Zdt::Zdt6 => line(ZDT6_MIN_F1, 1.0, n_points)
                .into_iter()
                .map(|f1| vec![f1, 1.0 - f1 * f1])
                .collect(),
            Zdt::Zdt3 => {
                let curve: Vec<Vec<f64>> = line(0.0, 1.0, 20 * n_points)
                    .into_iter()
                    .map(|f1| vec![f1, 1.0 - f1.sqrt() - f1 * (10.0 * PI * f1).sin()])
                    .collect();
                non_dominated(&curve)
                    .into_iter()
                    .map(|i| curve[i].clone())
                    .collect()
            }
        }
    }
}
