//! A MessagePack encoder for the subset meshcat's viewer decodes: nil, booleans, integers,
//! floats, strings, binary, arrays, string-keyed maps and extension types (meshcat's typed
//! arrays). Always the shortest encoding, as the MessagePack spec asks for and as
//! u-msgpack-python (meshcat-python's encoder) writes.

/// Extension type codes of the typed arrays the viewer's decoder (msgpack-lite) turns into
/// JavaScript typed arrays; the same codes meshcat-python writes (`geometry.threejs_type`).
pub mod ext {
    /// `Uint8Array` (also the payload of STL mesh files).
    pub const UINT8_ARRAY: i8 = 0x12;
    /// `Int32Array`.
    pub const INT32_ARRAY: i8 = 0x15;
    /// `Uint32Array` (triangle indices).
    pub const UINT32_ARRAY: i8 = 0x16;
    /// `Float32Array` (vertex positions).
    pub const FLOAT32_ARRAY: i8 = 0x17;
}

/// A MessagePack value. Maps keep their insertion order (the encoding is deterministic).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Nil,
    Bool(bool),
    /// Any integer that fits in i64; encoded in the smallest signed or unsigned form.
    Int(i64),
    /// A 64-bit float (how meshcat-python's floats arrive).
    F64(f64),
    /// A 32-bit float.
    F32(f32),
    Str(String),
    Bin(Vec<u8>),
    Array(Vec<Value>),
    Map(Vec<(String, Value)>),
    /// Extension type `code` with its raw payload.
    Ext(i8, Vec<u8>),
}

impl Value {
    /// A string value.
    pub fn str(s: impl Into<String>) -> Self {
        Value::Str(s.into())
    }

    /// A map from `(key, value)` pairs, in order.
    pub fn map<K: Into<String>>(entries: impl IntoIterator<Item = (K, Value)>) -> Self {
        Value::Map(entries.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }

    /// An array of 64-bit floats.
    pub fn f64s(values: impl IntoIterator<Item = f64>) -> Self {
        Value::Array(values.into_iter().map(Value::F64).collect())
    }

    /// A `Float32Array` (little-endian, like the browser's typed arrays on every platform we serve).
    pub fn float32_array(values: &[f32]) -> Self {
        Value::Ext(
            ext::FLOAT32_ARRAY,
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        )
    }

    /// A `Uint32Array`.
    pub fn uint32_array(values: &[u32]) -> Self {
        Value::Ext(
            ext::UINT32_ARRAY,
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        )
    }

    /// A `Uint8Array`.
    pub fn uint8_array(bytes: Vec<u8>) -> Self {
        Value::Ext(ext::UINT8_ARRAY, bytes)
    }

    /// The MessagePack encoding of this value.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode(&mut out);
        out
    }

    /// Appends the MessagePack encoding of this value to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Value::Nil => out.push(0xc0),
            Value::Bool(false) => out.push(0xc2),
            Value::Bool(true) => out.push(0xc3),
            Value::Int(i) => encode_int(*i, out),
            Value::F64(x) => {
                out.push(0xcb);
                out.extend_from_slice(&x.to_be_bytes());
            }
            Value::F32(x) => {
                out.push(0xca);
                out.extend_from_slice(&x.to_be_bytes());
            }
            Value::Str(s) => {
                let n = s.len();
                if n < 32 {
                    out.push(0xa0 | n as u8);
                } else {
                    length_prefix(n, [None, Some(0xd9), Some(0xda), Some(0xdb)], out);
                }
                out.extend_from_slice(s.as_bytes());
            }
            Value::Bin(b) => {
                length_prefix(b.len(), [None, Some(0xc4), Some(0xc5), Some(0xc6)], out);
                out.extend_from_slice(b);
            }
            Value::Array(items) => {
                let n = items.len();
                if n < 16 {
                    out.push(0x90 | n as u8);
                } else {
                    length_prefix(n, [None, None, Some(0xdc), Some(0xdd)], out);
                }
                for item in items {
                    item.encode(out);
                }
            }
            Value::Map(entries) => {
                let n = entries.len();
                if n < 16 {
                    out.push(0x80 | n as u8);
                } else {
                    length_prefix(n, [None, None, Some(0xde), Some(0xdf)], out);
                }
                for (k, v) in entries {
                    Value::Str(k.clone()).encode(out);
                    v.encode(out);
                }
            }
            Value::Ext(code, data) => {
                let fixed = match data.len() {
                    1 => Some(0xd4),
                    2 => Some(0xd5),
                    4 => Some(0xd6),
                    8 => Some(0xd7),
                    16 => Some(0xd8),
                    _ => None,
                };
                match fixed {
                    Some(marker) => out.push(marker),
                    None => {
                        length_prefix(data.len(), [None, Some(0xc7), Some(0xc8), Some(0xc9)], out)
                    }
                }
                out.push(*code as u8);
                out.extend_from_slice(data);
            }
        }
    }
}

impl From<bool> for Value {
    fn from(b: bool) -> Self {
        Value::Bool(b)
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::F64(x)
    }
}

impl From<i64> for Value {
    fn from(i: i64) -> Self {
        Value::Int(i)
    }
}

impl From<&str> for Value {
    fn from(s: &str) -> Self {
        Value::Str(s.to_owned())
    }
}

impl From<String> for Value {
    fn from(s: String) -> Self {
        Value::Str(s)
    }
}

/// Writes the marker and big-endian length for `n`, choosing among the 8-, 16- and 32-bit
/// forms (`markers[1..4]`; `None` where the type has no such form). Lengths beyond u32 cannot
/// be represented in MessagePack; the scenes we build stay far below (a debug assertion guards it).
fn length_prefix(n: usize, markers: [Option<u8>; 4], out: &mut Vec<u8>) {
    debug_assert!(n <= u32::MAX as usize, "MessagePack length {n} exceeds u32");
    if let (Some(m), true) = (markers[1], n <= u8::MAX as usize) {
        out.push(m);
        out.push(n as u8);
    } else if let (Some(m), true) = (markers[2], n <= u16::MAX as usize) {
        out.push(m);
        out.extend_from_slice(&(n as u16).to_be_bytes());
    } else {
        out.push(markers[3].expect("every MessagePack length type has a 32-bit form"));
        out.extend_from_slice(&(n as u32).to_be_bytes());
    }
}

/// The shortest encoding of an integer: fixint, then unsigned forms for non-negatives and
/// signed forms for negatives (what u-msgpack-python does).
fn encode_int(i: i64, out: &mut Vec<u8>) {
    if (0..=0x7f).contains(&i) {
        out.push(i as u8);
    } else if (-32..0).contains(&i) {
        out.push(i as i8 as u8);
    } else if i > 0 {
        let u = i as u64;
        if u <= u8::MAX as u64 {
            out.push(0xcc);
            out.push(u as u8);
        } else if u <= u16::MAX as u64 {
            out.push(0xcd);
            out.extend_from_slice(&(u as u16).to_be_bytes());
        } else if u <= u32::MAX as u64 {
            out.push(0xce);
            out.extend_from_slice(&(u as u32).to_be_bytes());
        } else {
            out.push(0xcf);
            out.extend_from_slice(&u.to_be_bytes());
        }
    } else if i >= i8::MIN as i64 {
        out.push(0xd0);
        out.push(i as i8 as u8);
    } else if i >= i16::MIN as i64 {
        out.push(0xd1);
        out.extend_from_slice(&(i as i16).to_be_bytes());
    } else if i >= i32::MIN as i64 {
        out.push(0xd2);
        out.extend_from_slice(&(i as i32).to_be_bytes());
    } else {
        out.push(0xd3);
        out.extend_from_slice(&i.to_be_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(v: Value) -> Vec<u8> {
        v.to_bytes()
    }

    #[test]
    fn integers_take_the_shortest_form() {
        assert_eq!(bytes(Value::Int(0)), [0x00]);
        assert_eq!(bytes(Value::Int(127)), [0x7f]);
        assert_eq!(bytes(Value::Int(128)), [0xcc, 0x80]);
        assert_eq!(bytes(Value::Int(255)), [0xcc, 0xff]);
        assert_eq!(bytes(Value::Int(256)), [0xcd, 0x01, 0x00]);
        assert_eq!(bytes(Value::Int(65535)), [0xcd, 0xff, 0xff]);
        assert_eq!(bytes(Value::Int(65536)), [0xce, 0, 1, 0, 0]);
        assert_eq!(
            bytes(Value::Int(u32::MAX as i64)),
            [0xce, 0xff, 0xff, 0xff, 0xff]
        );
        assert_eq!(bytes(Value::Int(1 << 32)), [0xcf, 0, 0, 0, 1, 0, 0, 0, 0]);
        assert_eq!(bytes(Value::Int(-1)), [0xff]);
        assert_eq!(bytes(Value::Int(-32)), [0xe0]);
        assert_eq!(bytes(Value::Int(-33)), [0xd0, 0xdf]);
        assert_eq!(bytes(Value::Int(-128)), [0xd0, 0x80]);
        assert_eq!(bytes(Value::Int(-129)), [0xd1, 0xff, 0x7f]);
        assert_eq!(bytes(Value::Int(-32768)), [0xd1, 0x80, 0x00]);
        assert_eq!(bytes(Value::Int(-32769)), [0xd2, 0xff, 0xff, 0x7f, 0xff]);
        assert_eq!(bytes(Value::Int(i32::MIN as i64 - 1))[0], 0xd3);
        assert_eq!(
            bytes(Value::Int(i64::MIN)),
            [0xd3, 0x80, 0, 0, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn floats_are_big_endian_ieee() {
        assert_eq!(bytes(Value::F64(1.5)), [0xcb, 0x3f, 0xf8, 0, 0, 0, 0, 0, 0]);
        assert_eq!(bytes(Value::F32(-2.0)), [0xca, 0xc0, 0, 0, 0]);
        assert_eq!(bytes(Value::F64(f64::INFINITY))[1..3], [0x7f, 0xf0]);
        // -0.0 keeps its sign bit.
        assert_eq!(bytes(Value::F64(-0.0))[1], 0x80);
    }

    #[test]
    fn strings_arrays_and_maps_use_length_prefixes() {
        assert_eq!(bytes(Value::str("")), [0xa0]);
        assert_eq!(bytes(Value::str("abc")), [0xa3, b'a', b'b', b'c']);
        let s31 = "x".repeat(31);
        assert_eq!(bytes(Value::str(s31.as_str()))[0], 0xbf);
        let s32 = "x".repeat(32);
        assert_eq!(bytes(Value::str(s32.as_str()))[..2], [0xd9, 32]);
        let s256 = "x".repeat(256);
        assert_eq!(bytes(Value::str(s256.as_str()))[..3], [0xda, 0x01, 0x00]);
        let s65536 = "x".repeat(65536);
        assert_eq!(bytes(Value::str(s65536.as_str()))[..5], [0xdb, 0, 1, 0, 0]);
        // Lengths count UTF-8 bytes, not characters.
        assert_eq!(bytes(Value::str("é"))[0], 0xa2);

        assert_eq!(bytes(Value::Array(vec![])), [0x90]);
        assert_eq!(bytes(Value::Array(vec![Value::Nil; 15]))[0], 0x9f);
        assert_eq!(
            bytes(Value::Array(vec![Value::Nil; 16]))[..3],
            [0xdc, 0, 16]
        );
        assert_eq!(
            bytes(Value::Array(vec![Value::Nil; 65536]))[..5],
            [0xdd, 0, 1, 0, 0]
        );
        let map = |n: usize| Value::Map((0..n).map(|i| (i.to_string(), Value::Nil)).collect());
        assert_eq!(bytes(map(0)), [0x80]);
        assert_eq!(bytes(map(15))[0], 0x8f);
        assert_eq!(bytes(map(16))[..3], [0xde, 0, 16]);
        assert_eq!(bytes(map(70000))[..5], [0xdf, 0, 1, 0x11, 0x70]);
        assert_eq!(
            bytes(Value::map([("a", Value::Bool(true)), ("b", Value::Nil)])),
            [0x82, 0xa1, b'a', 0xc3, 0xa1, b'b', 0xc0]
        );
    }

    #[test]
    fn binary_and_extensions() {
        assert_eq!(bytes(Value::Bin(vec![1, 2])), [0xc4, 2, 1, 2]);
        assert_eq!(bytes(Value::Bin(vec![0; 256]))[..3], [0xc5, 1, 0]);
        // Fixed-size extensions for 1, 2, 4, 8 and 16 bytes; ext8 otherwise.
        assert_eq!(bytes(Value::uint8_array(vec![7])), [0xd4, 0x12, 7]);
        assert_eq!(
            bytes(Value::float32_array(&[1.0])),
            [0xd6, 0x17, 0x00, 0x00, 0x80, 0x3f]
        );
        assert_eq!(bytes(Value::uint32_array(&[1, 2]))[..2], [0xd7, 0x16]);
        assert_eq!(bytes(Value::uint32_array(&[0; 4]))[..2], [0xd8, 0x16]);
        assert_eq!(
            bytes(Value::uint32_array(&[1, 2, 3]))[..3],
            [0xc7, 12, 0x16]
        );
        assert_eq!(
            bytes(Value::uint8_array(vec![0; 300]))[..4],
            [0xc8, 1, 44, 0x12]
        );
        assert_eq!(bytes(Value::uint8_array(vec![]))[..3], [0xc7, 0, 0x12]);
        assert_eq!(
            bytes(Value::uint8_array(vec![0; 70000]))[..6],
            [0xc9, 0, 1, 0x11, 0x70, 0x12]
        );
    }
}
