//! COLLADA (`.dae`) meshes, read the way ROS viewers (rviz) place them in a URDF link frame:
//! every `<instance_geometry>` of the document's visual scene, moved by its chain of node
//! transforms and scaled by the asset's `<unit meter=…>`. `<up_axis>` is read but not applied:
//! rviz drops that rotation as well, since robot CAD exports write the geometry in the link's own
//! (z-up) frame whatever the tag says.
//!
//! The geometry itself (sources, accessors, `<triangles>`/`<polylist>`/`<polygons>`/strips/fans)
//! is parsed by `mesh-loader`. Its 0.1.13 scene pass multiplies a node chain in reverse order
//! (innermost node last) and so also scales by the unit before translating: a millimetre file's
//! node translations stay in millimetres. So the scene graph is walked here, and mesh-loader is
//! given the document without its scene.

use std::cell::Cell;
use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Once;

use nalgebra::{Matrix4, Point3, Rotation3, Unit, Vector3};
use roxmltree::{Document, Node};

use crate::error::ModelError;
use crate::mesh::TriMesh;

/// Deepest `<instance_node>` nesting followed (a guard against reference cycles).
const MAX_NODE_DEPTH: usize = 64;

/// One placed copy of a geometry: its id and the transform into the file's (unit-scaled) frame.
struct Instance {
    geometry: String,
    transform: Matrix4<f64>,
}

/// Reads a COLLADA file into one triangle mesh in metres (the unit applied), coincident
/// corners welded so that the topology is that of the surface.
pub fn read_dae(path: &Path) -> Result<TriMesh, ModelError> {
    let text = std::fs::read(path).map_err(|cause| ModelError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let err = |message: String| ModelError::Mesh {
        path: path.to_path_buf(),
        message,
    };
    let text = String::from_utf8(text).map_err(|_| err("not UTF-8 text".into()))?;
    let mesh = parse_dae(&text).map_err(err)?;
    mesh.check(path)?;
    Ok(mesh)
}

/// Parses COLLADA text; errors are messages for the caller to attach the file name to.
pub fn parse_dae(text: &str) -> Result<TriMesh, String> {
    let doc = Document::parse(text).map_err(|e| format!("not XML: {e}"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "COLLADA" {
        return Err(format!(
            "root element is <{}>, not <COLLADA>",
            root.tag_name().name()
        ));
    }
    let unit = unit_meter(root)?;
    let instances = scene_instances(&doc, root)?;
    let geometries = parse_geometries(text, root)?;
    let scale = Matrix4::new_scaling(unit);

    let mut welder = Welder::default();
    for instance in &instances {
        let Some(triangles) = geometries.get(instance.geometry.as_str()) else {
            return Err(format!(
                "the scene instances geometry '#{}', which <library_geometries> does not hold",
                instance.geometry
            ));
        };
        welder.add(triangles, &(scale * instance.transform));
    }
    let mesh = welder.mesh;
    if mesh.triangles.is_empty() {
        return Err("the scene holds no triangles".into());
    }
    Ok(mesh)
}

/// `<asset><unit meter=…>`: metres per file unit (COLLADA's default is 1).
fn unit_meter(root: Node) -> Result<f64, String> {
    let unit = child(root, "asset")
        .and_then(|asset| child(asset, "unit"))
        .and_then(|unit| unit.attribute("meter"));
    let Some(text) = unit else {
        return Ok(1.0);
    };
    // Some exporters write the decimal comma of their locale.
    match text.trim().replace(',', ".").parse::<f64>() {
        Ok(m) if m.is_finite() && m > 0.0 => Ok(m),
        _ => Err(format!(
            "<unit meter=\"{text}\"> is not a positive number of metres"
        )),
    }
}

/// Every geometry instance of the scene with its transform. Without a visual scene (a bare
/// geometry library) each geometry is taken once, untransformed.
fn scene_instances(doc: &Document, root: Node) -> Result<Vec<Instance>, String> {
    let Some(scene) = visual_scene(root)? else {
        let library = child(root, "library_geometries");
        return Ok(library
            .into_iter()
            .flat_map(|l| l.children().filter(|n| n.has_tag_name("geometry")))
            .filter_map(|g| g.attribute("id"))
            .map(|id| Instance {
                geometry: id.to_string(),
                transform: Matrix4::identity(),
            })
            .collect());
    };
    let mut out = Vec::new();
    for node in scene.children().filter(|n| n.has_tag_name("node")) {
        walk_node(doc, node, &Matrix4::identity(), 0, &mut out)?;
    }
    Ok(out)
}

/// The visual scene `<scene><instance_visual_scene url>` names, else the only one there is.
fn visual_scene<'a, 'i>(root: Node<'a, 'i>) -> Result<Option<Node<'a, 'i>>, String> {
    let scenes: Vec<Node> = child(root, "library_visual_scenes")
        .into_iter()
        .flat_map(|l| l.children().filter(|n| n.has_tag_name("visual_scene")))
        .collect();
    let url = child(root, "scene")
        .and_then(|s| child(s, "instance_visual_scene"))
        .and_then(|i| i.attribute("url"));
    match url {
        Some(url) => {
            let id = local_id(url)?;
            scenes
                .iter()
                .find(|s| s.attribute("id") == Some(id))
                .copied()
                .map(Some)
                .ok_or_else(|| {
                    format!("<instance_visual_scene url=\"{url}\"> names no visual scene")
                })
        }
        None if scenes.len() <= 1 => Ok(scenes.first().copied()),
        None => Err("several visual scenes and no <scene> saying which one to show".into()),
    }
}

/// Collects the geometry instances under `node`, whose parent frame is `parent`.
fn walk_node(
    doc: &Document,
    node: Node,
    parent: &Matrix4<f64>,
    depth: usize,
    out: &mut Vec<Instance>,
) -> Result<(), String> {
    if depth > MAX_NODE_DEPTH {
        return Err(format!(
            "nodes nest deeper than {MAX_NODE_DEPTH} (an <instance_node> cycle?)"
        ));
    }
    // A node's transform elements compose left to right: the last one acts first on a point.
    let mut frame = *parent;
    for element in node.children().filter(Node::is_element) {
        if let Some(local) = transform_element(element)? {
            frame *= local;
        }
    }
    for element in node.children().filter(Node::is_element) {
        match element.tag_name().name() {
            "instance_geometry" => {
                let url = element
                    .attribute("url")
                    .ok_or("<instance_geometry> without url")?;
                out.push(Instance {
                    geometry: local_id(url)?.to_string(),
                    transform: frame,
                });
            }
            "node" => walk_node(doc, element, &frame, depth + 1, out)?,
            "instance_node" => {
                let url = element
                    .attribute("url")
                    .ok_or("<instance_node> without url")?;
                let id = local_id(url)?;
                let target = doc
                    .descendants()
                    .find(|n| n.has_tag_name("node") && n.attribute("id") == Some(id))
                    .ok_or_else(|| format!("<instance_node url=\"{url}\"> names no node"))?;
                walk_node(doc, target, &frame, depth + 1, out)?;
            }
            "instance_controller" => {
                return Err(
                    "skinned geometry (<instance_controller>) is not supported; export the mesh \
                     without its armature"
                        .into(),
                );
            }
            _ => {}
        }
    }
    Ok(())
}

/// The matrix of one transform element (None for any other child of a node).
fn transform_element(element: Node) -> Result<Option<Matrix4<f64>>, String> {
    let name = element.tag_name().name();
    let numbers = |n: usize| -> Result<Vec<f64>, String> {
        let text = element.text().unwrap_or("");
        let values: Vec<f64> = text
            .split_whitespace()
            .map(str::parse::<f64>)
            .collect::<Result<_, _>>()
            .map_err(|_| format!("<{name}> holds \"{}\", not numbers", text.trim()))?;
        if values.len() != n || values.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "<{name}> needs {n} finite numbers, has \"{}\"",
                text.trim()
            ));
        }
        Ok(values)
    };
    Ok(Some(match name {
        "translate" => {
            let t = numbers(3)?;
            Matrix4::new_translation(&Vector3::new(t[0], t[1], t[2]))
        }
        "rotate" => {
            let r = numbers(4)?;
            let axis = Vector3::new(r[0], r[1], r[2]);
            if axis.norm() == 0.0 {
                return Err("<rotate> has a zero axis".into());
            }
            Rotation3::from_axis_angle(&Unit::new_normalize(axis), r[3].to_radians())
                .to_homogeneous()
        }
        "scale" => {
            let s = numbers(3)?;
            Matrix4::new_nonuniform_scaling(&Vector3::new(s[0], s[1], s[2]))
        }
        // COLLADA writes matrices row by row.
        "matrix" => Matrix4::from_row_slice(&numbers(16)?),
        "lookat" | "skew" => {
            return Err(format!("<{name}> node transforms are not supported"));
        }
        _ => return Ok(None),
    }))
}

/// The triangles of every geometry, by id, in the geometry's own coordinates (mesh-loader on the
/// document without its scene, so that it applies no transform of its own).
fn parse_geometries(
    text: &str,
    root: Node,
) -> Result<HashMap<String, Vec<[Point3<f64>; 3]>>, String> {
    let mut geometry_only = String::with_capacity(text.len());
    let mut kept = 0;
    for element in root
        .children()
        .filter(|n| n.has_tag_name("library_visual_scenes") || n.has_tag_name("scene"))
    {
        let range = element.range();
        geometry_only.push_str(&text[kept..range.start]);
        kept = range.end;
    }
    geometry_only.push_str(&text[kept..]);

    // mesh-loader indexes its arrays without bounds checks in places: a malformed file (an
    // index past its source) panics inside it, which must come back as this file's error.
    let parsed = quietly_catching(|| mesh_loader::collada::from_str(&geometry_only));
    let scene = match parsed {
        Ok(Ok(scene)) => scene,
        Ok(Err(e)) => return Err(e.to_string()),
        Err(panic) => {
            let detail = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("no detail");
            return Err(format!("inconsistent geometry data ({detail})"));
        }
    };
    let mut out = HashMap::new();
    for mesh in scene.meshes {
        let corner = |i: u32| -> Result<Point3<f64>, String> {
            let v = mesh
                .vertices
                .get(i as usize)
                .ok_or_else(|| format!("geometry '{}' indexes a missing vertex {i}", mesh.name))?;
            Ok(Point3::new(v[0] as f64, v[1] as f64, v[2] as f64))
        };
        let triangles = mesh
            .faces
            .iter()
            .map(|f| Ok([corner(f[0])?, corner(f[1])?, corner(f[2])?]))
            .collect::<Result<Vec<_>, String>>()?;
        out.insert(mesh.name.clone(), triangles);
    }
    Ok(out)
}

thread_local! {
    /// Set while this thread runs the COLLADA parser: its panics are reported as errors.
    static PARSING: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, turning a panic into `Err(payload)` without the panic message on stderr (a user's
/// malformed file is an error, not a crash report). Panics of other threads, or of this one
/// outside `f`, still go to the previous hook.
fn quietly_catching<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !PARSING.with(Cell::get) {
                previous(info);
            }
        }));
    });
    PARSING.with(|p| p.set(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    PARSING.with(|p| p.set(false));
    result
}

/// Builds an indexed mesh from placed triangles, merging corners at the same position.
#[derive(Default)]
struct Welder {
    mesh: TriMesh,
    index_of: HashMap<[u64; 3], u32>,
}

impl Welder {
    fn add(&mut self, triangles: &[[Point3<f64>; 3]], transform: &Matrix4<f64>) {
        // A mirroring transform turns the winding inside out: swap two corners to keep it outward.
        let mirrored = transform.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
        for t in triangles {
            let mut ids = t.map(|p| self.vertex(transform.transform_point(&p).coords));
            if mirrored {
                ids.swap(1, 2);
            }
            self.mesh.triangles.push(ids);
        }
    }

    fn vertex(&mut self, v: Vector3<f64>) -> u32 {
        let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let next = self.mesh.vertices.len() as u32;
        let id = *self.index_of.entry(key).or_insert(next);
        if id == next {
            self.mesh.vertices.push(v);
        }
        id
    }
}

/// The first child element with this tag name.
fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(name))
}

/// The id of a same-document URL (`#id`).
fn local_id(url: &str) -> Result<&str, String> {
    url.strip_prefix('#')
        .ok_or_else(|| format!("reference \"{url}\" points outside the file (only #id is read)"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use jc_testkit::dae_document;

    /// A closed outward cube [0, 10]³ (file units) as positions and triangles.
    fn cube() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut positions = Vec::new();
        for k in 0..8u32 {
            let bit = |b: u32| if k & (1 << b) != 0 { 10.0 } else { 0.0 };
            positions.push([bit(0), bit(1), bit(2)]);
        }
        // Corner k has x = bit 0, y = bit 1, z = bit 2; faces wound outward.
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3], // z = 0
            [4, 5, 6],
            [5, 7, 6], // z = 10
            [0, 1, 4],
            [1, 5, 4], // y = 0
            [2, 6, 3],
            [3, 6, 7], // y = 10
            [0, 4, 2],
            [2, 4, 6], // x = 0
            [1, 3, 5],
            [3, 7, 5], // x = 10
        ];
        (positions, triangles)
    }

    /// A quarter turn about z, then 50 units up, row by row.
    const TURN_AND_LIFT: [f64; 16] = [
        0.0, -1.0, 0.0, 0.0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 50.0, //
        0.0, 0.0, 0.0, 1.0,
    ];

    fn assert_bounds(mesh: &TriMesh, min: [f64; 3], max: [f64; 3]) {
        let b = mesh.bounding_box().unwrap();
        // Positions pass through f32 in the parser; the rest is f64: 1e-12 m on 0.1 m.
        assert!(
            (b.min - Vector3::from(min)).norm() < 1e-12
                && (b.max - Vector3::from(max)).norm() < 1e-12,
            "bounds {:?} .. {:?}",
            b.min,
            b.max
        );
    }

    #[test]
    fn nested_nodes_and_the_unit_place_the_part_in_metres() {
        let (p, t) = cube();
        let text = dae_document(&p, &t, 0.001, [100.0, 0.0, 0.0], TURN_AND_LIFT);
        let mesh = parse_dae(&text).unwrap();
        // Point x ↦ 0.001 · (parent · node · x): the turned cube spans x ∈ [-10, 0] before the
        // parent's +100, and z ∈ [50, 60]. (Composing the other way round, as mesh-loader's own
        // scene pass does, leaves the 100 and 50 unscaled: the part lands 100 m away.)
        assert_bounds(&mesh, [0.09, 0.0, 0.05], [0.1, 0.01, 0.06]);
        // Welded back to the cube's 8 corners: closed, 1 cm³, outward.
        assert_eq!((mesh.vertices.len(), mesh.triangles.len()), (8, 12));
        assert!(mesh.is_closed());
        assert!((mesh.volume_m3() - 1e-6).abs() < 1e-18);
    }

    #[test]
    fn up_axis_is_not_applied_and_the_unit_defaults_to_metres() {
        let (p, t) = cube();
        let text = dae_document(&p, &t, 0.001, [100.0, 0.0, 0.0], TURN_AND_LIFT);
        // Y_UP instead of Z_UP: the same placement (rviz keeps the geometry in the link frame).
        let y_up = parse_dae(&text.replace("<up_axis>Z_UP", "<up_axis>Y_UP")).unwrap();
        assert_bounds(&y_up, [0.09, 0.0, 0.05], [0.1, 0.01, 0.06]);
        // A locale's decimal comma reads as the same unit.
        let comma = parse_dae(&text.replace(r#"meter="1e-3""#, r#"meter="0,001""#)).unwrap();
        assert_bounds(&comma, [0.09, 0.0, 0.05], [0.1, 0.01, 0.06]);
        // No <unit>: file units are metres.
        let no_unit = text.replace(r#"<unit name="file unit" meter="1e-3"/>"#, "");
        assert_ne!(no_unit, text, "the document spells the unit as expected");
        assert_bounds(
            &parse_dae(&no_unit).unwrap(),
            [90.0, 0.0, 50.0],
            [100.0, 10.0, 60.0],
        );
    }

    #[test]
    fn a_mirroring_node_keeps_the_mesh_outward() {
        let (p, t) = cube();
        let mirror = [
            -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let mesh = parse_dae(&dae_document(&p, &t, 0.01, [0.0; 3], mirror)).unwrap();
        assert_bounds(&mesh, [-0.1, 0.0, 0.0], [0.0, 0.1, 0.1]);
        // 10 cm cube, still positive after the mirror (winding flipped with it).
        assert!(
            (mesh.volume_m3() - 1e-3).abs() < 1e-15,
            "{}",
            mesh.volume_m3()
        );
    }

    #[test]
    fn malformed_files_are_errors_naming_the_file() {
        let (p, t) = cube();
        let good = dae_document(&p, &t, 0.001, [0.0; 3], TURN_AND_LIFT);
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            (
                "truncated.dae",
                good[..good.len() / 2].to_string(),
                "not XML",
            ),
            (
                "index.dae",
                good.replace("<p>0 2 1", "<p>0 2 99"),
                "inconsistent geometry",
            ),
            (
                "unit.dae",
                good.replace(r#"meter="1e-3""#, r#"meter="-1""#),
                "unit meter",
            ),
            (
                "url.dae",
                good.replace(r##"url="#part-mesh""##, r##"url="#other""##),
                "'#other'",
            ),
            (
                "rotate.dae",
                good.replace("<matrix>", "<rotate>0 0 1</rotate><matrix>"),
                "<rotate>",
            ),
            (
                "empty.dae",
                dae_document(&p, &[], 0.001, [0.0; 3], TURN_AND_LIFT),
                "no triangles",
            ),
            ("html.dae", "<html/>".to_string(), "not <COLLADA>"),
        ];
        for (name, text, expected) in cases {
            let path = dir.path().join(name);
            std::fs::write(&path, text).unwrap();
            let e = TriMesh::read(&path).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(expected), "{name}: {e}");
        }
        // And the good one reads.
        let path = dir.path().join("good.dae");
        std::fs::write(&path, &good).unwrap();
        assert_eq!(TriMesh::read(&path).unwrap().triangles.len(), 12);
    }
}
