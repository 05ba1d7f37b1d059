//! The one check of a user's executor choice, shared by `study run`'s flags and
//! `POST /api/studies`'s keys: what each refuses, with which field and message.

use jc_study::executor::settings::{ExecutorRequest, MAX_SLURM_COUNT, Origin, Problem};
use jc_study::executor::slurm::sbatch_available;
use jc_study::{ExecutorSettings, SlurmSettings};

fn slurm() -> ExecutorRequest {
    ExecutorRequest {
        executor: Some("slurm".into()),
        ..ExecutorRequest::default()
    }
}

#[test]
fn nothing_given_is_the_local_pool() {
    for origin in [Origin::CommandLine, Origin::Http] {
        assert_eq!(
            ExecutorRequest::default().resolve(origin),
            Ok(ExecutorSettings::Local)
        );
    }
}

#[test]
fn slurm_options_need_the_slurm_executor_named_as_each_origin_names_them() {
    let request = ExecutorRequest {
        slurm_chunk: Some(2),
        slurm_retries: Some(1),
        ..ExecutorRequest::default()
    };
    let e = request.resolve(Origin::CommandLine).unwrap_err();
    // The first one given, in the order of the flags.
    assert_eq!(e.field, "slurm_chunk");
    assert_eq!(e.problem, Problem::NeedsSlurm);
    assert_eq!(
        e.message(Origin::CommandLine),
        "--slurm-chunk needs --executor slurm"
    );
    assert_eq!(
        e.message(Origin::Http),
        "slurm_chunk needs \"executor\": \"slurm\""
    );
}

#[test]
fn an_unknown_executor_is_refused() {
    let e = ExecutorRequest {
        executor: Some("kubernetes".into()),
        ..ExecutorRequest::default()
    }
    .resolve(Origin::Http)
    .unwrap_err();
    assert_eq!(e.field, "executor");
    assert_eq!(
        e.message(Origin::Http),
        "executor: unknown executor 'kubernetes' (expected local or slurm)"
    );
}

#[test]
fn out_of_range_and_malformed_options_name_their_field() {
    let cases = [
        (
            ExecutorRequest {
                slurm_chunk: Some(0),
                ..slurm()
            },
            "slurm_chunk",
            "--slurm-chunk: must be at least 1",
        ),
        (
            ExecutorRequest {
                slurm_cpus_per_task: Some(MAX_SLURM_COUNT + 1),
                ..slurm()
            },
            "slurm_cpus_per_task",
            "--slurm-cpus-per-task: 10001 is more than 10000",
        ),
        (
            ExecutorRequest {
                slurm_partition: Some("a,b".into()),
                ..slurm()
            },
            "slurm_partition",
            "--slurm-partition: 'a,b' is not a partition name",
        ),
        (
            ExecutorRequest {
                slurm_extra: Some("--time=1:00:00 --array=0-3".into()),
                ..slurm()
            },
            "slurm_extra",
            "--slurm-extra: --array is set by jetcodesign itself and cannot be given",
        ),
        (
            ExecutorRequest {
                slurm_worker: Some("/nonexistent/jetcodesign".into()),
                ..slurm()
            },
            "slurm_worker",
            "--slurm-worker: no such file /nonexistent/jetcodesign",
        ),
    ];
    for (request, field, message) in cases {
        let e = request.resolve(Origin::CommandLine).unwrap_err();
        assert_eq!(e.field, field, "{request:?}");
        assert_eq!(e.message(Origin::CommandLine), message);
    }
}

#[test]
fn over_http_no_path_is_accepted() {
    for (request, field) in [
        (
            ExecutorRequest {
                slurm_worker: Some("/usr/bin/true".into()),
                ..slurm()
            },
            "slurm_worker",
        ),
        (
            ExecutorRequest {
                workdir: Some("/tmp".into()),
                ..slurm()
            },
            "workdir",
        ),
        (
            ExecutorRequest {
                slurm_extra: Some("--comment=a/b".into()),
                ..slurm()
            },
            "slurm_extra",
        ),
    ] {
        let e = request.resolve(Origin::Http).unwrap_err();
        assert_eq!(e.field, field);
        assert!(
            e.message(Origin::Http).contains("not accepted over HTTP"),
            "{}",
            e.message(Origin::Http)
        );
    }
    // The same sbatch argument is the command line's to give.
    let cli = ExecutorRequest {
        slurm_extra: Some("--comment=a/b".into()),
        ..slurm()
    }
    .resolve(Origin::CommandLine);
    assert!(
        cli.as_ref()
            .err()
            .is_none_or(|e| e.problem == Problem::NoSbatch),
        "{cli:?}"
    );
}

#[test]
fn a_valid_slurm_request_gets_the_defaults_or_the_missing_sbatch_named() {
    let request = ExecutorRequest {
        slurm_partition: Some("  compute ".into()),
        slurm_chunk: Some(2),
        slurm_extra: Some(" --time=1:00:00   --qos=short ".into()),
        ..slurm()
    };
    let resolved = request.resolve(Origin::Http);
    if sbatch_available() {
        let defaults = SlurmSettings::default();
        assert_eq!(
            resolved,
            Ok(ExecutorSettings::Slurm(SlurmSettings {
                partition: Some("compute".into()),
                chunk: 2,
                cpus_per_task: defaults.cpus_per_task,
                extra_args: vec!["--time=1:00:00".into(), "--qos=short".into()],
                workdir: None,
                worker: None,
                retries: defaults.retries,
            }))
        );
    } else {
        let e = resolved.unwrap_err();
        assert_eq!((e.field, &e.problem), ("executor", &Problem::NoSbatch));
        assert!(
            e.message(Origin::CommandLine)
                .starts_with("--executor slurm: sbatch is not on the PATH"),
            "{}",
            e.message(Origin::CommandLine)
        );
    }
}
