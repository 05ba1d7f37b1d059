//! Integration tests of `jetcodesign designs generate|cluster|run` (the real binary).

use std::path::Path;

use jc_design::io::{DESIGNS_CSV_HEADER, clusters_csv_header, read_clustering};
use jc_design::{read_design_set, read_designs};
use jc_testkit::Cli;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn generate_writes_a_reproducible_balanced_design_file() {
    let dir = tempfile::tempdir().unwrap();
    let stdout = Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs", "generate", "--count", "300", "--seed", "4", "--out", "a.json",
    ]);
    assert!(stdout.contains("DoE: 300 designs, seed 4"), "{stdout}");
    assert!(stdout.contains("max level-count deviation: 0"), "{stdout}");
    assert!(stdout.contains("mass: "), "{stdout}");
    let set = read_design_set(dir.path().join("a.json")).unwrap();
    assert_eq!(set.designs.len(), 300);
    assert!(
        set.designs
            .iter()
            .enumerate()
            .all(|(i, d)| d.id == i as u32)
    );
    let report = set
        .generation
        .expect("the JSON carries the generation report")
        .report;
    assert_eq!(report.max_level_deviation, 0);
    // Increments only add structure to the nominal iRonCub-Mk3 (65.95 kg), and even the largest
    // add a few kg (aluminium prisms of a few cm², ≤ 100 mm long).
    let nominal_kg = jc_design::Workbench::builtin().base().total_mass_kg();
    let mass = report.mass.unwrap();
    assert!(
        mass.min_kg >= nominal_kg - 1e-9 && mass.max_kg < nominal_kg + 5.0,
        "{mass:?}"
    );
    assert!(mass.min_kg < mass.max_kg, "{mass:?}");

    // Same seed → same designs; CSV chosen by the extension, with the exact header.
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs", "generate", "--count", "300", "--seed", "4", "--out", "b.csv",
    ]);
    let csv = std::fs::read_to_string(dir.path().join("b.csv")).unwrap();
    assert_eq!(csv.lines().next(), Some(DESIGNS_CSV_HEADER));
    assert_eq!(csv.lines().count(), 301);
    assert_eq!(read_designs(dir.path().join("b.csv")).unwrap(), set.designs);
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs", "generate", "--count", "300", "--seed", "5", "--out", "c.txt", "--format", "csv",
    ]);
    let other = read_designs(dir.path().join("c.txt")).unwrap();
    assert_ne!(other, set.designs);
}

#[test]
fn cluster_reads_json_or_csv_and_writes_json_or_csv() {
    let dir = tempfile::tempdir().unwrap();
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs", "generate", "--count", "400", "--seed", "2", "--out", "d.json",
    ]);
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs", "generate", "--count", "400", "--seed", "2", "--out", "d.csv",
    ]);
    let stdout = Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs",
        "cluster",
        "--designs",
        "d.json",
        "--k",
        "12",
        "--seed",
        "3",
        "--restarts",
        "4",
        "--out",
        "c.json",
    ]);
    assert!(
        stdout.contains("K-means: K = 12 over 400 designs, seed 3, 4 restarts"),
        "{stdout}"
    );
    let from_json = read_clustering(dir.path().join("c.json")).unwrap();
    assert_eq!(from_json.clusters.len(), 12);
    assert_eq!(
        from_json.clusters.iter().map(|c| c.size).sum::<usize>(),
        400
    );
    assert_eq!(from_json.restart_inertias.len(), 4);

    // The same designs from CSV cluster identically.
    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs",
        "cluster",
        "--designs",
        "d.csv",
        "--k",
        "12",
        "--seed",
        "3",
        "--restarts",
        "4",
        "--out",
        "c2.json",
    ]);
    assert_eq!(
        read_clustering(dir.path().join("c2.json")).unwrap(),
        from_json
    );

    Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs",
        "cluster",
        "--designs",
        "d.csv",
        "--k",
        "12",
        "--seed",
        "3",
        "--restarts",
        "4",
        "--out",
        "c.csv",
    ]);
    let csv = std::fs::read_to_string(dir.path().join("c.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], clusters_csv_header());
    assert!(lines[0].starts_with("cluster,representative_id,size,jet_angle_deg_mean,jet_angle_deg_std,jet_angle_deg_min,jet_angle_deg_max,"));
    assert_eq!(lines.len(), 13);
    for (line, c) in lines[1..].iter().zip(&from_json.clusters) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(
            fields[..3],
            [
                c.index.to_string(),
                c.representative_id.to_string(),
                c.size.to_string()
            ]
        );
    }
}

#[test]
fn run_generates_and_clusters_into_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let stdout = Cli::new(BIN).in_dir(dir.path()).ok(&[
        "designs",
        "run",
        "--count",
        "500",
        "--k",
        "20",
        "--seed",
        "7",
        "--out-dir",
        "out/study",
    ]);
    assert!(stdout.contains("DoE: 500 designs, seed 7"), "{stdout}");
    assert!(
        stdout.contains("K-means: K = 20 over 500 designs, seed 7, 10 restarts"),
        "{stdout}"
    );
    let out = dir.path().join("out/study");
    assert_eq!(files_in(&out), ["clusters.json", "designs.json"]);
    let designs = read_designs(out.join("designs.json")).unwrap();
    let clusters = read_clustering(out.join("clusters.json")).unwrap();
    assert_eq!(designs.len(), 500);
    // Every representative is one of the generated designs, with the same parameters.
    for c in &clusters.clusters {
        assert_eq!(
            designs[c.representative_id as usize].params,
            c.representative
        );
    }
}

#[test]
fn bad_input_fails_clearly_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let err = Cli::new(BIN)
        .in_dir(d)
        .fails(&["designs", "generate", "--count", "0", "--out", "x.json"]);
    assert!(err.contains("setting count = 0"), "{err}");
    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "run",
        "--count",
        "10",
        "--k",
        "11",
        "--out-dir",
        "r",
    ]);
    assert!(
        err.contains("--k 11 must be between 1 and --count 10"),
        "{err}"
    );
    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs", "generate", "--count", "5", "--out", "x.json", "--format", "xml",
    ]);
    assert!(err.contains("unknown format 'xml'"), "{err}");
    assert!(files_in(d).is_empty(), "{:?}", files_in(d));

    Cli::new(BIN)
        .in_dir(d)
        .ok(&["designs", "generate", "--count", "10", "--out", "ten.csv"]);
    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "cluster",
        "--designs",
        "ten.csv",
        "--k",
        "11",
        "--out",
        "c.json",
    ]);
    assert!(err.contains("setting k = 11"), "{err}");

    let csv = std::fs::read_to_string(d.join("ten.csv")).unwrap();
    let broken: String = csv.replacen("\n1,", "\n1,3x", 1);
    std::fs::write(d.join("broken.csv"), broken).unwrap();
    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "cluster",
        "--designs",
        "broken.csv",
        "--k",
        "2",
        "--out",
        "c.json",
    ]);
    assert!(err.contains("broken.csv:3: field 'jet_angle_deg'"), "{err}");

    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "cluster",
        "--designs",
        "missing.json",
        "--k",
        "2",
        "--out",
        "c.json",
    ]);
    assert!(err.contains("cannot read missing.json"), "{err}");

    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "generate",
        "--count",
        "10",
        "--out",
        "no/such/dir/x.json",
    ]);
    assert!(err.contains("cannot write no/such/dir/x.json"), "{err}");
    let err = Cli::new(BIN).in_dir(d).fails(&[
        "designs",
        "cluster",
        "--designs",
        "ten.csv",
        "--k",
        "2",
        "--out",
        "no/c.json",
    ]);
    assert!(err.contains("cannot write no/c.json"), "{err}");
    // Only the good design files exist: no partial outputs, no temporaries.
    assert_eq!(files_in(d), ["broken.csv", "ten.csv"]);
}
