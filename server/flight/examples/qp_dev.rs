//! Scratch: record MPC QPs from a flight and compare the fast backend with clarabel.
use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;

use jc_flight::flight::{FlightSettings, fly};
use jc_flight::mpc::weights::WeightMultipliers;
use jc_flight::qp::{ClarabelQp, QpError, QpProblem, QpSolver, QpStats, QpStatus};
use jc_flight::qp_fast::FastQp;
use jc_flight::trajectory::Track;

struct Rec {
    inner: ClarabelQp,
    log: Rc<RefCell<Vec<(QpProblem, Vec<f64>)>>>,
}
impl QpSolver for Rec {
    fn solve(&mut self, p: &QpProblem, z: &mut [f64]) -> Result<QpStatus, QpError> {
        let s = self.inner.solve(p, z)?;
        self.log.borrow_mut().push((p.clone(), z.to_vec()));
        Ok(s)
    }
    fn stats(&self) -> &QpStats {
        self.inner.stats()
    }
    fn eq_multipliers(&self) -> &[f64] {
        self.inner.eq_multipliers()
    }
    fn bound_multipliers(&self) -> &[f64] {
        self.inner.bound_multipliers()
    }
}

struct Dual {
    a: ClarabelQp,
    b: FastQp,
    zb: Vec<f64>,
    tick: usize,
    worst: f64,
    dump: Option<String>,
}
impl QpSolver for Dual {
    fn solve(&mut self, p: &QpProblem, z: &mut [f64]) -> Result<QpStatus, QpError> {
        let s = self.a.solve(p, z)?;
        if self.zb.len() != z.len() {
            self.zb = vec![0.0; z.len()];
        }
        let sb = self.b.solve(p, &mut self.zb)?;
        let nrm = z.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d = z
            .iter()
            .zip(&self.zb)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
            / nrm;
        self.worst = self.worst.max(d);
        let active = (486..p.num_vars())
            .filter(|&i| p.lo[i] != p.hi[i] && (z[i] <= p.lo[i] + 1e-7 || z[i] >= p.hi[i] - 1e-7))
            .count();
        if d > 1e-7 || s != sb || (active > 0 && self.tick % 10 == 0) {
            eprintln!(
                "tick {}: clarabel {:?} fast {:?} ({} kernel solves) rel {:.3e} active {}",
                self.tick,
                s,
                sb,
                self.b.stats().iterations,
                d,
                active
            );
            if d > 1e-6 || self.b.stats().iterations >= 20 {
                if let Some(path) = &self.dump {
                    std::fs::write(
                        format!("{path}_{}.json", self.tick),
                        serde_json::to_string(&(p, z.to_vec())).unwrap(),
                    )
                    .unwrap();
                }
            }
        }
        self.tick += 1;
        Ok(s)
    }
    fn stats(&self) -> &QpStats {
        self.a.stats()
    }
    fn eq_multipliers(&self) -> &[f64] {
        self.a.eq_multipliers()
    }
    fn bound_multipliers(&self) -> &[f64] {
        self.a.bound_multipliers()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args[1].as_str() {
        "record" => {
            let secs: f64 = args[2].parse().unwrap();
            let track = Track::builtin(&args[4]).unwrap();
            let robot = jc_model::builtin::ironcub_mk3();
            let log = Rc::new(RefCell::new(Vec::new()));
            let settings = FlightSettings {
                track,
                weights: WeightMultipliers::default(),
                mpc_period_s: 0.005,
                log_rate_hz: None,
                push: None,
                duration_s: Some(secs),
            };
            let r = fly(
                &robot,
                &settings,
                Rec {
                    inner: ClarabelQp::default(),
                    log: log.clone(),
                },
            )
            .unwrap();
            eprintln!("{:?}", r.diagnostics);
            let v = log.borrow();
            std::fs::write(&args[3], serde_json::to_string(&*v).unwrap()).unwrap();
        }
        "dual" => {
            let secs: f64 = args[2].parse().unwrap();
            let track = if args[3].ends_with(".toml") {
                Track::load(&args[3]).unwrap()
            } else {
                Track::builtin(&args[3]).unwrap()
            };
            let robot = jc_model::builtin::ironcub_mk3();
            let weights = std::env::var("WEIGHTS")
                .map(|w| WeightMultipliers::parse(&w).unwrap())
                .unwrap_or_default();
            let settings = FlightSettings {
                track,
                weights,
                mpc_period_s: 0.005,
                log_rate_hz: None,
                push: None,
                duration_s: Some(secs),
            };
            let r = fly(
                &robot,
                &settings,
                Dual {
                    a: ClarabelQp::default(),
                    b: FastQp::default(),
                    zb: vec![],
                    tick: 0,
                    worst: 0.0,
                    dump: args.get(4).cloned(),
                },
            )
            .unwrap();
            eprintln!("{:?}", r.diagnostics);
        }
        "kkt" => {
            for path in &args[2..] {
                let (p, zc): (QpProblem, Vec<f64>) =
                    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
                let mut c = ClarabelQp::new(jc_flight::qp::ClarabelQpSettings {
                    tol_gap_abs: std::env::var("TOL")
                        .map(|t| t.parse().unwrap())
                        .unwrap_or(1e-9),
                    tol_gap_rel: std::env::var("TOL")
                        .map(|t| t.parse().unwrap())
                        .unwrap_or(1e-9),
                    tol_feas: std::env::var("TOL")
                        .map(|t| t.parse().unwrap())
                        .unwrap_or(1e-9),
                    ..Default::default()
                });
                let mut z1 = vec![0.0; p.num_vars()];
                c.solve(&p, &mut z1).unwrap();
                let r1 = jc_flight::qp::kkt_residuals(
                    &p,
                    &z1,
                    c.eq_multipliers(),
                    c.bound_multipliers(),
                )
                .unwrap();
                let mut f = FastQp::new(jc_flight::qp_fast::FastQpSettings {
                    max_pivoting_iterations: std::env::var("PIV")
                        .map(|t| t.parse().unwrap())
                        .unwrap_or(200),
                    ..Default::default()
                });
                let mut z2 = vec![0.0; p.num_vars()];
                f.solve(&p, &mut z2).unwrap();
                let r2 = jc_flight::qp::kkt_residuals(
                    &p,
                    &z2,
                    f.eq_multipliers(),
                    f.bound_multipliers(),
                )
                .unwrap();
                let nrm = z1.iter().map(|x| x * x).sum::<f64>().sqrt();
                let d = z1
                    .iter()
                    .zip(&z2)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt()
                    / nrm;
                let dmax = (0..z1.len())
                    .max_by(|&i, &j| {
                        (z1[i] - z2[i])
                            .abs()
                            .partial_cmp(&(z1[j] - z2[j]).abs())
                            .unwrap()
                    })
                    .unwrap();
                println!(
                    "{path}: rel {d:.2e} (recorded {:.2e}) worst var {dmax} ({} vs {}) obj clarabel {:.10e} fast {:.10e}",
                    zc.iter()
                        .zip(&z1)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max),
                    z1[dmax],
                    z2[dmax],
                    p.objective(&z1),
                    p.objective(&z2)
                );
                println!(
                    "   clarabel kkt {:?}\n   fast     kkt {:?} solves {}",
                    r1,
                    r2,
                    f.stats().iterations
                );
            }
        }
        "compare" => {
            let text = std::fs::read_to_string(&args[2]).unwrap();
            let v: Vec<(QpProblem, Vec<f64>)> = serde_json::from_str(&text).unwrap();
            let mut fast = FastQp::new(jc_flight::qp_fast::FastQpSettings {
                allow_avx2: std::env::var("NOAVX").is_err(),
                ..Default::default()
            });
            let mut worst: f64 = 0.0;
            let mut total = 0.0;
            let mut iters = 0;
            let mut z = vec![0.0; v[0].0.num_vars()];
            let reps: usize = std::env::var("REPS")
                .ok()
                .and_then(|x| x.parse().ok())
                .unwrap_or(1);
            for (k, (p, zc)) in v.iter().enumerate().cycle().take(v.len() * reps) {
                let mut buf = p.clone();
                buf.clone_from(p);
                let p = &buf;
                let mut best = f64::INFINITY;
                let mut st = QpStatus::Failed;
                for _ in 0..std::env::var("INNER")
                    .ok()
                    .and_then(|x| x.parse().ok())
                    .unwrap_or(3)
                {
                    let t = Instant::now();
                    st = fast.solve(p, &mut z).unwrap();
                    best = best.min(t.elapsed().as_secs_f64());
                }
                total += best;
                iters += fast.stats().iterations;
                let nrm = zc.iter().map(|x| x * x).sum::<f64>().sqrt();
                let d = z
                    .iter()
                    .zip(zc)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt();
                let dmax = z
                    .iter()
                    .zip(zc)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(d / nrm);
                if d / nrm > 1e-7 || st != QpStatus::Solved {
                    println!(
                        "tick {k}: {st:?} rel {:.3e} max {:.3e} iters {}",
                        d / nrm,
                        dmax,
                        fast.stats().iterations
                    );
                }
                let active = (0..p.num_vars())
                    .filter(|&i| {
                        p.lo[i] != p.hi[i] && (zc[i] <= p.lo[i] + 1e-7 || zc[i] >= p.hi[i] - 1e-7)
                    })
                    .count();
                if active > 0 && k % 1 == 0 && args.len() > 3 {
                    println!(
                        "tick {k}: {active} active (clarabel), fast iters {}",
                        fast.stats().iterations
                    );
                }
            }
            println!(
                "{} problems, worst rel {:.3e}, mean solve {:.1} us, mean iters {:.2}",
                v.len(),
                worst,
                total / (v.len() * reps) as f64 * 1e6,
                iters as f64 / (v.len() * reps) as f64
            );
        }
        _ => panic!(),
    }
}
