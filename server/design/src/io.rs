//! Design and cluster files: JSON (default) or CSV, validated on every read, written atomically.
//!
//! Designs JSON: `{"kind": "jetcodesign.designs", "version": 1, "generation": {settings, report}?,
//! "designs": [{"id": 0, "jet_angle_deg": 2.0, ...}, ...]}` (one design per line), or a bare array of designs.
//! Designs CSV: the header [`DESIGNS_CSV_HEADER`] then one design per line.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use jc_model::{DesignParams, PARAMETERS};
use serde::de::{self, Deserializer};
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;

use crate::cluster::Clustering;
use crate::doe::{DoeReport, DoeSettings};
use crate::{Design, DesignError};

/// The exact header of a designs CSV file.
pub const DESIGNS_CSV_HEADER: &str =
    "id,jet_angle_deg,jet_offset_mm,jet_height_mm,forearm_mm,shoulder_mm,hip_mm,ankle_mm,foot_mm";

/// `kind` tag of a designs JSON file.
pub const DESIGNS_KIND: &str = "jetcodesign.designs";
/// `kind` tag of a clusters JSON file.
pub const CLUSTERS_KIND: &str = "jetcodesign.clusters";
const VERSION: u32 = 1;

jc_model::named_enum! {
    /// File format of a design or cluster file; its name is also the file extension.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum Format("format") {
        #[default]
        Json = "json",
        Csv = "csv",
    }
}

impl Format {
    /// Format implied by a `.json` or `.csv` extension (case-insensitive).
    pub fn from_extension(path: &Path) -> Option<Format> {
        Format::from_name(&path.extension()?.to_str()?.to_ascii_lowercase())
    }
}

/// How a design set was produced: the DoE settings and its report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Generation {
    pub settings: DoeSettings,
    pub report: DoeReport,
}

/// A design file's content: the designs and, when known, how they were generated.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DesignSet {
    pub generation: Option<Generation>,
    pub designs: Vec<Design>,
}

/// Serde form of a [`Design`]: flat fields, each value checked against the grid as it is read,
/// so a JSON error points at the offending value.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct DesignRecord {
    id: u32,
    #[serde(deserialize_with = "on_grid::<0, _>")]
    jet_angle_deg: f64,
    #[serde(deserialize_with = "on_grid::<1, _>")]
    jet_offset_mm: f64,
    #[serde(deserialize_with = "on_grid::<2, _>")]
    jet_height_mm: f64,
    #[serde(deserialize_with = "on_grid::<3, _>")]
    forearm_mm: f64,
    #[serde(deserialize_with = "on_grid::<4, _>")]
    shoulder_mm: f64,
    #[serde(deserialize_with = "on_grid::<5, _>")]
    hip_mm: f64,
    #[serde(deserialize_with = "on_grid::<6, _>")]
    ankle_mm: f64,
    #[serde(deserialize_with = "on_grid::<7, _>")]
    foot_mm: f64,
}

/// Reads parameter `P` and snaps it to its exact grid value, or fails naming the field.
fn on_grid<'de, const P: usize, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let value = f64::deserialize(d)?;
    grid_value(P, value).map_err(de::Error::custom)
}

fn grid_value(p: usize, value: f64) -> Result<f64, String> {
    let spec = &PARAMETERS[p];
    spec.level(value)
        .map(|k| spec.value(k))
        .map_err(|e| e.to_string())
}

impl From<Design> for DesignRecord {
    fn from(d: Design) -> Self {
        let p = d.params;
        Self {
            id: d.id,
            jet_angle_deg: p.jet_angle_deg,
            jet_offset_mm: p.jet_offset_mm,
            jet_height_mm: p.jet_height_mm,
            forearm_mm: p.forearm_mm,
            shoulder_mm: p.shoulder_mm,
            hip_mm: p.hip_mm,
            ankle_mm: p.ankle_mm,
            foot_mm: p.foot_mm,
        }
    }
}

impl From<DesignRecord> for Design {
    fn from(r: DesignRecord) -> Self {
        Design {
            id: r.id,
            params: DesignParams {
                jet_angle_deg: r.jet_angle_deg,
                jet_offset_mm: r.jet_offset_mm,
                jet_height_mm: r.jet_height_mm,
                forearm_mm: r.forearm_mm,
                shoulder_mm: r.shoulder_mm,
                hip_mm: r.hip_mm,
                ankle_mm: r.ankle_mm,
                foot_mm: r.foot_mm,
            },
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignsFile<'a> {
    #[serde(default)]
    kind: Option<String>,
    #[serde(default)]
    version: Option<u32>,
    #[serde(default)]
    generation: Option<Generation>,
    /// Kept raw so that each design's position in the file is known for error messages.
    #[serde(borrow)]
    designs: Vec<&'a RawValue>,
}

/// Reads the designs of a JSON or CSV file (see [`read_design_set`]).
pub fn read_designs(path: impl AsRef<Path>) -> Result<Vec<Design>, DesignError> {
    read_design_set(path).map(|s| s.designs)
}

/// Reads a JSON or CSV design file (by extension, else by content), validating the header, field
/// count, numbers, grid values and id uniqueness; errors name the file, line and field.
pub fn read_design_set(path: impl AsRef<Path>) -> Result<DesignSet, DesignError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|cause| DesignError::Io {
        path: path.into(),
        cause,
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let format = Format::from_extension(path).unwrap_or_else(|| {
        if text.trim_start().starts_with(['{', '[']) {
            Format::Json
        } else {
            Format::Csv
        }
    });
    let set = match format {
        Format::Json => parse_designs_json(path, text)?,
        Format::Csv => DesignSet {
            generation: None,
            designs: parse_designs_csv(path, text)?,
        },
    };
    if set.designs.is_empty() {
        return Err(DesignError::File {
            path: path.into(),
            message: "contains no designs".into(),
        });
    }
    Ok(set)
}

fn json_error(path: &Path, e: serde_json::Error) -> DesignError {
    json_error_at(path, e, (1, 1))
}

/// A serde_json error inside a fragment that starts at `origin` (line, column) of the file.
fn json_error_at(path: &Path, e: serde_json::Error, origin: (usize, usize)) -> DesignError {
    // serde_json appends " at line L column C"; the position is reported separately.
    let message = e.to_string();
    let message = match message.rfind(" at line ") {
        Some(cut) if e.line() > 0 => message[..cut].to_string(),
        _ => message,
    };
    let (line, column) = match e.line() {
        0 => origin,
        1 => (origin.0, origin.1 + e.column().saturating_sub(1)),
        l => (origin.0 + l - 1, e.column()),
    };
    DesignError::Json {
        path: path.into(),
        line,
        column,
        message,
    }
}

fn parse_designs_json(path: &Path, text: &str) -> Result<DesignSet, DesignError> {
    if text.trim_start().starts_with('[') {
        let raw: Vec<&RawValue> = serde_json::from_str(text).map_err(|e| json_error(path, e))?;
        return Ok(DesignSet {
            generation: None,
            designs: parse_design_values(path, text, &raw)?,
        });
    }
    let file: DesignsFile = serde_json::from_str(text).map_err(|e| json_error(path, e))?;
    let bad = |message: String| DesignError::File {
        path: path.into(),
        message,
    };
    if let Some(kind) = &file.kind
        && kind != DESIGNS_KIND
    {
        return Err(bad(format!(
            "field 'kind' is '{kind}', expected '{DESIGNS_KIND}'"
        )));
    }
    if let Some(version) = file.version
        && version != VERSION
    {
        return Err(bad(format!(
            "field 'version' is {version}, this program reads version {VERSION}"
        )));
    }
    Ok(DesignSet {
        generation: file.generation,
        designs: parse_design_values(path, text, &file.designs)?,
    })
}

/// Parses the raw design values (slices of `text`, in file order), checking id uniqueness; errors
/// carry the design's line and column in the file.
fn parse_design_values(
    path: &Path,
    text: &str,
    raw: &[&RawValue],
) -> Result<Vec<Design>, DesignError> {
    let mut designs = Vec::with_capacity(raw.len());
    let mut seen: HashMap<u32, usize> = HashMap::new();
    let (mut scanned, mut line, mut line_start) = (0, 1, 0);
    for (i, value) in raw.iter().enumerate() {
        let offset = value.get().as_ptr() as usize - text.as_ptr() as usize;
        for (k, b) in text.as_bytes()[scanned..offset].iter().enumerate() {
            if *b == b'\n' {
                line += 1;
                line_start = scanned + k + 1;
            }
        }
        scanned = offset;
        let origin = (line, text[line_start..offset].chars().count() + 1);
        let design: Design =
            serde_json::from_str(value.get()).map_err(|e| json_error_at(path, e, origin))?;
        if let Some(first) = seen.insert(design.id, i) {
            return Err(DesignError::Json {
                path: path.into(),
                line: origin.0,
                column: origin.1,
                message: format!(
                    "field 'id': duplicate design id {} (designs[{first}] and designs[{i}])",
                    design.id
                ),
            });
        }
        designs.push(design);
    }
    Ok(designs)
}

fn parse_designs_csv(path: &Path, text: &str) -> Result<Vec<Design>, DesignError> {
    let err = |line: usize, field: &str, message: String| DesignError::Csv {
        path: path.into(),
        line,
        field: field.to_string(),
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let Some((_, header)) = lines.next() else {
        return Err(err(
            1,
            "header",
            format!("empty file, expected the header '{DESIGNS_CSV_HEADER}'"),
        ));
    };
    if header.trim() != DESIGNS_CSV_HEADER {
        return Err(err(
            1,
            "header",
            format!("is '{header}', expected '{DESIGNS_CSV_HEADER}'"),
        ));
    }
    let names: Vec<&str> = DESIGNS_CSV_HEADER.split(',').collect();
    let mut designs = Vec::new();
    let mut seen: HashMap<u32, usize> = HashMap::new();
    for (line, content) in lines {
        if content.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = content.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            let field = names.get(fields.len()).unwrap_or(&"foot_mm");
            return Err(err(
                line,
                field,
                format!("{} fields, expected {}", fields.len(), names.len()),
            ));
        }
        let id: u32 = fields[0].parse().map_err(|_| {
            err(
                line,
                "id",
                format!("'{}' is not a non-negative integer", fields[0]),
            )
        })?;
        if let Some(first) = seen.insert(id, line) {
            return Err(err(
                line,
                "id",
                format!("duplicate design id {id} (first on line {first})"),
            ));
        }
        let mut values = [0.0; 8];
        for p in 0..8 {
            let raw = fields[p + 1];
            let value: f64 = raw
                .parse()
                .map_err(|_| err(line, names[p + 1], format!("'{raw}' is not a number")))?;
            values[p] = grid_value(p, value).map_err(|m| err(line, names[p + 1], m))?;
        }
        designs.push(Design {
            id,
            params: DesignParams::from_values(values),
        });
    }
    Ok(designs)
}

/// Writes designs (no generation record) atomically.
pub fn write_designs(
    path: impl AsRef<Path>,
    designs: &[Design],
    format: Format,
) -> Result<(), DesignError> {
    write_design_set(
        path,
        &DesignSet {
            generation: None,
            designs: designs.to_vec(),
        },
        format,
    )
}

/// Writes a design set atomically (temporary file in the same directory, then rename); CSV keeps only the designs.
pub fn write_design_set(
    path: impl AsRef<Path>,
    set: &DesignSet,
    format: Format,
) -> Result<(), DesignError> {
    let path = path.as_ref();
    let failed = |e: serde_json::Error| DesignError::Write {
        path: path.into(),
        message: e.to_string(),
    };
    let mut out = String::new();
    match format {
        Format::Json => {
            out.push_str(&format!(
                "{{\n  \"kind\": \"{DESIGNS_KIND}\",\n  \"version\": {VERSION},\n"
            ));
            if let Some(generation) = &set.generation {
                let pretty = serde_json::to_string_pretty(generation).map_err(failed)?;
                out.push_str(&format!(
                    "  \"generation\": {},\n",
                    pretty.replace('\n', "\n  ")
                ));
            }
            out.push_str("  \"designs\": [");
            for (i, d) in set.designs.iter().enumerate() {
                out.push_str(if i == 0 { "\n    " } else { ",\n    " });
                out.push_str(&serde_json::to_string(d).map_err(failed)?);
            }
            out.push_str("\n  ]\n}\n");
        }
        Format::Csv => {
            out.push_str(DESIGNS_CSV_HEADER);
            out.push('\n');
            for d in &set.designs {
                out.push_str(&d.id.to_string());
                for v in d.params.values() {
                    out.push_str(&format!(",{v}"));
                }
                out.push('\n');
            }
        }
    }
    write_atomic(path, out.as_bytes())
}

/// Header of a clusters CSV file: `cluster,representative_id,size` then mean/std/min/max per parameter.
pub fn clusters_csv_header() -> String {
    let mut h = String::from("cluster,representative_id,size");
    for spec in &PARAMETERS {
        for stat in ["mean", "std", "min", "max"] {
            h.push_str(&format!(",{}_{stat}", spec.name));
        }
    }
    h
}

#[derive(Serialize, Deserialize)]
struct ClustersFile {
    kind: String,
    version: u32,
    #[serde(flatten)]
    clustering: Clustering,
}

/// Writes a clustering atomically: JSON (everything, members included) or CSV (one row per cluster).
pub fn write_clustering(
    path: impl AsRef<Path>,
    clustering: &Clustering,
    format: Format,
) -> Result<(), DesignError> {
    let path = path.as_ref();
    let out = match format {
        Format::Json => {
            let file = ClustersFile {
                kind: CLUSTERS_KIND.into(),
                version: VERSION,
                clustering: clustering.clone(),
            };
            let mut s = serde_json::to_string_pretty(&file).map_err(|e| DesignError::Write {
                path: path.into(),
                message: e.to_string(),
            })?;
            s.push('\n');
            s
        }
        Format::Csv => {
            let mut s = clusters_csv_header();
            s.push('\n');
            for c in &clustering.clusters {
                s.push_str(&format!("{},{},{}", c.index, c.representative_id, c.size));
                for p in &c.spread {
                    let p = &p.spread;
                    s.push_str(&format!(",{},{},{},{}", p.mean, p.std, p.min, p.max));
                }
                s.push('\n');
            }
            s
        }
    };
    write_atomic(path, out.as_bytes())
}

/// Reads a clusters JSON file written by [`write_clustering`].
pub fn read_clustering(path: impl AsRef<Path>) -> Result<Clustering, DesignError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|cause| DesignError::Io {
        path: path.into(),
        cause,
    })?;
    let file: ClustersFile = serde_json::from_str(&text).map_err(|e| json_error(path, e))?;
    if file.kind != CLUSTERS_KIND || file.version != VERSION {
        return Err(DesignError::File {
            path: path.into(),
            message: format!(
                "kind '{}' version {}, expected '{CLUSTERS_KIND}' version {VERSION}",
                file.kind, file.version
            ),
        });
    }
    Ok(file.clustering)
}

/// Writes `bytes` to a temporary file beside `path`, then renames it over `path`, so readers never
/// see a half-written file and a failed write leaves the old file untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DesignError> {
    let failed = |message: String| DesignError::Write {
        path: path.into(),
        message,
    };
    let dir: PathBuf = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.into(),
        _ => PathBuf::from("."),
    };
    if path.is_dir() {
        return Err(failed("is a directory".into()));
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(".jetcodesign-").suffix(".tmp");
    // Temporary files are private by default; the result is an ordinary file (0666 less the umask).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut tmp = builder.tempfile_in(&dir).map_err(|e| {
        failed(format!(
            "cannot create a temporary file in {}: {e}",
            dir.display()
        ))
    })?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .map_err(|e| failed(e.to_string()))?;
    tmp.persist(path).map_err(|e| failed(e.error.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doe::{DoeSettings, generate};

    fn sample(n: usize) -> (Vec<Design>, DoeReport) {
        generate(&DoeSettings::new(n, 11), &|_| Ok(()), None).unwrap()
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn csv_header_matches_the_parameter_table() {
        let names: Vec<&str> = PARAMETERS.iter().map(|p| p.name).collect();
        assert_eq!(DESIGNS_CSV_HEADER, format!("id,{}", names.join(",")));
        assert!(
            clusters_csv_header().starts_with(
                "cluster,representative_id,size,jet_angle_deg_mean,jet_angle_deg_std,"
            )
        );
        assert_eq!(clusters_csv_header().split(',').count(), 3 + 8 * 4);
    }

    #[test]
    fn round_trips_in_both_formats_and_detects_the_format() {
        let dir = tempfile::tempdir().unwrap();
        let (designs, report) = sample(200);
        let set = DesignSet {
            generation: Some(Generation {
                settings: DoeSettings::new(200, 11),
                report,
            }),
            designs: designs.clone(),
        };
        for (name, format) in [
            ("d.json", Format::Json),
            ("d.csv", Format::Csv),
            ("d.txt", Format::Json),
            ("e.dat", Format::Csv),
        ] {
            let p = dir.path().join(name);
            write_design_set(&p, &set, format).unwrap();
            let back = read_design_set(&p).unwrap();
            assert_eq!(back.designs, designs, "{name}");
            assert_eq!(back.generation.is_some(), format == Format::Json, "{name}");
        }
        let back = read_design_set(dir.path().join("d.json")).unwrap();
        assert_eq!(back.generation, set.generation);
        // A bare JSON array is accepted too.
        let bare = write(
            dir.path(),
            "bare.json",
            &serde_json::to_string_pretty(&designs).unwrap(),
        );
        assert_eq!(read_designs(&bare).unwrap(), designs);
        // No temporary files are left behind.
        let leftovers = std::fs::read_dir(dir.path()).unwrap().filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".tmp")
        });
        assert_eq!(leftovers.count(), 0);
    }

    #[test]
    fn csv_errors_name_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let good = "0,2,5,10,40,0,0,50,100";
        let cases = [
            ("id,angle\n0,1\n", ":1: field 'header': is 'id,angle'"),
            ("", ":1: field 'header': empty file"),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good}\n1,2,5\n"),
                ":3: field 'jet_height_mm': 3 fields, expected 9",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good},7\n"),
                ":2: field 'foot_mm': 10 fields, expected 9",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good}\nx,2,5,10,40,0,0,50,100\n"),
                ":3: field 'id': 'x' is not",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good}\n0,2,5,10,40,0,0,50,100\n"),
                ":3: field 'id': duplicate design id 0 (first on line 2)",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good}\n1,3,5,10,40,0,0,50,100\n"),
                ":3: field 'jet_angle_deg': parameter jet_angle_deg = 3: off the grid",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n{good}\n1,2,5,10,40,0,0,55,100\n"),
                ":3: field 'ankle_mm': parameter ankle_mm = 55: out of range",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n1,2,5,ten,40,0,0,50,100\n"),
                ":2: field 'jet_height_mm': 'ten' is not a number",
            ),
            (
                &format!("{DESIGNS_CSV_HEADER}\n1,2,5,NaN,40,0,0,50,100\n"),
                ":2: field 'jet_height_mm': parameter jet_height_mm = NaN",
            ),
        ];
        for (text, expected) in cases {
            let p = write(dir.path(), "bad.csv", text);
            let err = read_designs(&p).unwrap_err().to_string();
            assert!(err.starts_with(&p.display().to_string()), "{err}");
            assert!(err.contains(expected), "{err}\n  expected: {expected}");
        }
        let p = write(dir.path(), "empty.csv", &format!("{DESIGNS_CSV_HEADER}\n"));
        assert!(
            read_designs(&p)
                .unwrap_err()
                .to_string()
                .ends_with("contains no designs")
        );
        // CRLF line ends, a BOM, blank lines and spaces around fields are tolerated.
        let p = write(
            dir.path(),
            "ok.csv",
            &format!("\u{feff}{DESIGNS_CSV_HEADER}\r\n{good}\r\n\r\n 1 , 4,0,0,0,0,0,0,0\r\n"),
        );
        let designs = read_designs(&p).unwrap();
        assert_eq!(designs.len(), 2);
        assert_eq!(designs[1].params.jet_angle_deg, 4.0);
    }

    #[test]
    fn json_errors_name_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let (designs, _) = sample(3);
        let p = dir.path().join("d.json");
        write_designs(&p, &designs, Format::Json).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        // Designs are written one per line: lines 5, 6, 7 after kind/version/"designs": [.
        let line_of = |id: u32| {
            text.lines()
                .position(|l| l.contains(&format!("\"id\":{id},")))
                .unwrap()
                + 1
        };
        let lines: Vec<usize> = (0..3).map(line_of).collect();
        let edits: [(String, String, usize, &str); 5] = [
            (
                "\"foot_mm\":".into(),
                "\"foot_mm\":105,\"x\":".into(),
                lines[0],
                "foot_mm = 105: out of range",
            ),
            (
                "\"jet_angle_deg\":".into(),
                "\"jet_angle_deg\":1,\"y\":".into(),
                lines[0],
                "jet_angle_deg = 1: off the grid",
            ),
            (
                "\"id\":1,".into(),
                "\"id\":0,".into(),
                lines[1],
                "duplicate design id 0 (designs[0] and designs[1])",
            ),
            (
                "\"hip_mm\":".into(),
                "\"hip\":".into(),
                lines[0],
                "unknown field `hip`",
            ),
            (
                "\"id\":2,".into(),
                "\"id\":\"2\",".into(),
                lines[2],
                "invalid type: string \"2\"",
            ),
        ];
        for (from, to, line, expected) in edits {
            let bad = write(dir.path(), "bad.json", &text.replacen(&from, &to, 1));
            match read_designs(&bad).unwrap_err() {
                e @ DesignError::Json { line: l, .. } => {
                    let msg = e.to_string();
                    assert_eq!(l, line, "{msg}");
                    assert!(
                        msg.starts_with(&format!("{}:{line}:", bad.display())),
                        "{msg}"
                    );
                    assert!(msg.contains(expected), "{msg}\n  expected: {expected}");
                }
                e => panic!("unexpected error {e}"),
            }
        }
        // Multi-line (pretty) designs: the position is that of the offending value itself.
        let pretty = serde_json::to_string_pretty(&designs).unwrap();
        let value_line = pretty
            .lines()
            .enumerate()
            .filter(|(_, l)| l.contains("\"ankle_mm\""))
            .nth(1)
            .unwrap()
            .0
            + 1;
        let at = pretty.match_indices("\"ankle_mm\": ").nth(1).unwrap().0 + "\"ankle_mm\": ".len();
        let end = at + pretty[at..].find(',').unwrap();
        let bad = write(
            dir.path(),
            "pretty.json",
            &format!("{}7{}", &pretty[..at], &pretty[end..]),
        );
        let err = read_designs(&bad).unwrap_err().to_string();
        assert!(
            err.starts_with(&format!("{}:{value_line}:", bad.display())),
            "{err}"
        );
        assert!(err.contains("ankle_mm = 7: off the grid"), "{err}");
        let bad = write(
            dir.path(),
            "kind.json",
            &text.replace(DESIGNS_KIND, "something.else"),
        );
        assert!(
            read_designs(&bad)
                .unwrap_err()
                .to_string()
                .contains("field 'kind'")
        );
        let bad = write(dir.path(), "trunc.json", &text[..text.len() / 2]);
        assert!(matches!(
            read_designs(&bad).unwrap_err(),
            DesignError::Json { .. }
        ));
        let missing = dir.path().join("missing.json");
        assert!(
            read_designs(&missing)
                .unwrap_err()
                .to_string()
                .starts_with(&format!("cannot read {}", missing.display()))
        );
    }

    #[test]
    fn failed_writes_leave_the_old_file_and_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let (designs, _) = sample(5);
        let p = dir.path().join("d.csv");
        write_designs(&p, &designs, Format::Csv).unwrap();
        let before = std::fs::read(&p).unwrap();
        let err =
            write_designs(dir.path().join("no/such/dir/d.csv"), &designs, Format::Csv).unwrap_err();
        assert!(err.to_string().starts_with("cannot write"), "{err}");
        let err = write_designs(dir.path(), &designs, Format::Csv).unwrap_err();
        assert!(err.to_string().contains("is a directory"), "{err}");
        assert_eq!(std::fs::read(&p).unwrap(), before);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn clustering_round_trips_and_csv_has_one_row_per_cluster() {
        let dir = tempfile::tempdir().unwrap();
        let (designs, _) = sample(300);
        let c = crate::cluster(&designs, &crate::ClusterSettings::new(7, 2)).unwrap();
        let p = dir.path().join("c.json");
        write_clustering(&p, &c, Format::Json).unwrap();
        assert_eq!(read_clustering(&p).unwrap(), c);
        let p = dir.path().join("c.csv");
        write_clustering(&p, &c, Format::Csv).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows[0], clusters_csv_header());
        assert_eq!(rows.len(), 8);
        let first: Vec<f64> = rows[1].split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(first.len(), 35);
        assert_eq!(first[1], c.clusters[0].representative_id as f64);
        assert_eq!(first[2], c.clusters[0].size as f64);
        assert_eq!(first[3], c.clusters[0].spread[0].spread.mean);
        assert_eq!(first[34], c.clusters[0].spread[7].spread.max);
    }
}
