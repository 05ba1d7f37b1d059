//! Export of any robot as URDF or MJCF into a folder, with every visual written beside it as a
//! binary STL mesh (relative paths). Folders are written atomically: into a temporary sibling,
//! then renamed into place.

pub mod mjcf;
pub mod urdf;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::error::ModelError;
use crate::primitives::geometry_mesh;
use crate::robot::Robot;

/// Folder (inside the export folder) holding the meshes.
pub const MESH_DIR: &str = "meshes";
/// File that marks a folder as a jetcodesign export, so a later export may replace it.
pub const EXPORT_MARKER: &str = ".jetcodesign-export";
/// File name of the URDF inside the export folder.
pub const URDF_FILE: &str = "robot.urdf";
/// File name of the MJCF inside the export folder.
pub const MJCF_FILE: &str = "robot.xml";

/// Relative mesh paths (`meshes/<name>.stl`) of every visual, indexed `[link][visual]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshFiles {
    pub files: Vec<Vec<String>>,
}

impl MeshFiles {
    /// Mesh file names without folder and extension, for MJCF asset names.
    pub fn stem(path: &str) -> &str {
        let name = path.rsplit('/').next().unwrap_or(path);
        name.strip_suffix(".stl").unwrap_or(name)
    }
}

/// Writes each visual's mesh (primitives tessellated, mesh files re-written with scale and
/// stretches applied) as `dir/meshes/<link>_<k>.stl`, in the visual's own frame.
pub fn write_meshes(robot: &Robot, dir: &Path) -> Result<MeshFiles, ModelError> {
    let mesh_dir = dir.join(MESH_DIR);
    std::fs::create_dir_all(&mesh_dir).map_err(|e| write_err(&mesh_dir, e))?;
    let mut used = BTreeSet::new();
    let mut files = Vec::with_capacity(robot.links.len());
    for link in &robot.links {
        let mut names = Vec::with_capacity(link.visuals.len());
        for (k, v) in link.visuals.iter().enumerate() {
            let mesh = geometry_mesh(&v.geometry)?;
            let base = format!("{}_{k}", sanitize(&link.name));
            let mut name = base.clone();
            let mut n = 1;
            while !used.insert(name.clone()) {
                name = format!("{base}_{n}");
                n += 1;
            }
            let rel = format!("{MESH_DIR}/{name}.stl");
            mesh.write_stl(&dir.join(&rel))?;
            names.push(rel);
        }
        files.push(names);
    }
    Ok(MeshFiles { files })
}

/// Writes the URDF and the MJCF of a robot into one folder sharing the meshes; returns the
/// paths of both files.
pub fn write_urdf_and_mjcf(robot: &Robot, dir: &Path) -> Result<(PathBuf, PathBuf), ModelError> {
    let mjcf_text = |m: &MeshFiles| mjcf::mjcf_string(robot, m);
    publish(dir, |tmp| {
        let meshes = write_meshes(robot, tmp)?;
        write_file(&tmp.join(URDF_FILE), &urdf::urdf_string(robot, &meshes))?;
        write_file(&tmp.join(MJCF_FILE), &mjcf_text(&meshes)?)
    })?;
    Ok((dir.join(URDF_FILE), dir.join(MJCF_FILE)))
}

/// File-name-safe version of a link name.
fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

pub(crate) fn write_err(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

pub(crate) fn write_file(path: &Path, text: &str) -> Result<(), ModelError> {
    std::fs::write(path, text).map_err(|e| write_err(path, e))
}

/// Escapes text for an XML attribute value.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// Space-separated numbers (shortest round-trip form).
pub(crate) fn nums(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Fills a temporary sibling of `dir` and renames it to `dir`. An existing `dir` is replaced
/// only when empty or a previous jetcodesign export (so user folders are never deleted).
pub(crate) fn publish(
    dir: &Path,
    fill: impl FnOnce(&Path) -> Result<(), ModelError>,
) -> Result<(), ModelError> {
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| write_err(&parent, e))?;
    if dir.exists() {
        let entries = std::fs::read_dir(dir).map_err(|e| write_err(dir, e))?;
        let empty = entries.count() == 0;
        if !(empty || dir.join(EXPORT_MARKER).is_file()) {
            return Err(write_err(
                dir,
                "folder exists and is neither empty nor a previous jetcodesign export; not replacing it",
            ));
        }
    }
    let tmp = tempfile::Builder::new()
        .prefix(".jc-export-")
        .tempdir_in(&parent)
        .map_err(|e| write_err(&parent, e))?;
    fill(tmp.path())?;
    write_file(
        &tmp.path().join(EXPORT_MARKER),
        "written by jetcodesign; this folder may be replaced by a new export\n",
    )?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Temporary folders are private (0700); an export is an ordinary folder.
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o755))
            .map_err(|e| write_err(tmp.path(), e))?;
    }
    if dir.exists() {
        // Move the old folder aside first: rename cannot replace a non-empty folder.
        let trash = tempfile::Builder::new()
            .prefix(".jc-old-")
            .tempdir_in(&parent)
            .map_err(|e| write_err(&parent, e))?;
        let old = trash.path().join("old");
        std::fs::rename(dir, &old).map_err(|e| write_err(dir, e))?;
        if let Err(e) = std::fs::rename(tmp.path(), dir) {
            // Put the previous export back rather than leave nothing.
            let _ = std::fs::rename(&old, dir);
            return Err(write_err(dir, e));
        }
        let _ = tmp.keep();
        drop(trash);
    } else {
        std::fs::rename(tmp.path(), dir).map_err(|e| write_err(dir, e))?;
        let _ = tmp.keep();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn publish_replaces_only_empty_or_previous_exports() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        publish(&out, |d| write_file(&d.join("a.txt"), "1")).unwrap();
        assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "1");
        // A previous export is replaced as a whole.
        publish(&out, |d| write_file(&d.join("b.txt"), "2")).unwrap();
        assert!(!out.join("a.txt").exists() && out.join("b.txt").exists());
        // A failed export leaves the previous one untouched.
        let e = publish(&out, |d| Err(write_err(d, "boom"))).unwrap_err();
        assert!(e.to_string().contains("boom"));
        assert!(out.join("b.txt").exists());
        // A user folder with other content is refused.
        let user = root.path().join("user");
        std::fs::create_dir(&user).unwrap();
        std::fs::write(user.join("notes.txt"), "mine").unwrap();
        let e = publish(&user, |d| write_file(&d.join("a.txt"), "1"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not replacing"), "{e}");
        assert!(user.join("notes.txt").exists());
        // No temporary folders are left behind.
        let leftovers: Vec<_> = std::fs::read_dir(root.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".jc-"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }

    #[test]
    fn names_and_numbers_are_safe_for_xml_and_files() {
        assert_eq!(sanitize("l hip/1"), "l_hip_1");
        assert_eq!(xml_escape("a<b&\"c\""), "a&lt;b&amp;&quot;c&quot;");
        assert_eq!(nums(&[0.1, -2.0, 1e-20]), "0.1 -2 0.00000000000000000001");
        assert_eq!(MeshFiles::stem("meshes/chest_0.stl"), "chest_0");
    }
}
