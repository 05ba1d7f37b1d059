//! Paths into the public reference data. It lives in `../shared/reference` next to the
//! repository (read-only, never copied in); a missing folder fails the test with a message
//! that says where it was looked for and what it is, instead of a bare "file not found".

use std::path::{Path, PathBuf};

/// The reference URDF of iRonCub-Mk3, relative to [`reference_root`].
const MK3_URDF: &str = "iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf";

/// `../shared/reference` (from the repository root).
pub fn reference_dir() -> PathBuf {
    // This crate sits at server/testkit: three levels below the repository's parent.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference");
    checked(
        dir,
        "the public reference data (../shared/reference next to the repository)",
    )
}

/// The ROS package root of the public iRonCub models (`package://` URIs resolve against it).
pub fn reference_root() -> PathBuf {
    checked(
        reference_dir().join("ironcub-models"),
        "the public iRonCub models (../shared/reference/ironcub-models)",
    )
}

/// The public iRonCub-Mk3 URDF.
pub fn reference_urdf() -> PathBuf {
    checked(
        reference_root().join(MK3_URDF),
        "the public iRonCub-Mk3 URDF",
    )
}

/// A copy of the public iRonCub-Mk3 URDF and its STL meshes under `to`, laid out as in the
/// reference data so that `to` is its package root (for tests that change a file); returns the
/// copied URDF.
pub fn copy_reference_model(to: &Path) -> PathBuf {
    let from = reference_root();
    let urdf = to.join(MK3_URDF);
    let meshes = "iRonCub-Mk3/iRonCub/meshes/stl";
    let copy = || -> std::io::Result<()> {
        std::fs::create_dir_all(urdf.parent().expect("the URDF sits in a folder"))?;
        std::fs::copy(from.join(MK3_URDF), &urdf)?;
        std::fs::create_dir_all(to.join(meshes))?;
        for entry in std::fs::read_dir(from.join(meshes))? {
            let entry = entry?;
            std::fs::copy(entry.path(), to.join(meshes).join(entry.file_name()))?;
        }
        Ok(())
    };
    copy().unwrap_or_else(|e| panic!("cannot copy the public model to {}: {e}", to.display()));
    urdf
}

/// A file or folder of the reference data, e.g. `trajectories/lab_minimum_jerk_148s.csv`.
pub fn reference_file(relative: &str) -> PathBuf {
    let path = reference_dir().join(relative);
    checked(path, &format!("reference file {relative}"))
}

fn checked(path: PathBuf, what: &str) -> PathBuf {
    match path.canonicalize() {
        Ok(p) => p,
        Err(e) => panic!(
            "{what} is missing: {} ({e}). The tests read the public reference data from \
             ../shared/reference next to the repository; it is not part of the repository.",
            path.display()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_paths_resolve() {
        let urdf = reference_urdf();
        assert!(urdf.is_file() && urdf.starts_with(reference_root()));
        assert!(reference_root().starts_with(reference_dir()));
    }

    #[test]
    fn a_missing_file_names_itself_and_the_folder() {
        let e = std::panic::catch_unwind(|| reference_file("no/such.csv")).unwrap_err();
        let message = e.downcast_ref::<String>().unwrap();
        assert!(
            message.contains("reference file no/such.csv is missing")
                && message.contains("../shared/reference next to the repository"),
            "{message}"
        );
    }
}
