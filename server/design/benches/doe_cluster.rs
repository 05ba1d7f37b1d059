//! Benchmark of the design-space stage: DoE of 5000 designs (with the structural screening) and
//! K-means (K = 100, 10 restarts).
//! Prints the median wall time over a few repetitions: `cargo bench -p jc-design`.

use std::time::{Duration, Instant};

use jc_design::{ClusterSettings, DoeSettings, Workbench, cluster, generate};

const REPETITIONS: usize = 5;

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

fn time<T>(mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..REPETITIONS {
        let start = Instant::now();
        last = Some(f());
        times.push(start.elapsed());
    }
    (median(times), last.unwrap())
}

fn main() {
    let threads = rayon::current_num_threads();
    println!("jc-design benchmark: median of {REPETITIONS} runs, {threads} rayon threads");

    let settings = DoeSettings::new(5000, 1);
    let (doe, (designs, report)) = time(|| generate(&settings, &|_| Ok(()), None).unwrap());
    println!(
        "generate 5000 designs, no screening           {:>9.1} ms",
        ms(doe)
    );
    assert_eq!(report.max_level_deviation, 0);

    let bench = Workbench::builtin();
    let (screened, (screened_designs, screened_report)) = time(|| bench.sample(&settings).unwrap());
    println!(
        "generate 5000 designs, screening + mass       {:>9.1} ms  ({} discarded, {} screenings)",
        ms(screened),
        screened_report.discarded_total,
        screened_report.feasibility_evaluations
    );

    let k = ClusterSettings::new(100, 1);
    let (km, clustering) = time(|| cluster(&screened_designs, &k).unwrap());
    println!(
        "cluster 5000 designs, K = 100, 10 restarts    {:>9.1} ms  (inertia {:.3}, {} Lloyd iterations)",
        ms(km),
        clustering.inertia,
        clustering.iterations
    );
    assert_eq!(designs.len(), screened_designs.len());
    println!(
        "generate (screened) + cluster                 {:>9.1} ms",
        ms(screened + km)
    );
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
