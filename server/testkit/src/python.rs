//! Runs a Python reference script (the cross-checks against pinocchio, scikit-learn, MuJoCo,
//! meshcat-python, pymoo, …) and reads the JSON it prints on stdout. A missing interpreter or
//! package fails the test with the packages named (`tests/requirements.txt` lists them all).

use std::ffi::{OsStr, OsString};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use serde_json::Value;

/// One invocation of `python3 SCRIPT ARGS...`, optionally fed on stdin.
pub struct Python {
    script: PathBuf,
    needs: String,
    args: Vec<OsString>,
    stdin: Option<String>,
}

impl Python {
    /// `script` (an absolute path, e.g. `concat!(env!("CARGO_MANIFEST_DIR"), "/tests/x.py")`);
    /// `needs` names what it imports, for the failure message (e.g. "scikit-learn").
    pub fn new(script: impl Into<PathBuf>, needs: &str) -> Self {
        Self {
            script: script.into(),
            needs: needs.to_string(),
            args: Vec::new(),
            stdin: None,
        }
    }

    /// Appends a command-line argument.
    pub fn arg(mut self, arg: impl AsRef<OsStr>) -> Self {
        self.args.push(arg.as_ref().to_os_string());
        self
    }

    /// Appends command-line arguments.
    pub fn args<I, S>(mut self, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        self.args
            .extend(args.into_iter().map(|a| a.as_ref().to_os_string()));
        self
    }

    /// Text written to the script's stdin.
    pub fn stdin(mut self, text: impl Into<String>) -> Self {
        self.stdin = Some(text.into());
        self
    }

    /// Runs the script to the end and parses its stdout as JSON.
    pub fn json(self) -> Value {
        let name = self
            .script
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.script.display().to_string());
        let mut child = Command::new("python3")
            .arg(&self.script)
            .args(&self.args)
            .stdin(if self.stdin.is_some() {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "cannot start python3 for {name}: {e} (it needs python3 with {})",
                    self.needs
                )
            });
        if let Some(text) = &self.stdin {
            let mut pipe = child.stdin.take().expect("stdin is piped");
            pipe.write_all(text.as_bytes())
                .unwrap_or_else(|e| panic!("cannot feed {name}: {e}"));
        }
        let out = child
            .wait_with_output()
            .unwrap_or_else(|e| panic!("{name} did not finish: {e}"));
        assert!(
            out.status.success(),
            "{name} failed ({}); is {} installed? (see tests/requirements.txt)\nstdout:\n{}\nstderr:\n{}",
            out.status,
            self.needs,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
            panic!(
                "{name} printed no JSON ({e}):\n{}",
                String::from_utf8_lossy(&out.stdout)
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn script(dir: &std::path::Path, body: &str) -> PathBuf {
        let path = dir.join("echo.py");
        std::fs::write(&path, body).unwrap();
        path
    }

    #[test]
    fn arguments_and_stdin_reach_the_script() {
        let dir = tempfile::tempdir().unwrap();
        let path = script(
            dir.path(),
            "import json, sys\nprint(json.dumps({'args': sys.argv[1:], 'stdin': sys.stdin.read()}))\n",
        );
        let v = Python::new(&path, "nothing")
            .arg("a")
            .args(["b", "c"])
            .stdin("{\"x\": 1}")
            .json();
        assert_eq!(v["args"], serde_json::json!(["a", "b", "c"]));
        assert_eq!(v["stdin"], "{\"x\": 1}");
    }

    #[test]
    fn a_failing_script_names_what_it_needs() {
        let dir = tempfile::tempdir().unwrap();
        let path = script(dir.path(), "import sys\nsys.exit('no module named foo')\n");
        let e = std::panic::catch_unwind(|| Python::new(&path, "the foo package").json());
        let message = e.unwrap_err().downcast_ref::<String>().unwrap().clone();
        assert!(
            message.contains("echo.py failed") && message.contains("is the foo package installed"),
            "{message}"
        );
    }
}
