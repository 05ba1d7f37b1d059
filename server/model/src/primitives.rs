//! Triangle meshes of the primitive geometries (for export and the 3-D viewer), the mesh of any
//! `Geometry`, and primitive stand-ins sized to a mesh's extent.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::error::ModelError;
use crate::mesh::TriMesh;
use crate::robot::{Geometry, Link, Robot, Visual};

/// Segments around the axis of round primitives: 32 keeps the volume within 0.7 % of the
/// true solid, plenty for display and export.
pub const ROUND_SEGMENTS: u32 = 32;
/// Latitude bands per hemisphere of spheres and capsules.
pub const HEMISPHERE_BANDS: u32 = 8;

fn invalid(what: &str, message: String) -> ModelError {
    ModelError::Geometry {
        what: what.to_string(),
        message,
    }
}

fn check_positive(what: &str, field: &str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            what,
            format!("{field} = {value} must be positive and finite"),
        ))
    }
}

fn check_non_negative(what: &str, field: &str, value: f64) -> Result<(), ModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            what,
            format!("{field} = {value} must be non-negative and finite"),
        ))
    }
}

/// Closed box centred at the origin with edge lengths `size_m`.
pub fn box_mesh(size_m: &Vector3<f64>) -> Result<TriMesh, ModelError> {
    for (k, field) in ["size_m.x", "size_m.y", "size_m.z"].iter().enumerate() {
        check_positive("box", field, size_m[k])?;
    }
    let h = size_m * 0.5;
    let mut vertices = Vec::with_capacity(8);
    for k in 0..8u32 {
        let s = |bit: u32| if k & bit != 0 { 1.0 } else { -1.0 };
        vertices.push(Vector3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z));
    }
    // Vertex k has x⁺ if bit 1, y⁺ if bit 2, z⁺ if bit 4; faces wound outward.
    let triangles = vec![
        [0, 2, 3],
        [0, 3, 1], // z−
        [4, 5, 7],
        [4, 7, 6], // z+
        [0, 1, 5],
        [0, 5, 4], // y−
        [2, 6, 7],
        [2, 7, 3], // y+
        [0, 4, 6],
        [0, 6, 2], // x−
        [1, 3, 7],
        [1, 7, 5], // x+
    ];
    Ok(TriMesh {
        vertices,
        triangles,
    })
}

/// Surface of revolution about z of a profile `(r, z)` that starts and ends on the axis
/// (r = 0), going upward; closed and wound outward.
fn revolve(profile: &[(f64, f64)], segments: u32) -> TriMesh {
    let mut mesh = TriMesh::default();
    // Ring k: one vertex on the axis, or `segments` vertices around it.
    let mut rings: Vec<(u32, bool)> = Vec::with_capacity(profile.len());
    for &(r, z) in profile {
        let start = mesh.vertices.len() as u32;
        if r == 0.0 {
            mesh.vertices.push(Vector3::new(0.0, 0.0, z));
            rings.push((start, true));
        } else {
            for s in 0..segments {
                let t = 2.0 * PI * s as f64 / segments as f64;
                mesh.vertices
                    .push(Vector3::new(r * t.cos(), r * t.sin(), z));
            }
            rings.push((start, false));
        }
    }
    for w in rings.windows(2) {
        let ((a, a_pole), (b, b_pole)) = (w[0], w[1]);
        for s in 0..segments {
            let n = (s + 1) % segments;
            match (a_pole, b_pole) {
                (true, true) => {}
                (true, false) => mesh.triangles.push([a, b + n, b + s]),
                (false, true) => mesh.triangles.push([a + s, a + n, b]),
                (false, false) => {
                    mesh.triangles.push([a + s, a + n, b + n]);
                    mesh.triangles.push([a + s, b + n, b + s]);
                }
            }
        }
    }
    mesh
}

/// Closed truncated cone along z, `radius_bottom_m` at z = −length/2, `radius_top_m` at +length/2.
pub fn frustum_mesh(
    radius_bottom_m: f64,
    radius_top_m: f64,
    length_m: f64,
    segments: u32,
) -> Result<TriMesh, ModelError> {
    check_non_negative("frustum", "radius_bottom_m", radius_bottom_m)?;
    check_non_negative("frustum", "radius_top_m", radius_top_m)?;
    check_positive("frustum", "length_m", length_m)?;
    if radius_bottom_m == 0.0 && radius_top_m == 0.0 {
        return Err(invalid("frustum", "both radii are zero".into()));
    }
    let h = length_m / 2.0;
    let mut profile = vec![(0.0, -h)];
    if radius_bottom_m > 0.0 {
        profile.push((radius_bottom_m, -h));
    }
    if radius_top_m > 0.0 {
        profile.push((radius_top_m, h));
    }
    profile.push((0.0, h));
    Ok(revolve(&profile, segments.max(3)))
}

/// Closed cylinder along z centred at the origin.
pub fn cylinder_mesh(radius_m: f64, length_m: f64, segments: u32) -> Result<TriMesh, ModelError> {
    check_positive("cylinder", "radius_m", radius_m)?;
    check_positive("cylinder", "length_m", length_m)?;
    frustum_mesh(radius_m, radius_m, length_m, segments)
}

/// Closed capsule along z: a cylinder of `length_m` between two hemispherical caps.
pub fn capsule_mesh(
    radius_m: f64,
    length_m: f64,
    segments: u32,
    bands: u32,
) -> Result<TriMesh, ModelError> {
    check_positive("capsule", "radius_m", radius_m)?;
    check_non_negative("capsule", "length_m", length_m)?;
    let bands = bands.max(2);
    let h = length_m / 2.0;
    let mut profile = Vec::with_capacity(2 * bands as usize + 2);
    for k in 0..=bands {
        let phi = PI / 2.0 * k as f64 / bands as f64; // from the south pole to the equator
        profile.push((radius_m * phi.sin(), -h - radius_m * phi.cos()));
    }
    let start = if length_m > 0.0 { 0 } else { 1 }; // a sphere shares its equator ring
    for k in start..=bands {
        let phi = PI / 2.0 * (bands - k) as f64 / bands as f64;
        profile.push((radius_m * phi.sin(), h + radius_m * phi.cos()));
    }
    profile[0].0 = 0.0;
    let last = profile.len() - 1;
    profile[last].0 = 0.0;
    Ok(revolve(&profile, segments.max(3)))
}

/// Closed UV sphere centred at the origin.
pub fn sphere_mesh(radius_m: f64, segments: u32, bands: u32) -> Result<TriMesh, ModelError> {
    check_positive("sphere", "radius_m", radius_m)?;
    capsule_mesh(radius_m, 0.0, segments, bands)
}

/// The triangle mesh of a geometry in its visual frame: primitives tessellated at the default
/// resolution; mesh files loaded, scaled and stretched.
pub fn geometry_mesh(geometry: &Geometry) -> Result<TriMesh, ModelError> {
    match geometry {
        Geometry::Box { size_m } => box_mesh(size_m),
        Geometry::Cylinder { radius_m, length_m } => {
            cylinder_mesh(*radius_m, *length_m, ROUND_SEGMENTS)
        }
        Geometry::Sphere { radius_m } => sphere_mesh(*radius_m, ROUND_SEGMENTS, HEMISPHERE_BANDS),
        Geometry::Capsule { radius_m, length_m } => {
            capsule_mesh(*radius_m, *length_m, ROUND_SEGMENTS, HEMISPHERE_BANDS)
        }
        Geometry::Frustum {
            radius_bottom_m,
            radius_top_m,
            length_m,
        } => frustum_mesh(*radius_bottom_m, *radius_top_m, *length_m, ROUND_SEGMENTS),
        Geometry::Mesh {
            path,
            scale,
            stretches,
        } => {
            let mut mesh = TriMesh::read(path)?;
            if scale.iter().any(|s| !s.is_finite() || *s == 0.0) {
                return Err(ModelError::Mesh {
                    path: path.clone(),
                    message: format!("scale {:?} must be finite and non-zero", scale.as_slice()),
                });
            }
            mesh.scale(scale);
            for s in stretches {
                mesh.apply_stretch(s);
            }
            Ok(mesh)
        }
    }
}

/// Which primitives stand in for a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StandIn {
    /// A box, or a capsule along the long axis when the part is at least twice as long as wide.
    Auto,
    /// A jet turbine on the mesh frame's z axis (its thrust axis): a casing cylinder, a nozzle
    /// frustum where the profile narrows towards +z, and a box around any side bracket.
    Turbine,
}

/// Rounds to 0.1 mm: stand-in sizes are visual only and read better rounded.
fn round_mm(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The rotation with its roll-pitch-yaw rounded to 1e-4 rad, or to the exact multiple of
/// π/2 when that close to one (stand-ins are visual only; rounded values keep generated files
/// stable and readable).
fn rounded_rotation(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let round = |a: f64| {
        let quarter = (a / (PI / 2.0)).round();
        if (a - quarter * PI / 2.0).abs() < 1e-9 {
            quarter * PI / 2.0
        } else {
            (a * 1e4).round() / 1e4
        }
    };
    crate::spatial::rotation_from_rpy(crate::spatial::rpy_from_rotation(q).map(round))
}

/// Primitives (pose in the mesh frame, geometry) sized to the mesh's extent.
pub fn stand_in(
    mesh: &TriMesh,
    kind: StandIn,
) -> Result<Vec<(Isometry3<f64>, Geometry)>, ModelError> {
    let empty = || invalid("mesh", "cannot size a stand-in for an empty mesh".into());
    match kind {
        StandIn::Turbine => turbine_stand_in(mesh).ok_or_else(empty),
        StandIn::Auto => {
            let b = mesh.fitted_box().ok_or_else(empty)?;
            let rot = b.pose.rotation.to_rotation_matrix();
            let mut axes: Vec<(f64, Vector3<f64>)> = (0..3)
                .map(|k| (b.size_m[k], rot.matrix().column(k).into_owned()))
                .collect();
            axes.sort_by(|a, b| b.0.total_cmp(&a.0));
            let centre = b.pose.translation.vector.map(round_mm);
            let (long, mid, short) = (axes[0], axes[1], axes[2]);
            if long.0 >= 2.0 * mid.0 {
                // Capsule along the long axis: radius = mean half-width, total length = extent.
                let radius = round_mm((mid.0 + short.0) / 4.0).max(1e-4);
                let length = round_mm((long.0 - 2.0 * radius).max(0.0));
                let z = long.1;
                let x = mid.1;
                let y = z.cross(&x);
                let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
                let q = rounded_rotation(&UnitQuaternion::from_rotation_matrix(&r));
                let geometry = Geometry::Capsule {
                    radius_m: radius,
                    length_m: length,
                };
                Ok(vec![(Isometry3::from_parts(centre.into(), q), geometry)])
            } else {
                let size = b.size_m.map(|s| round_mm(s).max(1e-4));
                let q = rounded_rotation(&b.pose.rotation);
                Ok(vec![(
                    Isometry3::from_parts(centre.into(), q),
                    Geometry::Box { size_m: size },
                )])
            }
        }
    }
}

/// Casing + nozzle (+ bracket) of a turbine mesh whose frame z is the thrust axis.
fn turbine_stand_in(mesh: &TriMesh) -> Option<Vec<(Isometry3<f64>, Geometry)>> {
    const SLICES: usize = 20;
    let aabb = mesh.bounding_box()?;
    let (z0, z1) = (aabb.min.z, aabb.max.z);
    let dz = (z1 - z0) / SLICES as f64;
    if dz.is_nan() || dz <= 0.0 {
        return None;
    }
    // Radial profile: the widest surface point in each of 20 slices along z, sampling every
    // edge at half-slice spacing so long triangles count in every slice they cross.
    let mut profile = [0.0f64; SLICES];
    // Exit radius: the widest point within the last 2 % of the length (the nozzle lip).
    let mut exit = 0.0f64;
    let mut mark = |p: Vector3<f64>| {
        let k = (((p.z - z0) / dz).max(0.0) as usize).min(SLICES - 1);
        let r = p.x.hypot(p.y);
        profile[k] = profile[k].max(r);
        if p.z >= z1 - 0.4 * dz {
            exit = exit.max(r);
        }
    };
    for t in &mesh.triangles {
        for e in 0..3 {
            let (Some(a), Some(b)) = (
                mesh.vertices.get(t[e] as usize),
                mesh.vertices.get(t[(e + 1) % 3] as usize),
            ) else {
                continue;
            };
            let n = ((b.z - a.z).abs() / (0.5 * dz)).ceil() as usize + 1;
            for i in 0..=n {
                mark(a + (b - a) * (i as f64 / n as f64));
            }
        }
    }
    // Casing radius: the median slice, which a bracket on a few slices cannot move.
    let mut sorted = profile;
    sorted.sort_by(f64::total_cmp);
    let casing = sorted[SLICES / 2];
    // Nozzle: the top slices narrower than 90 % of the casing.
    let narrow = profile
        .iter()
        .rev()
        .take_while(|r| **r < 0.9 * casing)
        .count()
        .min(SLICES - 1);
    let z_neck = z1 - narrow as f64 * dz;
    let mut parts = Vec::with_capacity(3);
    let cyl = |from: f64, to: f64| Isometry3::translation(0.0, 0.0, round_mm((from + to) / 2.0));
    parts.push((
        cyl(z0, z_neck),
        Geometry::Cylinder {
            radius_m: round_mm(casing),
            length_m: round_mm(z_neck - z0),
        },
    ));
    if narrow > 0 {
        parts.push((
            cyl(z_neck, z1),
            Geometry::Frustum {
                radius_bottom_m: round_mm(casing),
                radius_top_m: round_mm(exit),
                length_m: round_mm(z1 - z_neck),
            },
        ));
    }
    // Bracket: whatever sticks out more than 15 % beyond the casing.
    let outside: Vec<Vector3<f64>> = mesh
        .vertices
        .iter()
        .filter(|v| v.x.hypot(v.y) > 1.15 * casing)
        .copied()
        .collect();
    if outside.len() >= 8 {
        let bracket = TriMesh {
            vertices: outside,
            triangles: Vec::new(),
        }
        .bounding_box()?;
        let c = bracket.center().map(round_mm);
        parts.push((
            Isometry3::translation(c.x, c.y, c.z),
            Geometry::Box {
                size_m: bracket.size().map(|s| round_mm(s).max(1e-4)),
            },
        ));
    }
    Some(parts)
}

/// The robot with every mesh visual replaced by primitive stand-ins of the mesh's extent
/// (links named `*jet_turbine` get turbine stand-ins); the meshes must be readable.
pub fn with_primitive_visuals(robot: &Robot) -> Result<Robot, ModelError> {
    let mut out = robot.clone();
    for link in &mut out.links {
        link.visuals = stand_in_visuals(link)?;
    }
    Ok(out)
}

fn stand_in_visuals(link: &Link) -> Result<Vec<Visual>, ModelError> {
    let kind = if link.name.contains("jet_turbine") {
        StandIn::Turbine
    } else {
        StandIn::Auto
    };
    let mut visuals = Vec::with_capacity(link.visuals.len());
    for v in &link.visuals {
        if !matches!(v.geometry, Geometry::Mesh { .. }) {
            visuals.push(v.clone());
            continue;
        }
        // Fit in the link frame so the stand-in's axes follow the link where possible.
        let mesh = geometry_mesh(&v.geometry)?.transformed(&v.origin);
        for (pose, geometry) in stand_in(&mesh, kind)? {
            visuals.push(Visual {
                origin: pose,
                geometry,
                rgba: v.rgba,
            });
        }
    }
    Ok(visuals)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_closed_volume(m: &TriMesh, expected: f64, rel: f64, what: &str) {
        assert!(m.is_closed(), "{what} is closed");
        let v = m.volume_m3();
        assert!(
            (v / expected - 1.0).abs() < rel,
            "{what}: volume {v} vs {expected}"
        );
    }

    #[test]
    fn primitive_meshes_are_closed_with_the_right_volume() {
        let n = 64u32;
        let th = 2.0 * PI / n as f64;
        // Inscribed n-gon: the cross-section area is exactly n/2 r² sin θ of the circle's π r².
        let polygon = n as f64 * th.sin() / (2.0 * PI);
        check_closed_volume(
            &box_mesh(&Vector3::new(0.1, 0.2, 0.3)).unwrap(),
            0.006,
            1e-14,
            "box",
        );
        check_closed_volume(
            &cylinder_mesh(0.05, 0.2, n).unwrap(),
            PI * 0.0025 * 0.2 * polygon,
            1e-13,
            "cylinder",
        );
        // Frustum of n-gons: V = h/3 (A1 + A2 + √(A1A2)) holds exactly for similar polygons.
        let (r1, r2, h) = (0.06, 0.04, 0.3);
        let frustum = PI * h / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2) * polygon;
        check_closed_volume(
            &frustum_mesh(r1, r2, h, n).unwrap(),
            frustum,
            1e-13,
            "frustum",
        );
        check_closed_volume(
            &frustum_mesh(r1, 0.0, h, n).unwrap(),
            PI * h / 3.0 * r1 * r1 * polygon,
            1e-13,
            "cone",
        );
        // Sphere/capsule: polyhedral approximations from inside; error below 2 % at 64 × 16 bands.
        let r = 0.05;
        check_closed_volume(
            &sphere_mesh(r, n, 16).unwrap(),
            4.0 / 3.0 * PI * r.powi(3),
            0.02,
            "sphere",
        );
        let cap = PI * r * r * 0.2 + 4.0 / 3.0 * PI * r.powi(3);
        check_closed_volume(&capsule_mesh(r, 0.2, n, 16).unwrap(), cap, 0.02, "capsule");
        // Inscribed: the tessellation never exceeds the true solid.
        assert!(sphere_mesh(r, n, 16).unwrap().volume_m3() < 4.0 / 3.0 * PI * r.powi(3));
    }

    #[test]
    fn capsule_extent_and_centre() {
        let m = capsule_mesh(0.03, 0.1, 24, 6).unwrap();
        let b = m.bounding_box().unwrap();
        assert!((b.min.z + 0.08).abs() < 1e-15 && (b.max.z - 0.08).abs() < 1e-15);
        let p = m.mass_properties(1.0).unwrap();
        assert!(p.inertial.com_m.norm() < 1e-15);
    }

    #[test]
    fn bad_dimensions_name_the_field() {
        let e = box_mesh(&Vector3::new(0.1, -0.2, 0.3))
            .unwrap_err()
            .to_string();
        assert!(e.contains("size_m.y") && e.contains("-0.2"), "{e}");
        let e = cylinder_mesh(f64::NAN, 0.1, 8).unwrap_err().to_string();
        assert!(e.contains("radius_m"), "{e}");
        assert!(frustum_mesh(0.0, 0.0, 1.0, 8).is_err());
        let e = geometry_mesh(&Geometry::Mesh {
            path: "/nonexistent/part.stl".into(),
            scale: Vector3::repeat(1.0),
            stretches: vec![],
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("/nonexistent/part.stl"), "{e}");
    }

    #[test]
    fn stand_ins_fit_the_extent() {
        // A long bar becomes a capsule spanning its length; a cube stays a box of its size.
        let bar = box_mesh(&Vector3::new(0.02, 0.03, 0.3)).unwrap();
        let parts = stand_in(&bar, StandIn::Auto).unwrap();
        assert_eq!(parts.len(), 1);
        match &parts[0] {
            (pose, Geometry::Capsule { radius_m, length_m }) => {
                assert!((radius_m - 0.0125).abs() < 1e-12);
                assert!((length_m + 2.0 * radius_m - 0.3).abs() < 1e-12);
                let z = pose.rotation * Vector3::z();
                assert!(
                    (z.z.abs() - 1.0).abs() < 1e-12,
                    "capsule along the bar: {z}"
                );
            }
            other => panic!("expected a capsule, got {other:?}"),
        }
        let cube = box_mesh(&Vector3::new(0.1, 0.12, 0.08))
            .unwrap()
            .transformed(&Isometry3::translation(0.01, 0.02, 0.03));
        let parts = stand_in(&cube, StandIn::Auto).unwrap();
        assert_eq!(
            parts[0].1,
            Geometry::Box {
                size_m: Vector3::new(0.1, 0.12, 0.08)
            }
        );
        assert!((parts[0].0.translation.vector - Vector3::new(0.01, 0.02, 0.03)).norm() < 1e-12);
    }

    #[test]
    fn turbine_stand_in_finds_casing_nozzle_and_bracket() {
        // A synthetic turbine along z ∈ [−0.3, 0]: casing r = 60 mm over [−0.3, −0.06], nozzle
        // tapering to 30 mm, and a 40 × 40 × 30 mm bracket block out at y ≈ 0.1 m.
        let mut m = cylinder_mesh(0.06, 0.24, 64)
            .unwrap()
            .transformed(&Isometry3::translation(0.0, 0.0, -0.18));
        m.append(
            &frustum_mesh(0.06, 0.03, 0.06, 64)
                .unwrap()
                .transformed(&Isometry3::translation(0.0, 0.0, -0.03)),
        );
        m.append(
            &box_mesh(&Vector3::new(0.04, 0.04, 0.03))
                .unwrap()
                .transformed(&Isometry3::translation(0.0, 0.1, -0.15)),
        );
        let parts = stand_in(&m, StandIn::Turbine).unwrap();
        assert_eq!(parts.len(), 3, "{parts:?}");
        // Slices are 15 mm: the casing/nozzle split lands on the slice below the true neck.
        assert_eq!(
            parts[0].1,
            Geometry::Cylinder {
                radius_m: 0.06,
                length_m: 0.255
            }
        );
        match parts[1].1 {
            Geometry::Frustum {
                radius_bottom_m,
                radius_top_m,
                length_m,
            } => {
                assert_eq!((radius_bottom_m, length_m), (0.06, 0.045));
                // The lip band is 6 mm deep, where the cone is 30–33 mm wide.
                assert!((0.03..=0.033).contains(&radius_top_m), "{radius_top_m}");
            }
            ref other => panic!("expected the nozzle frustum, got {other:?}"),
        }
        let (pose, g) = &parts[2];
        assert_eq!(
            *g,
            Geometry::Box {
                size_m: Vector3::new(0.04, 0.04, 0.03)
            }
        );
        assert!((pose.translation.vector - Vector3::new(0.0, 0.1, -0.15)).norm() < 1e-12);
    }
}
