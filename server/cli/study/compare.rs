//! What `study compare` and `campaign run` print: the comparison of studies as tables.

use jc_study::compare::Comparison;

pub(crate) fn print_comparison(c: &Comparison) {
    println!(
        "common reference point: MSE_total {:.6e} m^2, E {:.6e} J ({} x the worst feasible objectives of all {} studies)",
        c.reference_point.mse_total_m2,
        c.reference_point.energy_j,
        c.reference_scale,
        c.studies.len()
    );
    println!();
    println!(
        "{:>4}  {:<9} {:>6} {:>6} {:>4} {:>11} {:>6} {:>13} {:>9}  name",
        "id", "preset", "seed", "dseed", "cfg", "evaluations", "front", "hypervolume", "fraction"
    );
    for s in &c.studies {
        println!(
            "{:>4}  {:<9} {:>6} {:>6} {:>4} {:>11} {:>6} {:>13.6e} {:>9.4}  {}",
            s.id,
            s.preset,
            s.seed,
            s.design_seed,
            s.configuration,
            format!("{}/{}", s.evaluations, s.evaluations_total),
            s.front_size,
            s.hypervolume,
            s.hypervolume_fraction,
            s.name
        );
    }
    println!();
    println!(
        "{:>4} {:>3} {:>13} {:>13} {:>13}  configuration",
        "cfg", "n", "median HV", "min HV", "max HV"
    );
    for (i, k) in c.configurations.iter().enumerate() {
        println!(
            "{:>4} {:>3} {:>13.6e} {:>13.6e} {:>13.6e}  {} (studies {})",
            i,
            k.n,
            k.hypervolume.median.unwrap_or(f64::NAN),
            k.hypervolume.min,
            k.hypervolume.max,
            k.label,
            k.study_ids
                .iter()
                .map(|id| id.to_string())
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    if !c.evaluation_counts.is_empty() {
        println!();
        println!("median hypervolume at equal evaluation counts (per configuration):");
        print!("{:>11}", "evaluations");
        for i in 0..c.configurations.len() {
            print!(" {:>13}", format!("cfg {i}"));
        }
        println!();
        for (k, n) in c.evaluation_counts.iter().enumerate() {
            print!("{n:>11}");
            for conf in &c.configurations {
                match conf.at_evaluations.get(k) {
                    Some(s) => print!(" {:>13.6e}", s.median.unwrap_or(f64::NAN)),
                    None => print!(" {:>13}", "-"),
                }
            }
            println!();
        }
    }
    println!();
    if c.rank_tests.is_empty() {
        println!("rank tests: none (one configuration)");
        return;
    }
    println!("Mann-Whitney U, two-sided, of the final hypervolumes:");
    println!(
        "{:>4} {:>4} {:>7} {:>7} {:>10} {:>12}  method",
        "cfg", "cfg", "n", "n", "U", "p"
    );
    for t in &c.rank_tests {
        println!(
            "{:>4} {:>4} {:>7} {:>7} {:>10} {:>12.6}  {}",
            t.configurations[0],
            t.configurations[1],
            t.n[0],
            t.n[1],
            t.test.u,
            t.test.p_value,
            match t.test.method {
                jc_study::stats::RankMethod::Exact => "exact",
                jc_study::stats::RankMethod::Asymptotic => "normal approximation (ties)",
            }
        );
    }
}
