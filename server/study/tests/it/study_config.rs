//! Study presets, overrides and their validation.

use jc_optimize::Gene;
use jc_study::{Overrides, Preset, StudyConfig, StudyError};

fn overrides() -> Overrides {
    Overrides {
        track: Some("short".into()),
        ..Overrides::default()
    }
}

#[test]
fn presets_follow_table_ii_with_even_populations() {
    let expect = [
        ("paper-50", 50, 25, 26),
        ("paper-100", 100, 40, 40),
        ("paper-250", 250, 100, 100),
    ];
    for (name, k, paper_pop, pop) in expect {
        let preset: Preset = name.parse().unwrap();
        assert_eq!(preset.name(), name);
        assert_eq!(preset.paper_population(), paper_pop);
        let c = StudyConfig::from_preset(preset, &overrides()).unwrap();
        assert_eq!(c.clustering.k, k);
        assert_eq!(c.nsga2.population_size, pop);
        assert_eq!(c.nsga2.generations, 60);
        assert_eq!(c.doe.count, 5000);
        assert_eq!(c.seed, 1);
        assert_eq!((c.doe.seed, c.clustering.seed, c.nsga2.seed), (1, 1, 1));
        assert_eq!(c.mpc_period_s, 0.005);
        assert_eq!(c.total_evaluations(), pop * 61);
        // The paper's variation rates: 90 % crossover, 1/9 per-gene mutation.
        assert_eq!(c.nsga2.crossover_probability, 0.9);
        assert_eq!(c.nsga2.mutation_probability, Some(1.0 / 9.0));
    }
    let c = StudyConfig::from_preset(Preset::Paper100, &Overrides::default()).unwrap();
    assert_eq!(c.track.name(), "gates");
}

#[test]
fn the_space_is_one_categorical_and_eight_log_weights() {
    let c = StudyConfig::from_preset(
        Preset::Paper100,
        &Overrides {
            k: Some(12),
            design_count: Some(300),
            ..overrides()
        },
    )
    .unwrap();
    let space = c.space();
    assert_eq!(space.len(), 9);
    assert_eq!(space.genes[0], Gene::Categorical { choices: 12 });
    for g in &space.genes[1..] {
        assert_eq!(
            *g,
            Gene::Real {
                low: -1.0,
                high: 1.0
            }
        );
    }
}

#[test]
fn overrides_apply_and_the_config_round_trips_through_json() {
    let c = StudyConfig::from_preset(
        Preset::Paper250,
        &Overrides {
            name: Some("mine".into()),
            k: Some(20),
            population: Some(8),
            generations: Some(3),
            design_count: Some(400),
            seed: Some(77),
            mpc_period_s: Some(0.01),
            ..overrides()
        },
    )
    .unwrap();
    assert_eq!(c.name, "mine");
    assert_eq!(
        (c.clustering.k, c.nsga2.population_size, c.nsga2.generations),
        (20, 8, 3)
    );
    assert_eq!((c.doe.count, c.doe.seed, c.nsga2.seed), (400, 77, 77));
    assert_eq!(c.mpc_period_s, 0.01);
    let json = serde_json::to_string(&c).unwrap();
    let back: StudyConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, c);
}

fn field_error(o: Overrides) -> (String, String) {
    match StudyConfig::from_preset(Preset::Paper50, &o) {
        Err(StudyError::Setting { field, value, .. }) => (field.to_string(), value),
        other => panic!("expected a setting error, got {other:?}"),
    }
}

#[test]
fn bad_overrides_are_named() {
    for bad in [0, 2, 3, 5, 41] {
        let o = Overrides {
            population: Some(bad),
            ..overrides()
        };
        assert_eq!(field_error(o), ("population".into(), bad.to_string()));
    }
    let o = Overrides {
        generations: Some(0),
        ..overrides()
    };
    assert_eq!(field_error(o), ("generations".into(), "0".into()));
    let o = Overrides {
        k: Some(201),
        design_count: Some(200),
        ..overrides()
    };
    assert_eq!(field_error(o), ("k".into(), "201".into()));
    let o = Overrides {
        k: Some(0),
        ..overrides()
    };
    assert_eq!(field_error(o), ("k".into(), "0".into()));
    // 7 ms does not divide the 100 ms throttle period; 2.5 ms is not a whole physics step.
    for ms in [7.0, 2.5, 0.0, -5.0] {
        let o = Overrides {
            mpc_period_s: Some(ms / 1000.0),
            ..overrides()
        };
        assert_eq!(field_error(o).0, "mpc_period_ms", "{ms} ms");
    }
    let o = Overrides {
        track: Some("/nonexistent/track.toml".into()),
        ..Overrides::default()
    };
    assert_eq!(
        field_error(o),
        ("track".into(), "/nonexistent/track.toml".into())
    );
    let err = "paper-75".parse::<Preset>().unwrap_err();
    assert!(err.to_string().contains("paper-75") && err.to_string().contains("paper-100"));
}

#[test]
fn a_malformed_track_file_is_reported_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.toml");
    std::fs::write(&path, "name = \"x\"\n[[waypoints]]\ntime_s = \"soon\"\n").unwrap();
    let err = StudyConfig::from_preset(
        Preset::Paper50,
        &Overrides {
            track: Some(path.display().to_string()),
            ..Overrides::default()
        },
    )
    .unwrap_err();
    assert!(matches!(err, StudyError::Track(_)), "{err:?}");
    assert!(err.to_string().contains("broken.toml"), "{err}");
}
