//! Rigid-body mass properties: mass, centre of mass and inertia tensor, with the exact
//! recombination rules (rigid transform, parallel-axis theorem, sum of bodies).

use nalgebra::{Isometry3, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Mass properties of a body: `inertia_kgm2` is about the centre of mass, in the body frame's axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inertial {
    pub mass_kg: f64,
    pub com_m: Vector3<f64>,
    pub inertia_kgm2: Matrix3<f64>,
}

impl Default for Inertial {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertial {
    /// A massless body.
    pub fn zero() -> Self {
        Self {
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_kgm2: Matrix3::zeros(),
        }
    }

    /// The same body expressed in a parent frame, where `pose` maps body coordinates to parent coordinates.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        Self {
            mass_kg: self.mass_kg,
            com_m: pose.transform_point(&self.com_m.into()).coords,
            inertia_kgm2: r * self.inertia_kgm2 * r.transpose(),
        }
    }

    /// Inertia tensor about an arbitrary point (same axes), by the parallel-axis theorem.
    pub fn inertia_about(&self, point: &Vector3<f64>) -> Matrix3<f64> {
        let d = self.com_m - point;
        self.inertia_kgm2 + self.mass_kg * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
    }

    /// Exact combination of two bodies expressed in the same frame.
    pub fn combined(&self, other: &Self) -> Self {
        let mass = self.mass_kg + other.mass_kg;
        if mass <= 0.0 {
            return Self::zero();
        }
        let com = (self.com_m * self.mass_kg + other.com_m * other.mass_kg) / mass;
        Self {
            mass_kg: mass,
            com_m: com,
            inertia_kgm2: self.inertia_about(&com) + other.inertia_about(&com),
        }
    }

    /// Sum of many bodies expressed in the same frame.
    pub fn sum<'a>(items: impl IntoIterator<Item = &'a Inertial>) -> Self {
        items
            .into_iter()
            .fold(Self::zero(), |acc, b| acc.combined(b))
    }

    /// A uniform solid box centred at the origin with edge lengths `size_m`.
    pub fn solid_box(mass_kg: f64, size_m: Vector3<f64>) -> Self {
        let (x2, y2, z2) = (size_m.x.powi(2), size_m.y.powi(2), size_m.z.powi(2));
        Self {
            mass_kg,
            com_m: Vector3::zeros(),
            inertia_kgm2: Matrix3::from_diagonal(&Vector3::new(y2 + z2, x2 + z2, x2 + y2))
                * (mass_kg / 12.0),
        }
    }

    /// A uniform solid cylinder centred at the origin with its axis along z.
    pub fn solid_cylinder(mass_kg: f64, radius_m: f64, length_m: f64) -> Self {
        let ixx = mass_kg * (3.0 * radius_m * radius_m + length_m * length_m) / 12.0;
        let izz = 0.5 * mass_kg * radius_m * radius_m;
        Self {
            mass_kg,
            com_m: Vector3::zeros(),
            inertia_kgm2: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, izz)),
        }
    }

    /// A uniform straight prism (bar) of cross-section `area_m2` and density `density_kg_m3`
    /// between two points, modelled as a thin solid cylinder of equal area.
    pub fn bar(from: &Vector3<f64>, to: &Vector3<f64>, area_m2: f64, density_kg_m3: f64) -> Self {
        let axis = to - from;
        let length = axis.norm();
        if length == 0.0 {
            return Self::zero();
        }
        let mass = area_m2 * length * density_kg_m3;
        let radius = (area_m2 / std::f64::consts::PI).sqrt();
        let local = Self::solid_cylinder(mass, radius, length);
        let rotation = nalgebra::UnitQuaternion::rotation_between(&Vector3::z(), &axis)
            .unwrap_or_else(|| {
                nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            });
        let pose = Isometry3::from_parts(((from + to) * 0.5).into(), rotation);
        local.transformed(&pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn two_half_boxes_make_one_box() {
        // A 2x1x1 box split into two 1x1x1 halves must recombine exactly (parallel axis).
        let half = Inertial::solid_box(1.0, Vector3::new(1.0, 1.0, 1.0));
        let left = half.transformed(&Isometry3::translation(-0.5, 0.0, 0.0));
        let right = half.transformed(&Isometry3::translation(0.5, 0.0, 0.0));
        let whole = left.combined(&right);
        let expected = Inertial::solid_box(2.0, Vector3::new(2.0, 1.0, 1.0));
        assert!((whole.mass_kg - 2.0).abs() < 1e-15);
        assert!(whole.com_m.norm() < 1e-15);
        assert!((whole.inertia_kgm2 - expected.inertia_kgm2).norm() < 1e-14);
    }

    #[test]
    fn rotation_keeps_inertia_invariants() {
        let b = Inertial::solid_box(3.0, Vector3::new(0.1, 0.2, 0.3));
        let pose = Isometry3::from_parts(
            Translation3::new(0.1, 0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let t = b.transformed(&pose);
        // Trace and eigenvalues of the tensor about the CoM do not change under rotation.
        assert!((t.inertia_kgm2.trace() - b.inertia_kgm2.trace()).abs() < 1e-14);
        assert!((t.com_m - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
    }

    #[test]
    fn bar_matches_cylinder_formula() {
        let area = 390e-6;
        let bar = Inertial::bar(
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, -0.04),
            area,
            2810.0,
        );
        // 390 mm² × 40 mm × 2.81 g/cm³ = 43.836 g.
        assert!((bar.mass_kg - 0.043836).abs() < 1e-9);
        assert!((bar.com_m - Vector3::new(0.0, 0.0, -0.02)).norm() < 1e-15);
        let r2 = area / std::f64::consts::PI;
        let ixx = bar.mass_kg * (3.0 * r2 + 0.04f64.powi(2)) / 12.0;
        assert!((bar.inertia_kgm2[(0, 0)] - ixx).abs() < 1e-15);
    }
}
