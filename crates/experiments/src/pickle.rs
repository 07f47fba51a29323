//! A reader of Python's pickle format, enough of it for files that
//! `torch.save` (legacy format) and `pickle.dump` of plain records write: it
//! runs the pickle machine's opcodes into a tree of [`Value`]s without
//! running any Python, so it can read untrusted files safely.
//!
//! Objects are values, not references: an entry of the memo holds the
//! object as it was when memoised, and later `SETITEMS`, `APPENDS` or `BUILD`
//! on the object on the stack are not seen through it. Pickles of state
//! dicts and of lists of records only fetch globals, strings and dtypes from
//! the memo, which never change.

use std::fmt;

/// A value the pickle machine made.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// `True` or `False`.
    Bool(bool),
    /// An integer (as big as 128 bits).
    Int(i128),
    /// A float.
    Float(f64),
    /// A `str`.
    Str(String),
    /// A `bytes` (or a Python 2 `str`).
    Bytes(Vec<u8>),
    /// A tuple.
    Tuple(Vec<Value>),
    /// A list.
    List(Vec<Value>),
    /// A dict (or an `OrderedDict`), in insertion order.
    Dict(Vec<(Value, Value)>),
    /// A module-level name, `module.name`.
    Global {
        /// The module.
        module: String,
        /// The name in it.
        name: String,
    },
    /// `callable(*args)`, by `REDUCE` or `NEWOBJ`, left uncalled.
    Call {
        /// What is called (usually a [`Value::Global`]).
        callable: Box<Value>,
        /// The arguments (a tuple).
        args: Box<Value>,
    },
    /// `obj.__setstate__(state)`, by `BUILD`, left unapplied.
    Build {
        /// The object.
        object: Box<Value>,
        /// Its state.
        state: Box<Value>,
    },
    /// An object the pickle names by a persistent id (a tensor's storage in
    /// `torch.save`'s files).
    Persistent(Box<Value>),
}

impl Value {
    /// Whether it is the global `module.name`.
    pub fn is_global(&self, module: &str, name: &str) -> bool {
        matches!(self, Value::Global { module: m, name: n } if m == module && n == name)
    }

    /// A short description for error messages.
    pub fn kind(&self) -> String {
        match self {
            Value::None => "None".into(),
            Value::Bool(_) => "a bool".into(),
            Value::Int(_) => "an int".into(),
            Value::Float(_) => "a float".into(),
            Value::Str(_) => "a str".into(),
            Value::Bytes(_) => "bytes".into(),
            Value::Tuple(v) => format!("a tuple of {}", v.len()),
            Value::List(v) => format!("a list of {}", v.len()),
            Value::Dict(v) => format!("a dict of {}", v.len()),
            Value::Global { module, name } => format!("the global {module}.{name}"),
            Value::Call { callable, .. } => format!("a call of {}", callable.kind()),
            Value::Build { object, .. } => object.kind(),
            Value::Persistent(_) => "a persistent id".into(),
        }
    }

    /// The value under `key` of a dict (looking through a `BUILD`).
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Dict(items) => items
                .iter()
                .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
                .map(|(_, v)| v),
            Value::Build { object, .. } => object.get(key),
            _ => None,
        }
    }
}

/// Why a pickle could not be read: what went wrong, at which byte.
#[derive(Debug, Clone, PartialEq)]
pub struct PickleError {
    /// The offset of the opcode that failed, from the start of the data.
    pub offset: usize,
    /// What went wrong.
    pub what: String,
}

impl fmt::Display for PickleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "pickle byte {}: {}", self.offset, self.what)
    }
}

impl std::error::Error for PickleError {}

/// One item of the machine's stack: a value, or a mark.
enum Item {
    Value(Value),
    Mark,
}

/// Reads one pickle from the start of `data`; returns its value and the
/// number of bytes it took (files of `torch.save` hold several in a row).
///
/// # Errors
/// An opcode it does not know (naming it), data cut short, or a malformed
/// stack.
pub fn read(data: &[u8]) -> Result<(Value, usize), PickleError> {
    Machine {
        data,
        pos: 0,
        stack: Vec::new(),
        memo: Vec::new(),
    }
    .run()
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    stack: Vec<Item>,
    memo: Vec<Option<Value>>,
}

impl Machine<'_> {
    fn run(mut self) -> Result<(Value, usize), PickleError> {
        loop {
            let start = self.pos;
            let step = self.bytes(1).map(|b| b[0]).and_then(|op| self.step(op));
            match step {
                Ok(Some(value)) => return Ok((value, self.pos)),
                Ok(None) => {}
                Err(what) => return Err(self.at(start, what)),
            }
        }
    }

    fn at(&self, offset: usize, what: String) -> PickleError {
        PickleError { offset, what }
    }

    /// Runs opcode `op`; `Some` at `STOP`.
    fn step(&mut self, op: u8) -> Result<Option<Value>, String> {
        match op {
            0x80 => {
                let protocol = self.bytes(1)?[0];
                if protocol > 5 {
                    return Err(format!("pickle protocol {protocol} is not one of 0-5"));
                }
            }
            0x95 => {
                self.bytes(8)?; // FRAME: a length hint only.
            }
            b'.' => {
                let value = self.pop()?;
                return Ok(Some(value));
            }
            b'(' => self.stack.push(Item::Mark),
            b')' => self.push(Value::Tuple(Vec::new())),
            b']' => self.push(Value::List(Vec::new())),
            b'}' => self.push(Value::Dict(Vec::new())),
            b'N' => self.push(Value::None),
            0x88 => self.push(Value::Bool(true)),
            0x89 => self.push(Value::Bool(false)),
            b'K' => {
                let v = self.bytes(1)?[0];
                self.push(Value::Int(i128::from(v)));
            }
            b'M' => {
                let v = u16::from_le_bytes(self.array()?);
                self.push(Value::Int(i128::from(v)));
            }
            b'J' => {
                let v = i32::from_le_bytes(self.array()?);
                self.push(Value::Int(i128::from(v)));
            }
            0x8a => {
                let n = usize::from(self.bytes(1)?[0]);
                let digits = self.bytes(n)?;
                if n > 16 {
                    return Err(format!("an integer of {n} bytes is too large"));
                }
                let mut value: i128 = 0;
                for (i, &b) in digits.iter().enumerate() {
                    value |= i128::from(b) << (8 * i);
                }
                if n > 0 && n < 16 && digits[n - 1] & 0x80 != 0 {
                    value -= 1_i128 << (8 * n);
                }
                self.push(Value::Int(value));
            }
            b'G' => {
                let v = f64::from_be_bytes(self.array()?);
                self.push(Value::Float(v));
            }
            b'X' => {
                let n = self.len4()?;
                let s = self.string(n)?;
                self.push(Value::Str(s));
            }
            0x8c => {
                let n = usize::from(self.bytes(1)?[0]);
                let s = self.string(n)?;
                self.push(Value::Str(s));
            }
            0x8d => {
                let n = self.len8()?;
                let s = self.string(n)?;
                self.push(Value::Str(s));
            }
            b'C' | b'U' => {
                let n = usize::from(self.bytes(1)?[0]);
                let b = self.bytes(n)?.to_vec();
                self.push(Value::Bytes(b));
            }
            b'B' | b'T' => {
                let n = self.len4()?;
                let b = self.bytes(n)?.to_vec();
                self.push(Value::Bytes(b));
            }
            0x8e => {
                let n = self.len8()?;
                let b = self.bytes(n)?.to_vec();
                self.push(Value::Bytes(b));
            }
            b'q' => {
                let i = usize::from(self.bytes(1)?[0]);
                self.put(i)?;
            }
            b'r' => {
                let i = self.len4()?;
                self.put(i)?;
            }
            0x94 => {
                let i = self.memo.len();
                self.put(i)?;
            }
            b'h' => {
                let i = usize::from(self.bytes(1)?[0]);
                self.get(i)?;
            }
            b'j' => {
                let i = self.len4()?;
                self.get(i)?;
            }
            b'c' => {
                let module = self.line()?;
                let name = self.line()?;
                self.push(Value::Global { module, name });
            }
            0x93 => {
                let name = self.pop()?;
                let module = self.pop()?;
                match (module, name) {
                    (Value::Str(module), Value::Str(name)) => {
                        self.push(Value::Global { module, name });
                    }
                    (m, n) => {
                        return Err(format!(
                            "STACK_GLOBAL of {} and {}, not two strs",
                            m.kind(),
                            n.kind()
                        ));
                    }
                }
            }
            b'R' | 0x81 => {
                let args = self.pop()?;
                let callable = self.pop()?;
                // An empty OrderedDict (a state dict) is a dict to fill.
                let value = if callable.is_global("collections", "OrderedDict")
                    && args == Value::Tuple(Vec::new())
                {
                    Value::Dict(Vec::new())
                } else {
                    Value::Call {
                        callable: Box::new(callable),
                        args: Box::new(args),
                    }
                };
                self.push(value);
            }
            b'b' => {
                let state = self.pop()?;
                let object = self.pop()?;
                self.push(Value::Build {
                    object: Box::new(object),
                    state: Box::new(state),
                });
            }
            b't' => {
                let items = self.pop_mark()?;
                self.push(Value::Tuple(items));
            }
            0x85..=0x87 => {
                let n = usize::from(op - 0x84);
                if self.stack.len() < n {
                    return Err(format!("TUPLE{n} on a stack of {}", self.stack.len()));
                }
                let items = (0..n).map(|_| self.pop()).collect::<Result<Vec<_>, _>>()?;
                self.push(Value::Tuple(items.into_iter().rev().collect()));
            }
            b'a' => {
                let item = self.pop()?;
                self.top_list()?.push(item);
            }
            b'e' => {
                let items = self.pop_mark()?;
                self.top_list()?.extend(items);
            }
            b's' => {
                let value = self.pop()?;
                let key = self.pop()?;
                self.top_dict()?.push((key, value));
            }
            b'u' => {
                let items = self.pop_mark()?;
                if items.len() % 2 != 0 {
                    return Err(format!("SETITEMS of {} values, not pairs", items.len()));
                }
                let mut items = items.into_iter();
                let dict = self.top_dict()?;
                while let (Some(k), Some(v)) = (items.next(), items.next()) {
                    dict.push((k, v));
                }
            }
            b'Q' => {
                let id = self.pop()?;
                self.push(Value::Persistent(Box::new(id)));
            }
            b'0' => {
                self.pop()?;
            }
            b'1' => {
                self.pop_mark()?;
            }
            b'2' => {
                let top = self.peek()?.clone();
                self.push(top);
            }
            other => {
                return Err(format!(
                    "opcode 0x{other:02x} ({:?}) is not one this reader knows",
                    char::from(other)
                ));
            }
        }
        Ok(None)
    }

    fn bytes(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&end| end <= self.data.len())
            .ok_or_else(|| {
                format!(
                    "the data ends after {} bytes, {n} more were needed",
                    self.data.len()
                )
            })?;
        let slice = &self.data[self.pos..end];
        self.pos = end;
        Ok(slice)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        Ok(self.bytes(N)?.try_into().expect("N bytes"))
    }

    fn len4(&mut self) -> Result<usize, String> {
        Ok(u32::from_le_bytes(self.array()?) as usize)
    }

    fn len8(&mut self) -> Result<usize, String> {
        usize::try_from(u64::from_le_bytes(self.array()?)).map_err(|e| e.to_string())
    }

    fn string(&mut self, n: usize) -> Result<String, String> {
        let bytes = self.bytes(n)?;
        String::from_utf8(bytes.to_vec()).map_err(|e| format!("a str that is not UTF-8 ({e})"))
    }

    fn line(&mut self) -> Result<String, String> {
        let rest = &self.data[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("a GLOBAL name without its newline")?;
        let line = self.string(n)?;
        self.pos += 1;
        Ok(line)
    }

    fn push(&mut self, value: Value) {
        self.stack.push(Item::Value(value));
    }

    fn pop(&mut self) -> Result<Value, String> {
        match self.stack.pop() {
            Some(Item::Value(v)) => Ok(v),
            Some(Item::Mark) => Err("a value was needed, the stack holds a mark".into()),
            None => Err("a value was needed, the stack is empty".into()),
        }
    }

    fn peek(&self) -> Result<&Value, String> {
        match self.stack.last() {
            Some(Item::Value(v)) => Ok(v),
            _ => Err("a value was needed on top of the stack".into()),
        }
    }

    fn pop_mark(&mut self) -> Result<Vec<Value>, String> {
        let mark = self
            .stack
            .iter()
            .rposition(|item| matches!(item, Item::Mark))
            .ok_or("no mark on the stack")?;
        let items = self
            .stack
            .split_off(mark + 1)
            .into_iter()
            .map(|item| match item {
                Item::Value(v) => v,
                Item::Mark => unreachable!("the last mark is below"),
            })
            .collect();
        self.stack.pop();
        Ok(items)
    }

    fn top_list(&mut self) -> Result<&mut Vec<Value>, String> {
        match self.stack.last_mut() {
            Some(Item::Value(Value::List(items))) => Ok(items),
            Some(Item::Value(v)) => Err(format!("APPEND to {}, not a list", v.kind())),
            _ => Err("APPEND with no list on the stack".into()),
        }
    }

    fn top_dict(&mut self) -> Result<&mut Vec<(Value, Value)>, String> {
        match self.stack.last_mut() {
            Some(Item::Value(Value::Dict(items))) => Ok(items),
            Some(Item::Value(v)) => Err(format!("SETITEM on {}, not a dict", v.kind())),
            _ => Err("SETITEM with no dict on the stack".into()),
        }
    }

    fn put(&mut self, index: usize) -> Result<(), String> {
        if index > 1 << 24 {
            return Err(format!("memo index {index} is implausibly large"));
        }
        let value = self.peek()?.clone();
        if self.memo.len() <= index {
            self.memo.resize(index + 1, None);
        }
        self.memo[index] = Some(value);
        Ok(())
    }

    fn get(&mut self, index: usize) -> Result<(), String> {
        let value = self
            .memo
            .get(index)
            .and_then(Option::as_ref)
            .ok_or_else(|| format!("memo entry {index} was never stored"))?
            .clone();
        self.push(value);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_opcodes_of_a_protocol_2_dict() {
        // pickle.dumps({'a': (1, -2, 3.5), 'b': [True, None]}, protocol=2)
        let data = b"\x80\x02}q\x00(X\x01\x00\x00\x00aq\x01K\x01J\xfe\xff\xff\xffG@\x0c\x00\x00\x00\x00\x00\x00\x87q\x02X\x01\x00\x00\x00bq\x03]q\x04(\x88Neu.";
        let (value, used) = read(data).unwrap();
        assert_eq!(used, data.len());
        assert_eq!(
            value.get("a"),
            Some(&Value::Tuple(vec![
                Value::Int(1),
                Value::Int(-2),
                Value::Float(3.5)
            ]))
        );
        assert_eq!(
            value.get("b"),
            Some(&Value::List(vec![Value::Bool(true), Value::None]))
        );
    }

    #[test]
    fn long1_is_twos_complement_little_endian() {
        let (value, _) = read(b"\x80\x02\x8a\x02\xff\x7f.").unwrap();
        assert_eq!(value, Value::Int(0x7fff));
        let (value, _) = read(b"\x80\x02\x8a\x01\xff.").unwrap();
        assert_eq!(value, Value::Int(-1));
        // torch.save's magic number.
        let (value, _) = read(b"\x80\x02\x8a\x0al\xfc\x9cF\xf9 j\xa8P\x19.").unwrap();
        assert_eq!(value, Value::Int(0x1950a86a20f9469cfc6c));
    }

    #[test]
    fn unknown_opcodes_and_short_data_are_errors_with_their_offset() {
        let err = read(b"\x80\x02K\x01\xff.").unwrap_err();
        assert_eq!(err.offset, 4);
        assert!(err.what.contains("0xff"), "{err}");
        let err = read(b"\x80\x02X\x10\x00\x00\x00ab").unwrap_err();
        assert_eq!(err.offset, 2);
        assert!(err.what.contains("ends"), "{err}");
        assert!(read(b"").is_err());
        assert!(read(b"u.").unwrap_err().what.contains("mark"));
    }
}
