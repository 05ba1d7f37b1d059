//! meshcat animations: per scene path, a three.js `AnimationClip` of keyframe tracks
//! (`.position`, `.quaternion`, `.scale`, ...), shaped like meshcat-python's `animation.py`.
//! Key times are in frames; the viewer divides them by the clip's `fps`. Times and values are
//! sent as 32-bit floats: three.js keeps keyframe tracks in `Float32Array`s, so nothing is lost
//! and a long flight's animation is half the size.

use super::msgpack::Value;

/// Value type of a keyframe track (three.js `KeyframeTrack` type names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    /// 3 components (`.position`, `.scale`).
    Vector3,
    /// 4 components x, y, z, w (`.quaternion`).
    Quaternion,
    /// 1 component.
    Number,
}

impl TrackKind {
    fn type_name(self) -> &'static str {
        match self {
            TrackKind::Vector3 => "vector3",
            TrackKind::Quaternion => "quaternion",
            TrackKind::Number => "number",
        }
    }
}

/// One animated property of a node: values at frame times, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The property without its leading dot (`position`).
    pub property: String,
    pub kind: TrackKind,
    pub keys: Vec<(f64, Vec<f64>)>,
}

impl Track {
    /// An empty track of `property`.
    pub fn new(property: &str, kind: TrackKind) -> Self {
        Self {
            property: property.into(),
            kind,
            keys: Vec::new(),
        }
    }

    fn lower(&self) -> Value {
        Value::map([
            ("name", Value::str(format!(".{}", self.property))),
            ("type", Value::str(self.kind.type_name())),
            (
                "keys",
                Value::Array(
                    self.keys
                        .iter()
                        .map(|(time, value)| {
                            let value = match self.kind {
                                TrackKind::Number => Value::F32(value[0] as f32),
                                _ => Value::Array(
                                    value.iter().map(|&x| Value::F32(x as f32)).collect(),
                                ),
                            };
                            Value::map([("time", Value::F32(*time as f32)), ("value", value)])
                        })
                        .collect(),
                ),
            ),
        ])
    }
}

/// The clip of one scene node.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    pub fps: f64,
    pub name: String,
    pub tracks: Vec<Track>,
}

impl Clip {
    fn lower(&self) -> Value {
        Value::map([
            ("fps", Value::F64(self.fps)),
            ("name", Value::str(self.name.as_str())),
            (
                "tracks",
                Value::Array(self.tracks.iter().map(Track::lower).collect()),
            ),
        ])
    }
}

/// A whole animation: one clip per animated scene path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Animation {
    pub clips: Vec<(String, Clip)>,
}

impl Animation {
    /// The `animations` field of a `set_animation` command.
    pub fn lower(&self) -> Value {
        Value::Array(
            self.clips
                .iter()
                .map(|(path, clip)| {
                    Value::map([("path", Value::str(path.as_str())), ("clip", clip.lower())])
                })
                .collect(),
        )
    }
}
