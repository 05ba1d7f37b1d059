//! Spatial algebra in the Pinocchio ordering: motion vectors are `[linear; angular]`, force
//! vectors `[force; torque]` (both `Vector6`), rigid transforms are `Se3` (rotation matrix +
//! translation), and spatial inertias use a compact 10-number form.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// A rigid transform x ↦ R x + t (rotation as a matrix: composing and acting are the hot operations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// From an nalgebra isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self {
            rotation: *iso.rotation.to_rotation_matrix().matrix(),
            translation: iso.translation.vector,
        }
    }

    /// To an nalgebra isometry (the rotation is re-orthonormalised through a quaternion).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = Rotation3::from_matrix_unchecked(self.rotation);
        Isometry3::from_parts(
            Translation3::from(self.translation),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// `self * other`: first `other`, then `self`.
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Image of a point.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }
}

/// Linear (first three) part of a spatial vector.
#[inline]
pub fn linear(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Angular (last three) part of a spatial vector.
#[inline]
pub fn angular(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// Spatial vector from its linear and angular parts.
#[inline]
pub fn spatial(lin: &Vector3<f64>, ang: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// Motion cross product v ×ₘ m (how a motion vector fixed in a body moving with v changes).
#[inline]
pub fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (vl, w) = (linear(v), angular(v));
    let (ml, mw) = (linear(m), angular(m));
    spatial(&(w.cross(&ml) + vl.cross(&mw)), &w.cross(&mw))
}

/// Force cross product v ×* f (the dual of `cross_motion`).
#[inline]
pub fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (vl, w) = (linear(v), angular(v));
    let (fl, fn_) = (linear(f), angular(f));
    spatial(&w.cross(&fl), &(w.cross(&fn_) + vl.cross(&fl)))
}

/// Rotation matrix about a unit axis (Rodrigues: R = c I + s [k]× + (1 − c) k kᵀ).
#[inline]
pub fn axis_rotation(k: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (k.x, k.y, k.z);
    Matrix3::new(
        c + t * x * x,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        c + t * y * y,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        c + t * z * z,
    )
}

/// Expresses a body-frame wrench (at the body origin, body axes) in a frame whose axes are the
/// world's and whose origin sits at `-r` from the body origin, given the body rotation `rot`.
#[inline]
pub fn force_to_world_axes(
    rot: &Matrix3<f64>,
    r: &Vector3<f64>,
    f_local: &Vector6<f64>,
) -> Vector6<f64> {
    let f = rot * linear(f_local);
    let n = rot * angular(f_local) + r.cross(&f);
    spatial(&f, &n)
}

/// Spatial inertia about a reference point: mass, first moment `h = m c` (c = CoM relative to the
/// point) and rotational inertia about the point, all in the same axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub rotational: Matrix3<f64>,
}

impl SpatialInertia {
    /// The zero inertia.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// A body with mass `mass`, CoM `com` (body frame) and inertia `inertia_com` about the CoM
    /// (body axes), placed with rotation `rot` and origin at `r` relative to the reference point.
    #[inline]
    pub fn of_body(
        mass: f64,
        com: &Vector3<f64>,
        inertia_com: &Matrix3<f64>,
        rot: &Matrix3<f64>,
        r: &Vector3<f64>,
    ) -> Self {
        let c = r + rot * com;
        let ic = rot * inertia_com * rot.transpose();
        Self {
            mass,
            first_moment: c * mass,
            rotational: ic + (Matrix3::from_diagonal_element(c.dot(&c)) - c * c.transpose()) * mass,
        }
    }

    /// Momentum (or force, for an acceleration) I·v of a motion vector.
    #[inline]
    pub fn apply(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let (vl, w) = (linear(v), angular(v));
        let h = &self.first_moment;
        spatial(
            &(vl * self.mass + w.cross(h)),
            &(h.cross(&vl) + self.rotational * w),
        )
    }

    /// In-place sum (both about the same point, same axes).
    #[inline]
    pub fn add(&mut self, other: &SpatialInertia) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.rotational += other.rotational;
    }

    /// The 6×6 matrix form `[[m I, −[h]×], [[h]×, I_O]]`.
    #[inline]
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let h = &self.first_moment;
        let s = skew(h);
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::from_diagonal_element(self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&s);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotational);
        m
    }

    /// Centre of mass relative to the reference point (zero for a massless body).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass (same axes).
    pub fn rotational_about_com(&self) -> Matrix3<f64> {
        let c = self.com();
        self.rotational
            - (Matrix3::from_diagonal_element(c.dot(&c)) - c * c.transpose()) * self.mass
    }
}

/// Skew-symmetric matrix S(v) with S(v) w = v × w (the model layer's).
pub use jc_model::spatial::skew;

/// Rotation vector (axis × angle) of a rotation matrix: the SO(3) logarithm.
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(*r).scaled_axis()
}

/// The SE(3) exponential of a twist `[v; ω]` (body frame): rotation exp(ω) and translation V(ω) v.
pub fn exp6(v: &Vector3<f64>, w: &Vector3<f64>) -> (UnitQuaternion<f64>, Vector3<f64>) {
    let theta2 = w.norm_squared();
    let theta = theta2.sqrt();
    // Series below 1e-4 rad keep full precision where the closed forms cancel catastrophically.
    let (a, b) = if theta < 1e-4 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let wv = w.cross(v);
    let translation = v + wv * a + w.cross(&wv) * b;
    (UnitQuaternion::from_scaled_axis(*w), translation)
}
