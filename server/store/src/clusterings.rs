//! The `design_sets` and `clusterings` tables: the design basis a study searches, shared by
//! studies with identical settings and content.

use rusqlite::{OptionalExtension, Transaction, params};

use crate::db::NOW;
use crate::error::StoreError;
use crate::records::{ClusteringRow, NewClustering, NewDesignSet};
use crate::store::Store;

impl Store {
    /// The clustering a study searches, with its design set.
    pub fn clustering(&self, id: i64) -> Result<ClusteringRow, StoreError> {
        self.db
            .conn
            .query_row(
                "SELECT c.id, c.design_set_id, d.settings_json, d.design_count, d.content_hash,
                        c.settings_json, c.cluster_count, c.content_hash, c.representatives_json
                 FROM clusterings c JOIN design_sets d ON d.id = c.design_set_id WHERE c.id = ?1",
                [id],
                |r| {
                    Ok(ClusteringRow {
                        id: r.get(0)?,
                        design_set_id: r.get(1)?,
                        design_settings_json: r.get(2)?,
                        design_count: r.get::<_, i64>(3)? as usize,
                        design_hash: r.get(4)?,
                        settings_json: r.get(5)?,
                        cluster_count: r.get::<_, i64>(6)? as usize,
                        content_hash: r.get(7)?,
                        representatives_json: r.get(8)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.db.err(e))?
            .ok_or_else(|| StoreError::UnknownClustering {
                path: self.db.path.clone(),
                id,
            })
    }
}

/// Records a design set and its clustering inside `tx`, reusing identical rows (same
/// settings and content hash); returns the clustering's id.
pub(crate) fn insert_basis(
    tx: &Transaction<'_>,
    design_set: &NewDesignSet,
    clustering: &NewClustering,
) -> rusqlite::Result<i64> {
    tx.execute(
        &format!(
            "INSERT OR IGNORE INTO design_sets (settings_json, design_count, content_hash, created_at)
             VALUES (?1, ?2, ?3, {NOW})"
        ),
        params![
            design_set.settings_json,
            design_set.design_count as i64,
            design_set.content_hash
        ],
    )
    ?;
    let design_set_id: i64 = tx.query_row(
        "SELECT id FROM design_sets WHERE settings_json = ?1 AND content_hash = ?2",
        params![design_set.settings_json, design_set.content_hash],
        |r| r.get(0),
    )?;
    tx.execute(
        &format!(
            "INSERT OR IGNORE INTO clusterings
             (design_set_id, settings_json, cluster_count, content_hash, representatives_json, created_at)
             VALUES (?1, ?2, ?3, ?4, ?5, {NOW})"
        ),
        params![
            design_set_id,
            clustering.settings_json,
            clustering.cluster_count as i64,
            clustering.content_hash,
            clustering.representatives_json
        ],
    )
    ?;
    let clustering_id: i64 = tx.query_row(
        "SELECT id FROM clusterings
             WHERE design_set_id = ?1 AND settings_json = ?2 AND content_hash = ?3",
        params![
            design_set_id,
            clustering.settings_json,
            clustering.content_hash
        ],
        |r| r.get(0),
    )?;
    // A row stored before representatives carried their cluster's spread has the same
    // clustering (same content hash, so the same representatives and members) without it:
    // give it the new representatives, which only add the spread. Rows that have it are
    // never rewritten.
    tx.execute(
        "UPDATE clusterings SET representatives_json = ?1
         WHERE id = ?2 AND instr(representatives_json, '\"spread\"') = 0
           AND instr(?1, '\"spread\"') > 0",
        params![clustering.representatives_json, clustering_id],
    )?;
    Ok(clustering_id)
}
