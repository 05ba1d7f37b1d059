//! `jetcodesign study bundle` on a tiny real study (K 3 of 50 designs, population 4, one
//! generation on `short`, seed 3: two front points and infeasible flights). The bundle of a
//! front point is unpacked and the command its README names (read from `refly.json`, which
//! the README shows verbatim) is run inside it: its objectives are the stored ones bit for
//! bit. The archive holds the URDF with every mesh it names, the MJCF, the weights (multipliers
//! and the absolute MPC weights they give), the track, the options, the replay log (the one
//! `study log` gives), the robot record as stored and the README; an infeasible evaluation
//! bundles too and re-flies to the same failure; bad ids are errors naming them. A robust
//! study's evaluation bundles with its scenario set and stored per-scenario outcomes, and every
//! scenario's re-fly prints its stored outcome bit for bit. Once a stress
//! test of the front point is stored, its bundle carries the set and the result under
//! `stress/`, and the `stress` command of its README and `refly.json`, run inside the unpacked
//! folder, prints the stored statistics and outcomes bit for bit.

use std::collections::BTreeSet;
use std::io::Read;
use std::path::Path;

use jc_testkit::Cli;
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn json(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// Unpacks a tar into `dir`; returns its member paths in order.
fn unpack(tar_file: &Path, dir: &Path) -> Vec<String> {
    let bytes = std::fs::read(tar_file).unwrap();
    let mut names = Vec::new();
    let mut archive = tar::Archive::new(bytes.as_slice());
    for entry in archive.entries().unwrap() {
        let mut entry = entry.unwrap();
        let path = entry.path().unwrap().into_owned();
        let mut data = Vec::new();
        entry.read_to_end(&mut data).unwrap();
        let out = dir.join(&path);
        std::fs::create_dir_all(out.parent().unwrap()).unwrap();
        std::fs::write(&out, data).unwrap();
        names.push(path.display().to_string());
    }
    names
}

/// Runs the bundle's re-fly (`refly.json`'s program and arguments) inside `folder`.
fn run_refly(folder: &Path) -> (Value, Value) {
    let refly = json(&std::fs::read_to_string(folder.join("refly.json")).unwrap());
    assert_eq!(refly["program"], "jetcodesign");
    let args: Vec<String> = refly["args"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap().to_string())
        .collect();
    let readme = std::fs::read_to_string(folder.join("README.md")).unwrap();
    let line = refly["command_line"].as_str().unwrap();
    assert!(
        readme.contains(&format!("```sh\n{line}\n```")),
        "the README shows the command: {readme}"
    );
    assert_eq!(line, format!("jetcodesign {}", args.join(" ")));
    let out = Cli::new(BIN).in_dir(folder).threads(2).ok(&args);
    (refly, json(&out))
}

/// The bundle of `eid` after its stress `stressed` was stored: the set and the result under
/// `stress/`, the command in `refly.json` and the README, and that command run in the folder
/// printing the stored statistics, nominal flight and outcomes, bit for bit.
fn stress_bundle(cli: &Cli, db: &str, eid: &str, stressed: &Value) {
    cli.ok([
        "study",
        "bundle",
        "1",
        "--evaluation",
        eid,
        "--out",
        "stressed.tar",
        "--db",
        db,
    ]);
    let names = unpack(&cli.dir().join("stressed.tar"), &cli.dir().join("stressed"));
    let folder = cli.dir().join(format!("stressed/study-1-evaluation-{eid}"));
    let sha = stressed["set"]["sha256"].as_str().unwrap();
    let set_file = format!("stress/lab-{}.toml", &sha[..12]);
    let result_file = format!("stress/lab-{}-n3-seed5.json", &sha[..12]);
    for name in [&set_file, &result_file] {
        assert!(
            names.iter().any(|n| n.ends_with(&format!("/{name}"))),
            "{name} missing from {names:?}"
        );
    }
    let toml = std::fs::read_to_string(folder.join(&set_file)).unwrap();
    let lab = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/scenarios/lab.toml"),
    )
    .unwrap();
    assert_eq!(toml, lab, "the set's text as stored");
    let kept = json(&std::fs::read_to_string(folder.join(&result_file)).unwrap());
    assert_eq!(
        kept["statistics"].to_string(),
        stressed["statistics"].to_string()
    );

    let refly = json(&std::fs::read_to_string(folder.join("refly.json")).unwrap());
    let entry = match refly["stress"].as_array().map(Vec::as_slice) {
        Some([one]) => one.clone(),
        _ => panic!("one stress command: {refly}"),
    };
    assert_eq!(
        (entry["set_file"].as_str(), entry["result_file"].as_str()),
        (Some(set_file.as_str()), Some(result_file.as_str()))
    );
    let args: Vec<String> = entry["args"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap().to_string())
        .collect();
    // The re-fly's own arguments, `fly` → `stress`, then the set file and the draw.
    let fly: Vec<&str> = refly["args"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(args[0], "stress");
    assert_eq!(args[1..fly.len() - 1], fly[1..fly.len() - 1]);
    assert_eq!(
        args[fly.len() - 1..],
        [
            "--scenarios",
            &set_file,
            "--scenario-count",
            "3",
            "--scenario-seed",
            "5",
            "--json"
        ]
    );
    let line = entry["command_line"].as_str().unwrap();
    assert_eq!(line, format!("jetcodesign {}", args.join(" ")));
    let readme = std::fs::read_to_string(folder.join("README.md")).unwrap();
    assert!(readme.contains(&format!("```sh\n{line}\n```")), "{readme}");
    assert!(readme.contains("## Stress tests"), "{readme}");
    assert!(
        readme.contains(&format!("| {result_file} | a stored stress test")),
        "{readme}"
    );

    let again = json(&Cli::new(BIN).in_dir(&folder).threads(2).ok(&args));
    for key in ["statistics", "nominal", "alpha", "jet"] {
        assert_eq!(again[key].to_string(), kept[key].to_string(), "{key}");
    }
    let scenarios = again["scenarios"].as_array().unwrap();
    assert_eq!(scenarios.len(), 3);
    for (got, want) in scenarios.iter().zip(kept["scenarios"].as_array().unwrap()) {
        let mut got = got.clone();
        got.as_object_mut().unwrap().remove("perturbation");
        assert_eq!(got.to_string(), want.to_string());
    }
}

fn bits(v: &Value) -> u64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{v} is not a number"))
        .to_bits()
}

#[test]
fn a_bundle_re_flies_to_the_stored_objectives_exactly() {
    let cli = Cli::new(BIN).threads(2);
    let db = cli.dir().join("bundle.db");
    let db = db.to_str().unwrap();
    cli.ok([
        "study",
        "run",
        "--preset",
        "paper-50",
        "--k",
        "3",
        "--population",
        "4",
        "--generations",
        "1",
        "--design-count",
        "50",
        "--track",
        "short",
        "--seed",
        "3",
        "--db",
        db,
    ]);
    let stored = json(&cli.ok(["study", "export", "1", "--format", "json", "--db", db]));
    let stored = stored.as_array().unwrap();
    let front = stored
        .iter()
        .find(|e| e["on_front"] == true)
        .expect("a front point");
    let eid = front["evaluation_id"].as_i64().unwrap().to_string();
    let out = cli.ok([
        "study",
        "bundle",
        "1",
        "--evaluation",
        &eid,
        "--out",
        "front.tar",
        "--db",
        db,
    ]);
    assert!(
        out.contains("(its replay log flown again and stored)"),
        "{out}"
    );
    let unpacked = cli.dir().join("front");
    let names = unpack(&cli.dir().join("front.tar"), &unpacked);
    let folder_name = format!("study-1-evaluation-{eid}");
    let folder = unpacked.join(&folder_name);
    let rel: Vec<&str> = names
        .iter()
        .map(|n| n.strip_prefix(&format!("{folder_name}/")).unwrap())
        .collect();
    assert_eq!(rel[0], "README.md");
    for name in [
        "refly.json",
        "evaluation.json",
        "designs.json",
        "weights.json",
        "mpc-weights.json",
        "track.json",
        "options.json",
        "robot-record.json",
        "variation.toml",
        "log.json",
        "model/robot.urdf",
        "model/robot.xml",
    ] {
        assert!(rel.contains(&name), "{name} missing from {rel:?}");
    }
    let meshes: BTreeSet<&str> = rel
        .iter()
        .filter(|n| n.starts_with("model/meshes/") && n.ends_with(".stl"))
        .map(|n| &n["model/".len()..])
        .collect();
    let urdf = std::fs::read_to_string(folder.join("model/robot.urdf")).unwrap();
    let mjcf = std::fs::read_to_string(folder.join("model/robot.xml")).unwrap();
    assert!(urdf.contains("<robot name=") && mjcf.contains("<mujoco model="));
    // The URDF names exactly the bundle's meshes, and so does the MJCF.
    let named = |text: &str, key: &str| -> BTreeSet<String> {
        text.split(key)
            .skip(1)
            .filter_map(|s| s.split('"').next())
            .map(str::to_string)
            .collect()
    };
    let meshes: BTreeSet<String> = meshes.into_iter().map(str::to_string).collect();
    assert!(!meshes.is_empty());
    assert_eq!(named(&urdf, "<mesh filename=\""), meshes);
    assert_eq!(named(&mjcf, " file=\""), meshes);

    // The re-fly: the stored objectives, bit for bit.
    let (refly, flown) = run_refly(&folder);
    assert_eq!(flown["feasible"], true);
    for key in ["mse_total_m2", "energy_j"] {
        assert_eq!(bits(&flown[key]), bits(&front[key]), "{key}: {flown}");
        assert_eq!(bits(&refly["expected"][key]), bits(&front[key]), "{key}");
    }
    let readme = std::fs::read_to_string(folder.join("README.md")).unwrap();
    assert!(
        readme.contains(&format!(
            "| {} | {} |",
            front["mse_total_m2"].as_f64().unwrap(),
            front["energy_j"].as_f64().unwrap()
        )),
        "the README names the stored objectives: {readme}"
    );

    // The weights: multipliers as stored; absolute MPC weights the lab's defaults times them
    // (docs/flight.md's table: W_x = diag(500, 500, 5000), W_uth = 80000).
    let weights = json(&std::fs::read_to_string(folder.join("weights.json")).unwrap());
    assert_eq!(weights, front["weights"]);
    let mpc = json(&std::fs::read_to_string(folder.join("mpc-weights.json")).unwrap());
    assert_eq!(mpc["multipliers"], front["weights"]);
    let w = |n: &str| front["weights"][n].as_f64().unwrap();
    assert_eq!(
        bits(&mpc["absolute"]["com_position"][2]),
        (5000.0 * w("w_x")).to_bits()
    );
    assert_eq!(
        bits(&mpc["absolute"]["throttle_rate"]),
        (80000.0 * w("w_uth")).to_bits()
    );
    assert_eq!(
        bits(&mpc["absolute"]["initial_throttle"]),
        80000f64.to_bits()
    );

    // The track, options, log and robot record as the study has them.
    let track = json(&std::fs::read_to_string(folder.join("track.json")).unwrap());
    assert_eq!(track["name"], "short");
    let options = json(&std::fs::read_to_string(folder.join("options.json")).unwrap());
    assert_eq!(options["mpc_period_ms"], 5.0);
    assert_eq!(options["jet_plant"], "polynomial");
    assert!(options["jet_nn"].is_null());
    cli.ok([
        "study",
        "log",
        "1",
        "--evaluation",
        &eid,
        "--out",
        "log.json",
        "--db",
        db,
    ]);
    assert!(
        std::fs::read(folder.join("log.json")).unwrap()
            == std::fs::read(cli.dir().join("log.json")).unwrap(),
        "the bundle's log is the study's"
    );
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
    let robot_json: String = conn
        .query_row("SELECT robot_json FROM studies WHERE id = 1", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(
        std::fs::read_to_string(folder.join("robot-record.json")).unwrap(),
        robot_json
    );
    // The design file holds exactly the design.
    let designs = json(&std::fs::read_to_string(folder.join("designs.json")).unwrap());
    assert_eq!(designs["designs"].as_array().unwrap().len(), 1);
    assert_eq!(designs["designs"][0]["id"], front["design_id"]);

    // The same evaluation bundles to the same bytes again (the log now read back).
    cli.ok([
        "study",
        "bundle",
        "1",
        "--evaluation",
        &eid,
        "--out",
        "again.tar",
        "--db",
        db,
    ]);
    assert!(
        std::fs::read(cli.dir().join("front.tar")).unwrap()
            == std::fs::read(cli.dir().join("again.tar")).unwrap()
    );
    assert!(!rel.iter().any(|n| n.starts_with("stress/")), "{rel:?}");
    let refly = json(&std::fs::read_to_string(folder.join("refly.json")).unwrap());
    assert_eq!(refly["stress"], serde_json::json!([]));

    // A stored stress test of the front point goes into its bundle with its command.
    let stressed = json(&cli.ok([
        "stress",
        "--study",
        "1",
        "--evaluation",
        &eid,
        "--db",
        db,
        "--scenarios",
        "lab",
        "--scenario-count",
        "3",
        "--scenario-seed",
        "5",
        "--json",
    ]));
    stress_bundle(&cli, db, &eid, &stressed);

    // An infeasible flight bundles too; its README says what it is; it re-flies to its failure.
    let bad = stored
        .iter()
        .find(|e| e["feasible"] == false && e["pruned"].is_null())
        .expect("seed 3's study has an infeasible flight");
    let bad_id = bad["evaluation_id"].as_i64().unwrap().to_string();
    cli.ok([
        "study",
        "bundle",
        "1",
        "--evaluation",
        &bad_id,
        "--out",
        "bad.tar",
        "--db",
        db,
    ]);
    unpack(&cli.dir().join("bad.tar"), &cli.dir().join("bad"));
    let bad_folder = cli.dir().join(format!("bad/study-1-evaluation-{bad_id}"));
    let readme = std::fs::read_to_string(bad_folder.join("README.md")).unwrap();
    let reason = bad["failure_reason"].as_str().unwrap();
    assert!(
        readme.contains(&format!("An infeasible flight: {reason}")),
        "{readme}"
    );
    let (refly, flown) = run_refly(&bad_folder);
    assert_eq!(flown["feasible"], false);
    assert_eq!(flown["failure_reason"], reason);
    assert!(refly["expected"]["mse_total_m2"].is_null());

    // Bad ids are errors naming them; nothing is written.
    let e = cli.fails([
        "study",
        "bundle",
        "1",
        "--evaluation",
        "999",
        "--out",
        "none.tar",
        "--db",
        db,
    ]);
    assert!(e.contains("no evaluation with id 999"), "{e}");
    let e = cli.fails([
        "study",
        "bundle",
        "7",
        "--evaluation",
        &eid,
        "--out",
        "none.tar",
        "--db",
        db,
    ]);
    assert!(e.contains("no study with id 7"), "{e}");
    assert!(!cli.dir().join("none.tar").exists());
}

/// The stored objectives of an exported evaluation (`None` when infeasible).
fn objectives(e: &Value) -> Option<[f64; 2]> {
    Some([e["mse_total_m2"].as_f64()?, e["energy_j"].as_f64()?])
}

/// A robust study (the same tiny study on 2 scenarios of the lab's set, read from a user's
/// annotated copy of it, half of them allowed to fail): every feasible evaluation bundles with
/// the set byte for byte and its stored outcomes; each scenario's command from `refly.json`,
/// run inside the unpacked folder, prints its stored outcome bit for bit, and the study's own
/// statistic (`jc_study::robust::reduce`) of the printed outcomes is the stored objectives bit
/// for bit. Bundling again gives the same bytes; a set file changed or gone since the study was
/// created is an error naming it.
#[test]
fn a_robust_bundle_re_flies_every_scenario_exactly() {
    use jc_study::robust::{ScenarioRecord, Statistic, reduce};
    let cli = Cli::new(BIN).threads(2);
    let db = cli.dir().join("robust.db");
    let db = db.to_str().unwrap();
    let set_path = cli.dir().join("my-lab.toml");
    let set_text = format!(
        "# the lab's set, annotated by its user\n{}",
        jc_study::scenarios::set::LAB_TOML
    );
    std::fs::write(&set_path, &set_text).unwrap();
    let set_arg = set_path.display().to_string();
    cli.ok([
        "study",
        "run",
        "--preset",
        "paper-50",
        "--k",
        "3",
        "--population",
        "4",
        "--generations",
        "1",
        "--design-count",
        "50",
        "--track",
        "short",
        "--seed",
        "3",
        "--scenarios",
        &set_arg,
        "--scenario-count",
        "2",
        "--scenario-seed",
        "7",
        "--robust",
        "mean",
        "--max-failure",
        "0.5",
        "--db",
        db,
    ]);
    let conn = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY).unwrap();
    let config: String = conn
        .query_row("SELECT config_json FROM studies WHERE id = 1", [], |r| {
            r.get(0)
        })
        .unwrap();
    let set_sha256 = json(&config)["robust"]["set_sha256"].clone();
    assert_eq!(set_sha256.as_str().map(str::len), Some(64), "{config}");
    let stored = json(&cli.ok(["study", "export", "1", "--format", "json", "--db", db]));
    let feasible: Vec<&Value> = stored
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["feasible"] == true)
        .collect();
    assert!(!feasible.is_empty(), "no feasible robust evaluation");
    for e in &feasible {
        let eid = e["evaluation_id"].as_i64().unwrap().to_string();
        let tar = format!("robust-{eid}.tar");
        let out = cli.ok([
            "study",
            "bundle",
            "1",
            "--evaluation",
            &eid,
            "--out",
            &tar,
            "--db",
            db,
        ]);
        assert!(
            out.contains("re-fly its 2 scenarios inside") && out.contains("in the ideal world"),
            "{out}"
        );
        let unpacked = cli.dir().join(format!("robust-{eid}"));
        let names = unpack(&cli.dir().join(&tar), &unpacked);
        let folder = unpacked.join(format!("study-1-evaluation-{eid}"));
        for name in ["scenarios.toml", "robust.json", "refly.json", "log.json"] {
            let path = format!("study-1-evaluation-{eid}/{name}");
            assert!(names.contains(&path), "{name} missing from {names:?}");
        }
        // The set as the user wrote it, comment and all.
        assert!(std::fs::read(folder.join("scenarios.toml")).unwrap() == set_text.as_bytes());
        let robust = json(&std::fs::read_to_string(folder.join("robust.json")).unwrap());
        assert_eq!(robust["scenarios"], set_arg.as_str());
        assert_eq!(robust["set"], "lab");
        assert_eq!(robust["set_sha256"], set_sha256);
        assert_eq!(robust["scenario_count"], 2);
        assert_eq!(robust["scenario_seed"], 7);
        assert_eq!(robust["statistic"], "mean");
        assert_eq!(robust["max_failure"], 0.5);
        assert_eq!(robust["outcomes"], e["scenarios"]);
        assert_eq!(robust["violation"], 0.0);
        for (k, key) in ["mse_total_m2", "energy_j"].iter().enumerate() {
            assert_eq!(bits(&robust["objectives"][k]), bits(&e[key]), "{key}");
        }

        // Every scenario's re-fly, exactly as refly.json gives it.
        let refly = json(&std::fs::read_to_string(folder.join("refly.json")).unwrap());
        let readme = std::fs::read_to_string(folder.join("README.md")).unwrap();
        let scenarios = refly["robust"]["scenarios"].as_array().unwrap();
        assert_eq!(scenarios.len(), 2);
        let mut flown = Vec::new();
        for (k, sc) in scenarios.iter().enumerate() {
            assert_eq!(sc["scenario"], k);
            let args: Vec<String> = sc["args"]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| a.as_str().unwrap().to_string())
                .collect();
            let line = sc["command_line"].as_str().unwrap();
            assert_eq!(line, format!("jetcodesign {}", args.join(" ")));
            assert!(readme.contains(&format!("```sh\n{line}\n```")), "{readme}");
            let out = json(&Cli::new(BIN).in_dir(&folder).threads(2).ok(&args));
            let want = &e["scenarios"][k];
            assert_eq!(out["scenario"]["index"], k);
            assert_eq!(out["scenario"]["set_hash"], set_sha256);
            assert_eq!(out["feasible"], want["feasible"], "scenario {k}: {out}");
            assert_eq!(sc["expected"]["feasible"], want["feasible"]);
            let printed = objectives(&out);
            match want["objectives"].as_array() {
                Some(o) => {
                    let p = printed.unwrap_or_else(|| panic!("scenario {k}: {out}"));
                    for i in 0..2 {
                        assert_eq!(p[i].to_bits(), bits(&o[i]), "scenario {k} objective {i}");
                    }
                    assert_eq!(bits(&sc["expected"]["mse_total_m2"]), bits(&o[0]));
                }
                None => assert_eq!(out["failure_reason"], want["failure_reason"], "{out}"),
            }
            flown.push(ScenarioRecord {
                scenario: k,
                feasible: out["feasible"] == true,
                objectives: printed.filter(|_| out["feasible"] == true),
                violation: out["diagnostics"]["violation"].as_f64().unwrap(),
                failure_reason: out["failure_reason"].as_str().map(str::to_string),
            });
        }
        // The study's statistic of the re-flown outcomes is the stored objectives, bit for bit.
        let statistic = Statistic::parse(robust["statistic"].as_str().unwrap()).unwrap();
        let (got, violation, _) = reduce(statistic, 0.5, &flown);
        let got = got.expect("the re-flown scenarios give a feasible evaluation");
        let want = objectives(e).unwrap();
        assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{e}");
        assert_eq!(violation, 0.0);
        assert_eq!(bits(&refly["expected"]["mse_total_m2"]), want[0].to_bits());
        // The nominal re-fly is kept, labelled as the ideal world, and runs.
        assert!(
            readme.contains("### Nominal re-fly (the ideal world)"),
            "{readme}"
        );
        assert!(
            refly["robust"]["nominal"]
                .as_str()
                .unwrap()
                .contains("ideal world")
        );
        let (_, nominal) = run_refly(&folder);
        assert!(nominal["scenario"].is_null() && nominal["feasible"].is_boolean());
        assert!(
            readme.contains("their mean: the sum of the n values in scenario order"),
            "{readme}"
        );

        // The same bytes again.
        cli.ok([
            "study",
            "bundle",
            "1",
            "--evaluation",
            &eid,
            "--out",
            "again.tar",
            "--db",
            db,
        ]);
        assert!(
            std::fs::read(cli.dir().join(&tar)).unwrap()
                == std::fs::read(cli.dir().join("again.tar")).unwrap(),
            "evaluation {eid} bundled twice differs"
        );
    }

    // The set file changed since the study: an error naming it, and nothing written.
    let eid = feasible[0]["evaluation_id"].as_i64().unwrap().to_string();
    let bundle = [
        "study",
        "bundle",
        "1",
        "--evaluation",
        &eid,
        "--out",
        "none.tar",
        "--db",
        db,
    ];
    let changed = set_text.replacen("\nmax = 0.03\n", "\nmax = 0.0123\n", 1);
    assert_ne!(changed, set_text);
    std::fs::write(&set_path, changed).unwrap();
    let err = cli.fails(bundle);
    assert!(
        err.contains(&format!(
            "scenario set {set_arg}: changed since the study was created"
        )),
        "{err}"
    );
    std::fs::remove_file(&set_path).unwrap();
    let err = cli.fails(bundle);
    assert!(
        err.contains(&format!("scenario set {set_arg}: cannot read it again")),
        "{err}"
    );
    assert!(!cli.dir().join("none.tar").exists());
}
