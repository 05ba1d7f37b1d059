//! Mass properties stay right on the URDF path: three designs of the public iRonCub-Mk3 URDF
//! (read from ../shared/reference) exported as URDF load in Pinocchio with our mass, CoM and
//! centroidal inertia (1e-9 relative) at the home posture, and as MJCF in MuJoCo with our mass.
//! The Python helpers are `server/model/tests/pin_check.py` and `tests/mjcf_mass.py`.

use std::path::PathBuf;

use jc_design::{ModelSource, RobotSource, Workbench};
use jc_model::DesignParams;
use jc_model::export::{mjcf::write_mjcf, urdf::write_urdf};
use jc_model::kinematics::whole_body;
use jc_testkit::{Python, reference_root, reference_urdf};
use nalgebra::{Isometry3, Matrix3, Vector3};
use serde_json::Value;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn public_model() -> Workbench {
    Workbench::build(&RobotSource {
        model: ModelSource::Urdf {
            path: reference_urdf(),
            package_root: Some(reference_root()),
        },
        variation: None,
    })
    .unwrap()
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::from_iterator((0..3).map(|i| v[i].as_f64().unwrap()))
}

#[test]
fn three_urdf_designs_match_pinocchio_and_mujoco() {
    let bench = public_model();
    let designs = [
        [0.0, 0.0, 0.0, 40.0, 0.0, 0.0, 0.0, 0.0],
        [14.0, 30.0, 30.0, 0.0, 50.0, 50.0, 50.0, 100.0],
        [6.0, 15.0, 10.0, 25.0, 20.0, 35.0, 15.0, 40.0],
    ];
    let tmp = tempfile::tempdir().unwrap();
    for (k, values) in designs.iter().enumerate() {
        let robot = bench.realise(&DesignParams::from_values(*values)).unwrap();
        let ours = whole_body(&robot, &Isometry3::identity(), &robot.home_posture);
        assert!(
            ours.mass_kg > bench.base().total_mass_kg(),
            "design {k} adds structure"
        );
        let dir = tmp.path().join(format!("d{k}"));
        let urdf = write_urdf(&robot, &dir.join("urdf")).unwrap();
        let posture = dir.join("posture.json");
        std::fs::write(
            &posture,
            serde_json::to_string(&robot.home_posture).unwrap(),
        )
        .unwrap();
        let pin = Python::new(repo().join("server/model/tests/pin_check.py"), "pin")
            .args([&urdf, &posture])
            .json();
        let mass = pin["mass"].as_f64().unwrap();
        assert!(
            ((mass - ours.mass_kg) / ours.mass_kg).abs() < 1e-9,
            "design {k}: mass {mass}"
        );
        let dc = (vec3(&pin["com"]) - ours.com_m).norm() / ours.com_m.norm().max(1e-3);
        assert!(dc < 1e-9, "design {k}: CoM differs by {dc} (relative)");
        let ig = Matrix3::from_fn(|i, j| pin["centroidal_inertia"][i][j].as_f64().unwrap());
        let rel = (ig - ours.centroidal_inertia_kgm2).norm() / ours.centroidal_inertia_kgm2.norm();
        assert!(
            rel < 1e-9,
            "design {k}: centroidal inertia differs by {rel} (relative)"
        );
        // Every visual is an exported (stretched) mesh that Pinocchio loads.
        let visuals: usize = robot.links.iter().map(|l| l.visuals.len()).sum();
        assert_eq!(pin["visual_geometries"], visuals);

        let xml = write_mjcf(&robot, &dir.join("mjcf")).unwrap();
        let mj = Python::new(repo().join("tests/mjcf_mass.py"), "mujoco")
            .arg(&xml)
            .json()
            .as_f64()
            .expect("mjcf_mass.py prints the total mass");
        assert!(
            ((mj - ours.mass_kg) / ours.mass_kg).abs() < 1e-9,
            "design {k}: MuJoCo mass {mj}"
        );
        eprintln!(
            "design {k}: {:.6} kg, Pinocchio mass/CoM/inertia rel. {:.1e}/{dc:.1e}/{rel:.1e}, MuJoCo mass {:.1e}",
            ours.mass_kg,
            ((mass - ours.mass_kg) / ours.mass_kg).abs(),
            ((mj - ours.mass_kg) / ours.mass_kg).abs()
        );
    }
}
