//! The 8 design parameters applied to a robot: a small serde spec (TOML) names the joints whose
//! origins move or turn, the links that stretch (visuals and an added aluminium prism), and the
//! section data of the screening. [`Variation`] resolves a spec against a base robot once; its
//! [`Variation::realise`] builds any design's robot, and its cheap per-design pieces
//! ([`Variation::joint_origins`], [`TrackedPoint`]) serve the screening of thousands of designs.
//!
//! Spec format (see `models/ironcub-mk3/variation.toml`, whose comments document every choice):
//! `density_kg_m3`; `[[side]] tag, mirror`; one `[[parameter]] name` per entry of
//! [`PARAMETERS`], each with `[[parameter.translate]] joints, frame, direction`,
//! `[[parameter.rotate]] joints, frame, axis, pivot` and `[[parameter.stretch]] link, point_mm,
//! normal, direction, area_mm2`; `[screening]` with `[[screening.cantilever]]` and
//! `[[screening.capsule]]`. `{s}` in a name expands to each side's tag; vectors are written for
//! the first (unmirrored) side and the mirrored side negates their y component (and rotation
//! angles).

mod spec;
mod visual;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::params::{DesignParams, PARAMETERS};
use crate::robot::{JointKind, Robot};

pub use spec::*;
use visual::stretch_visual;

/// Relative pose of a link with respect to another through fixed joints only: the joints to
/// invert going up from the first link, then those to compose going down to the second.
#[derive(Debug, Clone, PartialEq)]
struct FixedPath {
    up: Vec<usize>,
    down: Vec<usize>,
}

impl FixedPath {
    /// Pose of `to` in `from` with the given joint origins.
    fn pose(&self, origins: &[Isometry3<f64>]) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for &j in &self.up {
            t *= origins[j].inverse();
        }
        for &j in &self.down {
            t *= origins[j];
        }
        t
    }
}

/// Joints from link `a` up to the root (the joint whose child is each link on the way).
fn chain_to_root(robot: &Robot, mut link: usize) -> Vec<usize> {
    let mut chain = Vec::new();
    while link != 0 {
        let j = link - 1;
        chain.push(j);
        link = robot.joints[j].parent;
    }
    chain
}

fn fixed_path(robot: &Robot, from: usize, to: usize) -> Result<FixedPath, String> {
    let mut up = chain_to_root(robot, from);
    let mut down = chain_to_root(robot, to);
    // Drop the common part above the lowest common ancestor.
    while let (Some(a), Some(b)) = (up.last(), down.last()) {
        if a != b {
            break;
        }
        up.pop();
        down.pop();
    }
    down.reverse();
    for &j in up.iter().chain(&down) {
        if robot.joints[j].kind != JointKind::Fixed {
            return Err(format!(
                "'{}' and '{}' are joined through the revolute joint '{}' (only fixed joints allowed)",
                robot.links[from].name, robot.links[to].name, robot.joints[j].name
            ));
        }
    }
    Ok(FixedPath { up, down })
}

/// A resolved edit of one side.
#[derive(Debug, Clone, PartialEq)]
enum Op {
    /// Moves joint origins by value · direction (direction in the frame at the end of each path).
    Translate {
        joints: Vec<(usize, FixedPath)>,
        direction: Vector3<f64>,
    },
    /// Turns joint origins by sign · value about `axis` (frame) through the pivot's origin.
    Rotate {
        joints: Vec<(usize, FixedPath, FixedPath)>,
        axis: Vector3<f64>,
        sign: f64,
    },
    /// Stretches a link beyond a cut plane and adds the gap's prism.
    Stretch(StretchOp),
}

/// A resolved stretch of one link (link frame, SI units).
#[derive(Debug, Clone, PartialEq)]
struct StretchOp {
    link: usize,
    point_m: Vector3<f64>,
    normal: Unit<Vector3<f64>>,
    direction: Vector3<f64>,
    area_m2: f64,
}

/// A spec resolved against a base robot: realises designs, or just their joint origins.
#[derive(Debug, Clone)]
pub struct Variation {
    base: Robot,
    density_kg_m3: f64,
    /// Edits per parameter, in `PARAMETERS` order.
    ops: Vec<Vec<Op>>,
}

/// A point fixed in a link that follows the link's stretches (for screening geometry).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedPoint {
    pub link: usize,
    pub nominal_m: Vector3<f64>,
    /// (parameter index, displacement per SI unit of that parameter).
    moves: Vec<(usize, Vector3<f64>)>,
}

impl TrackedPoint {
    /// The point in its link frame for parameter values in SI units (see [`Variation::si_values`]).
    pub fn at(&self, si: &[f64; 8]) -> Vector3<f64> {
        let mut p = self.nominal_m;
        for (k, d) in &self.moves {
            p += d * si[*k];
        }
        p
    }
}

fn vec3_checked(v: [f64; 3], what: &str, context: &str) -> Result<Vector3<f64>, ModelError> {
    let v = Vector3::from(v);
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(spec_err(context, format!("{what} {v:?} must be finite")))
    }
}

fn spec_err(context: &str, message: String) -> ModelError {
    ModelError::Variation {
        context: context.to_string(),
        message,
    }
}

fn unit_checked(
    v: Vector3<f64>,
    what: &str,
    context: &str,
) -> Result<Unit<Vector3<f64>>, ModelError> {
    let n = v.norm();
    if n > 1e-12 && n.is_finite() {
        Ok(Unit::new_normalize(v))
    } else {
        Err(spec_err(
            context,
            format!("{what} {:?} must be a non-zero vector", [v.x, v.y, v.z]),
        ))
    }
}

/// Index of a link by name, or an error naming the spec entry.
pub fn resolve_link(robot: &Robot, name: &str, context: &str) -> Result<usize, ModelError> {
    robot.link_index(name).map_err(|_| {
        spec_err(
            context,
            format!("robot '{}' has no link or frame '{name}'", robot.name),
        )
    })
}

fn resolve_joint(robot: &Robot, name: &str, context: &str) -> Result<usize, ModelError> {
    robot.joint_index(name).map_err(|_| {
        spec_err(
            context,
            format!("robot '{}' has no joint '{name}'", robot.name),
        )
    })
}

impl Variation {
    /// Resolves `spec` against `base`: checks every parameter, name, unit, vector and frame path.
    pub fn new(base: &Robot, spec: &VariationSpec) -> Result<Self, ModelError> {
        if !(spec.density_kg_m3 > 0.0 && spec.density_kg_m3.is_finite()) {
            return Err(spec_err(
                "density_kg_m3",
                format!("{} must be a positive number", spec.density_kg_m3),
            ));
        }
        if spec.sides.is_empty() {
            return Err(spec_err("side", "at least one side is needed".into()));
        }
        for (i, s) in spec.sides.iter().enumerate() {
            if s.tag.is_empty() || spec.sides[..i].iter().any(|o| o.tag == s.tag) {
                return Err(spec_err(
                    "side",
                    format!("tag '{}' is empty or repeated", s.tag),
                ));
            }
        }
        for p in &spec.parameters {
            if !PARAMETERS.iter().any(|q| q.name == p.name) {
                let names: Vec<&str> = PARAMETERS.iter().map(|q| q.name).collect();
                return Err(spec_err(
                    &format!("parameter '{}'", p.name),
                    format!("unknown parameter (expected one of {names:?})"),
                ));
            }
        }
        let mut ops = Vec::with_capacity(PARAMETERS.len());
        for param in &PARAMETERS {
            let entries: Vec<&ParameterEdits> = spec
                .parameters
                .iter()
                .filter(|p| p.name == param.name)
                .collect();
            let edits = match entries.as_slice() {
                [one] => *one,
                [] => {
                    return Err(spec_err(
                        &format!("parameter '{}'", param.name),
                        "missing (give an empty [[parameter]] entry for a parameter without edits)"
                            .into(),
                    ));
                }
                _ => {
                    return Err(spec_err(
                        &format!("parameter '{}'", param.name),
                        "given more than once".into(),
                    ));
                }
            };
            ops.push(resolve_parameter(base, spec, edits, param.unit)?);
        }
        Ok(Self {
            base: base.clone(),
            density_kg_m3: spec.density_kg_m3,
            ops,
        })
    }

    /// The base robot.
    pub fn base(&self) -> &Robot {
        &self.base
    }

    /// Validates the parameters (on the grid, in range) and converts them to SI (m, rad).
    pub fn si_values(params: &DesignParams) -> Result<[f64; 8], ModelError> {
        params.levels()?;
        let v = params.values();
        let mut si = [0.0; 8];
        for k in 0..8 {
            si[k] = match PARAMETERS[k].unit {
                "deg" => v[k].to_radians(),
                "mm" => v[k] * 1e-3,
                other => unreachable!("PARAMETERS units are deg or mm, not {other}"),
            };
        }
        Ok(si)
    }

    /// Writes every joint origin of the design into `origins` (resized to the joint count).
    pub fn joint_origins_into(&self, si: &[f64; 8], origins: &mut Vec<Isometry3<f64>>) {
        origins.clear();
        origins.extend(self.base.joints.iter().map(|j| j.origin));
        for (k, ops) in self.ops.iter().enumerate() {
            let value = si[k];
            if value == 0.0 {
                continue;
            }
            for op in ops {
                apply_joint_op(op, value, origins);
            }
        }
    }

    /// Every joint origin of a design (indexed like `base().joints`).
    pub fn joint_origins(&self, params: &DesignParams) -> Result<Vec<Isometry3<f64>>, ModelError> {
        let si = Self::si_values(params)?;
        let mut origins = Vec::with_capacity(self.base.joints.len());
        self.joint_origins_into(&si, &mut origins);
        Ok(origins)
    }

    /// Mass of the added structure (kg) for SI parameter values.
    pub fn added_mass_si(&self, si: &[f64; 8]) -> f64 {
        let mut mass = 0.0;
        for (k, ops) in self.ops.iter().enumerate() {
            for op in ops {
                if let Op::Stretch(s) = op {
                    mass += s.area_m2 * (s.direction * si[k]).norm() * self.density_kg_m3;
                }
            }
        }
        mass
    }

    /// Total mass of a design (kg): the base's plus the added structure.
    pub fn total_mass_kg(&self, params: &DesignParams) -> Result<f64, ModelError> {
        Ok(self.base.total_mass_kg() + self.added_mass_si(&Self::si_values(params)?))
    }

    /// A point fixed in `link` (link frame, m) that follows that link's stretches.
    pub fn track_point(&self, link: usize, point_m: Vector3<f64>) -> TrackedPoint {
        let mut moves = Vec::new();
        for (k, ops) in self.ops.iter().enumerate() {
            for op in ops {
                if let Op::Stretch(s) = op
                    && s.link == link
                    && s.normal.dot(&(point_m - s.point_m)) > 0.0
                {
                    moves.push((k, s.direction));
                }
            }
        }
        TrackedPoint {
            link,
            nominal_m: point_m,
            moves,
        }
    }

    /// The robot of a design: edited joint origins, added prisms, stretched visuals.
    pub fn realise(&self, params: &DesignParams) -> Result<Robot, ModelError> {
        let si = Self::si_values(params)?;
        let mut robot = self.base.clone();
        let mut origins = Vec::with_capacity(robot.joints.len());
        self.joint_origins_into(&si, &mut origins);
        for (joint, origin) in robot.joints.iter_mut().zip(&origins) {
            joint.origin = *origin;
        }
        for (k, ops) in self.ops.iter().enumerate() {
            if si[k] == 0.0 {
                continue;
            }
            for op in ops {
                if let Op::Stretch(s) = op {
                    let displacement = s.direction * si[k];
                    let link = &mut robot.links[s.link];
                    let prism = Inertial::bar(
                        &s.point_m,
                        &(s.point_m + displacement),
                        s.area_m2,
                        self.density_kg_m3,
                    );
                    link.inertial = link.inertial.combined(&prism);
                    for visual in &mut link.visuals {
                        stretch_visual(visual, &s.point_m, &s.normal, &displacement);
                    }
                }
            }
        }
        Ok(robot)
    }
}

/// Applies `spec` to `base` for one design (resolves the spec each call; reuse a [`Variation`]
/// for many designs).
pub fn apply(
    base: &Robot,
    spec: &VariationSpec,
    params: &DesignParams,
) -> Result<Robot, ModelError> {
    Variation::new(base, spec)?.realise(params)
}

fn resolve_parameter(
    base: &Robot,
    spec: &VariationSpec,
    edits: &ParameterEdits,
    unit: &str,
) -> Result<Vec<Op>, ModelError> {
    let is_angle = unit == "deg";
    let mut ops = Vec::new();
    for (i, t) in edits.translate.iter().enumerate() {
        let context = format!("parameter '{}' translate #{}", edits.name, i + 1);
        if is_angle {
            return Err(spec_err(
                &context,
                format!("{} is an angle; it can only rotate", edits.name),
            ));
        }
        let mut names: Vec<&str> = t.joints.iter().map(String::as_str).collect();
        names.push(&t.frame);
        let direction = vec3_checked(t.direction, "direction", &context)?;
        for side in spec.expansions(&names) {
            let frame = resolve_link(base, &side.name(&t.frame), &context)?;
            let mut joints = Vec::new();
            for j in &t.joints {
                let joint = resolve_joint(base, &side.name(j), &context)?;
                let path = fixed_path(base, base.joints[joint].parent, frame)
                    .map_err(|m| spec_err(&context, m))?;
                joints.push((joint, path));
            }
            ops.push(Op::Translate {
                joints,
                direction: side.vector(direction.into()),
            });
        }
    }
    for (i, r) in edits.rotate.iter().enumerate() {
        let context = format!("parameter '{}' rotate #{}", edits.name, i + 1);
        if !is_angle {
            return Err(spec_err(
                &context,
                format!("{} is a length; it cannot rotate", edits.name),
            ));
        }
        let mut names: Vec<&str> = r.joints.iter().map(String::as_str).collect();
        names.push(&r.frame);
        names.push(&r.pivot);
        let axis = unit_checked(vec3_checked(r.axis, "axis", &context)?, "axis", &context)?;
        for side in spec.expansions(&names) {
            let frame = resolve_link(base, &side.name(&r.frame), &context)?;
            let pivot = resolve_link(base, &side.name(&r.pivot), &context)?;
            let mut joints = Vec::new();
            for j in &r.joints {
                let joint = resolve_joint(base, &side.name(j), &context)?;
                let parent = base.joints[joint].parent;
                let frame_path =
                    fixed_path(base, parent, frame).map_err(|m| spec_err(&context, m))?;
                let pivot_path =
                    fixed_path(base, parent, pivot).map_err(|m| spec_err(&context, m))?;
                joints.push((joint, frame_path, pivot_path));
            }
            ops.push(Op::Rotate {
                joints,
                axis: side.vector(axis.into_inner().into()),
                sign: side.angle_sign(),
            });
        }
    }
    for (i, s) in edits.stretch.iter().enumerate() {
        let context = format!("parameter '{}' stretch #{}", edits.name, i + 1);
        if is_angle {
            return Err(spec_err(
                &context,
                format!("{} is an angle; it cannot stretch", edits.name),
            ));
        }
        if !(s.area_mm2 >= 0.0 && s.area_mm2.is_finite()) {
            return Err(spec_err(
                &context,
                format!("area_mm2 = {} must be a non-negative number", s.area_mm2),
            ));
        }
        let point = vec3_checked(s.point_mm, "point_mm", &context)? * 1e-3;
        let normal = unit_checked(
            vec3_checked(s.normal, "normal", &context)?,
            "normal",
            &context,
        )?;
        let direction = vec3_checked(s.direction, "direction", &context)?;
        for side in spec.expansions(&[s.link.as_str()]) {
            let link = resolve_link(base, &side.name(&s.link), &context)?;
            ops.push(Op::Stretch(StretchOp {
                link,
                point_m: side.vector(point.into()),
                normal: Unit::new_normalize(side.vector(normal.into_inner().into())),
                direction: side.vector(direction.into()),
                area_m2: s.area_mm2 * 1e-6,
            }));
        }
    }
    Ok(ops)
}

/// Applies one translate/rotate op (`value` in SI units) to the joint origins.
fn apply_joint_op(op: &Op, value: f64, origins: &mut [Isometry3<f64>]) {
    match op {
        Op::Translate { joints, direction } => {
            // Evaluate every frame before editing, so an entry moves its joints as one rigid set.
            let shifts: Vec<Vector3<f64>> = joints
                .iter()
                .map(|(_, path)| path.pose(origins).rotation * (direction * value))
                .collect();
            for ((joint, _), shift) in joints.iter().zip(shifts) {
                origins[*joint].translation.vector += shift;
            }
        }
        Op::Rotate { joints, axis, sign } => {
            let turns: Vec<(Vector3<f64>, UnitQuaternion<f64>)> = joints
                .iter()
                .map(|(_, frame, pivot)| {
                    let axis = frame.pose(origins).rotation * axis;
                    let q =
                        UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), sign * value);
                    (pivot.pose(origins).translation.vector, q)
                })
                .collect();
            for ((joint, _, _), (pivot, q)) in joints.iter().zip(turns) {
                let o = origins[*joint];
                let t = pivot + q * (o.translation.vector - pivot);
                origins[*joint] = Isometry3::from_parts(Translation3::from(t), q * o.rotation);
            }
        }
        Op::Stretch(_) => {}
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::robot::{Geometry, JointSpec, Link, Visual};

    #[test]
    fn embedded_spec_parses_with_all_parameters() {
        let spec = VariationSpec::ironcub_mk3();
        assert_eq!(spec.parameters.len(), 8);
        assert_eq!(spec.sides.len(), 2);
        assert!((spec.density_kg_m3 - 2810.0).abs() < 1e-12);
        assert_eq!(spec.screening.cantilevers.len(), 2);
    }

    /// A two-link robot: a massless root and a 1 kg box link on a fixed joint 1 m along x.
    fn toy(visual: Geometry, visual_origin: Isometry3<f64>) -> Robot {
        let link = |name: &str, inertial: Inertial, visuals: Vec<Visual>| Link {
            name: name.into(),
            inertial,
            visuals,
        };
        let body = Inertial::solid_box(1.0, Vector3::new(0.1, 0.1, 0.1));
        let links = vec![
            link("root", Inertial::zero(), vec![]),
            link(
                "arm",
                body,
                vec![Visual {
                    origin: visual_origin,
                    geometry: visual,
                    rgba: [1.0; 4],
                }],
            ),
            link("tip", Inertial::zero(), vec![]),
        ];
        let joint = |name: &str, parent: &str, child: &str, x: f64| JointSpec {
            name: name.into(),
            kind: JointKind::Fixed,
            parent: parent.into(),
            child: child.into(),
            origin: Isometry3::translation(x, 0.0, 0.0),
            axis: Vector3::z(),
            limits: None,
            damping: 0.0,
        };
        Robot::from_parts(
            "toy",
            links,
            vec![
                joint("j_arm", "root", "arm", 1.0),
                joint("j_tip", "arm", "tip", 0.3),
            ],
        )
        .unwrap()
    }

    /// A spec where `forearm_mm` moves the tip along arm +x and stretches `arm` at x = 0.1 m.
    fn toy_spec(area_mm2: f64) -> VariationSpec {
        let empty = |name: &str| ParameterEdits {
            name: name.into(),
            translate: vec![],
            rotate: vec![],
            stretch: vec![],
        };
        let mut parameters: Vec<ParameterEdits> =
            PARAMETERS.iter().map(|p| empty(p.name)).collect();
        parameters[3].translate.push(Translate {
            joints: vec!["j_tip".into()],
            frame: "arm".into(),
            direction: [1.0, 0.0, 0.0],
        });
        parameters[3].stretch.push(Stretch {
            link: "arm".into(),
            point_mm: [100.0, 0.0, 0.0],
            normal: [1.0, 0.0, 0.0],
            direction: [1.0, 0.0, 0.0],
            area_mm2,
        });
        VariationSpec {
            density_kg_m3: 2810.0,
            sides: vec![Side {
                tag: "l".into(),
                mirror: false,
            }],
            parameters,
            screening: ScreeningSpec {
                thrust_n: 250.0,
                allowable_mpa: 524.0,
                min_safety_factor: 10.0,
                min_clearance_mm: 10.0,
                cantilevers: vec![],
                capsules: vec![],
            },
        }
    }

    fn forearm(mm: f64) -> DesignParams {
        DesignParams {
            forearm_mm: mm,
            ..DesignParams::nominal()
        }
    }

    #[test]
    fn box_across_the_cut_grows_by_the_displacement() {
        // Box from x = 0 to 0.3 m in the arm frame, cut at 0.1 m: a 40 mm stretch along x
        // makes it 0.34 m long, centred 20 mm further out; y/z sizes unchanged.
        let robot = toy(
            Geometry::Box {
                size_m: Vector3::new(0.3, 0.05, 0.04),
            },
            Isometry3::translation(0.15, 0.0, 0.0),
        );
        let out = apply(&robot, &toy_spec(390.0), &forearm(40.0)).unwrap();
        let v = &out.links[1].visuals[0];
        let Geometry::Box { size_m } = v.geometry else {
            panic!("still a box")
        };
        assert!((size_m - Vector3::new(0.34, 0.05, 0.04)).norm() < 1e-15);
        assert!((v.origin.translation.vector - Vector3::new(0.17, 0.0, 0.0)).norm() < 1e-15);
        // The tip frame moved 40 mm; the prism (390 mm² × 40 mm × 2.81 g/cm³ = 43.836 g) was added
        // on the axis from x = 0.1 to 0.14 m: CoM = (1 kg · 0 + m · 0.12 m) / (1 kg + m).
        assert!((out.joints[1].origin.translation.x - 0.34).abs() < 1e-15);
        let m = 390e-6 * 0.04 * 2810.0;
        let inertial = out.links[1].inertial;
        assert!((inertial.mass_kg - (1.0 + m)).abs() < 1e-15);
        assert!((inertial.com_m.x - m * 0.12 / (1.0 + m)).abs() < 1e-15);
        let expected =
            Inertial::solid_box(1.0, Vector3::new(0.1, 0.1, 0.1)).combined(&Inertial::bar(
                &Vector3::new(0.1, 0.0, 0.0),
                &Vector3::new(0.14, 0.0, 0.0),
                390e-6,
                2810.0,
            ));
        assert!((inertial.inertia_kgm2 - expected.inertia_kgm2).norm() < 1e-15);
    }

    #[test]
    fn primitives_beyond_before_and_rotated_across_the_cut() {
        // Entirely beyond the cut (x from 0.2 to 0.3 m): moves by the displacement.
        let beyond = toy(
            Geometry::Cylinder {
                radius_m: 0.02,
                length_m: 0.1,
            },
            Isometry3::new(
                Vector3::new(0.25, 0.0, 0.0),
                Vector3::y() * std::f64::consts::FRAC_PI_2,
            ),
        );
        let out = apply(&beyond, &toy_spec(0.0), &forearm(40.0)).unwrap();
        assert!(
            (out.links[1].visuals[0].origin.translation.vector - Vector3::new(0.29, 0.0, 0.0))
                .norm()
                < 1e-15
        );
        assert_eq!(
            out.links[1].visuals[0].geometry,
            beyond.links[1].visuals[0].geometry
        );
        // Entirely before it: unchanged.
        let before = toy(
            Geometry::Sphere { radius_m: 0.05 },
            Isometry3::translation(0.0, 0.0, 0.0),
        );
        let out = apply(&before, &toy_spec(0.0), &forearm(40.0)).unwrap();
        assert_eq!(out.links[1].visuals[0], before.links[1].visuals[0]);
        // A cylinder lying along x (rotated z -> x) across the cut gets 40 mm longer.
        let across = toy(
            Geometry::Cylinder {
                radius_m: 0.02,
                length_m: 0.3,
            },
            Isometry3::new(
                Vector3::new(0.15, 0.0, 0.0),
                Vector3::y() * std::f64::consts::FRAC_PI_2,
            ),
        );
        let out = apply(&across, &toy_spec(0.0), &forearm(40.0)).unwrap();
        let Geometry::Cylinder { radius_m, length_m } = out.links[1].visuals[0].geometry else {
            panic!("cylinder")
        };
        assert!((length_m - 0.34).abs() < 1e-15 && (radius_m - 0.02).abs() < 1e-15);
        // A sphere across the cut becomes the capsule it sweeps.
        let sphere = toy(
            Geometry::Sphere { radius_m: 0.05 },
            Isometry3::translation(0.1, 0.0, 0.0),
        );
        let out = apply(&sphere, &toy_spec(0.0), &forearm(40.0)).unwrap();
        let v = &out.links[1].visuals[0];
        assert_eq!(
            v.geometry,
            Geometry::Capsule {
                radius_m: 0.05,
                length_m: 0.04
            }
        );
        assert!(((v.origin.rotation * Vector3::z()) - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn meshes_get_the_stretch_in_their_own_frame() {
        // Mesh visual placed 0.05 m along y and turned 90° about z: the link-frame plane
        // x = 0.1 m becomes mesh-frame y = -0.1 m (x_link = -y_mesh), the displacement -y.
        let origin = Isometry3::new(
            Vector3::new(0.0, 0.05, 0.0),
            Vector3::z() * std::f64::consts::FRAC_PI_2,
        );
        let mesh = Geometry::Mesh {
            path: "part.stl".into(),
            scale: Vector3::repeat(0.001),
            stretches: vec![],
        };
        let out = apply(&toy(mesh, origin), &toy_spec(390.0), &forearm(40.0)).unwrap();
        let Geometry::Mesh { stretches, .. } = &out.links[1].visuals[0].geometry else {
            panic!("mesh")
        };
        assert_eq!(stretches.len(), 1);
        let s = &stretches[0];
        assert!((s.plane_point_m - Vector3::new(-0.05, -0.1, 0.0)).norm() < 1e-15);
        assert!((s.plane_normal - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
        assert!((s.displacement_m - Vector3::new(0.0, -0.04, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn bad_specs_and_params_are_errors_naming_the_culprit() {
        let robot = toy(Geometry::Sphere { radius_m: 0.01 }, Isometry3::identity());
        let mut spec = toy_spec(390.0);
        spec.parameters[3].translate[0].joints = vec!["j_missing".into()];
        let e = Variation::new(&robot, &spec).unwrap_err().to_string();
        assert!(e.contains("forearm_mm") && e.contains("j_missing"), "{e}");

        let mut spec = toy_spec(390.0);
        spec.parameters.pop();
        let e = Variation::new(&robot, &spec).unwrap_err().to_string();
        assert!(e.contains("foot_mm") && e.contains("missing"), "{e}");

        let mut spec = toy_spec(390.0);
        let moved = spec.parameters[3].translate[0].clone();
        spec.parameters[0].translate.push(moved);
        let e = Variation::new(&robot, &spec).unwrap_err().to_string();
        assert!(e.contains("jet_angle_deg") && e.contains("angle"), "{e}");

        let mut spec = toy_spec(390.0);
        spec.parameters[3].stretch[0].normal = [0.0, 0.0, 0.0];
        let e = Variation::new(&robot, &spec).unwrap_err().to_string();
        assert!(e.contains("normal"), "{e}");

        let e = apply(&robot, &toy_spec(390.0), &forearm(12.0))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("forearm_mm") && e.contains("off the grid"),
            "{e}"
        );
        let e = apply(&robot, &toy_spec(390.0), &forearm(45.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("out of range"), "{e}");

        let e = VariationSpec::from_toml_str("density_kg_m3 = 'x'", Path::new("v.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("v.toml") && e.contains("density_kg_m3"), "{e}");
    }

    #[test]
    fn tracked_points_follow_the_stretch_only_beyond_the_cut() {
        let robot = toy(Geometry::Sphere { radius_m: 0.01 }, Isometry3::identity());
        let v = Variation::new(&robot, &toy_spec(390.0)).unwrap();
        let si = Variation::si_values(&forearm(40.0)).unwrap();
        let beyond = v.track_point(1, Vector3::new(0.2, 0.0, 0.0));
        let on_plane = v.track_point(1, Vector3::new(0.1, 0.0, 0.0));
        assert!((beyond.at(&si) - Vector3::new(0.24, 0.0, 0.0)).norm() < 1e-15);
        assert_eq!(on_plane.at(&si), Vector3::new(0.1, 0.0, 0.0));
        assert!((v.added_mass_si(&si) - 390e-6 * 0.04 * 2810.0).abs() < 1e-15);
    }
}
