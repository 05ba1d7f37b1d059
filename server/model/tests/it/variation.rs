//! The 8 design parameters applied to the public iRonCub-Mk3 URDF (read from ../shared/reference,
//! never copied) and to the built-in model: exact nominal, exactly the right frames moved by the
//! right amounts, the right added mass, mirrored edits, stretched visuals.

use std::collections::{BTreeMap, BTreeSet};

use jc_model::builtin::ironcub_mk3;
use jc_model::kinematics::{Posture, link_poses};
use jc_model::mesh::TriMesh;
use jc_model::urdf::load_urdf;
use jc_model::variation::{Variation, VariationSpec, apply};
use jc_model::{DesignParams, Geometry, PARAMETERS, Robot};
use jc_testkit::{reference_root, reference_urdf};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

/// Float noise of composing ~15 isometries; the brief asks "unchanged to 1e-12".
const EXACT: f64 = 1e-12;
const RHO: f64 = 2810.0;

/// The public URDF with the lab's home posture (docs/model.md), which the URDF does not carry.
fn reference() -> Robot {
    let urdf = reference_urdf();
    let mut robot = load_urdf(&urdf, Some(&reference_root())).expect("reference URDF loads");
    let d = std::f64::consts::PI / 180.0;
    for (n, v) in [
        ("torso_pitch", 0.0),
        ("torso_roll", -1.02),
        ("torso_yaw", 0.0),
    ] {
        robot.home_posture.insert(n.into(), v * d);
    }
    for side in ["l", "r"] {
        for (n, v) in [
            ("shoulder_pitch", -19.0),
            ("shoulder_roll", 18.68),
            ("shoulder_yaw", 31.0),
            ("elbow", 15.0),
        ] {
            robot.home_posture.insert(format!("{side}_{n}"), v * d);
        }
        for (n, v) in [
            ("hip_pitch", 19.6),
            ("hip_roll", 8.43),
            ("hip_yaw", 4.64),
            ("knee", 0.0),
            ("ankle_pitch", 1.71),
            ("ankle_roll", -8.33),
        ] {
            robot.home_posture.insert(format!("{side}_{n}"), v * d);
        }
    }
    robot
}

fn models() -> Vec<(&'static str, Robot)> {
    vec![("urdf", reference()), ("builtin", ironcub_mk3())]
}

/// World pose of every link by name at a posture, root at the identity.
fn world(robot: &Robot, posture: &Posture) -> BTreeMap<String, Isometry3<f64>> {
    let poses = link_poses(robot, &Isometry3::identity(), posture);
    robot
        .links
        .iter()
        .zip(poses)
        .map(|(l, p)| (l.name.clone(), p))
        .collect()
}

fn at_max(k: usize) -> DesignParams {
    let mut v = [0.0; 8];
    v[k] = PARAMETERS[k].max;
    DesignParams::from_values(v)
}

/// A link and everything below it.
fn subtree(robot: &Robot, name: &str) -> BTreeSet<String> {
    let root = robot.link_index(name).unwrap();
    let mut inside = vec![false; robot.links.len()];
    inside[root] = true;
    for j in &robot.joints {
        if inside[j.parent] {
            inside[j.child] = true;
        }
    }
    robot
        .links
        .iter()
        .zip(inside)
        .filter(|(_, i)| *i)
        .map(|(l, _)| l.name.clone())
        .collect()
}

fn moved(
    before: &BTreeMap<String, Isometry3<f64>>,
    after: &BTreeMap<String, Isometry3<f64>>,
) -> BTreeSet<String> {
    before
        .iter()
        .filter(|(n, p)| {
            let q = after[*n];
            (p.translation.vector - q.translation.vector).norm() > EXACT
                || (p.rotation.to_rotation_matrix().matrix()
                    - q.rotation.to_rotation_matrix().matrix())
                .norm()
                    > EXACT
        })
        .map(|(n, _)| n.clone())
        .collect()
}

/// Side tag of an iRonCub frame name (`l_…`, `r_…`, `chest_l_…`, `chest_r_…`).
fn side_of(name: &str) -> &'static str {
    let rest = name.strip_prefix("chest_").unwrap_or(name);
    if rest.starts_with("l_") { "l" } else { "r" }
}

fn names(list: &[&str]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for side in ["l", "r"] {
        for n in list {
            out.insert(n.replace("{s}", side));
        }
    }
    out
}

fn assert_close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64, what: &str) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.to_rotation_matrix().matrix() - b.rotation.to_rotation_matrix().matrix())
        .norm();
    assert!(
        dt < tol && dr < tol,
        "{what}: translation off by {dt:e} m, rotation by {dr:e}"
    );
}

/// Expected added mass of one prism per side (kg): area × length × 2.81 g/cm³, both sides.
fn prisms(area_mm2: f64, length_mm: f64) -> f64 {
    2.0 * area_mm2 * 1e-6 * length_mm * 1e-3 * RHO
}

#[test]
fn all_zero_parameters_give_the_nominal_model_exactly() {
    let spec = VariationSpec::ironcub_mk3();
    for (what, base) in models() {
        let out = apply(&base, &spec, &DesignParams::nominal()).unwrap();
        assert!(
            out == base,
            "{what}: the nominal design is the base robot bit for bit"
        );
    }
}

#[test]
fn each_parameter_alone_moves_exactly_its_frames_by_the_right_amount() {
    let spec = VariationSpec::ironcub_mk3();
    for (what, base) in models() {
        let variation = Variation::new(&base, &spec).unwrap();
        let home = base.home_posture.clone();
        assert!(
            home.len() >= 23,
            "{what}: home posture set (torso, arms, legs)"
        );
        let w0 = world(&base, &home);
        let m0 = base.total_mass_kg();
        for (k, param) in PARAMETERS.iter().enumerate() {
            let p = at_max(k);
            let robot = variation.realise(&p).unwrap();
            let w1 = world(&robot, &home);
            let name = param.name;
            let ctx = format!("{what} {name}");
            // Expected world poses of the frames that move, per side.
            let mut expected: BTreeMap<String, Isometry3<f64>> = BTreeMap::new();
            let mut shift = |frames: &BTreeSet<String>, by: &dyn Fn(&str) -> Vector3<f64>| {
                for f in frames {
                    let mut e = w0[f];
                    e.translation.vector += by(side_of(f));
                    expected.insert(f.clone(), e);
                }
            };
            let sign = |side: &str| if side == "l" { 1.0 } else { -1.0 };
            let added_mass = match name {
                "jet_angle_deg" => {
                    // Turbine and mount frame turn 14° about chest x through the mount (left +, right −).
                    for side in ["l", "r"] {
                        let mount = w0[&format!("{side}_jet_ft")];
                        let axis = Unit::new_normalize(w0["chest"].rotation * Vector3::x());
                        let q =
                            UnitQuaternion::from_axis_angle(&axis, sign(side) * 14f64.to_radians());
                        let about = Translation3::from(mount.translation.vector)
                            * q
                            * Translation3::from(-mount.translation.vector);
                        for f in [
                            format!("chest_{side}_jet_turbine"),
                            format!("{side}_jet_ft"),
                        ] {
                            expected.insert(f.clone(), about * w0[&f]);
                        }
                    }
                    0.0
                }
                "jet_offset_mm" => {
                    // 30 mm along the turbine frame's −y (left) / +y (right): outward ⟂ the thrust axis.
                    let f = names(&["chest_{s}_jet_turbine"]);
                    shift(&f, &|s| {
                        w0[&format!("chest_{s}_jet_turbine")].rotation
                            * Vector3::new(0.0, -0.03 * sign(s), 0.0)
                    });
                    prisms(890.0, 30.0)
                }
                "jet_height_mm" => {
                    let f = names(&["chest_{s}_jet_turbine", "{s}_jet_ft"]);
                    shift(&f, &|_| w0["chest"].rotation * Vector3::new(0.0, 0.0, 0.03));
                    0.0
                }
                "forearm_mm" => {
                    let f = names(&["{s}_arm_jet_turbine"]);
                    shift(&f, &|s| {
                        w0[&format!("{s}_elbow_1")].rotation * Vector3::new(0.0, 0.0, -0.04)
                    });
                    prisms(390.0, 40.0)
                }
                "shoulder_mm" => {
                    let mut f = subtree(&base, "l_shoulder_2");
                    f.extend(subtree(&base, "r_shoulder_2"));
                    shift(&f, &|s| {
                        w0[&format!("{s}_shoulder_1")].rotation
                            * Vector3::new(0.0, 0.05 * sign(s), 0.0)
                    });
                    prisms(700.0, 50.0)
                }
                "hip_mm" => {
                    let mut f = subtree(&base, "l_hip_2");
                    f.extend(subtree(&base, "r_hip_2"));
                    shift(&f, &|s| {
                        w0[&format!("{s}_hip_1")].rotation * Vector3::new(0.0, 0.05 * sign(s), 0.0)
                    });
                    prisms(1260.0, 50.0)
                }
                "ankle_mm" => {
                    let f = names(&[
                        "{s}_foot_front",
                        "{s}_foot_rear",
                        "{s}_foot_front_ft",
                        "{s}_foot_rear_ft",
                        "{s}_sole",
                        "{s}_sole_1",
                        "{s}_sole_2",
                        "{s}_sole_3",
                        "{s}_sole_4",
                    ]);
                    shift(&f, &|s| {
                        w0[&format!("{s}_ankle_2")].rotation * Vector3::new(0.0, 0.0, -0.05)
                    });
                    prisms(2150.0, 50.0)
                }
                "foot_mm" => {
                    let f = names(&[
                        "{s}_foot_front",
                        "{s}_foot_front_ft",
                        "{s}_sole_1",
                        "{s}_sole_2",
                    ]);
                    shift(&f, &|s| {
                        w0[&format!("{s}_ankle_2")].rotation * Vector3::new(0.1, 0.0, 0.0)
                    });
                    shift(&names(&["{s}_sole"]), &|s| {
                        w0[&format!("{s}_ankle_2")].rotation * Vector3::new(0.05, 0.0, 0.0)
                    });
                    prisms(910.0, 100.0)
                }
                other => panic!("unexpected parameter {other}"),
            };
            let expected_set: BTreeSet<String> = expected.keys().cloned().collect();
            assert_eq!(moved(&w0, &w1), expected_set, "{ctx}: the frames that move");
            for (f, e) in &expected {
                assert_close(&w1[f], e, EXACT, &format!("{ctx}: {f}"));
            }
            // Mass: nominal + prisms, to rounding of the sums (1e-12 kg).
            assert!(
                (robot.total_mass_kg() - m0 - added_mass).abs() < EXACT,
                "{ctx}: mass {} vs {}",
                robot.total_mass_kg(),
                m0 + added_mass
            );
            assert!((variation.total_mass_kg(&p).unwrap() - robot.total_mass_kg()).abs() < EXACT);
        }
    }
}

#[test]
fn jet_angle_cants_the_thrust_and_swings_the_nozzle_out_and_up() {
    // facts §3: at θ = 14° the cant goes 15° → 29° and the nozzle moves ~30 mm out, ~37 mm up
    // (chest axes). The nominal cant is 15° to the URDF's 5-digit rpy (1e-4 rad).
    let base = reference();
    let spec = VariationSpec::ironcub_mk3();
    let robot = apply(&base, &spec, &at_max(0)).unwrap();
    let zero = Posture::new();
    let (w0, w1) = (world(&base, &zero), world(&robot, &zero));
    let chest = w0["chest"];
    for (side, out) in [("l", 1.0), ("r", -1.0)] {
        let jet = format!("chest_{side}_jet_turbine");
        let thrust = |w: &BTreeMap<String, Isometry3<f64>>| {
            chest.rotation.inverse() * (w[&jet].rotation * -Vector3::z())
        };
        let cant = |t: Vector3<f64>| (t.y * -out).atan2(t.z).to_degrees();
        assert!(
            (cant(thrust(&w0)) - 15.0).abs() < 1e-2,
            "{side}: nominal cant {}",
            cant(thrust(&w0))
        );
        assert!(
            (cant(thrust(&w1)) - cant(thrust(&w0)) - 14.0).abs() < 1e-9,
            "{side}: cant +14°"
        );
        assert!(
            thrust(&w1).x.abs() < 1e-4,
            "{side}: thrust stays in the chest frontal plane"
        );
        let d = chest.rotation.inverse()
            * (w1[&jet].translation.vector - w0[&jet].translation.vector)
            * 1000.0;
        assert!(
            (d.y * out - 30.0).abs() < 1.5 && (d.z - 37.0).abs() < 1.5,
            "{side}: nozzle moved {d:?} mm"
        );
    }
    // Turbine mass and inertia are carried, not changed.
    assert_eq!(robot.total_mass_kg(), base.total_mass_kg());
}

#[test]
fn left_and_right_edits_are_mirror_images() {
    // At the (mirror-symmetric) zero posture the world change of each right frame must be the
    // mirror (y → −y) of its left twin. The model's L/R frames are mirrors in rotation to ~1e-11
    // (its rpy digits compose slightly differently per side), so 1e-9 m / 1e-9 rad; P1's
    // displacement depends on the mount-to-nozzle offset, which differs by up to 0.5 mm L/R in
    // the public model, hence 1 mm there.
    let spec = VariationSpec::ironcub_mk3();
    let m = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
    for (what, base) in models() {
        let zero = Posture::new();
        let w0 = world(&base, &zero);
        for (k, param) in PARAMETERS.iter().enumerate() {
            let robot = apply(&base, &spec, &at_max(k)).unwrap();
            let w1 = world(&robot, &zero);
            let tol = if k == 0 { 1e-3 } else { 1e-9 };
            let mut pairs = 0;
            for f in moved(&w0, &w1) {
                let twin = if let Some(rest) = f.strip_prefix("l_") {
                    format!("r_{rest}")
                } else if let Some(rest) = f.strip_prefix("chest_l_") {
                    format!("chest_r_{rest}")
                } else {
                    continue;
                };
                let dl = w1[&f].translation.vector - w0[&f].translation.vector;
                let dr = w1[&twin].translation.vector - w0[&twin].translation.vector;
                assert!(
                    (m * dl - dr).norm() < tol,
                    "{what} {}: {f} {dl:?} vs {twin} {dr:?}",
                    param.name
                );
                let turn = |n: &str| {
                    (w1[n].rotation * w0[n].rotation.inverse())
                        .to_rotation_matrix()
                        .into_inner()
                };
                assert!(
                    (m * turn(&f) * m - turn(&twin)).norm() < 1e-9,
                    "{what} {}: {f} turn",
                    param.name
                );
                pairs += 1;
            }
            assert!(pairs > 0, "{what} {}: some left frame moved", param.name);
            // Each side gets the same added mass.
            for (l, r) in base
                .links
                .iter()
                .zip(&robot.links)
                .filter(|(l, _)| l.name.starts_with("l_"))
            {
                let twin = base.link_index(&l.name.replacen("l_", "r_", 1)).unwrap();
                let dl = r.inertial.mass_kg - l.inertial.mass_kg;
                let dr = robot.links[twin].inertial.mass_kg - base.links[twin].inertial.mass_kg;
                assert!(
                    (dl - dr).abs() < 1e-15,
                    "{what}: added mass on {} vs its twin",
                    l.name
                );
            }
        }
    }
}

#[test]
fn both_models_get_the_same_edits() {
    // The built-in model keeps the URDF's joint frames, so a full design moves its jets the same
    // way; 1e-9 m covers the built-in file's decimal rounding of the frames.
    let spec = VariationSpec::ironcub_mk3();
    let p = DesignParams::from_values(PARAMETERS.map(|s| s.max));
    let (urdf, builtin) = (reference(), ironcub_mk3());
    let (u, b) = (
        apply(&urdf, &spec, &p).unwrap(),
        apply(&builtin, &spec, &p).unwrap(),
    );
    let home = builtin.home_posture.clone();
    let (wu, wb) = (world(&u, &home), world(&b, &home));
    for jet in &builtin.jets {
        assert_close(&wu[jet], &wb[jet], 1e-9, jet);
    }
    let (du, db) = (
        u.total_mass_kg() - urdf.total_mass_kg(),
        b.total_mass_kg() - builtin.total_mass_kg(),
    );
    // All prisms at their maximum, both sides.
    let expected = prisms(890.0, 30.0)
        + prisms(390.0, 40.0)
        + prisms(700.0, 50.0)
        + prisms(1260.0, 50.0)
        + prisms(2150.0, 50.0)
        + prisms(910.0, 100.0);
    assert!(
        (du - expected).abs() < EXACT && (db - expected).abs() < EXACT,
        "{du} {db} {expected}"
    );
}

#[test]
fn forearm_prism_is_recombined_exactly_into_elbow_1() {
    // +40 mm forearm: 390 mm² × 40 mm × 2.81 g/cm³ = 43.836 g per arm on the strut axis from
    // z = −80 to −120 mm; elbow_1 = nominal ⊕ that bar (parallel-axis theorem).
    let spec = VariationSpec::ironcub_mk3();
    for (what, base) in models() {
        let robot = apply(&base, &spec, &at_max(3)).unwrap();
        for (side, y) in [("l", 0.002), ("r", -0.002)] {
            let i = base.link_index(&format!("{side}_elbow_1")).unwrap();
            let bar = jc_model::Inertial::bar(
                &Vector3::new(-0.0148, y, -0.08),
                &Vector3::new(-0.0148, y, -0.12),
                390e-6,
                RHO,
            );
            assert!((bar.mass_kg - 0.043836).abs() < 1e-9);
            let expected = base.links[i].inertial.combined(&bar);
            let got = robot.links[i].inertial;
            assert!(
                (got.mass_kg - expected.mass_kg).abs() < 1e-15,
                "{what} {side}"
            );
            assert!((got.com_m - expected.com_m).norm() < 1e-15, "{what} {side}");
            assert!(
                (got.inertia_kgm2 - expected.inertia_kgm2).norm() < 1e-15,
                "{what} {side}"
            );
        }
    }
}

#[test]
fn visuals_show_the_stretch_on_primitives_and_meshes() {
    let spec = VariationSpec::ironcub_mk3();
    // Built-in: the forearm box spans elbow_1 z −167..+9 mm, across the cut at −80 mm: it grows
    // 40 mm in z and its centre drops 20 mm; the turbine's own visual is unchanged (the link moved).
    let base = ironcub_mk3();
    let robot = apply(&base, &spec, &at_max(3)).unwrap();
    let i = base.link_index("l_elbow_1").unwrap();
    let (Geometry::Box { size_m: s0 }, Geometry::Box { size_m: s1 }) = (
        &base.links[i].visuals[0].geometry,
        &robot.links[i].visuals[0].geometry,
    ) else {
        panic!("the built-in forearm visual is a box")
    };
    assert!(
        (s1 - s0 - Vector3::new(0.0, 0.0, 0.04)).norm() < 1e-15,
        "{s0:?} -> {s1:?}"
    );
    let dz = robot.links[i].visuals[0].origin.translation.vector
        - base.links[i].visuals[0].origin.translation.vector;
    assert!((dz - Vector3::new(0.0, 0.0, -0.02)).norm() < 1e-15);
    let t = base.link_index("l_arm_jet_turbine").unwrap();
    assert_eq!(robot.links[t].visuals, base.links[t].visuals);

    // URDF: the forearm mesh gets a MeshStretch; applied to the STL it lowers the mesh's bottom
    // (the turbine clamp ring, z −167 mm) by 40 mm and keeps its top (+9 mm).
    let base = reference();
    let robot = apply(&base, &spec, &at_max(3)).unwrap();
    let Geometry::Mesh {
        path,
        scale,
        stretches,
    } = &robot.links[i].visuals[0].geometry
    else {
        panic!("the URDF forearm visual is a mesh")
    };
    assert_eq!(stretches.len(), 1);
    let mut mesh = TriMesh::read(path).unwrap();
    mesh.scale(scale);
    let before = mesh.clone();
    mesh.apply_stretch(&stretches[0]);
    let (b, a) = (before.bounding_box().unwrap(), mesh.bounding_box().unwrap());
    assert!(
        (a.min.z - (b.min.z - 0.04)).abs() < 1e-12,
        "{} -> {}",
        b.min.z,
        a.min.z
    );
    assert!((a.max.z - b.max.z).abs() < 1e-12);
    // Every vertex below the cut (z < −80 mm) dropped 40 mm, every other one stayed.
    let mut dropped = 0;
    for (v0, v1) in before.vertices.iter().zip(&mesh.vertices) {
        let expected = if v0.z < -0.08 {
            v0 - Vector3::new(0.0, 0.0, 0.04)
        } else {
            *v0
        };
        assert!((v1 - expected).norm() < 1e-15, "{v0:?} -> {v1:?}");
        dropped += usize::from(v0.z < -0.08);
    }
    assert!(dropped > 0 && dropped < before.vertices.len());
}

#[test]
fn rotation_about_a_pivot_keeps_the_mount_fixed() {
    // The jetpack mount frame (the pivot) keeps its position and turns with the turbine; the
    // turbine's offset from the mount is rotated by exactly 14° about chest x.
    let base = reference();
    let robot = apply(&base, &VariationSpec::ironcub_mk3(), &at_max(0)).unwrap();
    let zero = Posture::new();
    let (w0, w1) = (world(&base, &zero), world(&robot, &zero));
    let m0 = w0["l_jet_ft"].translation.vector;
    assert!((w1["l_jet_ft"].translation.vector - m0).norm() < EXACT);
    let r = Rotation3::from_axis_angle(
        &Unit::new_normalize(w0["chest"].rotation * Vector3::x()),
        14f64.to_radians(),
    );
    let before = w0["chest_l_jet_turbine"].translation.vector - m0;
    let after = w1["chest_l_jet_turbine"].translation.vector - m0;
    assert!((r * before - after).norm() < EXACT);
}

#[test]
fn added_sections_follow_the_3mm_tube_rule_on_the_public_meshes() {
    // The spec's areas for shoulder, hip, ankle and foot are a 3 mm-wall rectangular tube on the
    // part's mesh envelope at the cut (b h − (b − 6)(h − 6) mm², rounded to 10 mm²: 1 %), and the
    // prism axis passes through the envelope's centre (rounded to 0.1 mm). Forearm and bracket
    // use the lab's areas; their prism axis must lie inside the part's section at the cut.
    let base = reference();
    let spec = VariationSpec::ironcub_mk3();
    for p in &spec.parameters {
        for s in &p.stretch {
            let link = &base.links[base.link_index(&s.link.replace("{s}", "l")).unwrap()];
            let Geometry::Mesh { path, scale, .. } = &link.visuals[0].geometry else {
                panic!("{}: a mesh visual", link.name)
            };
            let mut mesh = TriMesh::read(path).unwrap();
            mesh.scale(scale);
            let axis = s
                .normal
                .iter()
                .position(|c| c.abs() == 1.0)
                .expect("axis-aligned cut");
            let (u, w) = match axis {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            let cut = s.point_mm[axis] * 1e-3;
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for t in &mesh.triangles {
                for k in 0..3 {
                    let (a, b) = (
                        mesh.vertices[t[k] as usize],
                        mesh.vertices[t[(k + 1) % 3] as usize],
                    );
                    if (a[axis] - cut) * (b[axis] - cut) < 0.0 {
                        let x = a + (b - a) * ((cut - a[axis]) / (b[axis] - a[axis]));
                        for (i, c) in [u, w].into_iter().enumerate() {
                            lo[i] = lo[i].min(x[c] * 1e3);
                            hi[i] = hi[i].max(x[c] * 1e3);
                        }
                    }
                }
            }
            let (b, h) = (hi[0] - lo[0], hi[1] - lo[1]);
            let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
            let point = [s.point_mm[u], s.point_mm[w]];
            let ctx = format!(
                "{} cut of {} at {cut} m: envelope {b:.1} x {h:.1} mm",
                p.name, link.name
            );
            match p.name.as_str() {
                "forearm_mm" | "jet_offset_mm" => {
                    assert!(
                        (0..2).all(|i| point[i] > lo[i] && point[i] < hi[i]),
                        "{ctx}: axis {point:?} inside"
                    );
                }
                _ => {
                    let tube = b * h - (b - 6.0) * (h - 6.0);
                    assert!(
                        (s.area_mm2 / tube - 1.0).abs() < 0.01,
                        "{ctx}: area {} vs tube {tube:.0}",
                        s.area_mm2
                    );
                    assert!(
                        (0..2).all(|i| (point[i] - centre[i]).abs() < 0.1),
                        "{ctx}: axis {point:?} vs centre {centre:?}"
                    );
                }
            }
        }
    }
}
