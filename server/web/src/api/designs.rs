//! A study's representative designs: details (parameters, mass properties, jets, screening)
//! and their robot model as URDF or MJCF with meshes, downloaded as one tar archive.

use std::path::Path as FsPath;
use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, RawQuery, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use jc_design::Workbench;
use jc_design::screening::ScreeningReport;
use jc_model::DesignParams;
use jc_model::kinematics::{link_poses, whole_body};
use jc_study::runner::representatives;
use jc_study::{Representative, study_robot};
use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::api::studies::read_store;
use crate::api::{parse_id, parse_query};
use crate::error::{ApiError, blocking};
use crate::state::AppState;

/// One representative design in full.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignDetail {
    pub study_id: i64,
    pub design_id: u32,
    pub cluster: usize,
    /// Designs in its cluster.
    pub cluster_size: usize,
    /// Its cluster's per-parameter spread (as in `GET /api/studies/{id}`'s representatives);
    /// `null` for a study stored before spreads were.
    pub spread: Option<Vec<jc_design::ParamSpread>>,
    /// The 8 parameters (increments per side; deg and mm as in the paper's Table III).
    pub params: DesignParams,
    /// At the home posture, root link at the world origin.
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    /// About the CoM, world axes (kg m²).
    pub centroidal_inertia_kgm2: [[f64; 3]; 3],
    pub jets: Vec<Jet>,
    pub screening: ScreeningReport,
    /// Evaluations of the study that flew this design.
    pub evaluations: usize,
}

/// A jet at the home posture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Jet {
    pub name: String,
    pub position_m: [f64; 3],
    /// Direction of the thrust force.
    pub thrust_axis: [f64; 3],
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The representative `design_id` of study `id` (404 when it is not one of them) and the
/// study's robot, rebuilt from its record (409 when one of its files changed).
fn representative(
    state: &AppState,
    id: i64,
    design_id: u32,
) -> Result<(Representative, Workbench), ApiError> {
    let store = read_store(state)?;
    let study = store.study(id)?;
    let rep = representatives(&store, &study)?
        .into_iter()
        .find(|r| r.design_id == design_id)
        .ok_or_else(|| {
            ApiError::not_found(format!(
                "design {design_id} is not one of the representative designs of study {id}"
            ))
            .field("design_id")
        })?;
    Ok((rep, study_robot(&study)?))
}

fn model_error(e: jc_model::ModelError) -> ApiError {
    ApiError::internal(format!("cannot build the design's robot: {e}"))
}

/// `GET /api/studies/{id}/designs/{design_id}`.
pub async fn detail(
    State(state): State<Arc<AppState>>,
    Path((id, design_id)): Path<(String, String)>,
) -> Result<Json<DesignDetail>, ApiError> {
    let id = parse_id(&id, "id")?;
    let design_id = parse_design_id(&design_id)?;
    blocking(move || {
        let (rep, bench) = representative(&state, id, design_id)?;
        let evaluations = read_store(&state)?
            .evaluations(id)?
            .iter()
            .filter(|e| e.design_id == design_id)
            .count();
        let screener = bench.screener();
        let robot = screener
            .variation()
            .realise(&rep.params)
            .map_err(model_error)?;
        let screening = screener.screen(&rep.params).map_err(model_error)?;
        let root = Isometry3::identity();
        let wb = whole_body(&robot, &root, &robot.home_posture);
        let poses = link_poses(&robot, &root, &robot.home_posture);
        let jets = robot
            .jets
            .iter()
            .map(|name| {
                let pose = poses[robot.link_index(name).map_err(model_error)?];
                Ok(Jet {
                    name: name.clone(),
                    position_m: arr(&pose.translation.vector),
                    // Jets push along their link's −z axis.
                    thrust_axis: arr(&(pose.rotation * -Vector3::z())),
                })
            })
            .collect::<Result<Vec<_>, ApiError>>()?;
        let i = wb.centroidal_inertia_kgm2;
        Ok(Json(DesignDetail {
            study_id: id,
            design_id,
            cluster: rep.cluster,
            cluster_size: rep.cluster_size,
            params: rep.params,
            spread: rep.spread,
            mass_kg: wb.mass_kg,
            com_m: arr(&wb.com_m),
            centroidal_inertia_kgm2: [0, 1, 2].map(|r| [i[(r, 0)], i[(r, 1)], i[(r, 2)]]),
            jets,
            screening,
            evaluations,
        }))
    })
    .await
}

fn parse_design_id(text: &str) -> Result<u32, ApiError> {
    text.parse::<u32>().map_err(|_| {
        ApiError::bad_request(format!(
            "design_id '{text}' is not a design id (a non-negative integer)"
        ))
        .field("design_id")
    })
}

/// `GET /api/studies/{id}/designs/{design_id}/urdf|mjcf`.
pub async fn download(
    State(state): State<Arc<AppState>>,
    Path((id, design_id, format)): Path<(String, String, String)>,
) -> Result<Response, ApiError> {
    let id = parse_id(&id, "id")?;
    let design_id = parse_design_id(&design_id)?;
    export(state, id, design_id, &format).await
}

/// `GET /api/designs/{design_id}/urdf|mjcf?study=S` (the same download, study in the query).
pub async fn download_by_query(
    State(state): State<Arc<AppState>>,
    Path((design_id, format)): Path<(String, String)>,
    RawQuery(query): RawQuery,
) -> Result<Response, ApiError> {
    let design_id = parse_design_id(&design_id)?;
    let pairs = parse_query(query.as_deref(), &["study"])?;
    let Some((_, study)) = pairs.iter().find(|(k, _)| k == "study") else {
        return Err(ApiError::invalid(
            "study",
            "study is required (?study=ID): design ids are per study",
        ));
    };
    let id = parse_id(study, "study")?;
    export(state, id, design_id, &format).await
}

async fn export(
    state: Arc<AppState>,
    id: i64,
    design_id: u32,
    format: &str,
) -> Result<Response, ApiError> {
    let urdf = match format {
        "urdf" => true,
        "mjcf" => false,
        other => {
            return Err(ApiError::not_found(format!(
                "no design export '{other}' (expected urdf or mjcf)"
            ))
            .field("format"));
        }
    };
    blocking(move || {
        let (rep, bench) = representative(&state, id, design_id)?;
        let robot = bench.realise(&rep.params).map_err(model_error)?;
        let tmp = tempfile::tempdir()
            .map_err(|e| ApiError::internal(format!("cannot create a temporary folder: {e}")))?;
        let folder = format!(
            "study-{id}-design-{design_id}-{}",
            if urdf { "urdf" } else { "mjcf" }
        );
        let out = tmp.path().join(&folder);
        let written = if urdf {
            jc_model::export::urdf::write_urdf(&robot, &out)
        } else {
            jc_model::export::mjcf::write_mjcf(&robot, &out)
        };
        written.map_err(|e| ApiError::internal(format!("cannot export the design: {e}")))?;
        let archive = tar_folder(&out, &folder)
            .map_err(|e| ApiError::internal(format!("cannot archive the export: {e}")))?;
        Ok((
            [
                (header::CONTENT_TYPE, "application/x-tar".to_string()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{folder}.tar\""),
                ),
            ],
            archive,
        )
            .into_response())
    })
    .await
}

/// A POSIX ustar archive of every non-hidden file under `dir`, stored as `prefix/<relative>`.
pub fn tar_folder(dir: &FsPath, prefix: &str) -> std::io::Result<Vec<u8>> {
    let mut files = Vec::new();
    collect_files(dir, dir, &mut files)?;
    files.sort();
    let mut out = Vec::new();
    for rel in files {
        let data = std::fs::read(dir.join(&rel))?;
        tar_entry(&mut out, &format!("{prefix}/{rel}"), &data)?;
    }
    // End of archive: two zero blocks.
    out.resize(out.len() + 1024, 0);
    Ok(out)
}

fn collect_files(root: &FsPath, dir: &FsPath, out: &mut Vec<String>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue; // the export marker
        }
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            collect_files(root, &path, out)?;
        } else {
            let rel = path
                .strip_prefix(root)
                .map_err(std::io::Error::other)?
                .to_string_lossy()
                .into_owned();
            out.push(rel);
        }
    }
    Ok(())
}

/// Appends one regular file (header block + data padded to 512 bytes).
fn tar_entry(out: &mut Vec<u8>, path: &str, data: &[u8]) -> std::io::Result<()> {
    let too_long = || std::io::Error::other(format!("path too long for a tar header: {path}"));
    // Names over 100 bytes are split at a '/' into the 155-byte prefix field.
    let (prefix, name) = if path.len() <= 100 {
        ("", path)
    } else {
        let cut = path[..path.len().min(156)]
            .rfind('/')
            .ok_or_else(too_long)?;
        (&path[..cut], &path[cut + 1..])
    };
    if name.len() > 100 || prefix.len() > 155 {
        return Err(too_long());
    }
    let mut h = [0u8; 512];
    let put =
        |h: &mut [u8; 512], at: usize, bytes: &[u8]| h[at..at + bytes.len()].copy_from_slice(bytes);
    put(&mut h, 0, name.as_bytes());
    put(&mut h, 100, b"0000644\0");
    put(&mut h, 108, b"0000000\0");
    put(&mut h, 116, b"0000000\0");
    put(&mut h, 124, format!("{:011o}\0", data.len()).as_bytes());
    put(&mut h, 136, b"00000000000\0");
    put(&mut h, 148, b"        "); // checksum field counts as spaces
    h[156] = b'0';
    put(&mut h, 257, b"ustar\0");
    put(&mut h, 263, b"00");
    put(&mut h, 345, prefix.as_bytes());
    let sum: u32 = h.iter().map(|&b| b as u32).sum();
    put(&mut h, 148, format!("{sum:06o}\0 ").as_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(data);
    out.resize(out.len().next_multiple_of(512), 0);
    Ok(())
}
