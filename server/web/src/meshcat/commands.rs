//! meshcat's scene commands as MessagePack values, field for field what meshcat-python's
//! `commands.py` sends, and the framing of a command sequence for one HTTP response.

use nalgebra::Isometry3;

use super::msgpack::Value;

/// `set_object`: puts a three.js JSON object (see [`super::three`]) at `path`.
pub fn set_object(path: &str, object: Value) -> Value {
    Value::map([
        ("type", Value::str("set_object")),
        ("object", object),
        ("path", Value::str(path)),
    ])
}

/// `set_transform`: sets the transform of the node at `path` (column-major 4×4 matrix).
pub fn set_transform(path: &str, matrix: [f64; 16]) -> Value {
    Value::map([
        ("type", Value::str("set_transform")),
        ("path", Value::str(path)),
        ("matrix", Value::f64s(matrix)),
    ])
}

/// `delete`: removes the node at `path` and everything below it.
pub fn delete(path: &str) -> Value {
    Value::map([("type", Value::str("delete")), ("path", Value::str(path))])
}

/// `set_property`: sets one property (`visible`, `position`, `zoom`, ...) of the object at `path`.
pub fn set_property(path: &str, property: &str, value: Value) -> Value {
    Value::map([
        ("type", Value::str("set_property")),
        ("path", Value::str(path)),
        ("property", Value::str(property.to_lowercase())),
        ("value", value),
    ])
}

/// `set_animation`: loads animation clips (see [`super::animation::Animation`]); `play` starts
/// them at once, `repetitions` is how often they loop.
pub fn set_animation(animations: Value, play: bool, repetitions: i64) -> Value {
    Value::map([
        ("type", Value::str("set_animation")),
        ("animations", animations),
        (
            "options",
            Value::map([
                ("play", Value::Bool(play)),
                ("repetitions", Value::Int(repetitions)),
            ]),
        ),
        ("path", Value::str("")),
    ])
}

/// The column-major 4×4 matrix of a pose (three.js `Matrix4.fromArray` order).
pub fn column_major(pose: &Isometry3<f64>) -> [f64; 16] {
    let m = pose.to_homogeneous();
    let mut out = [0.0; 16];
    out.copy_from_slice(m.as_slice()); // nalgebra stores matrices column-major
    out
}

/// Frames encoded commands for one response: each as `[u32 little-endian length][msgpack]`.
pub fn frame(commands: &[Value]) -> Vec<u8> {
    let mut out = Vec::new();
    for command in commands {
        let start = out.len();
        out.extend_from_slice(&[0; 4]);
        command.encode(&mut out);
        let len = (out.len() - start - 4) as u32;
        out[start..start + 4].copy_from_slice(&len.to_le_bytes());
    }
    out
}

/// Splits framed commands back into their MessagePack payloads (the inverse of [`frame`]);
/// `None` if the framing is broken.
pub fn unframe(mut bytes: &[u8]) -> Option<Vec<&[u8]>> {
    let mut out = Vec::new();
    while !bytes.is_empty() {
        let len = u32::from_le_bytes(bytes.get(..4)?.try_into().ok()?) as usize;
        let payload = bytes.get(4..4 + len)?;
        out.push(payload);
        bytes = &bytes[4 + len..];
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn column_major_puts_the_translation_last() {
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let m = column_major(&pose);
        assert_eq!(&m[12..16], &[1.0, 2.0, 3.0, 1.0]);
        // First column = image of x = +y after a quarter turn about z.
        assert!((m[0]).abs() < 1e-15 && (m[1] - 1.0).abs() < 1e-15 && m[3] == 0.0);
    }

    #[test]
    fn framing_round_trips() {
        let commands = vec![
            delete("/a"),
            set_property("/b", "Visible", Value::Bool(false)),
        ];
        let framed = frame(&commands);
        let parts = unframe(&framed).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], commands[0].to_bytes().as_slice());
        assert_eq!(parts[1], commands[1].to_bytes().as_slice());
        assert_eq!(
            u32::from_le_bytes(framed[..4].try_into().unwrap()) as usize,
            parts[0].len()
        );
        assert!(unframe(&framed[..framed.len() - 1]).is_none());
    }
}
