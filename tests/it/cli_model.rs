//! Integration tests of `jetcodesign model show|export` (the real binary).

use std::path::{Path, PathBuf};

use jc_design::io::write_designs;
use jc_design::{Design, Format};
use jc_model::urdf::load_urdf;
use jc_model::{DesignParams, PARAMETERS};
use jc_testkit::{Cli, Python, reference_root, reference_urdf};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_jetcodesign");

fn show_json(args: &[&str]) -> Value {
    let mut all = vec!["model", "show", "--json"];
    all.extend_from_slice(args);
    serde_json::from_str(&Cli::new(BIN).ok(&all)).expect("show --json prints JSON")
}

fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("a 3-vector");
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

/// A design file with design 7 = forearm +40 mm and design 9 = every parameter at its maximum.
fn designs_file(dir: &Path) -> PathBuf {
    let path = dir.join("designs.json");
    let forearm = DesignParams {
        forearm_mm: 40.0,
        ..DesignParams::nominal()
    };
    let all_max = DesignParams::from_values(PARAMETERS.map(|p| p.max));
    let designs = [
        Design {
            id: 7,
            params: forearm,
        },
        Design {
            id: 9,
            params: all_max,
        },
    ];
    write_designs(&path, &designs, Format::Json).unwrap();
    path
}

#[test]
fn show_nominal_gives_the_reference_mass_properties_and_jets() {
    let v = show_json(&["--design", "nominal"]);
    // Pinocchio on the public URDF at the home posture (docs/model.md): 65.94997 kg, CoM to 1 µm,
    // inertia to 1e-5 kg·m² (the stated digits).
    assert!((v["mass_kg"].as_f64().unwrap() - 65.94997).abs() < 1e-4);
    let com = vec3(&v["com_m"]);
    for (a, b) in com.iter().zip([47.047, -1.951, 18.274]) {
        assert!((a * 1e3 - b).abs() < 2e-3, "CoM {com:?}");
    }
    let expected = [
        [7.14713, -0.01098, 1.60761],
        [-0.01098, 6.82619, 0.02092],
        [1.60761, 0.02092, 2.23219],
    ];
    for (r, row) in expected.iter().enumerate() {
        let got = vec3(&v["centroidal_inertia_kgm2"][r]);
        for c in 0..3 {
            assert!((got[c] - row[c]).abs() < 2e-5, "I[{r}{c}] = {}", got[c]);
        }
    }
    let jets = v["jets"].as_array().unwrap();
    let names: Vec<&str> = jets.iter().map(|j| j["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "l_arm_jet_turbine",
            "r_arm_jet_turbine",
            "chest_l_jet_turbine",
            "chest_r_jet_turbine"
        ]
    );
    for j in jets {
        let a = vec3(&j["thrust_axis"]);
        assert!(((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() - 1.0).abs() < 1e-12);
        // Every jet pushes the robot upward at the home posture.
        assert!(a[2] > 0.7, "{}: {a:?}", j["name"]);
    }
    // Jetpack nozzles at the home posture: torso roll −1.02° tilts the facts' q = 0 values
    // ((−129.7, ±299.7, 162.9) mm) by a few mm; x is unchanged by a roll.
    let p = vec3(&jets[2]["position_m"]);
    assert!(
        (p[0] * 1e3 + 129.7).abs() < 0.1 && (p[1] * 1e3 - 299.7).abs() < 5.0,
        "{p:?}"
    );
    assert_eq!(v["design"], "nominal");
    assert_eq!(v["parameters"]["forearm_mm"], 0.0);
    assert_eq!(v["screening"]["feasible"], true);
    assert!(v["screening"]["bracket_safety_factor"].as_f64().unwrap() > 10.0);
}

#[test]
fn show_a_design_from_a_file_reports_its_edits() {
    let dir = tempfile::tempdir().unwrap();
    let file = designs_file(dir.path());
    let file = file.to_str().unwrap();
    let nominal = show_json(&["--design", "nominal"]);
    let v = show_json(&["--design", "7", "--designs", file]);
    assert_eq!(v["design"], "7");
    assert_eq!(v["parameters"]["forearm_mm"], 40.0);
    // Two forearm prisms of 390 mm² × 40 mm × 2.81 g/cm³.
    let dm = v["mass_kg"].as_f64().unwrap() - nominal["mass_kg"].as_f64().unwrap();
    assert!((dm - 2.0 * 0.043836).abs() < 1e-9, "{dm}");
    // Each arm jet moved 40 mm along its own thrust line (elbow_1 −z = the jet's z), jetpack jets stayed.
    for k in 0..4 {
        let (a, b) = (
            vec3(&nominal["jets"][k]["position_m"]),
            vec3(&v["jets"][k]["position_m"]),
        );
        let axis = vec3(&nominal["jets"][k]["thrust_axis"]);
        let d: Vec<f64> = (0..3).map(|i| b[i] - a[i]).collect();
        let expected = if k < 2 { 0.04 } else { 0.0 };
        for i in 0..3 {
            // The arm jet moves away from the elbow: opposite to the thrust (which points at the elbow).
            assert!((d[i] + expected * axis[i]).abs() < 1e-12, "jet {k}: {d:?}");
        }
    }
    // The readable table names the design and the screening verdict.
    let text = Cli::new(BIN).ok(&["model", "show", "--design", "9", "--designs", file]);
    assert!(
        text.contains("design 9") && text.contains("feasible: yes"),
        "{text}"
    );
    assert!(
        text.contains("forearm_mm") && text.contains("jetpack bracket safety factor"),
        "{text}"
    );
}

#[test]
fn a_urdf_base_gives_the_same_numbers_as_the_builtin_model() {
    let dir = tempfile::tempdir().unwrap();
    let file = designs_file(dir.path());
    let args = |model: &str| {
        vec![
            "--design".to_string(),
            "9".into(),
            "--designs".into(),
            file.to_str().unwrap().into(),
            "--model".into(),
            model.into(),
            "--package-root".into(),
            reference_root().to_str().unwrap().into(),
        ]
    };
    let urdf = reference_urdf();
    let a: Vec<String> = args(urdf.to_str().unwrap());
    let u = show_json(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let b: Vec<String> = args("builtin");
    let bi = show_json(&b.iter().map(String::as_str).collect::<Vec<_>>());
    // The built-in description stores the URDF's numbers (mass to 1e-9 kg, frames to 1e-9 m).
    assert!((u["mass_kg"].as_f64().unwrap() - bi["mass_kg"].as_f64().unwrap()).abs() < 1e-9);
    for k in 0..4 {
        let (p, q) = (
            vec3(&u["jets"][k]["position_m"]),
            vec3(&bi["jets"][k]["position_m"]),
        );
        assert!(
            (0..3).all(|i| (p[i] - q[i]).abs() < 1e-9),
            "jet {k}: {p:?} vs {q:?}"
        );
    }
    let (su, sb) = (&u["screening"], &bi["screening"]);
    assert!(
        (su["min_clearance_mm"].as_f64().unwrap() - sb["min_clearance_mm"].as_f64().unwrap()).abs()
            < 1e-6
    );
}

#[test]
fn export_writes_loadable_urdf_and_mjcf_of_the_design() {
    let dir = tempfile::tempdir().unwrap();
    let file = designs_file(dir.path());
    let file = file.to_str().unwrap();
    let mass = show_json(&["--design", "9", "--designs", file])["mass_kg"]
        .as_f64()
        .unwrap();

    let out = dir.path().join("urdf");
    let text = Cli::new(BIN).ok(&[
        "model",
        "export",
        "--design",
        "9",
        "--designs",
        file,
        "--format",
        "urdf",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("robot.urdf"), "{text}");
    let robot = load_urdf(&out.join("robot.urdf"), None).expect("the exported URDF loads");
    // Written with finite decimals: 1e-9 kg.
    assert!(
        (robot.total_mass_kg() - mass).abs() < 1e-9,
        "{} vs {mass}",
        robot.total_mass_kg()
    );
    assert_eq!(robot.jets.len(), 4);

    let out = dir.path().join("mjcf");
    Cli::new(BIN).ok(&[
        "model",
        "export",
        "--design",
        "9",
        "--designs",
        file,
        "--format",
        "mjcf",
        "--out",
        out.to_str().unwrap(),
    ]);
    let mj = Python::new(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/mjcf_mass.py"),
        "mujoco",
    )
    .arg(out.join("robot.xml"))
    .json()
    .as_f64()
    .expect("mjcf_mass.py prints the total mass");
    assert!((mj - mass).abs() < 1e-6, "MuJoCo mass {mj} vs {mass}");
}

#[test]
fn bad_input_fails_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let file = designs_file(dir.path());
    let file_s = file.to_str().unwrap();
    let e = Cli::new(BIN).fails(&["model", "show", "--design", "12", "--designs", file_s]);
    assert!(
        e.contains("design id 12") && e.contains("designs.json") && e.contains("7..=9"),
        "{e}"
    );
    let e = Cli::new(BIN).fails(&["model", "show", "--design", "7"]);
    assert!(e.contains("--designs"), "{e}");
    let e = Cli::new(BIN).fails(&["model", "show", "--design", "seven"]);
    assert!(e.contains("'seven'") && e.contains("nominal"), "{e}");
    let missing = dir.path().join("missing.json");
    let e = Cli::new(BIN).fails(&[
        "model",
        "show",
        "--design",
        "1",
        "--designs",
        missing.to_str().unwrap(),
    ]);
    assert!(e.contains("missing.json"), "{e}");
    let e = Cli::new(BIN).fails(&[
        "model",
        "show",
        "--design",
        "nominal",
        "--model",
        "/no/such.urdf",
    ]);
    assert!(e.contains("/no/such.urdf"), "{e}");
    // An off-grid value in a CSV design file is named by file, line and field.
    let csv = dir.path().join("bad.csv");
    std::fs::write(
        &csv,
        format!("{}\n0,3,0,0,0,0,0,0,0\n", jc_design::io::DESIGNS_CSV_HEADER),
    )
    .unwrap();
    let e = Cli::new(BIN).fails(&[
        "model",
        "show",
        "--design",
        "0",
        "--designs",
        csv.to_str().unwrap(),
    ]);
    assert!(e.contains("bad.csv") && e.contains("jet_angle_deg"), "{e}");
    let e = Cli::new(BIN).fails(&[
        "model", "export", "--design", "nominal", "--format", "step", "--out", "x",
    ]);
    assert!(e.contains("step"), "{e}");
}
