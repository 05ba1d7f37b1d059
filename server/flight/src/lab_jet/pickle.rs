//! A small reader for the pickles PyTorch writes into its zip checkpoints (`data.pkl`): just
//! the opcodes a `state_dict` with plain metadata uses (protocols 2–4), evaluated on a stack
//! machine. Callables are never run: `collections.OrderedDict` becomes a dict, the tensor
//! rebuild functions become [`Value::Tensor`], anything else becomes an opaque
//! [`Value::Object`] that only fails if someone needs its value. Persistent ids (torch's storage
//! references) become [`Value::Storage`]. The memo keeps copies, not references: a container
//! filled after it was memoised reads back as it was then, which a `state_dict` never relies on
//! (it re-reads only globals, strings and storage tuples).

use std::collections::HashMap;

/// A decoded pickle value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    /// Key/value pairs in insertion order (dicts and OrderedDicts).
    Dict(Vec<(Value, Value)>),
    /// A global reference `module.name` not yet called.
    Global(String, String),
    /// The result of calling a global we do not model.
    Object(String),
    /// A torch storage reference: `key` names the zip entry `data/<key>`.
    Storage {
        key: String,
        dtype: String,
        numel: usize,
    },
    /// A tensor view of a storage.
    Tensor(TensorRef),
}

/// What `torch._utils._rebuild_tensor_v2` was called with.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorRef {
    pub storage_key: String,
    /// Storage class name, e.g. `FloatStorage`.
    pub dtype: String,
    pub storage_numel: usize,
    pub offset: usize,
    pub shape: Vec<usize>,
    pub stride: Vec<usize>,
}

/// Marks the stack position of a MARK opcode.
#[derive(Debug, Clone, PartialEq)]
enum Slot {
    Mark,
    Val(Value),
}

/// Decodes a pickle; errors name the byte offset and the opcode.
pub fn decode(bytes: &[u8]) -> Result<Value, String> {
    let mut r = Reader { bytes, pos: 0 };
    let mut stack: Vec<Slot> = Vec::new();
    let mut memo: HashMap<u32, Value> = HashMap::new();
    loop {
        let at = r.pos;
        let op = r.u8().map_err(|_| "pickle ends without STOP".to_string())?;
        let fail = |m: String| format!("pickle byte {at} (opcode 0x{op:02x}): {m}");
        match op {
            0x80 => {
                // PROTO n
                let p = r.u8().map_err(fail)?;
                if p > 5 {
                    return Err(fail(format!("protocol {p} is not supported")));
                }
            }
            0x95 => {
                // FRAME length: framing only.
                r.take(8).map_err(fail)?;
            }
            b'.' => {
                return match stack.pop() {
                    Some(Slot::Val(v)) => Ok(v),
                    _ => Err(fail("STOP with an empty stack".into())),
                };
            }
            b'(' => stack.push(Slot::Mark),
            b'}' => stack.push(Slot::Val(Value::Dict(Vec::new()))),
            b']' => stack.push(Slot::Val(Value::List(Vec::new()))),
            b')' => stack.push(Slot::Val(Value::Tuple(Vec::new()))),
            b'N' => stack.push(Slot::Val(Value::None)),
            0x88 => stack.push(Slot::Val(Value::Bool(true))),
            0x89 => stack.push(Slot::Val(Value::Bool(false))),
            b'K' => {
                let v = r.u8().map_err(fail)?;
                stack.push(Slot::Val(Value::Int(v as i64)));
            }
            b'M' => {
                let b = r.take(2).map_err(fail)?;
                stack.push(Slot::Val(Value::Int(
                    u16::from_le_bytes([b[0], b[1]]) as i64
                )));
            }
            b'J' => {
                let b = r.take(4).map_err(fail)?;
                let v = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                stack.push(Slot::Val(Value::Int(v as i64)));
            }
            0x8a => {
                // LONG1: little-endian two's complement of n bytes.
                let n = r.u8().map_err(fail)? as usize;
                let b = r.take(n).map_err(fail)?;
                if n > 8 {
                    return Err(fail(format!("{n}-byte integer is too large")));
                }
                let mut buf = if b.last().is_some_and(|x| x & 0x80 != 0) {
                    [0xffu8; 8]
                } else {
                    [0u8; 8]
                };
                buf[..n].copy_from_slice(b);
                stack.push(Slot::Val(Value::Int(i64::from_le_bytes(buf))));
            }
            b'G' => {
                let b = r.take(8).map_err(fail)?;
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                stack.push(Slot::Val(Value::Float(f64::from_be_bytes(a))));
            }
            b'X' => {
                let n = r.u32().map_err(fail)? as usize;
                stack.push(Slot::Val(Value::Str(r.string(n).map_err(fail)?)));
            }
            0x8c => {
                let n = r.u8().map_err(fail)? as usize;
                stack.push(Slot::Val(Value::Str(r.string(n).map_err(fail)?)));
            }
            b'c' => {
                let module = r.line().map_err(fail)?;
                let name = r.line().map_err(fail)?;
                stack.push(Slot::Val(Value::Global(module, name)));
            }
            0x93 => {
                // STACK_GLOBAL
                let name = pop_str(&mut stack).map_err(fail)?;
                let module = pop_str(&mut stack).map_err(fail)?;
                stack.push(Slot::Val(Value::Global(module, name)));
            }
            b'q' => {
                let k = r.u8().map_err(fail)? as u32;
                memo.insert(k, top(&stack).map_err(fail)?);
            }
            b'r' => {
                let k = r.u32().map_err(fail)?;
                memo.insert(k, top(&stack).map_err(fail)?);
            }
            0x94 => {
                let k = memo.len() as u32;
                memo.insert(k, top(&stack).map_err(fail)?);
            }
            b'h' | b'j' => {
                let k = if op == b'h' {
                    r.u8().map_err(fail)? as u32
                } else {
                    r.u32().map_err(fail)?
                };
                let v = memo
                    .get(&k)
                    .cloned()
                    .ok_or_else(|| fail(format!("memo entry {k} was never stored")))?;
                stack.push(Slot::Val(v));
            }
            b't' => {
                let items = pop_to_mark(&mut stack).map_err(fail)?;
                stack.push(Slot::Val(Value::Tuple(items)));
            }
            0x85..=0x87 => {
                let n = (op - 0x84) as usize;
                let mut items = Vec::with_capacity(n);
                for _ in 0..n {
                    items.push(pop(&mut stack).map_err(fail)?);
                }
                items.reverse();
                stack.push(Slot::Val(Value::Tuple(items)));
            }
            b'a' => {
                let v = pop(&mut stack).map_err(fail)?;
                match stack.last_mut() {
                    Some(Slot::Val(Value::List(l))) => l.push(v),
                    _ => return Err(fail("APPEND to something that is not a list".into())),
                }
            }
            b'e' => {
                let items = pop_to_mark(&mut stack).map_err(fail)?;
                match stack.last_mut() {
                    Some(Slot::Val(Value::List(l))) => l.extend(items),
                    _ => return Err(fail("APPENDS to something that is not a list".into())),
                }
            }
            b's' => {
                let v = pop(&mut stack).map_err(fail)?;
                let k = pop(&mut stack).map_err(fail)?;
                match stack.last_mut() {
                    Some(Slot::Val(Value::Dict(d))) => d.push((k, v)),
                    _ => return Err(fail("SETITEM on something that is not a dict".into())),
                }
            }
            b'u' => {
                let items = pop_to_mark(&mut stack).map_err(fail)?;
                if items.len() % 2 != 0 {
                    return Err(fail("SETITEMS with an odd number of items".into()));
                }
                let Some(Slot::Val(Value::Dict(d))) = stack.last_mut() else {
                    return Err(fail("SETITEMS on something that is not a dict".into()));
                };
                let mut it = items.into_iter();
                while let (Some(k), Some(v)) = (it.next(), it.next()) {
                    d.push((k, v));
                }
            }
            b'Q' => {
                let pid = pop(&mut stack).map_err(fail)?;
                stack.push(Slot::Val(persistent(pid).map_err(fail)?));
            }
            b'R' => {
                let args = pop(&mut stack).map_err(fail)?;
                let callable = pop(&mut stack).map_err(fail)?;
                stack.push(Slot::Val(call(callable, args).map_err(fail)?));
            }
            b'b' => {
                // BUILD: sets an object's state (e.g. an OrderedDict's `_metadata`); not needed.
                pop(&mut stack).map_err(fail)?;
                top(&stack).map_err(fail)?;
            }
            _ => return Err(fail("unsupported opcode".into())),
        }
    }
}

fn top(stack: &[Slot]) -> Result<Value, String> {
    match stack.last() {
        Some(Slot::Val(v)) => Ok(v.clone()),
        _ => Err("stack is empty or at a mark".into()),
    }
}

fn pop(stack: &mut Vec<Slot>) -> Result<Value, String> {
    match stack.pop() {
        Some(Slot::Val(v)) => Ok(v),
        _ => Err("stack is empty or at a mark".into()),
    }
}

fn pop_str(stack: &mut Vec<Slot>) -> Result<String, String> {
    match pop(stack)? {
        Value::Str(s) => Ok(s),
        other => Err(format!("expected a string, found {other:?}")),
    }
}

fn pop_to_mark(stack: &mut Vec<Slot>) -> Result<Vec<Value>, String> {
    let mark = stack
        .iter()
        .rposition(|s| *s == Slot::Mark)
        .ok_or_else(|| "no MARK on the stack".to_string())?;
    let items = stack
        .drain(mark + 1..)
        .map(|s| match s {
            Slot::Val(v) => v,
            Slot::Mark => unreachable!("rposition found the last mark"),
        })
        .collect();
    stack.pop();
    Ok(items)
}

/// torch's persistent id: `('storage', <storage class>, key, location, numel)`.
fn persistent(pid: Value) -> Result<Value, String> {
    let Value::Tuple(items) = pid else {
        return Err(format!("persistent id {pid:?} is not a tuple"));
    };
    match items.as_slice() {
        [
            Value::Str(kind),
            Value::Global(_, dtype),
            Value::Str(key),
            _,
            Value::Int(numel),
        ] if kind == "storage" && *numel >= 0 => Ok(Value::Storage {
            key: key.clone(),
            dtype: dtype.clone(),
            numel: *numel as usize,
        }),
        _ => Err(format!("persistent id {items:?} is not a torch storage")),
    }
}

fn usizes(v: &Value, what: &str) -> Result<Vec<usize>, String> {
    match v {
        Value::Tuple(items) | Value::List(items) => items
            .iter()
            .map(|x| match x {
                Value::Int(i) if *i >= 0 => Ok(*i as usize),
                other => Err(format!("{what}: {other:?} is not a non-negative integer")),
            })
            .collect(),
        other => Err(format!("{what}: {other:?} is not a tuple")),
    }
}

fn call(callable: Value, args: Value) -> Result<Value, String> {
    let Value::Global(module, name) = callable else {
        return Err(format!("REDUCE on {callable:?}, not a global"));
    };
    let args = match args {
        Value::Tuple(a) => a,
        other => return Err(format!("REDUCE arguments {other:?} are not a tuple")),
    };
    match (module.as_str(), name.as_str()) {
        ("collections", "OrderedDict") => Ok(Value::Dict(Vec::new())),
        ("torch._utils", "_rebuild_tensor_v2") | ("torch._utils", "_rebuild_tensor") => {
            let [storage, offset, shape, stride, ..] = args.as_slice() else {
                return Err(format!("{name}: expected at least 4 arguments"));
            };
            let Value::Storage { key, dtype, numel } = storage else {
                return Err(format!(
                    "{name}: first argument {storage:?} is not a storage"
                ));
            };
            let Value::Int(offset) = offset else {
                return Err(format!("{name}: offset {offset:?} is not an integer"));
            };
            Ok(Value::Tensor(TensorRef {
                storage_key: key.clone(),
                dtype: dtype.clone(),
                storage_numel: *numel,
                offset: (*offset).max(0) as usize,
                shape: usizes(shape, "shape")?,
                stride: usizes(stride, "stride")?,
            }))
        }
        // nn.Parameter(tensor, requires_grad, hooks): the tensor is what matters.
        ("torch._utils", "_rebuild_parameter") => args
            .into_iter()
            .next()
            .ok_or_else(|| "_rebuild_parameter without arguments".to_string()),
        _ => Ok(Value::Object(format!("{module}.{name}"))),
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| format!("truncated: {n} bytes wanted at byte {}", self.pos))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn string(&mut self, n: usize) -> Result<String, String> {
        String::from_utf8(self.take(n)?.to_vec()).map_err(|e| format!("string is not UTF-8: {e}"))
    }
    fn line(&mut self) -> Result<String, String> {
        let rest = &self.bytes[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| "unterminated GLOBAL name".to_string())?;
        let s = self.string(n)?;
        self.pos += 1;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_containers_numbers_and_memo() {
        // {'a': [1, 300, -2, 1.5], 'b': ('x', True, None), 'c': <memo of 'a'>} by hand,
        // protocol 2.
        let mut p = vec![0x80, 2, b'}', b'q', 0, b'('];
        p.extend([b'X', 1, 0, 0, 0, b'a', b'q', 1, b']', b'(']);
        p.extend([b'K', 1, b'M', 0x2c, 0x01, b'J']);
        p.extend((-2i32).to_le_bytes());
        p.push(b'G');
        p.extend(1.5f64.to_be_bytes());
        p.extend([
            b'e', b'X', 1, 0, 0, 0, b'b', 0x8c, 1, b'x', 0x88, b'N', 0x87,
        ]);
        p.extend([b'X', 1, 0, 0, 0, b'c', b'h', 1, b'u', b'.']);
        let v = decode(&p).unwrap();
        let list = Value::List(vec![
            Value::Int(1),
            Value::Int(300),
            Value::Int(-2),
            Value::Float(1.5),
        ]);
        assert_eq!(
            v,
            Value::Dict(vec![
                (Value::Str("a".into()), list),
                (
                    Value::Str("b".into()),
                    Value::Tuple(vec![Value::Str("x".into()), Value::Bool(true), Value::None])
                ),
                (Value::Str("c".into()), Value::Str("a".into())),
            ])
        );
    }

    #[test]
    fn errors_name_the_byte_and_opcode() {
        let e = decode(&[0x80, 2, b'}', 0xff]).unwrap_err();
        assert!(e.contains("byte 3") && e.contains("0xff"), "{e}");
        let e = decode(&[0x80, 2, b'}']).unwrap_err();
        assert!(e.contains("without STOP"), "{e}");
        let e = decode(&[0x80, 2, b'X', 9, 0, 0, 0, b'a']).unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        let e = decode(&[0x80, 2, b'h', 4, b'.']).unwrap_err();
        assert!(e.contains("memo entry 4"), "{e}");
    }
}
