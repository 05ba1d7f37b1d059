//! The public iRonCub-Mk3 URDF (read from ../shared/reference, never copied) imports correctly.

use jc_model::kinematics::{Posture, whole_body};
use jc_model::urdf::load_urdf;
use jc_testkit::{reference_root, reference_urdf};
use nalgebra::Isometry3;

#[test]
fn public_model_loads_with_its_mass_joints_and_jets() {
    let robot =
        load_urdf(&reference_urdf(), Some(&reference_root())).expect("reference URDF loads");
    assert_eq!(robot.links.len(), 61);
    assert_eq!(robot.joints.len(), 60);
    assert_eq!(robot.revolute_joints().count(), 26);
    assert_eq!(robot.jets.len(), 4);
    assert_eq!(robot.links[0].name, "root_link");
    // 65.950 kg as stated by the model; 1e-3 kg covers the rounding of the stated figure.
    assert!(
        (robot.total_mass_kg() - 65.950).abs() < 1e-3,
        "{}",
        robot.total_mass_kg()
    );
    for l in &robot.links {
        for v in &l.visuals {
            if let jc_model::Geometry::Mesh { path, .. } = &v.geometry {
                assert!(
                    path.exists(),
                    "mesh {} resolves to an existing file",
                    path.display()
                );
            }
        }
    }
}

#[test]
fn home_posture_mass_properties_match_pinocchio_values() {
    // Values from docs/model.md (Pinocchio on the public URDF, home posture, root at identity).
    let robot = load_urdf(&reference_urdf(), Some(&reference_root())).unwrap();
    let d = std::f64::consts::PI / 180.0;
    let mut home = Posture::new();
    for (n, v) in [
        ("torso_pitch", 0.0),
        ("torso_roll", -1.02),
        ("torso_yaw", 0.0),
    ] {
        home.insert(n.into(), v * d);
    }
    for side in ["l", "r"] {
        for (n, v) in [
            ("shoulder_pitch", -19.0),
            ("shoulder_roll", 18.68),
            ("shoulder_yaw", 31.0),
            ("elbow", 15.0),
        ] {
            home.insert(format!("{side}_{n}"), v * d);
        }
        for (n, v) in [
            ("hip_pitch", 19.6),
            ("hip_roll", 8.43),
            ("hip_yaw", 4.64),
            ("knee", 0.0),
            ("ankle_pitch", 1.71),
            ("ankle_roll", -8.33),
        ] {
            home.insert(format!("{side}_{n}"), v * d);
        }
    }
    let wb = whole_body(&robot, &Isometry3::identity(), &home);
    assert!((wb.mass_kg - 65.94997).abs() < 1e-4);
    // CoM stated to 1 µm, inertia to 1e-5 kg·m².
    let com_mm = wb.com_m * 1000.0;
    for (a, b) in com_mm.iter().zip([47.047, -1.951, 18.274]) {
        assert!((a - b).abs() < 2e-3, "CoM {com_mm:?}");
    }
    let expected = [
        [7.14713, -0.01098, 1.60761],
        [-0.01098, 6.82619, 0.02092],
        [1.60761, 0.02092, 2.23219],
    ];
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (wb.centroidal_inertia_kgm2[(i, j)] - expected[i][j]).abs() < 2e-5,
                "I[{i}{j}] = {}",
                wb.centroidal_inertia_kgm2[(i, j)]
            );
        }
    }
}
