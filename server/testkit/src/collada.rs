//! Writes small COLLADA (`.dae`) documents for the mesh tests: one triangle geometry, placed by
//! one node matrix, in a chosen unit. The tests make their own DAE files this way (from a box or
//! a public STL mesh) rather than shipping any.

use std::fmt::Write;

/// A COLLADA 1.4.1 document holding `triangles` over `positions` (file units) as one
/// `<triangles>` geometry, instanced by a node whose `<matrix>` is `node_matrix` (row by row, as
/// COLLADA writes it), under a parent node with `parent_translation` (file units), with
/// `<unit meter="unit_m">` and `<up_axis>Z_UP</up_axis>`.
pub fn dae_document(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    unit_m: f64,
    parent_translation: [f64; 3],
    node_matrix: [f64; 16],
) -> String {
    let numbers = |values: &mut dyn Iterator<Item = String>| values.collect::<Vec<_>>().join(" ");
    let coords = numbers(&mut positions.iter().flatten().map(|v| format!("{v:e}")));
    let indices = numbers(&mut triangles.iter().flatten().map(u32::to_string));
    let matrix = numbers(&mut node_matrix.iter().map(|v| format!("{v:e}")));
    let [tx, ty, tz] = parent_translation;
    let mut out = String::new();
    write!(
        out,
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="file unit" meter="{unit_m:e}"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="part-mesh" name="part">
      <mesh>
        <source id="part-positions">
          <float_array id="part-positions-array" count="{count}">{coords}</float_array>
          <technique_common>
            <accessor source="#part-positions-array" count="{vertex_count}" stride="3">
              <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="part-vertices"><input semantic="POSITION" source="#part-positions"/></vertices>
        <triangles count="{triangle_count}">
          <input semantic="VERTEX" source="#part-vertices" offset="0"/>
          <p>{indices}</p>
        </triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene" name="scene">
      <node id="assembly" name="assembly">
        <translate>{tx:e} {ty:e} {tz:e}</translate>
        <node id="part" name="part">
          <matrix>{matrix}</matrix>
          <instance_geometry url="#part-mesh"/>
        </node>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##,
        count = positions.len() * 3,
        vertex_count = positions.len(),
        triangle_count = triangles.len(),
    )
    .expect("writing to a String cannot fail");
    out
}
