//! Track files (the TOML format of `jc_flight::Track`) for tests to fly: waypoints at
//! given times, every one a hover point (the only kind the tests use).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A track: a name, an optional description and waypoints (time s, CoM position m).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackFile {
    name: String,
    description: Option<String>,
    waypoints: Vec<(f64, [f64; 3])>,
}

impl TrackFile {
    /// A track with no waypoints yet.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            description: None,
            waypoints: Vec::new(),
        }
    }

    /// Hovering at the origin from `start_s` to `end_s`.
    pub fn hover(name: &str, start_s: f64, end_s: f64) -> Self {
        Self::new(name)
            .waypoint(start_s, [0.0; 3])
            .waypoint(end_s, [0.0; 3])
    }

    /// Hovering at the origin from 0 until `hold_s`, then moving to `to` by `end_s`.
    pub fn step(name: &str, hold_s: f64, end_s: f64, to: [f64; 3]) -> Self {
        Self::hover(name, 0.0, hold_s).waypoint(end_s, to)
    }

    /// Sets the description.
    pub fn description(mut self, text: &str) -> Self {
        self.description = Some(text.to_string());
        self
    }

    /// Appends a hover waypoint at `time_s` (s), `position_m` (m).
    pub fn waypoint(mut self, time_s: f64, position_m: [f64; 3]) -> Self {
        self.waypoints.push((time_s, position_m));
        self
    }

    /// The TOML text. Numbers are written with `{:?}`, which keeps a decimal point (`1.0`,
    /// not `1`) and round-trips every f64 exactly.
    pub fn toml(&self) -> String {
        let mut text = format!("name = {:?}\n", self.name);
        if let Some(d) = &self.description {
            let _ = writeln!(text, "description = {d:?}");
        }
        for (t, p) in &self.waypoints {
            let _ = write!(
                text,
                "[[waypoints]]\ntime_s = {t:?}\nposition_m = [{:?}, {:?}, {:?}]\nhover = true\n",
                p[0], p[1], p[2]
            );
        }
        text
    }

    /// Writes the track to `path` and returns the path.
    pub fn write(&self, path: impl AsRef<Path>) -> PathBuf {
        let path = path.as_ref();
        std::fs::write(path, self.toml())
            .unwrap_or_else(|e| panic!("cannot write track {}: {e}", path.display()));
        path.to_path_buf()
    }

    /// Writes the track as `dir/<file>` and returns the path as a string (for arguments).
    pub fn write_in(&self, dir: &Path, file: &str) -> String {
        self.write(dir.join(file)).display().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_track_text() {
        let t = TrackFile::step("tiny", 0.3, 1.5, [0.02, 0.0, 0.05]).description("hover, step");
        assert_eq!(
            t.toml(),
            "name = \"tiny\"\ndescription = \"hover, step\"\n\
             [[waypoints]]\ntime_s = 0.0\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n\
             [[waypoints]]\ntime_s = 0.3\nposition_m = [0.0, 0.0, 0.0]\nhover = true\n\
             [[waypoints]]\ntime_s = 1.5\nposition_m = [0.02, 0.0, 0.05]\nhover = true\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let path = t.write_in(dir.path(), "tiny.toml");
        assert_eq!(std::fs::read_to_string(path).unwrap(), t.toml());
    }
}
