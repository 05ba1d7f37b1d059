//! What `study run` and `study show` print: a study's summary, its executor and its front.

use jc_flight::WEIGHT_NAMES;
use jc_study::report::EvaluationView;
use jc_study::summary::{ExecutorView, StudyDetail};

/// `robust`: the study flies scenarios, so a Slurm task holds scenario flights.
pub(super) fn print_executor(executor: &ExecutorView, robust: bool) {
    println!();
    let Some(s) = &executor.slurm else {
        println!("executor     local thread pool");
        return;
    };
    println!(
        "executor     slurm (partition {}, {} {} per task, {} CPUs per task, {} retries{}{})",
        s.partition.as_deref().unwrap_or("default"),
        s.chunk,
        if robust {
            "scenario flights"
        } else {
            "evaluations"
        },
        s.cpus_per_task,
        s.retries,
        s.workdir
            .as_ref()
            .map(|d| format!(", work directory {}", d.display()))
            .unwrap_or_default(),
        if s.extra_args.is_empty() {
            String::new()
        } else {
            format!(", sbatch {}", s.extra_args.join(" "))
        }
    );
    let Some(last) = executor.slurm_generation else {
        println!("slurm        no job submitted yet");
        return;
    };
    let jobs = &executor.slurm_jobs;
    println!(
        "slurm        generation {last}: job{} {}",
        if jobs.len() == 1 { "" } else { "s" },
        if jobs.is_empty() {
            "-".to_string()
        } else {
            jobs.join(", ")
        }
    );
    for t in &executor.slurm_tasks {
        println!(
            "             task {:>3} (job {}): {}{}, evaluations {:?}, {} submission{}, {} failure{}",
            t.chunk,
            t.job_id.as_deref().unwrap_or("-"),
            t.state,
            t.slurm_state
                .as_deref()
                .map(|s| format!(" (last Slurm state {s})"))
                .unwrap_or_default(),
            t.indices,
            t.submissions,
            if t.submissions == 1 { "" } else { "s" },
            t.failures,
            if t.failures == 1 { "" } else { "s" },
        );
    }
}

pub(super) fn print_summary(s: &StudyDetail) {
    let c = &s.config;
    let st = &s.item;
    println!("study {} '{}'", st.id, st.name);
    println!(
        "state        {}{}",
        st.state,
        match (&st.error, &st.finish_reason) {
            (Some(e), _) => format!(" ({e})"),
            (None, Some(reason)) => format!(", early: {reason}"),
            (None, None) => String::new(),
        }
    );
    if !st.note.is_empty() {
        // Indented under its label, line by line, exactly as typed.
        let mut lines = st.note.lines();
        println!("note         {}", lines.next().unwrap_or_default());
        for line in lines {
            println!("             {line}");
        }
    }
    match &c.survey {
        Some(survey) => println!(
            "survey       every one of {} designs (seed {}, K {}) flown with weights {:?} (statistics: jetcodesign survey show {})",
            c.doe.count, c.seed, c.clustering.k, survey.weights, st.id
        ),
        None => println!(
            "preset       {} (K {}, population {}, generations {}, designs {}, seed {})",
            c.preset,
            c.clustering.k,
            c.nsga2.population_size,
            c.nsga2.generations,
            c.doe.count,
            c.seed
        ),
    }
    println!(
        "track        {} ({}; {:.1} s), MPC period {} ms, QP {:?}",
        c.track.name(),
        c.track_source,
        c.track.duration_s(),
        c.mpc_period_s * 1e3,
        c.qp_backend
    );
    if !c.is_survey() {
        println!(
            "search       gene 0 {} over {} representatives, genes 1-8 log10 weight multipliers in [{}, {}]",
            c.search.representative_gene,
            c.clustering.k,
            c.search.log10_weight_bounds[0],
            c.search.log10_weight_bounds[1]
        );
    }
    if let Some(r) = &c.robust {
        println!(
            "robust       {} of each objective over {} scenarios of '{}' ({}, sha256 {}), scenario seed {}, max failure {}",
            r.statistic,
            r.scenario_count,
            r.set.name,
            r.scenarios,
            r.set_sha256,
            r.scenario_seed,
            r.max_failure
        );
    }
    if c.mode == jc_study::StudyMode::SteadyState {
        println!(
            "mode         steady-state (μ + 1; generations are generation-equivalents of {} integrations)",
            c.nsga2.population_size
        );
    }
    println!(
        "progress     {}/{} evaluations, {}/{} generations closed",
        st.evaluations_done,
        st.evaluations_total,
        st.generations_closed,
        c.nsga2.generations + 1
    );
    match &st.stop_when_stalled {
        _ if c.is_survey() => {}
        Some(rule) => println!(
            "stop rule    {rule}: finish after generation g >= {} when 0 < HV_g < (1 + {}) × HV_(g-{})",
            rule.generations, rule.tolerance, rule.generations
        ),
        None => println!("stop rule    none (every generation runs)"),
    }
    let p = &s.pruning;
    if p.enabled {
        println!(
            "pruning      on: {} of {} evaluations pruned, {:.1} s of {:.1} s of flight time saved ({:.1} %)",
            p.pruned,
            s.item.evaluations_done,
            p.flight_time_saved_s,
            p.flight_time_s,
            100.0 * p.flight_time_saved_s / p.flight_time_s.max(f64::MIN_POSITIVE)
        );
    } else {
        println!("pruning      off (every evaluation flown in full)");
    }
    match s.reference_point {
        Some(r) => println!(
            "reference    MSE_total {:.6e} m², E {:.6e} J ({} × worst feasible of the first population with any)",
            r.mse_total_m2, r.energy_j, c.reference_scale
        ),
        None => {
            println!("reference    not fixed yet (no feasible evaluation in a closed generation)")
        }
    }
    println!("designs      sha256 {}", s.design_set_hash);
    println!("clustering   sha256 {}", s.clustering_hash);
    println!("created      {} (updated {})", st.created_at, st.updated_at);
    if !s.generations.is_empty() {
        println!();
        println!(
            "{:>10}  {:>14}  {:>5}",
            "generation", "hypervolume", "front"
        );
        for g in &s.generations {
            println!(
                "{:>10}  {:>14.6e}  {:>5}",
                g.generation, g.hypervolume, g.front_size
            );
        }
    }
    println!();
    print_sensitivity(s);
    println!();
    print_front(&s.front);
}

/// The study's sensitivity reading: which parameters still vary most within clusters.
fn print_sensitivity(s: &StudyDetail) {
    let Some(rows) = &s.sensitivity else {
        println!(
            "sensitivity: not available (this study's clusters were stored without their spread)"
        );
        return;
    };
    println!(
        "sensitivity (std within clusters, size-weighted, vs over all {} designs; / range over the designs):",
        s.representatives
            .iter()
            .map(|r| r.cluster_size)
            .sum::<usize>()
    );
    println!(
        "{:>4}  {:<14} {:>10} {:>12} {:>10} {:>13} {:>12}",
        "rank", "parameter", "range", "within_std", "total_std", "within/range", "total/range"
    );
    let ratio = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or("-".into());
    for r in rows {
        println!(
            "{:>4}  {:<14} {:>10.3} {:>12.4} {:>10.4} {:>13} {:>12}",
            r.rank,
            r.parameter,
            r.range,
            r.within_cluster_std,
            r.total_std,
            ratio(r.within_cluster_std_over_range),
            ratio(r.total_std_over_range)
        );
    }
}

pub(super) fn print_front(front: &[EvaluationView]) {
    if front.is_empty() {
        println!("front: no feasible evaluation yet");
        return;
    }
    println!("front ({} points, by MSE_total):", front.len());
    print!(
        "{:>6} {:>4} {:>4} {:>6} {:>7}",
        "eval", "gen", "idx", "design", "cluster"
    );
    for n in WEIGHT_NAMES {
        print!(" {n:>7}");
    }
    println!(" {:>13} {:>11}", "MSE_total_m2", "E_J");
    for v in front {
        print!(
            "{:>6} {:>4} {:>4} {:>6} {:>7}",
            v.evaluation_id, v.generation, v.index, v.design_id, v.cluster
        );
        for n in WEIGHT_NAMES {
            print!(" {:>7.3}", v.weights[n]);
        }
        println!(
            " {:>13.6e} {:>11.4}",
            v.mse_total_m2.unwrap_or(f64::NAN),
            v.energy_j.unwrap_or(f64::NAN)
        );
    }
}
