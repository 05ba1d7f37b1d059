//! Search space (categorical and real genes), genomes, and Latin hypercube sampling.

use crate::error::OptimizeError;
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One dimension of the search space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gene {
    /// A category `0..choices` whose index order carries no meaning (never averaged).
    Categorical {
        /// Number of levels, >= 1.
        choices: usize,
    },
    /// A real number in `[low, high]`.
    Real {
        /// Lower bound (finite, < high).
        low: f64,
        /// Upper bound (finite, > low).
        high: f64,
    },
}

/// The value a genome holds for one gene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GeneValue {
    /// A level of a categorical gene.
    Category(usize),
    /// The value of a real gene.
    Real(f64),
}

/// A candidate solution: one value per gene of the search space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Genome {
    /// Values in search-space order.
    pub values: Vec<GeneValue>,
}

impl Genome {
    /// Level of gene `index`, if it exists and is categorical.
    pub fn category(&self, index: usize) -> Option<usize> {
        match self.values.get(index)? {
            GeneValue::Category(c) => Some(*c),
            GeneValue::Real(_) => None,
        }
    }

    /// Value of gene `index`, if it exists and is real.
    pub fn real(&self, index: usize) -> Option<f64> {
        match self.values.get(index)? {
            GeneValue::Real(x) => Some(*x),
            GeneValue::Category(_) => None,
        }
    }

    /// The real values in gene order, skipping categorical genes.
    pub fn reals(&self) -> Vec<f64> {
        self.values
            .iter()
            .filter_map(|v| match v {
                GeneValue::Real(x) => Some(*x),
                GeneValue::Category(_) => None,
            })
            .collect()
    }

    /// Exact bit pattern of the genome (with -0.0 folded into 0.0), for duplicate detection.
    pub(crate) fn key(&self) -> Vec<u64> {
        self.values
            .iter()
            .map(|v| match v {
                GeneValue::Category(c) => *c as u64,
                GeneValue::Real(x) => (x + 0.0).to_bits(),
            })
            .collect()
    }
}

/// The ordered list of genes an optimiser searches over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    /// Genes in genome order.
    pub genes: Vec<Gene>,
}

impl SearchSpace {
    /// A space of the given genes (checked by [`SearchSpace::validate`] when an optimiser is built).
    pub fn new(genes: Vec<Gene>) -> Self {
        Self { genes }
    }

    /// `n` real genes sharing the bounds `[low, high]`.
    pub fn uniform_real(n: usize, low: f64, high: f64) -> Self {
        Self::new(vec![Gene::Real { low, high }; n])
    }

    /// Number of genes.
    pub fn len(&self) -> usize {
        self.genes.len()
    }

    /// True when there are no genes.
    pub fn is_empty(&self) -> bool {
        self.genes.is_empty()
    }

    /// Checks the space is non-empty and every gene well-defined.
    pub fn validate(&self) -> Result<(), OptimizeError> {
        if self.genes.is_empty() {
            return Err(OptimizeError::EmptySpace);
        }
        for (index, gene) in self.genes.iter().enumerate() {
            match *gene {
                Gene::Categorical { choices: 0 } => {
                    return Err(OptimizeError::Gene {
                        index,
                        reason: "categorical gene with choices = 0".into(),
                    });
                }
                Gene::Real { low, high }
                    if !(low.is_finite() && high.is_finite() && low < high) =>
                {
                    return Err(OptimizeError::Gene {
                        index,
                        reason: format!(
                            "real gene bounds [{low}, {high}] must be finite with low < high"
                        ),
                    });
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Checks that `genome` has one in-range value of the right kind per gene.
    pub fn check_genome(
        &self,
        genome: &Genome,
        what: &'static str,
        individual: usize,
    ) -> Result<(), OptimizeError> {
        let fail = |reason: String| OptimizeError::Genome {
            what,
            individual,
            reason,
        };
        if genome.values.len() != self.genes.len() {
            return Err(fail(format!(
                "has {} genes, the search space has {}",
                genome.values.len(),
                self.genes.len()
            )));
        }
        for (index, (gene, value)) in self.genes.iter().zip(&genome.values).enumerate() {
            match (*gene, *value) {
                (Gene::Categorical { choices }, GeneValue::Category(c)) if c < choices => {}
                (Gene::Real { low, high }, GeneValue::Real(x)) if (low..=high).contains(&x) => {}
                _ => {
                    return Err(fail(format!(
                        "gene {index} value {value:?} does not fit {gene:?}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Latin hypercube sample of `n` genomes: each real gene gets one point in each of `n`
    /// equal strata; each categorical gene gets balanced levels (counts differ by at most 1,
    /// a random subset of levels when `n < choices`), in random order.
    pub fn latin_hypercube(&self, n: usize, rng: &mut ChaCha8Rng) -> Vec<Genome> {
        let mut columns: Vec<Vec<GeneValue>> = Vec::with_capacity(self.genes.len());
        for gene in &self.genes {
            let column = match *gene {
                Gene::Real { low, high } => {
                    let mut strata: Vec<usize> = (0..n).collect();
                    strata.shuffle(rng);
                    strata
                        .into_iter()
                        .map(|s| {
                            let u: f64 = rng.random();
                            let x = low + (s as f64 + u) / n as f64 * (high - low);
                            GeneValue::Real(x.clamp(low, high))
                        })
                        .collect()
                }
                Gene::Categorical { choices } => {
                    // Whole shuffled rounds of all levels, the last round cut short.
                    let mut levels = Vec::with_capacity(n + choices);
                    while levels.len() < n {
                        let mut round: Vec<usize> = (0..choices).collect();
                        round.shuffle(rng);
                        levels.extend(round);
                    }
                    levels.truncate(n);
                    levels.shuffle(rng);
                    levels.into_iter().map(GeneValue::Category).collect()
                }
            };
            columns.push(column);
        }
        (0..n)
            .map(|i| Genome {
                values: columns.iter().map(|c| c[i]).collect(),
            })
            .collect()
    }
}
