//! three.js JSON objects (format 4.5, what `THREE.ObjectLoader` and meshcat's
//! `ExtensibleObjectLoader` parse) as MessagePack values: geometries, materials and the object
//! that ties them together, shaped like meshcat-python's `geometry.py` lowers them.

use jc_model::mesh::TriMesh;
use nalgebra::Isometry3;

use super::commands::column_major;
use super::msgpack::Value;

/// Identity matrix, column-major.
pub const IDENTITY: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

/// A three.js geometry with its uuid.
pub struct Geometry {
    pub uuid: String,
    pub json: Value,
}

/// A three.js material with its uuid.
pub struct Material {
    pub uuid: String,
    pub json: Value,
}

/// A typed-array attribute (`BufferAttribute` JSON) with `item_size` components per item.
fn attribute(array: Value, type_name: &str, item_size: i64) -> Value {
    Value::map([
        ("itemSize", Value::Int(item_size)),
        ("type", Value::str(type_name)),
        ("array", array),
        ("normalized", Value::Bool(false)),
    ])
}

/// An indexed triangle `BufferGeometry` (meshcat-python's `TriangularMeshGeometry`); the viewer
/// computes the vertex normals.
pub fn triangle_mesh(uuid: &str, mesh: &TriMesh) -> Geometry {
    let positions: Vec<f32> = mesh
        .vertices
        .iter()
        .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
        .collect();
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    Geometry {
        uuid: uuid.into(),
        json: Value::map([
            ("uuid", Value::str(uuid)),
            ("type", Value::str("BufferGeometry")),
            (
                "data",
                Value::map([
                    (
                        "attributes",
                        Value::map([(
                            "position",
                            attribute(Value::float32_array(&positions), "Float32Array", 3),
                        )]),
                    ),
                    (
                        "index",
                        attribute(Value::uint32_array(&indices), "Uint32Array", 3),
                    ),
                ]),
            ),
        ]),
    }
}

/// A polyline's points (`BufferGeometry` with positions only, drawn by a `Line` object).
pub fn points(uuid: &str, points: &[[f64; 3]]) -> Geometry {
    let positions: Vec<f32> = points.iter().flatten().map(|&x| x as f32).collect();
    Geometry {
        uuid: uuid.into(),
        json: Value::map([
            ("uuid", Value::str(uuid)),
            ("type", Value::str("BufferGeometry")),
            (
                "data",
                Value::map([(
                    "attributes",
                    Value::map([(
                        "position",
                        attribute(Value::float32_array(&positions), "Float32Array", 3),
                    )]),
                )]),
            ),
        ]),
    }
}

/// Format of a mesh file sent whole to the viewer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary or ASCII STL, sent as a `Uint8Array`.
    Stl,
    /// Wavefront OBJ text.
    Obj,
}

/// A mesh file the viewer parses itself (meshcat's `_meshfile_geometry`).
pub fn mesh_file(uuid: &str, format: MeshFormat, data: Vec<u8>) -> Geometry {
    let (name, payload) = match format {
        MeshFormat::Stl => ("stl", Value::uint8_array(data)),
        // OBJ is text; meshcat-python sends the file's contents as a string.
        MeshFormat::Obj => (
            "obj",
            Value::Str(String::from_utf8_lossy(&data).into_owned()),
        ),
    };
    Geometry {
        uuid: uuid.into(),
        json: Value::map([
            ("type", Value::str("_meshfile_geometry")),
            ("uuid", Value::str(uuid)),
            ("format", Value::str(name)),
            ("data", payload),
        ]),
    }
}

/// Material kinds used by the replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaterialKind {
    /// Lit surfaces (robot links).
    MeshPhong,
    /// Unlit surfaces (plumes, markers).
    MeshBasic,
    /// Lines (paths, trails).
    LineBasic,
}

impl MaterialKind {
    fn type_name(self) -> &'static str {
        match self {
            MaterialKind::MeshPhong => "MeshPhongMaterial",
            MaterialKind::MeshBasic => "MeshBasicMaterial",
            MaterialKind::LineBasic => "LineBasicMaterial",
        }
    }
}

/// The colour of an RGB triple in [0, 1] as three.js's 0xRRGGBB integer.
pub fn hex_colour(rgb: [f64; 3]) -> i64 {
    let channel = |c: f64| (c.clamp(0.0, 1.0) * 255.0).round() as i64;
    (channel(rgb[0]) << 16) | (channel(rgb[1]) << 8) | channel(rgb[2])
}

/// A material with meshcat-python's `GenericMaterial` fields: double-sided, transparent
/// exactly when `opacity < 1`.
pub fn material(
    uuid: &str,
    kind: MaterialKind,
    colour: i64,
    opacity: f64,
    linewidth: f64,
) -> Material {
    Material {
        uuid: uuid.into(),
        json: Value::map([
            ("uuid", Value::str(uuid)),
            ("type", Value::str(kind.type_name())),
            ("color", Value::Int(colour)),
            ("reflectivity", Value::F64(0.5)),
            ("side", Value::Int(2)),
            ("transparent", Value::Bool(opacity != 1.0)),
            ("opacity", Value::F64(opacity)),
            ("linewidth", Value::F64(linewidth)),
            ("wireframe", Value::Bool(false)),
            ("wireframeLinewidth", Value::F64(1.0)),
            ("vertexColors", Value::Int(0)),
        ]),
    }
}

/// Kind of a three.js object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectKind {
    Mesh,
    Line,
}

/// The three.js JSON scene of one object: its geometry and material, placed at `matrix`
/// (column-major) relative to its node — what `set_object` carries.
pub fn object(
    uuid: &str,
    kind: ObjectKind,
    geometry: Geometry,
    material: Material,
    matrix: [f64; 16],
) -> Value {
    let type_name = match kind {
        ObjectKind::Mesh => "Mesh",
        ObjectKind::Line => "Line",
    };
    Value::map([
        (
            "metadata",
            Value::map([("version", Value::F64(4.5)), ("type", Value::str("Object"))]),
        ),
        ("geometries", Value::Array(vec![geometry.json])),
        ("materials", Value::Array(vec![material.json])),
        (
            "object",
            Value::map([
                ("uuid", Value::str(uuid)),
                ("type", Value::str(type_name)),
                ("geometry", Value::str(geometry.uuid)),
                ("material", Value::str(material.uuid)),
                ("matrix", Value::f64s(matrix)),
            ]),
        ),
    ])
}

/// [`object`] placed at a pose.
pub fn object_at(
    uuid: &str,
    kind: ObjectKind,
    geometry: Geometry,
    material: Material,
    pose: &Isometry3<f64>,
) -> Value {
    object(uuid, kind, geometry, material, column_major(pose))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_pack_like_three_js_hex() {
        assert_eq!(hex_colour([1.0, 0.0, 0.0]), 0xff0000);
        assert_eq!(hex_colour([0.0, 0.5, 1.0]), 0x0080ff);
        assert_eq!(hex_colour([2.0, -1.0, 0.25]), 0xff0040);
    }
}
