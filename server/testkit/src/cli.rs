//! The command-line runner.
//!
//! Rules, the same for every test:
//! - **Backtraces off.** `RUST_BACKTRACE` and `RUST_LIB_BACKTRACE` are set to `0` for the child,
//!   whatever the test's environment, so error messages (anyhow's included) read the same on
//!   every machine and a panic is recognisable by its `panicked at` line alone.
//! - **Working directory.** The child runs in a fresh temporary directory owned by the
//!   [`Cli`] (removed with it) unless the test names one with [`Cli::in_dir`]; a relative
//!   output path therefore never lands in the repository.
//! - **No panics.** Every run through [`Cli::run`], [`Cli::ok`] and [`Cli::fails`] fails the
//!   test if the binary's stderr holds `panicked at`: bad input must be a clear error.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// What a panic of a Rust program prints on stderr.
const PANIC_MARK: &str = "panicked at";

/// Where the child runs.
enum WorkDir {
    Temp(tempfile::TempDir),
    Given(PathBuf),
}

/// A runner for one binary with its environment and working directory.
pub struct Cli {
    bin: PathBuf,
    dir: WorkDir,
    env: Vec<(OsString, Option<OsString>)>,
}

impl Cli {
    /// Runs `bin` (pass `env!("CARGO_BIN_EXE_jetcodesign")`) in a fresh temporary directory.
    pub fn new(bin: impl Into<PathBuf>) -> Self {
        let dir = tempfile::tempdir().expect("a temporary directory for the CLI under test");
        Self {
            bin: bin.into(),
            dir: WorkDir::Temp(dir),
            env: Vec::new(),
        }
    }

    /// Runs in `dir` instead of the temporary directory.
    pub fn in_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.dir = WorkDir::Given(dir.into());
        self
    }

    /// Sets an environment variable for every run.
    pub fn env(mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> Self {
        let key = key.as_ref().to_os_string();
        self.env.retain(|(k, _)| *k != key);
        self.env.push((key, Some(value.as_ref().to_os_string())));
        self
    }

    /// Removes an environment variable for every run.
    pub fn env_remove(mut self, key: impl AsRef<OsStr>) -> Self {
        let key = key.as_ref().to_os_string();
        self.env.retain(|(k, _)| *k != key);
        self.env.push((key, None));
        self
    }

    /// Caps the child's thread pool (`RAYON_NUM_THREADS`).
    pub fn threads(self, n: usize) -> Self {
        self.env("RAYON_NUM_THREADS", n.to_string())
    }

    /// The directory the child runs in.
    pub fn dir(&self) -> &Path {
        match &self.dir {
            WorkDir::Temp(t) => t.path(),
            WorkDir::Given(p) => p,
        }
    }

    /// The command for `args`, with the rules applied, for a test that spawns and watches the
    /// process itself (check its stderr with [`assert_no_panic`]).
    pub fn command<I, S>(&self, args: I) -> Command
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let mut c = Command::new(&self.bin);
        c.args(args)
            .current_dir(self.dir())
            .env("RUST_BACKTRACE", "0")
            .env("RUST_LIB_BACKTRACE", "0");
        for (k, v) in &self.env {
            match v {
                Some(v) => c.env(k, v),
                None => c.env_remove(k),
            };
        }
        c
    }

    /// Runs to the end and returns what it printed; fails the test if it panicked.
    pub fn run<I, S>(&self, args: I) -> Output
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let args: Vec<OsString> = args.into_iter().map(|a| a.as_ref().into()).collect();
        let out = self
            .command(&args)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", self.bin.display()));
        assert_no_panic(&describe(&args), &String::from_utf8_lossy(&out.stderr));
        out
    }

    /// Runs and expects success; returns stdout.
    pub fn ok<I, S>(&self, args: I) -> String
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let args: Vec<OsString> = args.into_iter().map(|a| a.as_ref().into()).collect();
        let out = self.run(&args);
        assert!(
            out.status.success(),
            "{} failed ({}):\nstdout:\n{}\nstderr:\n{}",
            describe(&args),
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).expect("stdout is UTF-8")
    }

    /// Runs and expects failure (a clear error, not a panic); returns stderr.
    pub fn fails<I, S>(&self, args: I) -> String
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let args: Vec<OsString> = args.into_iter().map(|a| a.as_ref().into()).collect();
        let out = self.run(&args);
        assert!(
            !out.status.success(),
            "{} should fail; stdout:\n{}",
            describe(&args),
            String::from_utf8_lossy(&out.stdout)
        );
        String::from_utf8(out.stderr).expect("stderr is UTF-8")
    }
}

/// Fails the test if `stderr` (of the run described by `what`) shows a panic.
pub fn assert_no_panic(what: &str, stderr: &str) {
    assert!(
        !stderr.contains(PANIC_MARK),
        "{what} panicked (bad input must be a clear error):\n{stderr}"
    );
}

fn describe(args: &[OsString]) -> String {
    let shown: Vec<String> = args
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    format!("jetcodesign {}", shown.join(" "))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sh` stands in for the binary: the rules hold for any program.
    fn sh() -> Cli {
        Cli::new("/bin/sh")
    }

    #[test]
    fn runs_in_its_own_directory_with_backtraces_off() {
        let cli = sh().env("JC_X", "1");
        let out = cli.ok([
            "-c",
            "pwd; echo $RUST_BACKTRACE $RUST_LIB_BACKTRACE $JC_X; touch here",
        ]);
        let lines: Vec<&str> = out.lines().collect();
        let dir = cli.dir().canonicalize().unwrap();
        assert_eq!(Path::new(lines[0]).canonicalize().unwrap(), dir);
        assert_eq!(lines[1], "0 0 1");
        assert!(
            dir.join("here").exists(),
            "relative outputs land in the run's directory"
        );
        let given = tempfile::tempdir().unwrap();
        let cli = sh().in_dir(given.path()).threads(3).env_remove("HOME");
        let out = cli.ok(["-c", "echo $RAYON_NUM_THREADS ${HOME:-none}; touch there"]);
        assert_eq!(out.trim(), "3 none");
        assert!(given.path().join("there").exists());
    }

    #[test]
    fn failures_return_stderr() {
        let err = sh().fails(["-c", "echo 'bad input: x' >&2; exit 2"]);
        assert_eq!(err.trim(), "bad input: x");
    }

    #[test]
    #[should_panic(expected = "panicked (bad input must be a clear error)")]
    fn a_panic_fails_the_test_even_when_failure_was_expected() {
        sh().fails([
            "-c",
            "echo \"thread 'main' panicked at src/x.rs:1:1:\" >&2; exit 101",
        ]);
    }

    #[test]
    #[should_panic(expected = "should fail")]
    fn unexpected_success_fails_the_test() {
        sh().fails(["-c", "true"]);
    }
}
