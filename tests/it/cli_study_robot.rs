//! A study of the public iRonCub-Mk3 URDF (copied from ../shared/reference into a temporary
//! package root, never into the repository) run from the CLI, killed, refused while one of its
//! mesh files is changed (the message names the file, nothing is written), and resumed to the
//! end once the file is back. The refusal prints its cause once.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use jc_testkit::Cli;
use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const MESH: &str = "iRonCub-Mk3/iRonCub/meshes/stl/sim_icub3_l_elbow_prosup.stl";

fn evaluations(db: &Path) -> i64 {
    let Ok(c) = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY) else {
        return 0;
    };
    c.query_row("SELECT count(*) FROM evaluations", [], |r| r.get(0))
        .unwrap_or(0)
}

fn state(cli: &Cli, db: &str) -> String {
    let list: Value =
        serde_json::from_str(&cli.ok(["study", "list", "--json", "--db", db])).unwrap();
    list[0]["state"].as_str().unwrap().to_string()
}

#[test]
fn urdf_study_is_killed_refused_with_a_changed_mesh_and_resumed() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("models");
    let urdf = jc_testkit::copy_reference_model(&root);
    let db_path = tmp.path().join("studies.db");
    let db = db_path.to_str().unwrap().to_string();
    let cli = Cli::new(env!("CARGO_BIN_EXE_jetcodesign")).threads(2);
    let mut child = cli
        .command([
            "study",
            "run",
            "--preset",
            "paper-50",
            "--k",
            "3",
            "--population",
            "4",
            "--generations",
            "1",
            "--design-count",
            "50",
            "--track",
            "short",
            "--db",
            db.as_str(),
            "--model",
            urdf.to_str().unwrap(),
            "--package-root",
            root.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while evaluations(&db_path) < 1 {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            panic!("study run exited ({status}) before its first evaluation: {err}");
        }
        assert!(
            started.elapsed() < Duration::from_secs(180),
            "no evaluation stored"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let after_kill = evaluations(&db_path);
    assert!(
        (1..8).contains(&after_kill),
        "{after_kill} of 8 stored when killed"
    );
    cli.ok(["study", "stop", "1", "--db", db.as_str()]);
    assert_eq!(state(&cli, &db), "stopped");
    let show = cli.ok(["study", "show", "1", "--db", db.as_str()]);
    assert!(
        show.contains("model_stl.urdf"),
        "study show names the robot:\n{show}"
    );

    // One mesh changes by one bit: the resume is refused naming it, nothing is written.
    let mesh = root.join(MESH);
    let original = std::fs::read(&mesh).unwrap();
    let mut changed = original.clone();
    changed[200] ^= 1;
    std::fs::write(&mesh, &changed).unwrap();
    let err = cli.fails(["study", "resume", "1", "--db", db.as_str()]);
    assert!(
        err.contains("sim_icub3_l_elbow_prosup.stl") && err.contains("changed"),
        "{err}"
    );
    // The cause is printed once, not again under "Caused by:".
    assert_eq!(
        err.matches("changed since the study was created").count(),
        1,
        "{err}"
    );
    assert_eq!(evaluations(&db_path), after_kill);
    assert_eq!(state(&cli, &db), "stopped", "the study is left untouched");

    // The file back: the study resumes to all 8 evaluations.
    std::fs::write(&mesh, &original).unwrap();
    let out = cli.ok(["study", "resume", "1", "--db", db.as_str()]);
    assert!(out.contains("study 1 finished: 8 evaluations"), "{out}");
    assert_eq!(evaluations(&db_path), 8);
}
