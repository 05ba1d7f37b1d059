//! The real cluster behind [`Scheduler`]: Slurm's `sbatch`, `squeue` and `scancel` on the PATH.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::Command;

use super::scheduler::{ArrayJob, JobState, QueueStates, Scheduler, TaskId, TaskStatus};

/// Slurm's client commands.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sbatch;

/// Whether `sbatch` is on the PATH (what the dashboard offers the Slurm executor on).
pub fn sbatch_available() -> bool {
    which("sbatch").is_some()
}

fn which(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

/// `0-3,5,7-9`.
pub(crate) fn array_list(tasks: &[u32]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < tasks.len() {
        let mut j = i;
        while j + 1 < tasks.len() && tasks[j + 1] == tasks[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            tasks[i].to_string()
        } else {
            format!("{}-{}", tasks[i], tasks[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// The `sbatch` arguments of an array.
fn sbatch_args(job: &ArrayJob<'_>) -> Vec<String> {
    let dir = job.dir.display();
    let mut args = vec![
        "--parsable".to_string(),
        format!("--array={}", array_list(job.tasks)),
        format!("--job-name={}", job.name),
        format!("--chdir={dir}"),
        format!("--output={dir}/chunk-%a.job-%A.log"),
        "--ntasks=1".to_string(),
        format!("--cpus-per-task={}", job.cpus_per_task),
    ];
    if let Some(p) = job.partition {
        args.push(format!("--partition={p}"));
    }
    args.extend(job.extra_args.iter().cloned());
    args.push(job.script.display().to_string());
    args
}

/// Runs a Slurm command; its stdout, or its stderr as the error.
fn run(program: &str, args: &[String]) -> Result<String, String> {
    let out = Command::new(program).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            format!("{program} not found on the PATH (the Slurm executor needs the Slurm client commands)")
        } else {
            format!("cannot run {program}: {e}")
        }
    })?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!(
            "{program} {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Reads `squeue -o "%F %K %T %j"` lines: job id, array index (`N/A` for an array's own
/// record), state, name.
fn parse_queue(text: &str) -> QueueStates {
    let mut states = BTreeMap::new();
    for line in text.lines() {
        let mut fields = line.split_whitespace();
        if let (Some(job), Some(task), Some(state), Some(name)) =
            (fields.next(), fields.next(), fields.next(), fields.next())
        {
            let task = match task.parse::<u32>() {
                Ok(t) => Some(t),
                Err(_) if task == "N/A" => None,
                Err(_) => continue,
            };
            states.insert(
                (job.to_string(), task),
                TaskStatus {
                    state: JobState::parse(state),
                    name: name.to_string(),
                },
            );
        }
    }
    states
}

impl Scheduler for Sbatch {
    fn submit(&mut self, job: &ArrayJob<'_>) -> Result<String, String> {
        let out = run("sbatch", &sbatch_args(job))?;
        // `--parsable` prints `ID` or `ID;CLUSTER`.
        out.trim()
            .split(';')
            .next()
            .filter(|j| !j.is_empty() && j.chars().all(|c| c.is_ascii_digit()))
            .map(str::to_string)
            .ok_or_else(|| format!("sbatch printed '{}' instead of a job id", out.trim()))
    }

    fn query(&mut self, jobs: &BTreeSet<String>) -> Result<Option<QueueStates>, String> {
        let list = jobs.iter().cloned().collect::<Vec<_>>().join(",");
        let out = Command::new("squeue")
            .args(["-h", "-r", "-t", "all", "-o", "%F %K %T %j", "-j", &list])
            .output()
            .map_err(|e| format!("cannot run squeue: {e}"))?;
        if !out.status.success() {
            // Jobs the controller forgot (all of those asked about) are not an error: they vanished.
            if String::from_utf8_lossy(&out.stderr).contains("Invalid job id") {
                return Ok(Some(BTreeMap::new()));
            }
            return Ok(None);
        }
        Ok(Some(parse_queue(&String::from_utf8_lossy(&out.stdout))))
    }

    fn cancel(&mut self, tasks: &[TaskId]) -> Result<(), String> {
        let args: Vec<String> = tasks.iter().map(TaskId::to_string).collect();
        run("scancel", &args).map(|_| ())
    }

    /// `sinfo -h -o %C` gives allocated/idle/other/total CPUs per partition line; the totals
    /// are summed.
    fn cpus(&mut self, partition: Option<&str>) -> Option<usize> {
        let mut args = vec!["-h".to_string(), "-o".into(), "%C".into()];
        if let Some(p) = partition {
            args.push(format!("--partition={p}"));
        }
        let out = Command::new("sinfo").args(&args).output().ok()?;
        if !out.status.success() {
            return None;
        }
        let total: usize = String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.trim().rsplit('/').next()?.parse::<usize>().ok())
            .sum();
        (total > 0).then_some(total)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn array_lists_are_compressed_ranges() {
        assert_eq!(array_list(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_list(&[0, 2, 3, 4, 7, 9, 10]), "0,2-4,7,9-10");
        assert_eq!(array_list(&[5]), "5");
    }

    #[test]
    fn squeue_lines_become_states() {
        let q = parse_queue(
            "12 0 COMPLETED jc-study1-gen0\n12 1 RUNNING jc-study1-gen0\n13 N/A CANCELLED jc-study1-gen0\n\
             garbage\n14 x PENDING n\n",
        );
        assert_eq!(q.len(), 3);
        assert_eq!(q[&("12".into(), Some(0))].state, JobState::Completed);
        assert_eq!(q[&("12".into(), Some(1))].state, JobState::Running);
        assert_eq!(q[&("13".into(), None)].state, JobState::Cancelled);
        assert_eq!(q[&("13".into(), None)].name, "jc-study1-gen0");
    }

    #[test]
    fn sbatch_arguments_hold_the_array_and_the_options() {
        let extra = vec!["--time=10".to_string()];
        let args = sbatch_args(&ArrayJob {
            name: "jc-study3-gen2",
            dir: Path::new("/w"),
            script: Path::new("/w/task.sh"),
            tasks: &[0, 1, 3],
            cpus_per_task: 2,
            partition: Some("p"),
            extra_args: &extra,
        });
        assert_eq!(
            args,
            [
                "--parsable",
                "--array=0-1,3",
                "--job-name=jc-study3-gen2",
                "--chdir=/w",
                "--output=/w/chunk-%a.job-%A.log",
                "--ntasks=1",
                "--cpus-per-task=2",
                "--partition=p",
                "--time=10",
                "/w/task.sh"
            ]
        );
    }
}
