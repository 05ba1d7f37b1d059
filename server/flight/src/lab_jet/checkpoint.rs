//! PyTorch zip checkpoints (`torch.save` since 1.6): a zip holding `<root>/data.pkl` (the pickled
//! object, tensors as references to storages) and one raw little-endian storage per tensor in
//! `<root>/data/<key>`. Read with the `zip` crate and our own pickle reader; no Python.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use super::pickle::{self, TensorRef, Value};

/// Why a checkpoint cannot be used; every variant names the file, and the tensor or key at fault.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("jet network checkpoint {path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("jet network checkpoint {path}: not a PyTorch zip checkpoint: {message}")]
    Zip { path: PathBuf, message: String },
    #[error("jet network checkpoint {path}: data.pkl: {message}")]
    Pickle { path: PathBuf, message: String },
    #[error("jet network checkpoint {path}: {what} '{name}' is missing")]
    Missing {
        path: PathBuf,
        what: &'static str,
        name: String,
    },
    #[error(
        "jet network checkpoint {path}: tensor '{tensor}' has shape {got:?}, expected {expected:?}"
    )]
    Shape {
        path: PathBuf,
        tensor: String,
        got: Vec<usize>,
        expected: Vec<usize>,
    },
    #[error("jet network checkpoint {path}: tensor '{tensor}': {message}")]
    Tensor {
        path: PathBuf,
        tensor: String,
        message: String,
    },
    #[error("jet network checkpoint {path}: metadata '{key}': {message}")]
    Metadata {
        path: PathBuf,
        key: String,
        message: String,
    },
}

/// A dense tensor, row-major, converted to f64.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// The parts of a checkpoint a model needs: the named tensors of `state_key` and the numbers of
/// `metadata_key`.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub path: PathBuf,
    tensors: BTreeMap<String, Tensor>,
    metadata: BTreeMap<String, Value>,
}

impl Checkpoint {
    /// Reads `path`, taking the tensor dict at top-level key `state_key` (e.g.
    /// `model_state_dict`; `None`: the top level is the state dict) and, if given, the dict at
    /// `metadata_key`.
    pub fn read(
        path: &Path,
        state_key: Option<&str>,
        metadata_key: Option<&str>,
    ) -> Result<Self, CheckpointError> {
        let file = std::fs::File::open(path).map_err(|source| CheckpointError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let zip_err = |message: String| CheckpointError::Zip {
            path: path.to_path_buf(),
            message,
        };
        let mut archive = zip::ZipArchive::new(file).map_err(|e| zip_err(e.to_string()))?;
        let pkl_name = archive
            .file_names()
            .filter_map(|n| n.ok())
            .find(|n| n == "data.pkl" || n.ends_with("/data.pkl"))
            .map(|n| n.to_string())
            .ok_or_else(|| zip_err("no data.pkl entry".into()))?;
        let root = &pkl_name[..pkl_name.len() - "data.pkl".len()];
        if let Some(order) = read_entry(&mut archive, &format!("{root}byteorder"))
            .map_err(|e| zip_err(format!("byteorder: {e}")))?
            && order.trim_ascii() != b"little"
        {
            return Err(zip_err(format!(
                "byte order '{}' is not little-endian",
                String::from_utf8_lossy(&order)
            )));
        }
        let pkl = read_entry(&mut archive, &pkl_name)
            .map_err(|e| zip_err(format!("{pkl_name}: {e}")))?
            .expect("listed above");
        let top = pickle::decode(&pkl).map_err(|message| CheckpointError::Pickle {
            path: path.to_path_buf(),
            message,
        })?;
        let missing = |what, name: &str| CheckpointError::Missing {
            path: path.to_path_buf(),
            what,
            name: name.to_string(),
        };
        let state = match state_key {
            Some(k) => dict_get(&top, k).ok_or_else(|| missing("entry", k))?,
            None => &top,
        };
        let Value::Dict(entries) = state else {
            return Err(CheckpointError::Pickle {
                path: path.to_path_buf(),
                message: format!("'{}' is not a dict", state_key.unwrap_or("<top level>")),
            });
        };
        let mut tensors = BTreeMap::new();
        for (k, v) in entries {
            let (Value::Str(name), Value::Tensor(t)) = (k, v) else {
                continue;
            };
            let tensor =
                load_tensor(&mut archive, root, t).map_err(|message| CheckpointError::Tensor {
                    path: path.to_path_buf(),
                    tensor: name.clone(),
                    message,
                })?;
            tensors.insert(name.clone(), tensor);
        }
        let mut metadata = BTreeMap::new();
        if let Some(mk) = metadata_key {
            let Some(Value::Dict(entries)) = dict_get(&top, mk) else {
                return Err(missing("entry", mk));
            };
            for (k, v) in entries {
                if let Value::Str(name) = k {
                    metadata.insert(name.clone(), v.clone());
                }
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            tensors,
            metadata,
        })
    }

    /// The tensor `name`, which must have exactly `shape`.
    pub fn tensor(&self, name: &str, shape: &[usize]) -> Result<&Tensor, CheckpointError> {
        let t = self
            .tensors
            .get(name)
            .ok_or_else(|| CheckpointError::Missing {
                path: self.path.clone(),
                what: "tensor",
                name: name.to_string(),
            })?;
        if t.shape != shape {
            return Err(CheckpointError::Shape {
                path: self.path.clone(),
                tensor: name.to_string(),
                got: t.shape.clone(),
                expected: shape.to_vec(),
            });
        }
        Ok(t)
    }

    /// The finite number stored under metadata key `key`.
    pub fn number(&self, key: &str) -> Result<f64, CheckpointError> {
        let err = |message: String| CheckpointError::Metadata {
            path: self.path.clone(),
            key: key.to_string(),
            message,
        };
        let x = match self.metadata.get(key) {
            Some(Value::Float(x)) => *x,
            Some(Value::Int(i)) => *i as f64,
            Some(other) => return Err(err(format!("{other:?} is not a number"))),
            None => return Err(err("missing".into())),
        };
        if !x.is_finite() {
            return Err(err(format!("{x} is not finite")));
        }
        Ok(x)
    }
}

fn dict_get<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    match v {
        Value::Dict(entries) => entries
            .iter()
            .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
            .map(|(_, v)| v),
        _ => None,
    }
}

/// The bytes of entry `name`, `None` if the archive has no such entry.
fn read_entry(
    archive: &mut zip::ZipArchive<std::fs::File>,
    name: &str,
) -> Result<Option<Vec<u8>>, String> {
    let mut entry = match archive.by_name(name) {
        Ok(e) => e,
        Err(zip::result::ZipError::FileNotFound) => return Ok(None),
        Err(e) => return Err(e.to_string()),
    };
    let mut buf = Vec::with_capacity(entry.size() as usize);
    entry.read_to_end(&mut buf).map_err(|e| e.to_string())?;
    Ok(Some(buf))
}

/// Reads a tensor's storage and copies its (row-major contiguous) view out as f64.
fn load_tensor(
    archive: &mut zip::ZipArchive<std::fs::File>,
    root: &str,
    t: &TensorRef,
) -> Result<Tensor, String> {
    let width = match t.dtype.as_str() {
        "FloatStorage" => 4,
        "DoubleStorage" => 8,
        other => {
            return Err(format!(
                "storage type {other} is not supported (float32/float64 only)"
            ));
        }
    };
    let numel: usize = t.shape.iter().product();
    // Row-major contiguous strides (dimensions of size 1 may carry any stride).
    let mut expect = 1;
    for (d, (&n, &s)) in t.shape.iter().zip(&t.stride).enumerate().rev() {
        if n != 1 && s != expect {
            return Err(format!(
                "stride {:?} of shape {:?} is not row-major contiguous (dimension {d})",
                t.stride, t.shape
            ));
        }
        expect *= n;
    }
    if t.stride.len() != t.shape.len() {
        return Err(format!(
            "stride {:?} does not match shape {:?}",
            t.stride, t.shape
        ));
    }
    if t.offset + numel > t.storage_numel {
        return Err(format!(
            "view of {numel} elements at offset {} exceeds its storage of {}",
            t.offset, t.storage_numel
        ));
    }
    let name = format!("{root}data/{}", t.storage_key);
    let bytes =
        read_entry(archive, &name)?.ok_or_else(|| format!("storage entry {name} is missing"))?;
    if bytes.len() != t.storage_numel * width {
        return Err(format!(
            "storage {name} has {} bytes, expected {} ({} × {width}): truncated or corrupt",
            bytes.len(),
            t.storage_numel * width,
            t.storage_numel
        ));
    }
    let data = bytes[t.offset * width..(t.offset + numel) * width]
        .chunks_exact(width)
        .map(|c| match width {
            4 => f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64,
            _ => f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]),
        })
        .collect();
    Ok(Tensor {
        shape: t.shape.clone(),
        data,
    })
}
