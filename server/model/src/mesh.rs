//! Triangle meshes: STL/OBJ/DAE reading, binary STL writing, scaling, vertex stretches, bounding
//! boxes and the mass properties of closed meshes (divergence theorem).

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use crate::error::ModelError;
use crate::inertia::Inertial;
use crate::robot::MeshStretch;

/// An indexed triangle mesh; triangles wind counter-clockwise seen from outside.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Aabb {
    /// Centre of the box.
    pub fn center(&self) -> Vector3<f64> {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths of the box.
    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }
}

/// A box around a mesh with its own axes: `pose` maps box coordinates (centred, axes along the
/// edges) to mesh coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    pub pose: Isometry3<f64>,
    pub size_m: Vector3<f64>,
}

/// Volume and mass properties of a closed mesh of uniform density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    pub volume_m3: f64,
    /// Mass, centre of mass and inertia about the centre of mass, in the mesh's axes.
    pub inertial: Inertial,
}

impl TriMesh {
    /// Reads an STL (binary or ASCII), OBJ or COLLADA (`.dae`, see [`crate::collada`]) file,
    /// chosen by extension.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("stl") => Self::read_stl(path),
            Some("obj") => Self::read_obj(path),
            Some("dae") => crate::collada::read_dae(path),
            _ => Err(ModelError::Mesh {
                path: path.to_path_buf(),
                message: "unsupported mesh format (expected .stl, .obj or .dae)".into(),
            }),
        }
    }

    /// Reads a binary or ASCII STL file; coincident corners are merged into shared vertices.
    pub fn read_stl(path: &Path) -> Result<Self, ModelError> {
        let file = File::open(path).map_err(|cause| ModelError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_stl_reader(&mut BufReader::new(file), path)
    }

    /// Parses STL data from a reader; `source` only names it in error messages.
    pub fn from_stl_reader<R: Read + Seek>(
        reader: &mut R,
        source: &Path,
    ) -> Result<Self, ModelError> {
        let indexed = stl_io::read_stl(reader).map_err(|e| ModelError::Mesh {
            path: source.to_path_buf(),
            message: e.to_string(),
        })?;
        let vertices: Vec<Vector3<f64>> = indexed
            .vertices
            .iter()
            .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64))
            .collect();
        let mut triangles = Vec::with_capacity(indexed.faces.len());
        for f in &indexed.faces {
            triangles.push(f.vertices.map(|i| i as u32));
        }
        let mesh = Self {
            vertices,
            triangles,
        };
        mesh.check(source)?;
        Ok(mesh)
    }

    /// Reads an OBJ file (all objects merged, polygons triangulated); vertices at the same
    /// position are merged so that the topology (e.g. `is_closed`) is that of the surface.
    pub fn read_obj(path: &Path) -> Result<Self, ModelError> {
        let options = tobj::LoadOptions {
            single_index: true,
            triangulate: true,
            ignore_points: true,
            ignore_lines: true,
        };
        let (models, _materials) =
            tobj::load_obj(path, &options).map_err(|e| ModelError::Mesh {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        let mut mesh = Self::default();
        let mut index_of: HashMap<[u32; 3], u32> = HashMap::new();
        for model in &models {
            let m = &model.mesh;
            let mut local = Vec::with_capacity(m.positions.len() / 3);
            for p in m.positions.chunks_exact(3) {
                let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
                let next = mesh.vertices.len() as u32;
                let id = *index_of.entry(key).or_insert(next);
                if id == next {
                    mesh.vertices
                        .push(Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                }
                local.push(id);
            }
            for t in m.indices.chunks_exact(3) {
                let get = |i: u32| {
                    local
                        .get(i as usize)
                        .copied()
                        .ok_or_else(|| ModelError::Mesh {
                            path: path.to_path_buf(),
                            message: format!(
                                "object '{}' has face index {i} out of range",
                                model.name
                            ),
                        })
                };
                mesh.triangles.push([get(t[0])?, get(t[1])?, get(t[2])?]);
            }
        }
        mesh.check(path)?;
        Ok(mesh)
    }

    /// The colour an OBJ file's material gives it: the diffuse colour (alpha from `d`) of the
    /// first `usemtl` material in its `mtllib`, else of the library's first material. None
    /// without a readable material: a colour only matters for display, and the URDF's own
    /// colour comes first anyway.
    pub fn obj_material_rgba(path: &Path) -> Option<[f64; 4]> {
        let text = std::fs::read_to_string(path).ok()?;
        let directive = |name: &str| {
            text.lines()
                .filter_map(|l| l.trim().strip_prefix(name))
                .find(|rest| rest.starts_with(char::is_whitespace))
                .map(str::trim)
        };
        let library = path.parent()?.join(directive("mtllib")?);
        let (materials, by_name) = tobj::load_mtl(&library).ok()?;
        let material = match directive("usemtl").and_then(|n| by_name.get(n)) {
            Some(&k) => materials.get(k)?,
            None => materials.first()?,
        };
        let [r, g, b] = material.diffuse?;
        let alpha = material.dissolve.unwrap_or(1.0);
        Some([r, g, b, alpha].map(|c| f64::from(c).clamp(0.0, 1.0)))
    }

    /// The three corners of a triangle (None when an index is out of range).
    fn corners(&self, t: &[u32; 3]) -> Option<[Vector3<f64>; 3]> {
        let v = |i: u32| self.vertices.get(i as usize).copied();
        Some([v(t[0])?, v(t[1])?, v(t[2])?])
    }

    /// Checks that indices are in range and coordinates finite.
    pub fn check(&self, source: &Path) -> Result<(), ModelError> {
        let err = |message: String| ModelError::Mesh {
            path: source.to_path_buf(),
            message,
        };
        if let Some(v) = self
            .vertices
            .iter()
            .find(|v| !v.iter().all(|c| c.is_finite()))
        {
            return Err(err(format!("non-finite vertex {v:?}")));
        }
        let n = self.vertices.len() as u32;
        if let Some((k, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i >= n))
        {
            return Err(err(format!("triangle {k} {t:?} indexes past {n} vertices")));
        }
        Ok(())
    }

    /// Writes the mesh as binary STL.
    pub fn write_stl(&self, path: &Path) -> Result<(), ModelError> {
        self.check(path)?;
        let write_err = |e: std::io::Error| ModelError::Write {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let file = File::create(path).map_err(write_err)?;
        let mut out = BufWriter::new(file);
        self.write_stl_to(&mut out).map_err(write_err)?;
        out.flush().map_err(write_err)
    }

    /// Writes the mesh as binary STL to any writer.
    pub fn write_stl_to<W: Write>(&self, out: &mut W) -> std::io::Result<()> {
        let to_f32 = |v: &Vector3<f64>| stl_io::Vector::new([v.x as f32, v.y as f32, v.z as f32]);
        let triangles: Vec<stl_io::Triangle> = self
            .triangles
            .iter()
            .filter_map(|t| self.corners(t))
            .map(|[a, b, c]| {
                let n = (b - a).cross(&(c - a));
                let n = if n.norm() > 0.0 { n.normalize() } else { n };
                stl_io::Triangle {
                    normal: to_f32(&n),
                    vertices: [to_f32(&a), to_f32(&b), to_f32(&c)],
                }
            })
            .collect();
        stl_io::write_stl(out, triangles.iter())
    }

    /// Scales the vertices per axis; a mirroring scale (odd number of negative factors) also
    /// flips the winding so the mesh keeps facing outward.
    pub fn scale(&mut self, scale: &Vector3<f64>) {
        for v in &mut self.vertices {
            *v = v.component_mul(scale);
        }
        if scale.x * scale.y * scale.z < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
    }

    /// Translates every vertex strictly on the positive side of the stretch's cut plane by its
    /// displacement (the part beyond the cut moves, the rest stays).
    pub fn apply_stretch(&mut self, stretch: &MeshStretch) {
        for v in &mut self.vertices {
            if (*v - stretch.plane_point_m).dot(&stretch.plane_normal) > 0.0 {
                *v += stretch.displacement_m;
            }
        }
    }

    /// The mesh with every vertex mapped by `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        Self {
            vertices: self
                .vertices
                .iter()
                .map(|v| pose.transform_point(&(*v).into()).coords)
                .collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Appends another mesh (its triangles keep referring to its own vertices).
    pub fn append(&mut self, other: &Self) {
        let offset = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + offset)));
    }

    /// Axis-aligned bounding box of the vertices (None for an empty mesh).
    pub fn bounding_box(&self) -> Option<Aabb> {
        let first = *self.vertices.first()?;
        let mut b = Aabb {
            min: first,
            max: first,
        };
        for v in &self.vertices {
            b.min = b.min.inf(v);
            b.max = b.max.sup(v);
        }
        Some(b)
    }

    /// Whether every edge is shared by exactly two triangles with opposite directions
    /// (a closed, consistently oriented surface: what the mass properties need).
    pub fn is_closed(&self) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        let mut count: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                *count.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        count
            .iter()
            .all(|(&(a, b), &n)| n == 1 && count.get(&(b, a)) == Some(&1))
    }

    /// Signed enclosed volume (m³ for a mesh in metres); positive for a closed outward mesh.
    /// Triangles with out-of-range indices are skipped (`check` reports them).
    pub fn volume_m3(&self) -> f64 {
        self.moments().0
    }

    /// Volume integrals about `reference`: (∫dV, ∫x dV, ∫x xᵀ dV), with x relative to `reference`.
    fn moments_about(&self, reference: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        // Each triangle spans a signed tetrahedron with the reference point; for a tetrahedron
        // (0, a, b, c) with d = a·(b×c): ∫dV = d/6, ∫x dV = d(a+b+c)/24 and
        // ∫x xᵀ dV = d(aaᵀ + bbᵀ + ccᵀ + ssᵀ)/120 with s = a+b+c. Signed sums give the solid.
        let mut vol6 = 0.0;
        let mut first = Vector3::zeros();
        let mut second = Matrix3::zeros();
        for [a, b, c] in self.triangles.iter().filter_map(|t| self.corners(t)) {
            let [a, b, c] = [a - reference, b - reference, c - reference];
            let d = a.dot(&b.cross(&c));
            let s = a + b + c;
            vol6 += d;
            first += s * d;
            second +=
                (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) * d;
        }
        (vol6 / 6.0, first / 24.0, second / 120.0)
    }

    /// Volume integrals about the bounding-box centre (kept small for accuracy), plus that centre.
    fn moments(&self) -> (f64, Vector3<f64>, Matrix3<f64>, Vector3<f64>) {
        let reference = self.bounding_box().map(|b| b.center()).unwrap_or_default();
        let (v, f, s) = self.moments_about(&reference);
        (v, f, s, reference)
    }

    /// Volume, centre of mass and inertia (about the CoM, mesh axes) of the solid enclosed by a
    /// closed, outward-oriented mesh of uniform density. Meaningless for open meshes (see
    /// `is_closed`); an error when the enclosed volume is not positive or an index is invalid.
    pub fn mass_properties(&self, density_kg_m3: f64) -> Result<MassProperties, ModelError> {
        self.check(Path::new("<mesh>"))?;
        let err = |message: String| ModelError::Geometry {
            what: "mesh".into(),
            message,
        };
        if !(density_kg_m3.is_finite() && density_kg_m3 > 0.0) {
            return Err(err(format!(
                "density {density_kg_m3} kg/m³ must be positive"
            )));
        }
        let (volume, first, second, reference) = self.moments();
        if !(volume.is_finite() && volume > 0.0) {
            return Err(err(format!(
                "enclosed volume {volume} m³ is not positive (open or inside-out mesh)"
            )));
        }
        let com_rel = first / volume;
        // Second moment about the CoM, then I = tr(C) 1 − C.
        let c = (second - com_rel * com_rel.transpose() * volume) * density_kg_m3;
        let inertia = Matrix3::identity() * c.trace() - c;
        Ok(MassProperties {
            volume_m3: volume,
            inertial: Inertial {
                mass_kg: volume * density_kg_m3,
                com_m: reference + com_rel,
                inertia_kgm2: (inertia + inertia.transpose()) * 0.5,
            },
        })
    }

    /// The tighter of the axis-aligned box and the box along the surface's principal axes
    /// (area-weighted covariance), as the smallest-volume box; None for an empty mesh.
    pub fn fitted_box(&self) -> Option<OrientedBox> {
        let aabb = self.bounding_box()?;
        let aligned = OrientedBox {
            pose: Isometry3::translation(aabb.center().x, aabb.center().y, aabb.center().z),
            size_m: aabb.size(),
        };
        let Some(rotation) = self.principal_axes() else {
            return Some(aligned);
        };
        let principal = self.box_along(&rotation);
        let volume = |b: &OrientedBox| b.size_m.x * b.size_m.y * b.size_m.z;
        // Prefer the link-aligned box unless the principal one is clearly tighter (CAD parts
        // are mostly drawn along their link axes).
        if volume(&principal) < 0.9 * volume(&aligned) {
            Some(principal)
        } else {
            Some(aligned)
        }
    }

    /// The box with the given axes (columns of `rotation`) that encloses every vertex.
    pub fn box_along(&self, rotation: &Rotation3<f64>) -> OrientedBox {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for v in &self.vertices {
            let p = rotation.inverse_transform_vector(v);
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        let centre = rotation * ((lo + hi) * 0.5);
        OrientedBox {
            pose: Isometry3::from_parts(
                centre.into(),
                UnitQuaternion::from_rotation_matrix(rotation),
            ),
            size_m: hi - lo,
        }
    }

    /// Principal axes of the surface (area-weighted second moment of the triangles), as a
    /// right-handed rotation whose columns go from the largest to the smallest spread.
    fn principal_axes(&self) -> Option<Rotation3<f64>> {
        let mut area = 0.0;
        let mut first = Vector3::zeros();
        let mut second = Matrix3::zeros();
        for [a, b, c] in self.triangles.iter().filter_map(|t| self.corners(t)) {
            let w = 0.5 * (b - a).cross(&(c - a)).norm();
            // Exact second moment of a uniform triangle: A/12 (Σ vvᵀ + s sᵀ), s = a+b+c.
            let s = a + b + c;
            area += w;
            first += s * (w / 3.0);
            second +=
                (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
                    * (w / 12.0);
        }
        if area.is_nan() || area <= 0.0 {
            return None;
        }
        let mean = first / area;
        let cov = second / area - mean * mean.transpose();
        let eig = SymmetricEigen::new(cov);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let e0 = eig.eigenvectors.column(order[0]).into_owned();
        let e1 = eig.eigenvectors.column(order[1]).into_owned();
        let e2 = e0.cross(&e1);
        Some(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            e0, e1, e2,
        ])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Closed outward box [0,a]×[0,b]×[0,c].
    fn box_mesh(a: f64, b: f64, c: f64) -> TriMesh {
        let v = |x: f64, y: f64, z: f64| Vector3::new(x * a, y * b, z * c);
        TriMesh {
            vertices: vec![
                v(0., 0., 0.),
                v(1., 0., 0.),
                v(1., 1., 0.),
                v(0., 1., 0.),
                v(0., 0., 1.),
                v(1., 0., 1.),
                v(1., 1., 1.),
                v(0., 1., 1.),
            ],
            triangles: vec![
                [0, 2, 1],
                [0, 3, 2],
                [4, 5, 6],
                [4, 6, 7],
                [0, 1, 5],
                [0, 5, 4],
                [1, 2, 6],
                [1, 6, 5],
                [2, 3, 7],
                [2, 7, 6],
                [3, 0, 4],
                [3, 4, 7],
            ],
        }
    }

    /// Closed outward n-gon prism of circumradius r along z, centred at the origin.
    fn prism(r: f64, len: f64, n: u32) -> TriMesh {
        let mut m = TriMesh::default();
        m.vertices.push(Vector3::new(0.0, 0.0, -len / 2.0));
        m.vertices.push(Vector3::new(0.0, 0.0, len / 2.0));
        for k in 0..n {
            let t = 2.0 * PI * k as f64 / n as f64;
            m.vertices
                .push(Vector3::new(r * t.cos(), r * t.sin(), -len / 2.0));
            m.vertices
                .push(Vector3::new(r * t.cos(), r * t.sin(), len / 2.0));
        }
        for k in 0..n {
            let (b0, t0) = (2 + 2 * k, 3 + 2 * k);
            let (b1, t1) = (2 + 2 * ((k + 1) % n), 3 + 2 * ((k + 1) % n));
            m.triangles.push([0, b1, b0]);
            m.triangles.push([1, t0, t1]);
            m.triangles.push([b0, b1, t1]);
            m.triangles.push([b0, t1, t0]);
        }
        m
    }

    fn assert_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64, what: &str) {
        assert!((a - b).abs().max() <= tol, "{what}: {a} vs {b}");
    }

    #[test]
    fn box_mass_properties_are_exact() {
        let (a, b, c, rho) = (0.3, 0.2, 0.1, 2810.0);
        let m = box_mesh(a, b, c);
        assert!(m.is_closed());
        let p = m.mass_properties(rho).unwrap();
        // A box is represented exactly, so only rounding error remains (1e-15 relative).
        assert!((p.volume_m3 - a * b * c).abs() < 1e-17);
        assert!((p.inertial.com_m - Vector3::new(a, b, c) / 2.0).norm() < 1e-15);
        let expected = Inertial::solid_box(rho * a * b * c, Vector3::new(a, b, c));
        assert_close(
            &p.inertial.inertia_kgm2,
            &expected.inertia_kgm2,
            1e-14,
            "box inertia",
        );
    }

    #[test]
    fn moved_box_carries_its_inertia_rigidly() {
        let m = box_mesh(0.3, 0.2, 0.1);
        let pose = Isometry3::from_parts(
            Vector3::new(1.5, -2.0, 0.7).into(),
            UnitQuaternion::from_euler_angles(0.4, -1.1, 2.3),
        );
        let moved = m.transformed(&pose);
        let p0 = m.mass_properties(1000.0).unwrap();
        let p1 = moved.mass_properties(1000.0).unwrap();
        let expected = p0.inertial.transformed(&pose);
        // Rigid motion: volume invariant, CoM and inertia follow the transform (rounding only).
        assert!((p1.volume_m3 - p0.volume_m3).abs() < 1e-15);
        assert!((p1.inertial.com_m - expected.com_m).norm() < 1e-14);
        assert_close(
            &p1.inertial.inertia_kgm2,
            &expected.inertia_kgm2,
            1e-13,
            "moved box",
        );
    }

    #[test]
    fn fine_cylinder_matches_polygon_and_circle_formulas() {
        let (r, len, n, rho) = (0.05, 0.3, 512u32, 1200.0);
        let m = prism(r, len, n);
        assert!(m.is_closed());
        let p = m.mass_properties(rho).unwrap();
        // Exact n-gon prism: area A = n/2 r² sin θ, polar moment J = A r² (2 + cos θ)/6, θ = 2π/n.
        let th = 2.0 * PI / n as f64;
        let area = 0.5 * n as f64 * r * r * th.sin();
        let j = area * r * r * (2.0 + th.cos()) / 6.0;
        let mass = rho * area * len;
        assert!((p.volume_m3 - area * len).abs() < 1e-15);
        assert!(p.inertial.com_m.norm() < 1e-15);
        let izz = rho * len * j;
        let ixx = rho * (len * j / 2.0 + area * len.powi(3) / 12.0);
        let exact = Matrix3::from_diagonal(&Vector3::new(ixx, ixx, izz));
        assert_close(&p.inertial.inertia_kgm2, &exact, 1e-15, "n-gon prism");
        // Against the circular cylinder the tessellation error is ~θ²/6 relative (2.5e-5 at n = 512).
        let circle = Inertial::solid_cylinder(rho * PI * r * r * len, r, len);
        let tess = th * th / 6.0 * 1.1;
        assert!((p.volume_m3 / (PI * r * r * len) - 1.0).abs() < tess);
        assert!((mass / circle.mass_kg - 1.0).abs() < tess);
        for k in 0..3 {
            let rel = p.inertial.inertia_kgm2[(k, k)] / circle.inertia_kgm2[(k, k)] - 1.0;
            // Izz has r⁴ weighting: error ≈ 2θ²/6 at most.
            assert!(rel.abs() < 2.0 * tess, "axis {k}: {rel}");
        }
    }

    #[test]
    fn rotated_cylinder_inertia_rotates() {
        let m = prism(0.05, 0.3, 64);
        let q = UnitQuaternion::from_euler_angles(0.0, PI / 2.0, 0.0);
        let pose = Isometry3::from_parts(Vector3::new(0.0, 0.1, 0.0).into(), q);
        let p0 = m.mass_properties(1000.0).unwrap();
        let p1 = m.transformed(&pose).mass_properties(1000.0).unwrap();
        // A quarter turn about y swaps Ixx and Izz.
        let i0 = p0.inertial.inertia_kgm2;
        let i1 = p1.inertial.inertia_kgm2;
        assert!((i1[(0, 0)] - i0[(2, 2)]).abs() < 1e-15);
        assert!((i1[(2, 2)] - i0[(0, 0)]).abs() < 1e-15);
        assert!((p1.inertial.com_m - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn inside_out_mesh_is_an_error() {
        let mut m = box_mesh(1.0, 1.0, 1.0);
        m.scale(&Vector3::new(1.0, 1.0, 1.0));
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        assert!((m.volume_m3() + 1.0).abs() < 1e-15);
        let e = m.mass_properties(1000.0).unwrap_err().to_string();
        assert!(e.contains("not positive"), "{e}");
        assert!(m.mass_properties(-1.0).is_err());
    }

    #[test]
    fn out_of_range_indices_are_errors_not_panics() {
        let mut m = box_mesh(1.0, 1.0, 1.0);
        m.triangles.push([0, 1, 99]);
        let e = m.mass_properties(1.0).unwrap_err().to_string();
        assert!(e.contains("indexes past 8 vertices"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        assert!(m.write_stl(&dir.path().join("bad.stl")).is_err());
        // The volume skips the bad triangle: still the unit cube.
        assert!((m.volume_m3() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn mirroring_scale_keeps_the_mesh_outward() {
        let mut m = box_mesh(1.0, 2.0, 3.0);
        m.scale(&Vector3::new(-0.001, 0.001, 0.001));
        // 1·2·3 mm³ = 6e-9 m³, positive after the flip.
        assert!((m.volume_m3() - 6e-9).abs() < 1e-22);
        let b = m.bounding_box().unwrap();
        assert!((b.min - Vector3::new(-0.001, 0.0, 0.0)).norm() < 1e-18);
        assert!((b.size() - Vector3::new(0.001, 0.002, 0.003)).norm() < 1e-18);
    }

    #[test]
    fn stretch_moves_only_the_far_side() {
        let mut m = box_mesh(1.0, 1.0, 1.0);
        m.apply_stretch(&MeshStretch {
            plane_point_m: Vector3::new(0.0, 0.0, 0.5),
            plane_normal: Vector3::new(0.0, 0.0, 1.0),
            displacement_m: Vector3::new(0.0, 0.0, 0.25),
        });
        // The unit cube becomes 1 × 1 × 1.25: volume and CoM follow exactly.
        let p = m.mass_properties(1.0).unwrap();
        assert!((p.volume_m3 - 1.25).abs() < 1e-15);
        assert!((p.inertial.com_m - Vector3::new(0.5, 0.5, 0.625)).norm() < 1e-15);
    }

    #[test]
    fn written_stl_reads_back() {
        let m = prism(0.05, 0.3, 48).transformed(&Isometry3::translation(0.1, 0.2, 0.3));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("prism.stl");
        m.write_stl(&path).unwrap();
        let back = TriMesh::read(&path).unwrap();
        assert_eq!(back.triangles.len(), m.triangles.len());
        // Vertices are welded back to the same count (STL stores corners per triangle).
        assert_eq!(back.vertices.len(), m.vertices.len());
        assert!(back.is_closed());
        // f32 storage: relative error ~6e-8 per coordinate, so volume agrees to 1e-6 relative.
        assert!((back.volume_m3() / m.volume_m3() - 1.0).abs() < 1e-6);
        let (b0, b1) = (m.bounding_box().unwrap(), back.bounding_box().unwrap());
        assert!((b0.min - b1.min).norm() < 1e-7 && (b0.max - b1.max).norm() < 1e-7);
    }

    #[test]
    fn ascii_stl_and_obj_read() {
        let dir = tempfile::tempdir().unwrap();
        let stl = dir.path().join("t.stl");
        std::fs::write(
            &stl,
            "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n",
        )
        .unwrap();
        let m = TriMesh::read(&stl).unwrap();
        assert_eq!((m.vertices.len(), m.triangles.len()), (3, 1));
        assert!(!m.is_closed());
        // A unit tetrahedron in OBJ with one quad-free face list; volume 1/6.
        let obj = dir.path().join("t.obj");
        std::fs::write(
            &obj,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n",
        )
        .unwrap();
        let t = TriMesh::read(&obj).unwrap();
        assert!(t.is_closed());
        assert!((t.volume_m3() - 1.0 / 6.0).abs() < 1e-15);
        let p = t.mass_properties(1.0).unwrap();
        assert!((p.inertial.com_m - Vector3::repeat(0.25)).norm() < 1e-15);
        let bad = dir.path().join("bad.stl");
        std::fs::write(&bad, [1u8; 90]).unwrap();
        let e = TriMesh::read(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.stl"), "{e}");
        assert!(TriMesh::read(&dir.path().join("x.ply")).is_err());
    }

    #[test]
    fn fitted_box_follows_a_rotated_bar() {
        let bar = box_mesh(0.4, 0.05, 0.02).transformed(&Isometry3::from_parts(
            Vector3::new(0.1, 0.0, 0.0).into(),
            UnitQuaternion::from_euler_angles(0.3, 0.2, 0.6),
        ));
        let b = bar.fitted_box().unwrap();
        // Principal axes recover the bar's own edges (sorted largest first) to rounding error.
        assert!(
            (b.size_m - Vector3::new(0.4, 0.05, 0.02)).norm() < 1e-12,
            "{}",
            b.size_m
        );
        let p = bar.mass_properties(1.0).unwrap();
        assert!((b.pose.translation.vector - p.inertial.com_m).norm() < 1e-12);
    }

    #[test]
    fn reference_foot_plate_volume() {
        // sim_icub3_l_foot_front.stl (public iRonCub-Mk3 model, mm): closed, 79 cm³ per the facts table.
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/reference/ironcub-models/iRonCub-Mk3/iRonCub/meshes/stl/sim_icub3_l_foot_front.stl");
        let mut m = TriMesh::read(&path).unwrap();
        m.scale(&Vector3::repeat(0.001));
        assert!(m.is_closed());
        let v_cm3 = m.volume_m3() * 1e6;
        // Facts table gives 79 cm³ to the nearest cm³; the plate is 117 × 100 × 10.3 mm with chamfers.
        assert!((v_cm3 - 79.0).abs() < 0.5, "volume {v_cm3} cm³");
        let size = m.bounding_box().unwrap().size() * 1000.0;
        assert!(
            (size - Vector3::new(117.0, 100.0, 10.3)).abs().max() < 0.5,
            "{size}"
        );
        eprintln!("l_foot_front STL volume {v_cm3:.3} cm³, bbox {size:?} mm");
    }
}
