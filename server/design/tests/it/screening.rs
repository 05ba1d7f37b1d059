//! Structural and assembly screening: analytic cantilevers, the nominal iRonCub-Mk3 passes,
//! constructed extremes fail with the reason named.

use jc_design::Workbench;
use jc_design::screening::{Screener, segment_distance};
use jc_model::kinematics::link_poses;
use jc_model::urdf::load_urdf;
use jc_model::variation::{
    Cantilever, Capsule, FramePoint, ParameterEdits, Part, ScreeningSpec, Side, VariationSpec,
};
use jc_model::{DesignParams, Inertial, JointKind, JointSpec, Link, PARAMETERS, Robot};
use jc_testkit::{reference_root, reference_urdf};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

const ALLOWABLE_PA: f64 = 524e6;

fn spec_without_edits(cantilevers: Vec<Cantilever>, capsules: Vec<Capsule>) -> VariationSpec {
    VariationSpec {
        density_kg_m3: 2810.0,
        sides: vec![Side {
            tag: "l".into(),
            mirror: false,
        }],
        parameters: PARAMETERS
            .iter()
            .map(|p| ParameterEdits {
                name: p.name.into(),
                translate: vec![],
                rotate: vec![],
                stretch: vec![],
            })
            .collect(),
        screening: ScreeningSpec {
            thrust_n: 250.0,
            allowable_mpa: 524.0,
            min_safety_factor: 10.0,
            min_clearance_mm: 10.0,
            cantilevers,
            capsules,
        },
    }
}

/// Root frame `mount` at the origin and a jet frame at `jet_pose`, both fixed to a massless root.
fn toy(jet_pose: Isometry3<f64>) -> Robot {
    let link = |name: &str| Link {
        name: name.into(),
        inertial: Inertial::zero(),
        visuals: vec![],
    };
    let joint = |name: &str, child: &str, origin: Isometry3<f64>| JointSpec {
        name: name.into(),
        kind: JointKind::Fixed,
        parent: "base".into(),
        child: child.into(),
        origin,
        axis: Vector3::z(),
        limits: None,
        damping: 0.0,
    };
    Robot::from_parts(
        "toy",
        vec![link("base"), link("mount"), link("jet")],
        vec![
            joint("j_mount", "mount", Isometry3::identity()),
            joint("j_jet", "jet", jet_pose),
        ],
    )
    .unwrap()
}

fn beam(
    part: Part,
    axis: [f64; 3],
    height_axis: [f64; 3],
    width_mm: f64,
    height_mm: f64,
) -> Cantilever {
    Cantilever {
        part,
        jet: "jet".into(),
        root: FramePoint {
            frame: "mount".into(),
            point_mm: [0.0; 3],
        },
        frame: "mount".into(),
        axis,
        height_axis,
        width_mm,
        height_mm,
    }
}

#[test]
fn cantilevers_match_the_beam_formulas() {
    // Bracket: thrust 250 N along −z at 100 mm along −y of the clamp, section 50 × 17.8 mm with
    // the height along the thrust: pure bending, σ = M c / I = 6 F L / (b h²) = 9.4686 MPa.
    let robot = toy(Isometry3::translation(0.0, -0.1, 0.0));
    let spec = spec_without_edits(
        vec![beam(
            Part::JetpackBracket,
            [0., -1., 0.],
            [0., 0., 1.],
            50.0,
            17.8,
        )],
        vec![],
    );
    let r = Screener::new(&robot, &spec)
        .unwrap()
        .screen(&DesignParams::nominal())
        .unwrap();
    let sigma = 6.0 * 250.0 * 0.1 / (0.05 * 0.0178f64.powi(2));
    assert!((sigma - 9.4686e6).abs() < 1e2);
    assert!(
        (r.bracket_safety_factor - ALLOWABLE_PA / sigma).abs() < 1e-9,
        "{}",
        r.bracket_safety_factor
    );
    assert!(r.forearm_safety_factor.is_infinite());

    // Forearm: jet turned 180° about x (thrust along +z, i.e. along the strut toward the root),
    // 90 mm to the side and 300 mm down; 20 × 19.5 mm section with the height along the offset:
    // σ = F/A + 6 F e / (b h²) with e = 90 mm, independent of the 300 mm.
    let jet = Isometry3::from_parts(
        Vector3::new(0.0, 0.09, -0.3).into(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let robot = toy(jet);
    let spec = spec_without_edits(
        vec![beam(Part::Forearm, [0., 0., -1.], [0., 1., 0.], 20.0, 19.5)],
        vec![],
    );
    let r = Screener::new(&robot, &spec)
        .unwrap()
        .screen(&DesignParams::nominal())
        .unwrap();
    let sigma = 250.0 / (0.020 * 0.0195) + 6.0 * 250.0 * 0.09 / (0.020 * 0.0195f64.powi(2));
    assert!(
        (r.forearm_safety_factor - ALLOWABLE_PA / sigma).abs() < 1e-9,
        "{}",
        r.forearm_safety_factor
    );

    // Biaxial: the same load also 40 mm off along x adds the bending about the height axis,
    // 6 F e_x / (h b²), at the same corner.
    let robot = toy(Isometry3::from_parts(
        Vector3::new(0.04, 0.09, -0.3).into(),
        jet.rotation,
    ));
    let r = Screener::new(&robot, &spec)
        .unwrap()
        .screen(&DesignParams::nominal())
        .unwrap();
    let sigma = sigma + 6.0 * 250.0 * 0.04 / (0.0195 * 0.020f64.powi(2));
    assert!((r.forearm_safety_factor - ALLOWABLE_PA / sigma).abs() < 1e-9);
}

#[test]
fn capsule_clearance_is_the_segment_distance_minus_the_radii() {
    // Two capsules 1 m apart along y (segments along x), radii 0.2 and 0.3 m: clearance 500 mm.
    let robot = toy(Isometry3::translation(0.0, 1.0, 0.0));
    let cap = |name: &str, frame: &str, r: f64| Capsule {
        name: name.into(),
        group: name.into(),
        from: FramePoint {
            frame: frame.into(),
            point_mm: [-100.0, 0.0, 0.0],
        },
        to: FramePoint {
            frame: frame.into(),
            point_mm: [100.0, 0.0, 0.0],
        },
        radius_mm: r,
    };
    let spec = spec_without_edits(
        vec![],
        vec![cap("a", "mount", 200.0), cap("b", "jet", 300.0)],
    );
    let r = Screener::new(&robot, &spec)
        .unwrap()
        .screen(&DesignParams::nominal())
        .unwrap();
    assert!((r.min_clearance_mm - 500.0).abs() < 1e-9);
    assert_eq!(r.closest_pair, ["a".to_string(), "b".to_string()]);
    assert!(r.feasible);
    // Radii that overlap: −100 mm, infeasible, the pair named.
    let spec = spec_without_edits(
        vec![],
        vec![cap("a", "mount", 500.0), cap("b", "jet", 600.0)],
    );
    let screener = Screener::new(&robot, &spec).unwrap();
    let r = screener.screen(&DesignParams::nominal()).unwrap();
    assert!((r.min_clearance_mm + 100.0).abs() < 1e-9 && !r.feasible);
    assert_eq!(
        r.reasons,
        vec!["clearance a–b: -100.0 mm < 10 mm".to_string()]
    );
    assert_eq!(
        screener.feasibility(&DesignParams::nominal()),
        Err("clearance a–b".to_string())
    );
}

/// World poses by name at the robot's home posture (root at the identity).
fn poses(robot: &Robot) -> impl Fn(&str) -> Isometry3<f64> {
    let p = link_poses(robot, &Isometry3::identity(), &robot.home_posture);
    let names: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
    move |n: &str| p[names.iter().position(|x| x == n).unwrap()]
}

#[test]
fn nominal_ironcub_passes_with_the_hand_computed_factors() {
    let spec = Workbench::builtin().spec().clone();
    let mut urdf = load_urdf(&reference_urdf(), Some(&reference_root())).unwrap();
    let builtin = Workbench::builtin().base().clone();
    urdf.home_posture = builtin.home_posture.clone();
    for (what, base) in [("builtin", builtin), ("urdf", urdf)] {
        let screener = Screener::new(&base, &spec).unwrap();
        let r = screener.screen(&DesignParams::nominal()).unwrap();
        assert!(r.feasible && r.reasons.is_empty(), "{what}: {r:?}");
        assert_eq!(screener.feasibility(&DesignParams::nominal()), Ok(()));

        // Bracket by hand: the thrust runs along the turbine axis, so the mount's offset across
        // it along the arm (turbine-frame y, 94.5 mm) is the lever: σ = 6 F L / (b h²), b 50, h 17.8 mm.
        let w = poses(&base);
        let bracket_sf = |robot: &Robot, side: &str| {
            let w = poses(robot);
            let t = w(&format!("chest_{side}_jet_turbine"));
            let mount =
                t.inverse_transform_point(&w(&format!("{side}_jet_ft")).translation.vector.into());
            ALLOWABLE_PA / (6.0 * 250.0 * mount.y.abs() / (0.05 * 0.0178f64.powi(2)))
        };
        let expected = bracket_sf(&base, "l").min(bracket_sf(&base, "r"));
        assert!(
            (r.bracket_safety_factor - expected).abs() < 1e-9,
            "{what}: {} vs {expected}",
            r.bracket_safety_factor
        );
        assert!(
            (r.bracket_safety_factor - 58.3).abs() < 0.1,
            "{what}: 94.5 mm lever → SF ≈ 58.3"
        );

        // Forearm by hand: compression F/A plus 6 F e/(b h²) for the turbine axis' offsets from the
        // strut's section centroid (elbow_1 frame: e_y across the 19.5 mm height, e_x across the 20 mm width).
        let forearm_sf = |side: &str, sy: f64| {
            let e = w(&format!("{side}_elbow_1"));
            let jet = e.inverse_transform_point(
                &w(&format!("{side}_arm_jet_turbine"))
                    .translation
                    .vector
                    .into(),
            );
            let (ex, ey) = (jet.x + 0.0148, jet.y - sy * 0.002);
            let sigma = 250.0 / 390e-6
                + 6.0 * 250.0 * ey.abs() / (0.020 * 0.0195f64.powi(2))
                + 6.0 * 250.0 * ex.abs() / (0.0195 * 0.020f64.powi(2));
            ALLOWABLE_PA / sigma
        };
        let expected = forearm_sf("l", 1.0).min(forearm_sf("r", -1.0));
        assert!(
            (r.forearm_safety_factor - expected).abs() < 1e-9,
            "{what}: {} vs {expected}",
            r.forearm_safety_factor
        );

        // Clearance: the shanks are closest (their capsules, segment distance minus 86 + 86 mm).
        assert_eq!(
            r.closest_pair,
            ["l_shank".to_string(), "r_shank".to_string()],
            "{what}"
        );
        let seg = |side: &str, y: f64| {
            let p = w(&format!("{side}_lower_leg"));
            (
                p.transform_point(&Vector3::new(-0.01, y, -0.04).into())
                    .coords,
                p.transform_point(&Vector3::new(-0.01, y, -0.25).into())
                    .coords,
            )
        };
        let (l, rr) = (seg("l", -0.02), seg("r", 0.02));
        let clearance = (segment_distance(&l.0, &l.1, &rr.0, &rr.1) - 0.172) * 1e3;
        assert!(
            (r.min_clearance_mm - clearance).abs() < 1e-9,
            "{what}: {} vs {clearance}",
            r.min_clearance_mm
        );
        assert!(
            r.min_clearance_mm > 40.0 && r.min_clearance_mm < 50.0,
            "{what}: {}",
            r.min_clearance_mm
        );
    }
}

#[test]
fn parameters_change_the_checks_the_way_the_mechanics_says() {
    let base = Workbench::builtin().base().clone();
    let screener = Screener::new(&base, &Workbench::builtin().spec().clone()).unwrap();
    let nominal = screener.screen(&DesignParams::nominal()).unwrap();
    let with = |f: &dyn Fn(&mut DesignParams)| {
        let mut p = DesignParams::nominal();
        f(&mut p);
        screener.screen(&p).unwrap()
    };
    // A 30 mm longer bracket arm: lever 94.5 → 124.5 mm, SF scales by 94.5/124.5 (to the model's
    // 0.1 mm rounding of the lever, 2e-3 relative).
    let r = with(&|p| p.jet_offset_mm = 30.0);
    let ratio = r.bracket_safety_factor / nominal.bracket_safety_factor;
    assert!((ratio - 94.5 / 124.5).abs() < 2e-3, "{ratio}");
    // The cant and the height turn/move bracket and turbine together: no change (1e-9 relative).
    for r in [
        with(&|p| p.jet_angle_deg = 14.0),
        with(&|p| p.jet_height_mm = 30.0),
    ] {
        assert!((r.bracket_safety_factor / nominal.bracket_safety_factor - 1.0).abs() < 1e-9);
    }
    // The forearm's load is parallel to it: its length does not change the stress.
    let r = with(&|p| p.forearm_mm = 40.0);
    assert!((r.forearm_safety_factor / nominal.forearm_safety_factor - 1.0).abs() < 1e-9);
    // Wider hips move each leg 50 mm outward: the shanks, closest at nominal (≈ 46 mm), separate
    // by up to 100 mm, so the closest pair becomes another one, farther than 46 + 40 mm.
    let r = with(&|p| p.hip_mm = 50.0);
    assert_ne!(r.closest_pair, nominal.closest_pair);
    assert!(
        r.min_clearance_mm > nominal.min_clearance_mm + 40.0,
        "{r:?}"
    );
    // Every design of the grid's extreme corner is still feasible.
    let all_max = DesignParams::from_values(PARAMETERS.map(|p| p.max));
    assert!(screener.screen(&all_max).unwrap().feasible);
}

#[test]
fn constructed_extremes_fail_with_the_reason_named() {
    let base = Workbench::builtin().base().clone();
    // A 2 mm thin bracket: SF drops by (2/17.8)² to ~0.7 on both sides.
    let mut spec = Workbench::builtin().spec().clone();
    for c in &mut spec.screening.cantilevers {
        if c.part == Part::JetpackBracket {
            c.height_mm = 2.0;
        }
    }
    let screener = Screener::new(&base, &spec).unwrap();
    let r = screener.screen(&DesignParams::nominal()).unwrap();
    assert!(!r.feasible);
    assert!(
        (r.bracket_safety_factor - 58.25 * (2.0f64 / 17.8).powi(2)).abs() < 0.01,
        "{}",
        r.bracket_safety_factor
    );
    assert_eq!(r.reasons.len(), 2, "{:?}", r.reasons);
    assert!(
        r.reasons[0].starts_with("jetpack bracket (l) stress: safety factor 0.7"),
        "{:?}",
        r.reasons
    );
    assert!(
        r.reasons[1].starts_with("jetpack bracket (r) stress"),
        "{:?}",
        r.reasons
    );
    assert_eq!(
        screener.feasibility(&DesignParams::nominal()),
        Err("jetpack bracket stress".into())
    );

    // The left jetpack turbine bolted 120 mm further inboard and 130 mm forward (jetpack x =
    // chest −y, y = chest +x): it runs into the left upper arm (−62 mm: the capsules overlap).
    let mut robot = base.clone();
    let j = robot.joint_index("l_jet_ft_sensor").unwrap();
    robot.joints[j].origin.translation.vector += Vector3::new(0.12, 0.13, 0.0);
    let screener = Screener::new(&robot, &Workbench::builtin().spec().clone()).unwrap();
    let r = screener.screen(&DesignParams::nominal()).unwrap();
    assert!(!r.feasible && r.min_clearance_mm < 10.0, "{r:?}");
    assert_eq!(
        r.closest_pair,
        ["chest_l_turbine".to_string(), "l_upper_arm".to_string()]
    );
    assert!(
        r.reasons
            .iter()
            .all(|m| m.starts_with("clearance ") && m.contains("chest_l_turbine")),
        "{:?}",
        r.reasons
    );
    assert_eq!(
        screener.feasibility(&DesignParams::nominal()),
        Err("clearance chest_l_turbine–l_upper_arm".into())
    );
}

#[test]
fn bad_parameters_and_specs_are_errors() {
    let base = Workbench::builtin().base().clone();
    let screener = Screener::new(&base, &Workbench::builtin().spec().clone()).unwrap();
    let p = DesignParams {
        jet_angle_deg: 3.0,
        ..DesignParams::nominal()
    };
    let e = screener.screen(&p).unwrap_err().to_string();
    assert!(
        e.contains("jet_angle_deg") && e.contains("off the grid"),
        "{e}"
    );
    assert!(
        screener
            .feasibility(&p)
            .unwrap_err()
            .contains("jet_angle_deg")
    );

    let mut spec = Workbench::builtin().spec().clone();
    spec.screening.capsules[0].from.frame = "nowhere".into();
    let e = Screener::new(&base, &spec).unwrap_err().to_string();
    assert!(e.contains("capsule") && e.contains("nowhere"), "{e}");
    let mut spec = Workbench::builtin().spec().clone();
    spec.screening.cantilevers[0].height_axis = [0.0, -1.0, 0.0];
    let e = Screener::new(&base, &spec).unwrap_err().to_string();
    assert!(e.contains("perpendicular"), "{e}");

    // The DoE evaluates feasibility from many threads.
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Screener>();
}
