//! Validation of a parsed description into a [`Robot`]: every field checked, errors naming
//! the field's path (`links[3].visuals[0].radius_m`) and the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::{DEFAULT_RGBA, Description, LinkDesc, Shape, VisualDesc};
use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::{
    Geometry, JointKind, JointLimits, JointSpec, Link, MeshStretch, Robot, ServoGains, Visual,
};
use crate::spatial::pose;

/// Collects validation errors with the path of the field at fault.
struct Check<'a> {
    source: &'a Path,
}

impl Check<'_> {
    fn fail(&self, field: &str, message: impl std::fmt::Display) -> ModelError {
        ModelError::Description {
            path: self.source.to_path_buf(),
            message: format!("{field}: {message}"),
        }
    }

    fn finite(&self, field: &str, values: &[f64]) -> Result<(), ModelError> {
        match values.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(self.fail(field, format!("{v} is not a finite number"))),
            None => Ok(()),
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be finite and >= 0")))
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(field, format!("{v} must be finite and > 0")))
        }
    }

    fn required<T: Copy>(&self, field: &str, v: Option<T>) -> Result<T, ModelError> {
        v.ok_or_else(|| self.fail(field, "missing (required by this shape or joint type)"))
    }

    fn absent<T>(&self, field: &str, v: &Option<T>, why: &str) -> Result<(), ModelError> {
        match v {
            Some(_) => Err(self.fail(field, format!("not allowed {why}"))),
            None => Ok(()),
        }
    }
}

impl Description {
    /// Validates the description and builds the robot; `source` names the file in errors and
    /// anchors relative mesh paths.
    pub fn to_robot(&self, source: &Path) -> Result<Robot, ModelError> {
        let c = Check { source };
        let base_dir = source.parent().unwrap_or(Path::new("."));
        if self.name.trim().is_empty() {
            return Err(c.fail("name", "must not be empty"));
        }
        let mut links = Vec::with_capacity(self.links.len());
        for (k, l) in self.links.iter().enumerate() {
            links.push(self.link(&c, k, l, base_dir)?);
        }
        let mut specs = Vec::with_capacity(self.joints.len());
        let mut home = BTreeMap::new();
        let mut servos = BTreeMap::new();
        for (k, j) in self.joints.iter().enumerate() {
            let f = |field: &str| format!("joints[{k}] ({}).{field}", j.name);
            if j.name.trim().is_empty() {
                return Err(c.fail(&format!("joints[{k}].name"), "must not be empty"));
            }
            if self.joints[..k].iter().any(|o| o.name == j.name) {
                return Err(c.fail(&f("name"), "joint defined twice"));
            }
            c.finite(&f("xyz_m"), &j.xyz_m)?;
            c.finite(&f("rpy_rad"), &j.rpy_rad)?;
            c.non_negative(&f("damping"), j.damping)?;
            let revolute = j.kind == JointKind::Revolute;
            let (axis, limits) = if revolute {
                let axis = Vector3::from(c.required(&f("axis"), j.axis)?);
                c.finite(&f("axis"), axis.as_slice())?;
                if axis.norm() < 1e-9 {
                    return Err(c.fail(&f("axis"), "must not be zero"));
                }
                let given = [j.lower_rad, j.upper_rad, j.effort, j.velocity];
                let limits = if given.iter().all(Option::is_none) {
                    None
                } else {
                    let lower = c.required(&f("lower_rad"), j.lower_rad)?;
                    let upper = c.required(&f("upper_rad"), j.upper_rad)?;
                    let effort = c.required(&f("effort"), j.effort)?;
                    let velocity = c.required(&f("velocity"), j.velocity)?;
                    c.finite(&f("lower_rad"), &[lower, upper])?;
                    if lower > upper {
                        return Err(c.fail(
                            &f("lower_rad"),
                            format!("{lower} is above upper_rad {upper}"),
                        ));
                    }
                    c.positive(&f("effort"), effort)?;
                    c.positive(&f("velocity"), velocity)?;
                    Some(JointLimits {
                        lower_rad: lower,
                        upper_rad: upper,
                        effort,
                        velocity,
                    })
                };
                if let Some(deg) = j.home_deg {
                    c.finite(&f("home_deg"), &[deg])?;
                    let q = deg.to_radians();
                    if let Some(l) = limits {
                        // 1e-9 rad of slack for the degree round trip.
                        if q < l.lower_rad - 1e-9 || q > l.upper_rad + 1e-9 {
                            return Err(c.fail(
                                &f("home_deg"),
                                format!(
                                    "{deg} deg is outside the limits [{}, {}] deg",
                                    l.lower_rad.to_degrees(),
                                    l.upper_rad.to_degrees()
                                ),
                            ));
                        }
                    }
                    home.insert(j.name.clone(), q);
                }
                match (j.kp_nm_per_rad, j.kv_nms_per_rad) {
                    (None, None) => {}
                    (kp, kv) => {
                        let kp = c.required(&f("kp_nm_per_rad"), kp)?;
                        let kv = c.required(&f("kv_nms_per_rad"), kv)?;
                        c.non_negative(&f("kp_nm_per_rad"), kp)?;
                        c.non_negative(&f("kv_nms_per_rad"), kv)?;
                        servos.insert(
                            j.name.clone(),
                            ServoGains {
                                kp_nm_per_rad: kp,
                                kv_nms_per_rad: kv,
                            },
                        );
                    }
                }
                (axis, limits)
            } else {
                let why = "on a fixed joint";
                c.absent(&f("axis"), &j.axis, why)?;
                for (field, v) in [
                    ("lower_rad", j.lower_rad),
                    ("upper_rad", j.upper_rad),
                    ("effort", j.effort),
                    ("velocity", j.velocity),
                    ("home_deg", j.home_deg),
                    ("kp_nm_per_rad", j.kp_nm_per_rad),
                    ("kv_nms_per_rad", j.kv_nms_per_rad),
                ] {
                    c.absent(&f(field), &v, why)?;
                }
                (Vector3::x(), None)
            };
            specs.push(JointSpec {
                name: j.name.clone(),
                kind: j.kind,
                parent: j.parent.clone(),
                child: j.child.clone(),
                origin: pose(j.xyz_m, j.rpy_rad),
                axis,
                limits,
                damping: j.damping,
            });
        }
        let mut robot =
            Robot::from_parts(&self.name, links, specs).map_err(|e| c.fail("joints", e))?;
        let frame = |field: String, name: &str| {
            robot
                .link_index(name)
                .map(|_| ())
                .map_err(|_| c.fail(&field, format!("'{name}' is not a link of the description")))
        };
        for (k, n) in self.jets.iter().enumerate() {
            frame(format!("jets[{k}]"), n)?;
        }
        for (k, n) in self.soles.iter().enumerate() {
            frame(format!("soles[{k}]"), n)?;
        }
        if !self.base_frame.is_empty() {
            frame("base_frame".into(), &self.base_frame)?;
        }
        robot.jets = self.jets.clone();
        robot.soles = self.soles.clone();
        robot.base_frame = self.base_frame.clone();
        robot.home_posture = home;
        robot.servos = servos;
        Ok(robot)
    }

    fn link(&self, c: &Check, k: usize, l: &LinkDesc, base_dir: &Path) -> Result<Link, ModelError> {
        let f = |field: &str| format!("links[{k}] ({}).{field}", l.name);
        if l.name.trim().is_empty() {
            return Err(c.fail(&format!("links[{k}].name"), "must not be empty"));
        }
        c.non_negative(&f("mass_kg"), l.mass_kg)?;
        c.finite(&f("com_m"), &l.com_m)?;
        c.finite(&f("inertia_kgm2"), &l.inertia_kgm2)?;
        let [ixx, iyy, izz, ixy, ixz, iyz] = l.inertia_kgm2;
        let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let eig = SymmetricEigen::new(tensor).eigenvalues;
        let scale = tensor.abs().max().max(1e-30);
        // A physical tensor is positive semi-definite with principal moments obeying the
        // triangle inequality; 1e-9 relative slack absorbs rounding of written values.
        if eig.min() < -1e-9 * scale {
            return Err(c.fail(
                &f("inertia_kgm2"),
                format!("not positive semi-definite (principal moments {eig:?})"),
            ));
        }
        let (a, b, cc) = (eig[0], eig[1], eig[2]);
        if a + b < cc - 1e-9 * scale || a + cc < b - 1e-9 * scale || b + cc < a - 1e-9 * scale {
            return Err(c.fail(
                &f("inertia_kgm2"),
                format!("principal moments {eig:?} violate the triangle inequality"),
            ));
        }
        let mut visuals = Vec::with_capacity(l.visuals.len());
        for (vk, v) in l.visuals.iter().enumerate() {
            let fv = |field: &str| format!("links[{k}] ({}).visuals[{vk}].{field}", l.name);
            visuals.push(visual(c, v, &fv, base_dir)?);
        }
        Ok(Link {
            name: l.name.clone(),
            inertial: Inertial {
                mass_kg: l.mass_kg,
                com_m: Vector3::from(l.com_m),
                inertia_kgm2: tensor,
            },
            visuals,
        })
    }
}

fn visual(
    c: &Check,
    v: &VisualDesc,
    f: &dyn Fn(&str) -> String,
    base_dir: &Path,
) -> Result<Visual, ModelError> {
    c.finite(&f("xyz_m"), &v.xyz_m)?;
    c.finite(&f("rpy_rad"), &v.rpy_rad)?;
    let rgba = v.rgba.unwrap_or(DEFAULT_RGBA);
    if rgba.iter().any(|x| !(0.0..=1.0).contains(x)) {
        return Err(c.fail(&f("rgba"), format!("{rgba:?} must lie in [0, 1]")));
    }
    // Fields that belong to other shapes are rejected so that typos do not pass silently.
    let used: &[&str] = match v.shape {
        Shape::Box => &["size_m"],
        Shape::Cylinder | Shape::Capsule => &["radius_m", "length_m"],
        Shape::Sphere => &["radius_m"],
        Shape::Frustum => &["radius_bottom_m", "radius_top_m", "length_m"],
        Shape::Mesh => &["path", "scale", "stretches"],
    };
    let present = [
        ("size_m", v.size_m.is_some()),
        ("radius_m", v.radius_m.is_some()),
        ("radius_bottom_m", v.radius_bottom_m.is_some()),
        ("radius_top_m", v.radius_top_m.is_some()),
        ("length_m", v.length_m.is_some()),
        ("path", v.path.is_some()),
        ("scale", v.scale.is_some()),
        ("stretches", !v.stretches.is_empty()),
    ];
    if let Some((field, _)) = present.iter().find(|(n, p)| *p && !used.contains(n)) {
        return Err(c.fail(&f(field), format!("not used by shape {:?}", v.shape)));
    }
    let geometry = match v.shape {
        Shape::Box => {
            let s = c.required(&f("size_m"), v.size_m)?;
            for x in s {
                c.positive(&f("size_m"), x)?;
            }
            Geometry::Box { size_m: s.into() }
        }
        Shape::Cylinder | Shape::Capsule => {
            let r = c.required(&f("radius_m"), v.radius_m)?;
            let len = c.required(&f("length_m"), v.length_m)?;
            c.positive(&f("radius_m"), r)?;
            if v.shape == Shape::Cylinder {
                c.positive(&f("length_m"), len)?;
                Geometry::Cylinder {
                    radius_m: r,
                    length_m: len,
                }
            } else {
                c.non_negative(&f("length_m"), len)?;
                Geometry::Capsule {
                    radius_m: r,
                    length_m: len,
                }
            }
        }
        Shape::Sphere => {
            let r = c.required(&f("radius_m"), v.radius_m)?;
            c.positive(&f("radius_m"), r)?;
            Geometry::Sphere { radius_m: r }
        }
        Shape::Frustum => {
            let rb = c.required(&f("radius_bottom_m"), v.radius_bottom_m)?;
            let rt = c.required(&f("radius_top_m"), v.radius_top_m)?;
            let len = c.required(&f("length_m"), v.length_m)?;
            c.non_negative(&f("radius_bottom_m"), rb)?;
            c.non_negative(&f("radius_top_m"), rt)?;
            c.positive(&f("length_m"), len)?;
            if rb == 0.0 && rt == 0.0 {
                return Err(c.fail(&f("radius_bottom_m"), "both radii are zero"));
            }
            Geometry::Frustum {
                radius_bottom_m: rb,
                radius_top_m: rt,
                length_m: len,
            }
        }
        Shape::Mesh => {
            let path = v
                .path
                .as_ref()
                .ok_or_else(|| c.fail(&f("path"), "missing (required by shape mesh)"))?;
            let scale = v.scale.unwrap_or([1.0; 3]);
            if scale.iter().any(|s| !s.is_finite() || *s == 0.0) {
                return Err(c.fail(
                    &f("scale"),
                    format!("{scale:?} must be finite and non-zero"),
                ));
            }
            let mut stretches = Vec::with_capacity(v.stretches.len());
            for (sk, s) in v.stretches.iter().enumerate() {
                let field = f(&format!("stretches[{sk}]"));
                c.finite(&field, &s.plane_point_m)?;
                c.finite(&field, &s.plane_normal)?;
                c.finite(&field, &s.displacement_m)?;
                stretches.push(MeshStretch {
                    plane_point_m: s.plane_point_m.into(),
                    plane_normal: s.plane_normal.into(),
                    displacement_m: s.displacement_m.into(),
                });
            }
            let p = PathBuf::from(path);
            Geometry::Mesh {
                path: if p.is_absolute() { p } else { base_dir.join(p) },
                scale: scale.into(),
                stretches,
            }
        }
    };
    Ok(Visual {
        origin: pose(v.xyz_m, v.rpy_rad),
        geometry,
        rgba,
    })
}
