//! How a stretch shows on a link's visuals: meshes record a vertex stretch, primitives move or
//! grow to cover the swept gap.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use crate::robot::{Geometry, MeshStretch, Visual};

/// Half-extent of a primitive along unit `n` (visual axes given by `rot`).
fn half_extent(geometry: &Geometry, rot: &UnitQuaternion<f64>, n: &Vector3<f64>) -> Option<f64> {
    let z = rot * Vector3::z();
    let along = n.dot(&z).abs();
    let across = (1.0 - along * along).max(0.0).sqrt();
    match geometry {
        Geometry::Box { size_m } => Some(
            (0..3)
                .map(|k| {
                    let axis = rot * Vector3::ith(k, 1.0);
                    0.5 * size_m[k] * n.dot(&axis).abs()
                })
                .sum(),
        ),
        Geometry::Cylinder { radius_m, length_m } => {
            Some(0.5 * length_m * along + radius_m * across)
        }
        Geometry::Capsule { radius_m, length_m } => Some(0.5 * length_m * along + radius_m),
        Geometry::Sphere { radius_m } => Some(*radius_m),
        Geometry::Frustum {
            radius_bottom_m,
            radius_top_m,
            length_m,
        } => Some(0.5 * length_m * along + radius_bottom_m.max(*radius_top_m) * across),
        Geometry::Mesh { .. } => None,
    }
}

/// Shows a stretch on one visual: meshes get a [`MeshStretch`]; primitives beyond the cut move,
/// primitives across it grow to cover the swept gap (exact when the displacement runs along a
/// stretchable axis), primitives before it stay.
pub(super) fn stretch_visual(
    visual: &mut Visual,
    point: &Vector3<f64>,
    normal: &Unit<Vector3<f64>>,
    displacement: &Vector3<f64>,
) {
    let inv = visual.origin.inverse();
    if let Geometry::Mesh { stretches, .. } = &mut visual.geometry {
        stretches.push(MeshStretch {
            plane_point_m: inv.transform_point(&(*point).into()).coords,
            plane_normal: inv.rotation * normal.into_inner(),
            displacement_m: inv.rotation * displacement,
        });
        return;
    }
    let rot = visual.origin.rotation;
    let centre = visual.origin.translation.vector;
    let extent = half_extent(&visual.geometry, &rot, normal).unwrap_or(0.0);
    let side = normal.dot(&(centre - point));
    if side - extent >= 0.0 {
        visual.origin.translation.vector += displacement;
        return;
    }
    if side + extent <= 0.0 {
        return;
    }
    visual.origin.translation.vector += displacement * 0.5;
    let z = rot * Vector3::z();
    let d_along = displacement.dot(&z).abs();
    let d_across = (displacement - z * displacement.dot(&z)).norm();
    match &mut visual.geometry {
        Geometry::Box { size_m } => {
            for k in 0..3 {
                let axis = rot * Vector3::ith(k, 1.0);
                size_m[k] += displacement.dot(&axis).abs();
            }
        }
        Geometry::Cylinder { radius_m, length_m } | Geometry::Capsule { radius_m, length_m } => {
            *length_m += d_along;
            *radius_m += 0.5 * d_across;
        }
        Geometry::Frustum {
            radius_bottom_m,
            radius_top_m,
            length_m,
        } => {
            *length_m += d_along;
            *radius_bottom_m += 0.5 * d_across;
            *radius_top_m += 0.5 * d_across;
        }
        Geometry::Sphere { radius_m } => {
            // A sphere swept along the displacement is exactly a capsule.
            let r = *radius_m;
            let q = UnitQuaternion::rotation_between(&Vector3::z(), displacement).unwrap_or_else(
                || UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            );
            visual.origin.rotation = q;
            visual.geometry = Geometry::Capsule {
                radius_m: r,
                length_m: displacement.norm(),
            };
        }
        Geometry::Mesh { .. } => unreachable!("meshes handled above"),
    }
}
