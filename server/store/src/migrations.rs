//! Versioned schema migrations: `MIGRATIONS[i]` brings a database from version i to i + 1.

/// The schema version this build writes and understands.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// Migration scripts in order; append, never edit a released one.
pub(crate) const MIGRATIONS: &[&str] = &[
    include_str!("migrations/0001_initial.sql"),
    include_str!("migrations/0002_slurm.sql"),
    include_str!("migrations/0003_robot.sql"),
    include_str!("migrations/0004_pruning.sql"),
    include_str!("migrations/0005_steady.sql"),
    include_str!("migrations/0006_stall_note.sql"),
    include_str!("migrations/0007_campaigns.sql"),
    include_str!("migrations/0008_robust.sql"),
    include_str!("migrations/0009_stress.sql"),
];
