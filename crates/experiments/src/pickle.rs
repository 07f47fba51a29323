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
//!
//! Untrusted input is bounded: no value may nest deeper than [`MAX_DEPTH`]
//! levels (deeper trees would overflow the stack when they are dropped,
//! compared or printed), and copies out of the memo (`GET`, `PUT`, `DUP`)
//! have a budget ([`copy_budget`]), so that a small file cannot expand
//! itself exponentially by memoising a value and fetching it twice over.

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

/// The deepest nesting of values a pickle may build (lists, tuples, dicts,
/// calls, builds and persistent ids inside one another; a scalar or an
/// empty container is one level). Python's pickler stops at the
/// interpreter's recursion limit (1000 by default), so what it writes stays
/// within this; deeper trees would overflow the stack when dropped,
/// compared or printed.
pub const MAX_DEPTH: usize = 1000;

/// How many bytes a pickle of `len` bytes may copy out of its memo and
/// stack (`GET`, `PUT`, `DUP`), counting each value as the size of a
/// [`Value`] plus the bytes of its strings: 64 times its length, and at
/// least 64 MiB. A pickle that memoises a value and fetches it twice, over
/// and over, doubles its size at each step; one that `torch.save` or
/// `pickle.dump` writes copies each value once or a few times (once per
/// tuple it is nested in: tuples are memoised whole).
pub fn copy_budget(len: usize) -> usize {
    len.saturating_mul(64).max(64 << 20)
}

/// The bytes a value takes besides its strings, in [`copy_budget`]'s count.
const VALUE_BYTES: usize = std::mem::size_of::<Value>();

/// How big a value is, kept beside it so that neither number is ever
/// found by walking the value: its nesting depth (a scalar is 1) and its
/// weight (about the bytes it takes: [`VALUE_BYTES`] a value, plus the
/// bytes of its strings).
#[derive(Debug, Clone, Copy)]
struct Size {
    depth: usize,
    weight: usize,
}

impl Size {
    /// No value at all (the size of no children).
    const NONE: Size = Size {
        depth: 0,
        weight: 0,
    };

    /// The size of a value that holds no other (a scalar, a string, a
    /// global or an empty container).
    fn leaf(value: &Value) -> Size {
        let bytes = match value {
            Value::Str(s) => s.len(),
            Value::Bytes(b) => b.len(),
            Value::Global { module, name } => module.len() + name.len(),
            _ => 0,
        };
        Size {
            depth: 1,
            weight: bytes.saturating_add(VALUE_BYTES),
        }
    }

    /// The size of two groups of values side by side.
    fn and(self, other: Size) -> Size {
        Size {
            depth: self.depth.max(other.depth),
            weight: self.weight.saturating_add(other.weight),
        }
    }

    /// The size of a container of values whose size together is `self`.
    fn wrapped(self) -> Size {
        Size {
            depth: self.depth.saturating_add(1),
            weight: self.weight.saturating_add(VALUE_BYTES),
        }
    }

    /// `self`, or the error of nesting too deep.
    fn checked(self) -> Result<Size, String> {
        if self.depth > MAX_DEPTH {
            Err(format!(
                "nesting deeper than {MAX_DEPTH} levels of lists, tuples, dicts or calls"
            ))
        } else {
            Ok(self)
        }
    }
}

/// One item of the machine's stack: a value with its size, or a mark.
enum Item {
    Value(Value, Size),
    Mark,
}

/// Reads one pickle from the start of `data`; returns its value and the
/// number of bytes it took (files of `torch.save` hold several in a row).
///
/// # Errors
/// An opcode it does not know (naming it), data cut short, a malformed
/// stack, values nested deeper than [`MAX_DEPTH`], or more copying out of
/// the memo than [`copy_budget`] allows.
pub fn read(data: &[u8]) -> Result<(Value, usize), PickleError> {
    Machine {
        data,
        pos: 0,
        stack: Vec::new(),
        memo: Vec::new(),
        copied: 0,
        budget: copy_budget(data.len()),
    }
    .run()
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    stack: Vec<Item>,
    memo: Vec<Option<(Value, Size)>>,
    /// The weight copied out of the memo and the stack so far.
    copied: usize,
    /// The most `copied` may reach.
    budget: usize,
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
                let (args, args_size) = self.pop_sized()?;
                let (callable, callable_size) = self.pop_sized()?;
                // An empty OrderedDict (a state dict) is a dict to fill.
                if callable.is_global("collections", "OrderedDict")
                    && args == Value::Tuple(Vec::new())
                {
                    self.push(Value::Dict(Vec::new()));
                } else {
                    let value = Value::Call {
                        callable: Box::new(callable),
                        args: Box::new(args),
                    };
                    self.push_sized(value, callable_size.and(args_size).wrapped())?;
                }
            }
            b'b' => {
                let (state, state_size) = self.pop_sized()?;
                let (object, object_size) = self.pop_sized()?;
                let value = Value::Build {
                    object: Box::new(object),
                    state: Box::new(state),
                };
                self.push_sized(value, object_size.and(state_size).wrapped())?;
            }
            b't' => {
                let (items, size) = self.pop_mark()?;
                self.push_sized(Value::Tuple(items), size.wrapped())?;
            }
            0x85..=0x87 => {
                let n = usize::from(op - 0x84);
                if self.stack.len() < n {
                    return Err(format!("TUPLE{n} on a stack of {}", self.stack.len()));
                }
                let mut items = Vec::with_capacity(n);
                let mut size = Size::NONE;
                for _ in 0..n {
                    let (item, item_size) = self.pop_sized()?;
                    items.push(item);
                    size = size.and(item_size);
                }
                items.reverse();
                self.push_sized(Value::Tuple(items), size.wrapped())?;
            }
            b'a' => {
                let (item, size) = self.pop_sized()?;
                self.append([item], size)?;
            }
            b'e' => {
                let (items, size) = self.pop_mark()?;
                self.append(items, size)?;
            }
            b's' => {
                let (value, value_size) = self.pop_sized()?;
                let (key, key_size) = self.pop_sized()?;
                self.set_items([(key, value)], key_size.and(value_size))?;
            }
            b'u' => {
                let (items, size) = self.pop_mark()?;
                if items.len() % 2 != 0 {
                    return Err(format!("SETITEMS of {} values, not pairs", items.len()));
                }
                let mut items = items.into_iter();
                let pairs = std::iter::from_fn(|| Some((items.next()?, items.next()?)));
                self.set_items(pairs, size)?;
            }
            b'Q' => {
                let (id, size) = self.pop_sized()?;
                self.push_sized(Value::Persistent(Box::new(id)), size.wrapped())?;
            }
            b'0' => {
                self.pop()?;
            }
            b'1' => {
                self.pop_mark()?;
            }
            b'2' => {
                let size = self.peek_sized()?.1;
                self.charge(size)?;
                let top = self.peek_sized()?.0.clone();
                self.stack.push(Item::Value(top, size));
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

    /// Pushes a value that holds no other.
    fn push(&mut self, value: Value) {
        let size = Size::leaf(&value);
        self.stack.push(Item::Value(value, size));
    }

    /// Pushes a value of `size`, unless it nests too deep.
    fn push_sized(&mut self, value: Value, size: Size) -> Result<(), String> {
        let size = size.checked()?;
        self.stack.push(Item::Value(value, size));
        Ok(())
    }

    fn pop(&mut self) -> Result<Value, String> {
        self.pop_sized().map(|(value, _)| value)
    }

    fn pop_sized(&mut self) -> Result<(Value, Size), String> {
        match self.stack.pop() {
            Some(Item::Value(v, size)) => Ok((v, size)),
            Some(Item::Mark) => Err("a value was needed, the stack holds a mark".into()),
            None => Err("a value was needed, the stack is empty".into()),
        }
    }

    fn peek_sized(&self) -> Result<(&Value, Size), String> {
        match self.stack.last() {
            Some(Item::Value(v, size)) => Ok((v, *size)),
            _ => Err("a value was needed on top of the stack".into()),
        }
    }

    /// The values above the last mark, and their size together; the mark
    /// is removed.
    fn pop_mark(&mut self) -> Result<(Vec<Value>, Size), String> {
        let mark = self
            .stack
            .iter()
            .rposition(|item| matches!(item, Item::Mark))
            .ok_or("no mark on the stack")?;
        let mut size = Size::NONE;
        let items = self
            .stack
            .split_off(mark + 1)
            .into_iter()
            .map(|item| match item {
                Item::Value(v, item_size) => {
                    size = size.and(item_size);
                    v
                }
                Item::Mark => unreachable!("the last mark is below"),
            })
            .collect();
        self.stack.pop();
        Ok((items, size))
    }

    /// Appends `items` (of `size` together) to the list on top of the
    /// stack, unless the list would nest too deep.
    fn append(&mut self, items: impl IntoIterator<Item = Value>, size: Size) -> Result<(), String> {
        let (list, list_size) = match self.stack.last_mut() {
            Some(Item::Value(Value::List(list), list_size)) => (list, list_size),
            Some(Item::Value(v, _)) => return Err(format!("APPEND to {}, not a list", v.kind())),
            _ => return Err("APPEND with no list on the stack".into()),
        };
        *list_size = list_size.and(size.wrapped()).checked()?;
        list.extend(items);
        Ok(())
    }

    /// Adds `pairs` (of `size` together) to the dict on top of the stack,
    /// unless the dict would nest too deep.
    fn set_items(
        &mut self,
        pairs: impl IntoIterator<Item = (Value, Value)>,
        size: Size,
    ) -> Result<(), String> {
        let (dict, dict_size) = match self.stack.last_mut() {
            Some(Item::Value(Value::Dict(dict), dict_size)) => (dict, dict_size),
            Some(Item::Value(v, _)) => return Err(format!("SETITEM on {}, not a dict", v.kind())),
            _ => return Err("SETITEM with no dict on the stack".into()),
        };
        *dict_size = dict_size.and(size.wrapped()).checked()?;
        dict.extend(pairs);
        Ok(())
    }

    /// Counts a copy of a value of `size` against the budget.
    fn charge(&mut self, size: Size) -> Result<(), String> {
        self.copied = self.copied.saturating_add(size.weight);
        if self.copied > self.budget {
            return Err(format!(
                "the pickle copies more than {} MiB out of its memo (a value fetched over and over, as a pickle that expands itself does)",
                self.budget >> 20
            ));
        }
        Ok(())
    }

    fn put(&mut self, index: usize) -> Result<(), String> {
        // Python numbers memo entries from 0, one per PUT, so an index is
        // below the number of bytes read.
        if index > 1 << 24 || index > self.pos {
            return Err(format!(
                "memo index {index} is implausibly large (at byte {} of the pickle)",
                self.pos
            ));
        }
        let size = self.peek_sized()?.1;
        self.charge(size)?;
        let value = self.peek_sized()?.0.clone();
        if self.memo.len() <= index {
            self.memo.resize(index + 1, None);
        }
        self.memo[index] = Some((value, size));
        Ok(())
    }

    fn get(&mut self, index: usize) -> Result<(), String> {
        let missing = || format!("memo entry {index} was never stored");
        let size = self
            .memo
            .get(index)
            .and_then(Option::as_ref)
            .ok_or_else(missing)?
            .1;
        self.charge(size)?;
        let value = self.memo[index].as_ref().ok_or_else(missing)?.0.clone();
        self.stack.push(Item::Value(value, size));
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

    /// `depth` empty lists, each appended to the one below: a list nested
    /// `depth` levels deep.
    fn nested_lists(depth: usize) -> Vec<u8> {
        let mut data = b"\x80\x02".to_vec();
        data.extend(std::iter::repeat_n(b']', depth));
        data.extend(std::iter::repeat_n(b'a', depth - 1));
        data.push(b'.');
        data
    }

    #[test]
    fn nesting_is_read_up_to_the_bound_and_refused_beyond_it_at_its_byte() {
        let (value, _) = read(&nested_lists(MAX_DEPTH)).unwrap();
        let mut depth = 1;
        let mut inner = &value;
        while let Value::List(items) = inner
            && let [item] = items.as_slice()
        {
            depth += 1;
            inner = item;
        }
        assert_eq!(depth, MAX_DEPTH);
        // The append that makes level MAX_DEPTH + 1 fails, and nothing
        // deeper is ever built (so nothing overflows the stack).
        for depth in [MAX_DEPTH + 1, 300_000] {
            let err = read(&nested_lists(depth)).unwrap_err();
            assert_eq!(err.offset, 2 + depth + MAX_DEPTH - 1, "{err}");
            assert!(
                err.to_string()
                    .contains(&format!("nesting deeper than {MAX_DEPTH} levels")),
                "{err}"
            );
        }
    }

    #[test]
    fn every_way_of_nesting_counts() {
        // (before, opened this many times, closed as often): each close
        // nests the value on top one level deeper.
        let n = 300_000;
        let cases: [(&[u8], &[u8], &[u8]); 8] = [
            (b"", b"(", b"t"),      // TUPLE
            (b"N", b"", b"\x85"),   // TUPLE1
            (b"N", b"", b"NN\x87"), // TUPLE3
            (b"N", b"", b"Q"),      // persistent ids
            (b"N", b"", b"NR"),     // REDUCE
            (b"N", b"", b"Nb"),     // BUILD
            (b"]", b"(]", b"e"),    // APPENDS
            (b"}", b"(N}", b"u"),   // SETITEMS
        ];
        for (before, open, close) in cases {
            let mut data = b"\x80\x02".to_vec();
            data.extend_from_slice(before);
            data.extend(std::iter::repeat_n(open, n).flatten());
            let closes = data.len();
            data.extend(std::iter::repeat_n(close, n).flatten());
            data.push(b'.');
            let err = read(&data).unwrap_err();
            let what = String::from_utf8_lossy(close);
            assert!(err.what.contains("nesting deeper"), "{what}: {err}");
            // It fails at the close that makes level MAX_DEPTH + 1.
            let nth = (err.offset - closes) / close.len();
            assert!(nth < MAX_DEPTH + 1, "{what}: {err}");
            assert!(nth + 2 >= MAX_DEPTH, "{what}: {err}");
        }
        // SETITEM: a dict under a key of the dict below.
        let mut data = b"\x80\x02".to_vec();
        data.extend(std::iter::repeat_n(b"N}", n).flatten());
        data.extend(std::iter::repeat_n(b's', n));
        data.push(b'.');
        let err = read(&data).unwrap_err();
        assert_eq!(err.offset, 2 + 2 * n + MAX_DEPTH - 1, "{err}");
        assert!(err.what.contains("nesting deeper"), "{err}");
    }

    #[test]
    fn a_pickle_that_doubles_itself_through_its_memo_is_refused() {
        // L0 = [], L(k+1) = [Lk, Lk]: 2^64 lists from 11 bytes a level,
        // refused at about 2^20.
        let mut data = b"\x80\x02]q\x00".to_vec();
        for _ in 0..64 {
            data.extend_from_slice(b"](h\x00h\x00eq\x00");
        }
        data.push(b'.');
        let err = read(&data).unwrap_err();
        assert!(err.what.contains("copies more than 64 MiB"), "{err}");
        // Ten levels are 2^10 lists: read.
        let mut data = b"\x80\x02]q\x00".to_vec();
        for _ in 0..10 {
            data.extend_from_slice(b"](h\x00h\x00eq\x00");
        }
        data.push(b'.');
        assert!(read(&data).is_ok());
        // Python memoises each tuple whole: 50 tuples around 100 kB are
        // 5 MB of copies, read.
        let mut data = b"\x80\x04B".to_vec();
        data.extend_from_slice(&100_000_u32.to_le_bytes());
        data.extend(std::iter::repeat_n(b'x', 100_000));
        data.push(0x94);
        for _ in 0..50 {
            data.extend_from_slice(b"\x85\x94");
        }
        data.push(b'.');
        assert!(read(&data).is_ok());
        // A memo index beyond anything the pickle could have stored.
        let err = read(b"\x80\x02Nr\x00\x00\x00\x01.").unwrap_err();
        assert!(err.what.contains("implausibly large"), "{err}");
    }
}
