//! Uniform Latin hypercube on the stepped design grid: balanced level counts per parameter,
//! independent seeded permutations, and repair of duplicate or infeasible designs.

use std::collections::{BTreeMap, HashMap};
use std::fmt;

use jc_model::{DesignParams, PARAMETERS};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Design, DesignError};

/// Default number of designs (the paper's 5,000).
pub const DEFAULT_COUNT: usize = 5000;

/// Reason counted when a design repeats an earlier one.
pub const DUPLICATE: &str = "duplicate";

/// Candidates evaluated together (in parallel) during repair; a fixed size keeps results thread-count independent.
const BATCH: usize = 32;

/// Fresh draws relax one more column from "under-filled levels only" to "any level" every this many candidates.
const RELAX_EVERY: usize = 2 * BATCH;

/// Feasibility of a variant: `Err(reason)` rejects it. Reasons are counted verbatim, so return a short category.
pub type Feasibility<'a> = &'a (dyn Fn(&DesignParams) -> Result<(), String> + Sync);

/// Realised total mass of a variant, kg.
pub type MassOf<'a> = &'a (dyn Fn(&DesignParams) -> Result<f64, String> + Sync);

/// What to sample: the number of designs, the seed and the repair budgets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DoeSettings {
    pub count: usize,
    pub seed: u64,
    /// Column-swap candidates tried per rejected design before falling back to fresh draws.
    #[serde(default = "default_swap_attempts")]
    pub swap_attempts: usize,
    /// Fresh-draw candidates tried per rejected design before giving up.
    #[serde(default = "default_draw_attempts")]
    pub draw_attempts: usize,
}

fn default_swap_attempts() -> usize {
    2 * BATCH
}

fn default_draw_attempts() -> usize {
    1000 * BATCH
}

impl DoeSettings {
    /// Settings with the default repair budgets.
    pub fn new(count: usize, seed: u64) -> Self {
        Self {
            count,
            seed,
            swap_attempts: default_swap_attempts(),
            draw_attempts: default_draw_attempts(),
        }
    }
}

/// How often each level of one parameter occurs in the final sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelCounts {
    pub name: String,
    /// Level values in the parameter's unit (deg or mm).
    pub values: Vec<f64>,
    pub counts: Vec<usize>,
    /// A perfectly balanced sample has every count in `balanced_min..=balanced_max` (⌊N/L⌋, ⌈N/L⌉).
    pub balanced_min: usize,
    pub balanced_max: usize,
    /// Largest distance of a count from the balanced interval.
    pub deviation: usize,
}

/// Realised mass over the sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MassRange {
    pub min_kg: f64,
    pub min_id: u32,
    pub max_kg: f64,
    pub max_id: u32,
    pub mean_kg: f64,
}

/// What the DoE did: balance, replacements and their reasons, mass range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DoeReport {
    pub count: usize,
    pub seed: u64,
    pub level_counts: Vec<LevelCounts>,
    /// Largest `LevelCounts::deviation` over all parameters (0 = perfectly balanced).
    pub max_level_deviation: usize,
    /// Designs of the initial hypercube that were replaced, per reason.
    pub discarded: BTreeMap<String, usize>,
    pub discarded_total: usize,
    /// Replacements found by exchanging one level with another design (balance kept exactly).
    pub repaired_by_swap: usize,
    /// Replacements drawn afresh (balance may deviate).
    pub repaired_by_draw: usize,
    /// Repair candidates that were rejected too, per reason.
    pub rejected_candidates: BTreeMap<String, usize>,
    /// Number of feasibility-callback evaluations.
    pub feasibility_evaluations: usize,
    pub mass: Option<MassRange>,
}

impl fmt::Display for DoeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "DoE: {} designs, seed {}", self.count, self.seed)?;
        writeln!(
            f,
            "level counts (balanced = every count within [min, max]):"
        )?;
        for lc in &self.level_counts {
            let counts: Vec<String> = lc.counts.iter().map(|c| c.to_string()).collect();
            writeln!(
                f,
                "  {:<14} [{}, {}] deviation {:>3}: {}",
                lc.name,
                lc.balanced_min,
                lc.balanced_max,
                lc.deviation,
                counts.join(" ")
            )?;
        }
        writeln!(f, "max level-count deviation: {}", self.max_level_deviation)?;
        write!(f, "discarded: {}", self.discarded_total)?;
        for (reason, n) in &self.discarded {
            write!(f, "; {reason}: {n}")?;
        }
        writeln!(
            f,
            "\nrepaired: {} by level swap, {} by fresh draw ({} rejected repair candidates)",
            self.repaired_by_swap,
            self.repaired_by_draw,
            self.rejected_candidates.values().sum::<usize>()
        )?;
        writeln!(
            f,
            "feasibility evaluations: {}",
            self.feasibility_evaluations
        )?;
        match &self.mass {
            Some(m) => write!(
                f,
                "mass: {:.3} kg (design {}) .. {:.3} kg (design {}), mean {:.3} kg",
                m.min_kg, m.min_id, m.max_kg, m.max_id, m.mean_kg
            ),
            None => write!(f, "mass: not computed"),
        }
    }
}

/// Grid levels of one design, in `PARAMETERS` order.
type Row = [u8; 8];

fn params_of(row: &Row) -> DesignParams {
    DesignParams::from_levels(row.map(usize::from))
}

fn level_count(p: usize) -> usize {
    PARAMETERS[p].levels()
}

/// Samples `settings.count` designs: a balanced Latin hypercube on the grid, with duplicates and
/// designs rejected by `feasible` replaced; ids are 0..N−1 and depend only on (N, seed, `feasible`).
pub fn generate(
    settings: &DoeSettings,
    feasible: Feasibility<'_>,
    mass: Option<MassOf<'_>>,
) -> Result<(Vec<Design>, DoeReport), DesignError> {
    let n = settings.count;
    let grid_size: usize = (0..8).map(level_count).product();
    if n == 0 || n > grid_size {
        return Err(DesignError::Setting {
            name: "count",
            value: n.to_string(),
            message: format!("must be between 1 and the grid size {grid_size}"),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut rows = latin_hypercube(n, &mut rng);

    let mut sampler = Sampler {
        feasible,
        rows: Vec::new(),
        index: HashMap::with_capacity(n),
        valid: vec![false; n],
        evaluations: 0,
        rejected: BTreeMap::new(),
    };
    let verdicts: Vec<Result<(), String>> =
        rows.par_iter().map(|r| feasible(&params_of(r))).collect();
    sampler.evaluations += n;

    let mut discarded: BTreeMap<String, usize> = BTreeMap::new();
    let mut bad = Vec::new();
    for (i, verdict) in verdicts.into_iter().enumerate() {
        let reason = match verdict {
            Err(reason) => reason,
            Ok(()) if sampler.index.contains_key(&rows[i]) => DUPLICATE.to_string(),
            Ok(()) => {
                sampler.index.insert(rows[i], i);
                sampler.valid[i] = true;
                continue;
            }
        };
        *discarded.entry(reason).or_default() += 1;
        bad.push(i);
    }
    sampler.rows = std::mem::take(&mut rows);

    let (mut by_swap, mut by_draw) = (0, 0);
    for &i in &bad {
        if sampler.repair_by_swap(i, settings.swap_attempts, &mut rng) {
            by_swap += 1;
        } else if sampler.repair_by_draw(i, settings.draw_attempts, &mut rng) {
            by_draw += 1;
        } else {
            return Err(DesignError::Sampling(format!(
                "no feasible, unique replacement for design {i} after {} swaps and {} fresh draws; \
                 the feasible part of the grid is too small for {n} designs",
                settings.swap_attempts, settings.draw_attempts
            )));
        }
    }

    let designs: Vec<Design> = sampler
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| Design {
            id: i as u32,
            params: params_of(r),
        })
        .collect();
    let level_counts = level_counts(&sampler.rows);
    let mass = match mass {
        Some(mass_of) => Some(mass_range(&designs, mass_of)?),
        None => None,
    };
    let report = DoeReport {
        count: n,
        seed: settings.seed,
        max_level_deviation: level_counts.iter().map(|l| l.deviation).max().unwrap_or(0),
        level_counts,
        discarded_total: discarded.values().sum(),
        discarded,
        repaired_by_swap: by_swap,
        repaired_by_draw: by_draw,
        rejected_candidates: sampler.rejected,
        feasibility_evaluations: sampler.evaluations,
        mass,
    };
    Ok((designs, report))
}

/// N rows whose every column holds each level ⌊N/L⌋ or ⌈N/L⌉ times, columns permuted independently.
fn latin_hypercube(n: usize, rng: &mut ChaCha8Rng) -> Vec<Row> {
    let mut rows = vec![[0u8; 8]; n];
    for p in 0..8 {
        let levels = level_count(p);
        // Which levels get the extra ⌈N/L⌉-th sample is itself random, so no level is favoured.
        let mut order: Vec<u8> = (0..levels as u8).collect();
        order.shuffle(rng);
        let mut column = Vec::with_capacity(n);
        for (rank, &level) in order.iter().enumerate() {
            let count = n / levels + usize::from(rank < n % levels);
            column.extend(std::iter::repeat_n(level, count));
        }
        column.shuffle(rng);
        for (row, level) in rows.iter_mut().zip(column) {
            row[p] = level;
        }
    }
    rows
}

/// Repair state: the current rows, which of them are accepted, and an index of accepted rows.
struct Sampler<'a> {
    feasible: Feasibility<'a>,
    rows: Vec<Row>,
    index: HashMap<Row, usize>,
    valid: Vec<bool>,
    evaluations: usize,
    rejected: BTreeMap<String, usize>,
}

impl Sampler<'_> {
    fn reject(&mut self, reason: String) {
        *self.rejected.entry(reason).or_default() += 1;
    }

    /// Row `i` takes one level from an accepted row `j` and gives its own in exchange, so every
    /// column keeps its counts; both rows must then be unique and feasible.
    fn repair_by_swap(&mut self, i: usize, attempts: usize, rng: &mut ChaCha8Rng) -> bool {
        let n = self.rows.len();
        let mut left = attempts;
        while left > 0 {
            let batch = left.min(BATCH);
            left -= batch;
            // Draw the whole batch first so the RNG stream does not depend on which candidate wins.
            let mut candidates = Vec::with_capacity(batch);
            for _ in 0..batch {
                let j = rng.random_range(0..n);
                let p = rng.random_range(0..8usize);
                if j == i || !self.valid[j] || self.rows[j][p] == self.rows[i][p] {
                    continue;
                }
                let (mut new_i, mut new_j) = (self.rows[i], self.rows[j]);
                new_i[p] = self.rows[j][p];
                new_j[p] = self.rows[i][p];
                let free = |r: &Row| self.index.get(r).is_none_or(|&owner| owner == j);
                if !free(&new_i) || !free(&new_j) {
                    self.reject(DUPLICATE.to_string());
                    continue;
                }
                candidates.push((j, new_i, new_j));
            }
            let verdicts: Vec<Result<(), String>> = candidates
                .par_iter()
                .map(|(_, new_i, _)| (self.feasible)(&params_of(new_i)))
                .collect();
            self.evaluations += candidates.len();
            for ((j, new_i, new_j), verdict) in candidates.into_iter().zip(verdicts) {
                if let Err(reason) = verdict {
                    self.reject(reason);
                    continue;
                }
                self.evaluations += 1;
                if let Err(reason) = (self.feasible)(&params_of(&new_j)) {
                    self.reject(reason);
                    continue;
                }
                self.index.remove(&self.rows[j]);
                self.rows[j] = new_j;
                self.index.insert(new_j, j);
                self.accept(i, new_i);
                return true;
            }
        }
        false
    }

    /// Row `i` is drawn afresh from the least-used level(s) of each column, so the counts stay as
    /// close to balanced as possible; when that keeps failing (e.g. the under-filled level is
    /// itself infeasible) more and more columns, chosen at random, are drawn from all levels.
    fn repair_by_draw(&mut self, i: usize, attempts: usize, rng: &mut ChaCha8Rng) -> bool {
        let mut counts: Vec<Vec<usize>> = (0..8).map(|p| vec![0; level_count(p)]).collect();
        for (row, _) in self.rows.iter().zip(&self.valid).filter(|(_, v)| **v) {
            for p in 0..8 {
                counts[p][row[p] as usize] += 1;
            }
        }
        let under_filled: Vec<Vec<u8>> = counts
            .iter()
            .map(|c| {
                let least = c.iter().copied().min().unwrap_or(0);
                (0..c.len() as u8)
                    .filter(|&l| c[l as usize] == least)
                    .collect()
            })
            .collect();
        let mut tried = 0;
        while tried < attempts {
            let batch = (attempts - tried).min(BATCH);
            let relaxed = (tried / RELAX_EVERY).min(8);
            tried += batch;
            let mut candidates = Vec::with_capacity(batch);
            for _ in 0..batch {
                let mut columns: [usize; 8] = std::array::from_fn(|p| p);
                let mut free = [false; 8];
                for &p in columns.partial_shuffle(rng, relaxed).0.iter() {
                    free[p] = true;
                }
                let mut row = [0u8; 8];
                for p in 0..8 {
                    row[p] = if !free[p] && !under_filled[p].is_empty() {
                        under_filled[p][rng.random_range(0..under_filled[p].len())]
                    } else {
                        rng.random_range(0..level_count(p) as u8)
                    };
                }
                if self.index.contains_key(&row) || candidates.contains(&row) {
                    self.reject(DUPLICATE.to_string());
                    continue;
                }
                candidates.push(row);
            }
            let verdicts: Vec<Result<(), String>> = candidates
                .par_iter()
                .map(|row| (self.feasible)(&params_of(row)))
                .collect();
            self.evaluations += candidates.len();
            for (row, verdict) in candidates.into_iter().zip(verdicts) {
                match verdict {
                    Ok(()) => {
                        self.accept(i, row);
                        return true;
                    }
                    Err(reason) => self.reject(reason),
                }
            }
        }
        false
    }

    fn accept(&mut self, i: usize, row: Row) {
        self.rows[i] = row;
        self.index.insert(row, i);
        self.valid[i] = true;
    }
}

fn level_counts(rows: &[Row]) -> Vec<LevelCounts> {
    let n = rows.len();
    (0..8)
        .map(|p| {
            let spec = &PARAMETERS[p];
            let levels = spec.levels();
            let mut counts = vec![0; levels];
            for row in rows {
                counts[row[p] as usize] += 1;
            }
            let (lo, hi) = (n / levels, n.div_ceil(levels));
            let deviation = counts
                .iter()
                .map(|&c| lo.saturating_sub(c).max(c.saturating_sub(hi)))
                .max()
                .unwrap_or(0);
            LevelCounts {
                name: spec.name.to_string(),
                values: (0..levels).map(|k| spec.value(k)).collect(),
                counts,
                balanced_min: lo,
                balanced_max: hi,
                deviation,
            }
        })
        .collect()
}

fn mass_range(designs: &[Design], mass_of: MassOf<'_>) -> Result<MassRange, DesignError> {
    let masses: Vec<Result<f64, String>> = designs.par_iter().map(|d| mass_of(&d.params)).collect();
    let mut range = MassRange {
        min_kg: f64::INFINITY,
        min_id: 0,
        max_kg: f64::NEG_INFINITY,
        max_id: 0,
        mean_kg: 0.0,
    };
    for (d, m) in designs.iter().zip(masses) {
        let m = m.map_err(|e| DesignError::Sampling(format!("mass of design {}: {e}", d.id)))?;
        if !m.is_finite() {
            return Err(DesignError::Sampling(format!(
                "mass of design {} is {m}",
                d.id
            )));
        }
        if m < range.min_kg {
            (range.min_kg, range.min_id) = (m, d.id);
        }
        if m > range.max_kg {
            (range.max_kg, range.max_id) = (m, d.id);
        }
        range.mean_kg += m / designs.len() as f64;
    }
    Ok(range)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn all_feasible(_: &DesignParams) -> Result<(), String> {
        Ok(())
    }

    fn unique(designs: &[Design]) -> bool {
        let set: HashSet<[usize; 8]> = designs.iter().map(|d| d.params.levels().unwrap()).collect();
        set.len() == designs.len()
    }

    #[test]
    fn balance_is_exact_when_nothing_is_rejected() {
        for n in [1, 7, 11, 100, 5000] {
            let (designs, report) = generate(&DoeSettings::new(n, 3), &all_feasible, None).unwrap();
            assert_eq!(designs.len(), n);
            assert!(designs.iter().enumerate().all(|(i, d)| d.id == i as u32));
            for (p, lc) in report.level_counts.iter().enumerate() {
                let levels = PARAMETERS[p].levels();
                // Exact balance: every level ⌊N/L⌋ or ⌈N/L⌉ times, counted independently here.
                let mut counts = vec![0usize; levels];
                for d in &designs {
                    counts[d.params.levels().unwrap()[p]] += 1;
                }
                assert_eq!(counts, lc.counts);
                assert!(
                    counts
                        .iter()
                        .all(|&c| c == n / levels || c == n.div_ceil(levels)),
                    "{counts:?}"
                );
                assert_eq!(counts.iter().sum::<usize>(), n);
            }
            assert_eq!(report.max_level_deviation, 0);
            assert!(unique(&designs), "n = {n}");
        }
    }

    #[test]
    fn deterministic_for_a_seed_and_different_across_seeds() {
        let a = generate(&DoeSettings::new(500, 42), &all_feasible, None).unwrap();
        let b = generate(&DoeSettings::new(500, 42), &all_feasible, None).unwrap();
        let c = generate(&DoeSettings::new(500, 43), &all_feasible, None).unwrap();
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        let same =
            a.0.iter()
                .zip(&c.0)
                .filter(|(x, y)| x.params == y.params)
                .count();
        // Two independent hypercubes share a row at the same index with probability ~1/grid size.
        assert!(same < 5, "{same} identical rows across seeds");
    }

    #[test]
    fn repairs_do_not_depend_on_the_thread_count() {
        let picky = |p: &DesignParams| {
            if p.hip_mm + p.shoulder_mm > 80.0 {
                Err("wide".to_string())
            } else {
                Ok(())
            }
        };
        let settings = DoeSettings::new(2000, 17);
        let many = generate(&settings, &picky, None).unwrap();
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let one = one_thread.install(|| generate(&settings, &picky, None).unwrap());
        assert!(many.1.discarded["wide"] > 0);
        assert_eq!(many, one);
    }

    #[test]
    fn duplicates_are_replaced_keeping_balance() {
        // At N = 20000 the hypercube repeats a few of the 51.6 M grid points (≈ N²/2G ≈ 4 expected).
        let (n, seed) = (20_000, 5);
        let initial = latin_hypercube(n, &mut ChaCha8Rng::seed_from_u64(seed));
        let repeats = n - initial.iter().collect::<HashSet<_>>().len();
        assert!(repeats >= 1, "pick a seed whose hypercube has a repeat");
        let (designs, report) = generate(&DoeSettings::new(n, seed), &all_feasible, None).unwrap();
        assert_eq!(report.discarded[DUPLICATE], repeats);
        assert_eq!(report.repaired_by_swap, repeats);
        assert!(unique(&designs));
        assert_eq!(report.max_level_deviation, 0);
        // Untouched rows keep their hypercube levels: at most 2 rows change per repaired duplicate.
        let changed = designs
            .iter()
            .zip(&initial)
            .filter(|(d, r)| d.params != params_of(r))
            .count();
        assert!(changed <= 2 * repeats, "{changed} rows changed");
    }

    #[test]
    fn rejected_region_is_replaced_and_reported() {
        // Large jet angle together with large offset "collides" (a corner of the grid: 2·2/(8·7) of it).
        let corner = |p: &DesignParams| {
            if p.jet_angle_deg >= 12.0 && p.jet_offset_mm >= 25.0 {
                Err("clearance".to_string())
            } else {
                Ok(())
            }
        };
        let mass = |p: &DesignParams| Ok(60.0 + p.forearm_mm * 0.01);
        let (designs, report) = generate(&DoeSettings::new(5000, 9), &corner, Some(&mass)).unwrap();
        assert_eq!(designs.len(), 5000);
        assert!(designs.iter().all(|d| corner(&d.params).is_ok()));
        assert!(unique(&designs));
        // Expected ≈ 5000·4/56 ≈ 357 corner rows; ±5 σ of a binomial (σ ≈ 18).
        let n = report.discarded["clearance"];
        assert!((267..=447).contains(&n), "{n} discarded");
        assert_eq!(
            report.discarded_total,
            n + report.discarded.get(DUPLICATE).copied().unwrap_or(0)
        );
        assert_eq!(
            report.repaired_by_swap + report.repaired_by_draw,
            report.discarded_total
        );
        // Swapping an angle or offset level with a design outside the corner always exists, so the
        // repair keeps the balance exact.
        assert_eq!(report.repaired_by_draw, 0);
        assert_eq!(report.max_level_deviation, 0);
        let m = report.mass.unwrap();
        assert_eq!((m.min_kg, m.max_kg), (60.0, 60.4));
        assert!(designs[m.min_id as usize].params.forearm_mm == 0.0);
        assert!(designs[m.max_id as usize].params.forearm_mm == 40.0);
    }

    #[test]
    fn a_level_that_is_never_feasible_is_reported_as_deviation() {
        let no_long_foot = |p: &DesignParams| {
            if p.foot_mm == 100.0 {
                Err("foot".to_string())
            } else {
                Ok(())
            }
        };
        let (designs, report) = generate(&DoeSettings::new(1100, 2), &no_long_foot, None).unwrap();
        assert!(designs.iter().all(|d| d.params.foot_mm < 100.0));
        assert_eq!(report.discarded["foot"], 100);
        // No swap can help (the foot level itself is infeasible), so fresh draws fill the 100 rows.
        assert_eq!(report.repaired_by_draw, 100);
        let foot = &report.level_counts[7];
        assert_eq!(foot.counts[10], 0);
        assert_eq!(foot.deviation, 100);
        assert_eq!(foot.counts.iter().sum::<usize>(), 1100);
        // Fresh draws take the least-used levels, so the other parameters stay balanced.
        assert!(
            report.level_counts[..7].iter().all(|l| l.deviation == 0),
            "{report}"
        );
        assert!(unique(&designs));
    }

    #[test]
    fn bad_settings_and_impossible_requests_are_errors() {
        assert!(
            generate(&DoeSettings::new(0, 1), &all_feasible, None)
                .unwrap_err()
                .to_string()
                .contains("count")
        );
        let nothing = |_: &DesignParams| Err("never".to_string());
        let err = generate(
            &DoeSettings {
                draw_attempts: 64,
                ..DoeSettings::new(10, 1)
            },
            &nothing,
            None,
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("no feasible, unique replacement"),
            "{err}"
        );
        let bad_mass = |_: &DesignParams| Err("no model".to_string());
        let err = generate(&DoeSettings::new(10, 1), &all_feasible, Some(&bad_mass)).unwrap_err();
        assert!(
            err.to_string().contains("mass of design 0: no model"),
            "{err}"
        );
    }
}
