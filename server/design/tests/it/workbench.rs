//! The robot being co-designed built from the public iRonCub-Mk3 URDF (read from
//! ../shared/reference, never copied into the repository): its record names every file, and a
//! rebuild from the record refuses a changed or missing mesh, naming it.

use std::path::Path;

use jc_design::{ModelSource, RobotError, RobotSource, Workbench};
use jc_model::{DesignParams, Geometry};

const URDF: &str = "iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf";

fn public_source(root: &Path) -> RobotSource {
    RobotSource {
        model: ModelSource::Urdf {
            path: root.join(URDF),
            package_root: Some(root.to_path_buf()),
        },
        variation: None,
    }
}

#[test]
fn public_model_record_names_the_urdf_every_mesh_and_the_spec() {
    let root = jc_testkit::reference_root();
    let bench = Workbench::build(&public_source(&root)).unwrap();
    let record = bench.record();
    let roles = |r: &str| record.files.iter().filter(|f| f.role == r).count();
    // 41 visuals, each its own STL file.
    let meshes = bench
        .base()
        .links
        .iter()
        .flat_map(|l| &l.visuals)
        .filter(|v| matches!(v.geometry, Geometry::Mesh { .. }))
        .count();
    assert_eq!(meshes, 41);
    assert_eq!(
        (roles("model"), roles("mesh"), roles("variation")),
        (1, 41, 1)
    );
    assert!(record.files[0].path.ends_with("model_stl.urdf"));
    // The same files give the same hash; the built-in robot another one.
    let again = Workbench::build(&public_source(&root)).unwrap();
    assert_eq!(again.record().sha256, record.sha256);
    assert_ne!(Workbench::builtin().record().sha256, record.sha256);
    // Its designs realise and screen like the built-in's (same joint names, same spec).
    let params = DesignParams::from_values([10.0, 20.0, 15.0, 40.0, 30.0, 20.0, 25.0, 60.0]);
    let robot = bench.realise(&params).unwrap();
    assert!(robot.total_mass_kg() > bench.base().total_mass_kg());
    bench.screener().screen(&params).unwrap();
    // Borrowed home posture and servo gains for the 26 revolute joints.
    assert_eq!(bench.base().servos.len(), 26);
}

#[test]
fn a_changed_or_missing_mesh_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    jc_testkit::copy_reference_model(tmp.path());
    let bench = Workbench::build(&public_source(tmp.path())).unwrap();
    let record = bench.record().clone();
    assert!(Workbench::from_record(&record).is_ok());

    let mesh = tmp
        .path()
        .join("iRonCub-Mk3/iRonCub/meshes/stl/sim_icub3_l_elbow_prosup.stl");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes[100] ^= 1;
    std::fs::write(&mesh, &bytes).unwrap();
    let e = Workbench::from_record(&record).unwrap_err();
    assert!(matches!(e, RobotError::Changed { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("sim_icub3_l_elbow_prosup.stl") && text.contains("changed"),
        "{text}"
    );

    std::fs::remove_file(&mesh).unwrap();
    let text = Workbench::from_record(&record).unwrap_err().to_string();
    assert!(
        text.contains("sim_icub3_l_elbow_prosup.stl") && text.contains("missing"),
        "{text}"
    );

    // A moved URDF: the record's absolute path no longer exists.
    std::fs::rename(tmp.path().join(URDF), tmp.path().join("moved.urdf")).unwrap();
    let text = Workbench::from_record(&record).unwrap_err().to_string();
    assert!(
        text.contains("model_stl.urdf") && text.contains("missing"),
        "{text}"
    );
}

#[test]
fn a_missing_variation_file_is_an_error_naming_it() {
    let source =
        RobotSource::from_options("builtin", None, Some(Path::new("/nonexistent/v.toml"))).unwrap();
    let e = Workbench::build(&source).unwrap_err().to_string();
    assert!(
        e.contains("/nonexistent/v.toml") && e.contains("variation spec"),
        "{e}"
    );
}
