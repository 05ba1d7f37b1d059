//! A study of the public iRonCub-Mk3 URDF (copied from ../shared/reference into a temporary
//! package root, never into the repository) run from the CLI, killed, refused while one of its
//! mesh files is changed (the message names the file, nothing is written), and resumed to the
//! end once the file is back.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use rusqlite::{Connection, OpenFlags};
use serde_json::Value;

const URDF: &str = "iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf";
const MESH: &str = "iRonCub-Mk3/iRonCub/meshes/stl/sim_icub3_l_elbow_prosup.stl";

fn jetcodesign(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_jetcodesign"));
    c.args(args)
        .env("RAYON_NUM_THREADS", "2")
        .env_remove("RUST_BACKTRACE");
    c
}

fn run(args: &[&str]) -> Output {
    jetcodesign(args).output().expect("the jetcodesign binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "jetcodesign {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn copy_public_model(to: &Path) {
    let from = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/ironcub-models");
    assert!(from.is_dir(), "public model expected at {}", from.display());
    let urdf = to.join(URDF);
    std::fs::create_dir_all(urdf.parent().unwrap()).unwrap();
    std::fs::copy(from.join(URDF), &urdf).unwrap();
    let meshes = Path::new(MESH).parent().unwrap();
    std::fs::create_dir_all(to.join(meshes)).unwrap();
    for entry in std::fs::read_dir(from.join(meshes)).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(meshes).join(entry.file_name())).unwrap();
    }
}

fn evaluations(db: &Path) -> i64 {
    let Ok(c) = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_ONLY) else {
        return 0;
    };
    c.query_row("SELECT count(*) FROM evaluations", [], |r| r.get(0))
        .unwrap_or(0)
}

fn state(db: &str) -> String {
    let list: Value = serde_json::from_str(&ok(&["study", "list", "--json", "--db", db])).unwrap();
    list[0]["state"].as_str().unwrap().to_string()
}

#[test]
fn urdf_study_is_killed_refused_with_a_changed_mesh_and_resumed() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("models");
    copy_public_model(&root);
    let db_path = tmp.path().join("studies.db");
    let db = db_path.to_str().unwrap().to_string();
    let urdf = root.join(URDF);
    let mut child = jetcodesign(&[
        "study", "run", "--preset", "paper-50", "--k", "3", "--population", "4",
        "--generations", "1", "--design-count", "50", "--track", "short", "--db", &db,
        "--model", urdf.to_str().unwrap(), "--package-root", root.to_str().unwrap(),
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
        assert!(started.elapsed() < Duration::from_secs(180), "no evaluation stored");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let after_kill = evaluations(&db_path);
    assert!((1..8).contains(&after_kill), "{after_kill} of 8 stored when killed");
    ok(&["study", "stop", "1", "--db", &db]);
    assert_eq!(state(&db), "stopped");
    let show = ok(&["study", "show", "1", "--db", &db]);
    assert!(show.contains("model_stl.urdf"), "study show names the robot:\n{show}");

    // One mesh changes by one bit: the resume is refused naming it, nothing is written.
    let mesh = root.join(MESH);
    let original = std::fs::read(&mesh).unwrap();
    let mut changed = original.clone();
    changed[200] ^= 1;
    std::fs::write(&mesh, &changed).unwrap();
    let out = run(&["study", "resume", "1", "--db", &db]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a changed mesh must be refused");
    assert!(err.contains("sim_icub3_l_elbow_prosup.stl") && err.contains("changed"), "{err}");
    assert_eq!(evaluations(&db_path), after_kill);
    assert_eq!(state(&db), "stopped", "the study is left untouched");

    // The file back: the study resumes to all 8 evaluations.
    std::fs::write(&mesh, &original).unwrap();
    let out = ok(&["study", "resume", "1", "--db", &db]);
    assert!(out.contains("study 1 finished: 8 evaluations"), "{out}");
    assert_eq!(evaluations(&db_path), 8);
}
