//! The options of the Slurm executor, stored with the study, and their checks.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Options of the Slurm executor, stored with the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// `--partition`; the cluster's default partition when `None`.
    #[serde(default)]
    pub partition: Option<String>,
    /// Evaluations per array task; (evaluation, scenario) flights for a robust study.
    pub chunk: usize,
    /// `--cpus-per-task`, also the worker's thread count.
    pub cpus_per_task: usize,
    /// More `sbatch` arguments, one per element (e.g. `--time=1:00:00`).
    #[serde(default)]
    pub extra_args: Vec<String>,
    /// Shared folder for batch and results files; `None`: `<database>.slurm` next to it.
    #[serde(default)]
    pub workdir: Option<PathBuf>,
    /// The `jetcodesign` binary the tasks run, as the nodes see it; `None`: the running binary.
    #[serde(default)]
    pub worker: Option<PathBuf>,
    /// How many times a failed or vanished task is submitted again before the run fails.
    pub retries: u32,
}

impl Default for SlurmSettings {
    fn default() -> Self {
        Self {
            partition: None,
            chunk: 4,
            cpus_per_task: 1,
            extra_args: Vec::new(),
            workdir: None,
            worker: None,
            retries: 3,
        }
    }
}

/// sbatch options the executor sets itself.
const OWN_OPTIONS: [&str; 8] = [
    "--array",
    "-a",
    "--parsable",
    "--wrap",
    "--output",
    "-o",
    "--chdir",
    "-D",
];

impl SlurmSettings {
    /// Checks the options; `field` names the offending one.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.chunk == 0 {
            return Err(("slurm_chunk", "must be at least 1".into()));
        }
        if self.cpus_per_task == 0 {
            return Err(("slurm_cpus_per_task", "must be at least 1".into()));
        }
        if let Some(p) = &self.partition
            && (p.is_empty() || p.chars().any(|c| c.is_whitespace() || c == ','))
        {
            return Err(("slurm_partition", format!("'{p}' is not a partition name")));
        }
        for a in &self.extra_args {
            let name = a.split('=').next().unwrap_or(a);
            if OWN_OPTIONS.contains(&name) {
                return Err((
                    "slurm_extra",
                    format!("{name} is set by jetcodesign itself and cannot be given"),
                ));
            }
        }
        Ok(())
    }

    /// Splits `--slurm-extra "ARGS"` into arguments at white space (no shell quoting).
    pub fn split_extra(args: &str) -> Vec<String> {
        args.split_whitespace().map(String::from).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_set_by_the_executor_are_refused() {
        let mut s = SlurmSettings {
            extra_args: SlurmSettings::split_extra("--time=10 --array=0-3"),
            ..SlurmSettings::default()
        };
        assert_eq!(s.validate().unwrap_err().0, "slurm_extra");
        s.extra_args = SlurmSettings::split_extra("  --time=10   --qos=short ");
        assert_eq!(s.extra_args, ["--time=10", "--qos=short"]);
        assert!(s.validate().is_ok());
        s.chunk = 0;
        assert_eq!(s.validate().unwrap_err().0, "slurm_chunk");
        s.chunk = 2;
        s.partition = Some("a b".into());
        assert_eq!(s.validate().unwrap_err().0, "slurm_partition");
    }
}
