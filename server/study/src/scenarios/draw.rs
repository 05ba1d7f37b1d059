//! Drawing N scenarios from a set: a Latin hypercube over every scalar component of every
//! uncertainty (each component's range cut into N equal-probability strata, one draw per
//! stratum, the strata's order shuffled per component), each point mapped through its
//! distribution's inverse CDF (`docs/scenarios.md`).
//!
//! `jc_design::doe` has a Latin hypercube too, but on the design space's stepped grid with
//! feasibility repair; here the ranges are continuous and nothing is rejected, so the few lines
//! are our own.

use std::collections::BTreeMap;

use jc_flight::{Gust, MeasurementNoise, Perturbation};
use jc_model::Robot;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::ScenarioError;
use super::set::{Range, ScenarioSet, Shape, UNCERTAINTIES};

/// The most scenarios one draw may ask for.
pub const MAX_SCENARIOS: usize = 1024;

/// One drawn scenario before it becomes a [`Perturbation`]: its index in the draw, the seed of
/// its noise and gust streams, and the value of every component of every uncertainty the set
/// names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    pub index: usize,
    pub seed: u64,
    /// By uncertainty key, one value per component ([`component_names`]).
    pub values: BTreeMap<String, Vec<f64>>,
}

impl Scenario {
    /// The component values of `key`, or `None` when the set does not name it.
    fn get(&self, key: &str) -> Option<&[f64]> {
        self.values.get(key).map(Vec::as_slice)
    }

    /// The plant perturbation this scenario stands for on `robot`; an uncertainty the set does
    /// not name stays zero.
    pub fn perturbation(&self, set: &ScenarioSet, robot: &Robot) -> Perturbation {
        let jets = |key: &str| -> [f64; jc_flight::jets::NUM_JETS] {
            let mut out = [0.0; jc_flight::jets::NUM_JETS];
            if let Some(v) = self.get(key) {
                for (o, x) in out.iter_mut().zip(v) {
                    *o = *x;
                }
            }
            out
        };
        let axes =
            |key: &str| -> [f64; 3] { self.get(key).map_or([0.0; 3], |v| [v[0], v[1], v[2]]) };
        let one = |key: &str| self.get(key).map_or(0.0, |v| v[0]);
        let mut tilt = [[0.0; 2]; jc_flight::jets::NUM_JETS];
        if let Some(v) = self.get("thrust_misalignment_deg") {
            for (j, t) in tilt.iter_mut().enumerate() {
                *t = [v[2 * j], v[2 * j + 1]];
            }
        }
        // Drawn per link with mass, applied in the robot's link order (massless links: 0);
        // none at all when every drawn value is zero, so that a zero draw is the nominal one.
        let link_mass = match self.get("link_mass") {
            Some(v) if v.iter().any(|x| *x != 0.0) => {
                let mut drawn = v.iter();
                robot
                    .links
                    .iter()
                    .map(|l| {
                        if l.inertial.mass_kg > 0.0 {
                            drawn.next().copied().unwrap_or(0.0)
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        let gust_n = one("gust_n");
        Perturbation {
            thrust_gain: jets("thrust_gain"),
            jet_lag_scale: jets("jet_lag"),
            jet_tilt_deg: tilt,
            mass: one("total_mass"),
            link_mass,
            com_shift_m: axes("com_shift_m"),
            inertia_scale: one("inertia_scale"),
            servo_gain: one("servo_gain"),
            noise: MeasurementNoise {
                base_position_m: one("noise_base_position_m"),
                base_attitude_rad: one("noise_base_attitude_rad"),
                base_rate_rad_s: one("noise_base_rate_radps"),
                base_velocity_m_s: one("noise_base_velocity_mps"),
                joints_rad: one("noise_joints_rad"),
                thrust_n: one("noise_thrust_n"),
            },
            delay_ms: one("delay_ms"),
            wind_n: axes("wind_n"),
            gust: Gust {
                amplitude_n: gust_n,
                // The correlation time only matters with an amplitude; zero keeps the
                // perturbation nominal.
                time_scale_s: match &set.gust {
                    Some(g) if gust_n > 0.0 => g.time_scale_s,
                    _ => 0.0,
                },
            },
            start_position_m: axes("initial_position_m"),
            start_attitude_rad: axes("initial_attitude_deg").map(f64::to_radians),
            seed: self.seed,
        }
    }
}

/// The names of an uncertainty's components on `robot` (jet names, link names, x/y/z).
pub fn component_names(shape: Shape, robot: &Robot) -> Vec<String> {
    match shape {
        Shape::One => vec![String::new()],
        Shape::Axes => ["x", "y", "z"].map(String::from).to_vec(),
        Shape::Jets => robot.jets.clone(),
        Shape::JetTilts => robot
            .jets
            .iter()
            .flat_map(|j| [format!("{j}.x"), format!("{j}.y")])
            .collect(),
        Shape::Links => robot
            .links
            .iter()
            .filter(|l| l.inertial.mass_kg > 0.0)
            .map(|l| l.name.clone())
            .collect(),
    }
}

/// The seed of scenario `index` of a draw with seed `seed`: SplitMix64 of both, so that
/// neighbouring indices and seeds give unrelated streams.
pub fn scenario_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(
        (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0xbf58_476d_1ce4_e5b9),
    );
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Checks a scenario count: 1..=[`MAX_SCENARIOS`].
pub fn check_count(count: usize) -> Result<(), ScenarioError> {
    if count == 0 || count > MAX_SCENARIOS {
        return Err(ScenarioError::Count {
            count,
            max: MAX_SCENARIOS,
        });
    }
    Ok(())
}

/// `count` plant perturbations of `set` on `robot`, by Latin hypercube seeded with `seed`
/// ([`draw_values`] turned into [`Perturbation`]s). A set whose ranges are all zero gives
/// nominal perturbations (only their seeds differ).
pub fn draw(
    set: &ScenarioSet,
    count: usize,
    seed: u64,
    robot: &Robot,
) -> Result<Vec<Perturbation>, ScenarioError> {
    Ok(draw_values(set, count, seed, robot)?
        .iter()
        .map(|s| s.perturbation(set, robot))
        .collect())
}

/// `count` scenarios of `set` on `robot`, by Latin hypercube seeded with `seed`. The same
/// arguments always give the same scenarios.
pub fn draw_values(
    set: &ScenarioSet,
    count: usize,
    seed: u64,
    robot: &Robot,
) -> Result<Vec<Scenario>, ScenarioError> {
    check_count(count)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scenarios: Vec<Scenario> = (0..count)
        .map(|index| Scenario {
            index,
            seed: scenario_seed(seed, index),
            values: BTreeMap::new(),
        })
        .collect();
    // The table's order, not the file's, fixes which random numbers each component gets.
    for kind in UNCERTAINTIES {
        let Some(range) = set.uncertainty.get(kind.key) else {
            continue;
        };
        let components = component_names(kind.shape, robot).len();
        let columns: Vec<Vec<f64>> = (0..components)
            .map(|_| stratified_column(range, count, &mut rng))
            .collect();
        for (i, s) in scenarios.iter_mut().enumerate() {
            s.values
                .insert(kind.key.to_string(), columns.iter().map(|c| c[i]).collect());
        }
    }
    Ok(scenarios)
}

/// One hypercube column: the N strata in shuffled order, a uniform point inside each, through
/// the range's quantile function.
fn stratified_column(range: &Range, n: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut strata: Vec<usize> = (0..n).collect();
    strata.shuffle(rng);
    strata
        .into_iter()
        .map(|k| {
            let jitter: f64 = rng.random_range(0.0..1.0);
            range.quantile((k as f64 + jitter) / n as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        jc_model::builtin::ironcub_mk3()
    }

    #[test]
    fn every_stratum_is_hit_once_and_draws_repeat() {
        let lab = ScenarioSet::builtin("lab").unwrap().unwrap();
        let robot = robot();
        let n = 8;
        let a = draw_values(&lab, n, 5, &robot).unwrap();
        assert_eq!(a, draw_values(&lab, n, 5, &robot).unwrap());
        assert_ne!(a, draw_values(&lab, n, 6, &robot).unwrap());
        assert_eq!(a.len(), n);
        assert_eq!(a[0].values["thrust_gain"].len(), robot.jets.len());
        assert_eq!(
            a[0].values["thrust_misalignment_deg"].len(),
            2 * robot.jets.len()
        );
        assert_eq!(
            a[0].values["link_mass"].len(),
            robot
                .links
                .iter()
                .filter(|l| l.inertial.mass_kg > 0.0)
                .count()
        );
        // Uniform thrust gain on [-0.03, 0.03]: one value per eighth of the range, per jet.
        for jet in 0..robot.jets.len() {
            let mut strata: Vec<usize> = a
                .iter()
                .map(|s| ((s.values["thrust_gain"][jet] + 0.03) / 0.06 * n as f64) as usize)
                .collect();
            strata.sort();
            assert_eq!(strata, (0..n).collect::<Vec<_>>());
        }
        // A fixed σ stays fixed; a truncated normal stays in its range.
        assert!(
            a.iter()
                .all(|s| s.values["noise_base_attitude_rad"] == [0.015])
        );
        assert!(
            a.iter()
                .all(|s| s.values["wind_n"].iter().all(|w| w.abs() <= 15.0))
        );
        // Scenario seeds differ between indices and between draw seeds.
        let mut seeds: Vec<u64> = a.iter().map(|s| s.seed).collect();
        seeds.extend(draw(&lab, n, 6, &robot).unwrap().iter().map(|p| p.seed));
        seeds.sort();
        seeds.dedup();
        assert_eq!(seeds.len(), 2 * n);
        // The perturbations carry the values where the plant reads them, and pass its checks.
        let p = draw(&lab, n, 5, &robot).unwrap();
        for (s, p) in a.iter().zip(&p) {
            assert!(p.validate().is_ok(), "{:?}", p.validate());
            assert_eq!(p.seed, s.seed);
            assert_eq!(p.thrust_gain.to_vec(), s.values["thrust_gain"]);
            assert_eq!(
                p.jet_tilt_deg[1],
                [
                    s.values["thrust_misalignment_deg"][2],
                    s.values["thrust_misalignment_deg"][3]
                ]
            );
            assert_eq!(p.link_mass.len(), robot.links.len());
            assert_eq!(
                p.noise.base_rate_rad_s,
                s.values["noise_base_rate_radps"][0]
            );
            assert_eq!(
                p.start_attitude_rad[2],
                s.values["initial_attitude_deg"][2].to_radians()
            );
            assert_eq!(p.gust.time_scale_s > 0.0, p.gust.amplitude_n > 0.0);
            assert!(!p.is_nominal());
        }
    }

    #[test]
    fn a_zero_set_draws_zeros_and_counts_are_checked() {
        let mut zero = ScenarioSet::builtin("lab").unwrap().unwrap();
        for r in zero.uncertainty.values_mut() {
            r.min = 0.0;
            r.max = 0.0;
        }
        let robot = robot();
        for s in draw_values(&zero, 3, 1, &robot).unwrap() {
            assert!(s.values.values().flatten().all(|v| *v == 0.0), "{s:?}");
        }
        for p in draw(&zero, 3, 1, &robot).unwrap() {
            assert!(p.is_nominal(), "{p:?}");
            assert!(p.link_mass.is_empty());
        }
        for bad in [0, MAX_SCENARIOS + 1] {
            let e = draw(&zero, bad, 1, &robot).unwrap_err().to_string();
            assert!(e.contains("scenario count") && e.contains("1024"), "{e}");
        }
        assert!(draw(&zero, MAX_SCENARIOS, 1, &robot).is_ok());
    }
}
