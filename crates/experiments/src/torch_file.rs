//! Reading a state dict that `torch.save` wrote in PyTorch's legacy
//! (non-zip) format, without Python: five pickles (a magic number, the
//! protocol version, the system's sizes, the dict whose tensors name their
//! storages by persistent id, the storage keys) and then each storage's raw
//! bytes, behind its element count.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::pickle::{self, Value};

/// The magic number a legacy `torch.save` file starts with.
const MAGIC: i128 = 0x1950a86a20f9469cfc6c;
/// The only protocol version of the legacy format.
const PROTOCOL_VERSION: i128 = 1001;

/// A tensor of a state dict, as `f32` in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct TorchTensor {
    /// Its shape (empty for a scalar).
    pub shape: Vec<usize>,
    /// Its values, row-major.
    pub data: Vec<f32>,
}

/// Why a file could not be read as a legacy state dict.
#[derive(Debug, Clone, PartialEq)]
pub struct TorchFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub what: String,
}

impl fmt::Display for TorchFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.what)
    }
}

impl std::error::Error for TorchFileError {}

/// Reads the state dict in `path`: its tensors by name, in the file's order.
///
/// # Errors
/// The file cannot be read, is a zip-format `torch.save` (PyTorch ≥ 1.6's
/// default), is no legacy `torch.save` at all, holds something other than a
/// dict of float tensors, or is cut short.
pub fn read_state_dict(path: &Path) -> Result<Vec<(String, TorchTensor)>, TorchFileError> {
    let error = |what: String| TorchFileError {
        path: path.to_owned(),
        what,
    };
    let bytes =
        disturbances::read_input(path).map_err(|e| error(format!("cannot read it ({e})")))?;
    parse_state_dict(&bytes).map_err(error)
}

/// [`read_state_dict`] on the bytes of a file.
///
/// # Errors
/// As [`read_state_dict`], without the path.
pub fn parse_state_dict(bytes: &[u8]) -> Result<Vec<(String, TorchTensor)>, String> {
    if bytes.starts_with(b"PK\x03\x04") {
        return Err("a zip archive (the format of torch.save since PyTorch 1.6): only the legacy format is read; save it again with `torch.save(sd, f, _use_new_zipfile_serialization=False)`".into());
    }
    let mut pos = 0;
    let mut next = |what: &str| -> Result<Value, String> {
        let (value, used) = pickle::read(&bytes[pos..]).map_err(|e| {
            format!(
                "not a legacy torch.save file: its {what} does not read ({} at byte {})",
                e.what,
                pos + e.offset
            )
        })?;
        pos += used;
        Ok(value)
    };
    match next("magic number")? {
        Value::Int(MAGIC) => {}
        other => {
            return Err(format!(
                "not a legacy torch.save file: it starts with {}, not torch's magic number",
                other.kind()
            ));
        }
    }
    match next("protocol version")? {
        Value::Int(PROTOCOL_VERSION) => {}
        Value::Int(other) => {
            return Err(format!(
                "protocol version {other} is not {PROTOCOL_VERSION}"
            ));
        }
        other => {
            return Err(format!(
                "its protocol version is {}, not the int {PROTOCOL_VERSION}",
                other.kind()
            ));
        }
    }
    let sys_info = next("system info")?;
    if sys_info.get("little_endian") != Some(&Value::Bool(true)) {
        return Err("it was saved on a big-endian machine, which this reader does not read".into());
    }
    let root = next("object")?;
    let keys = match next("storage keys")? {
        Value::List(keys) => keys
            .into_iter()
            .map(|k| match k {
                Value::Str(s) => Ok(s),
                other => Err(format!("a storage key is {}, not a str", other.kind())),
            })
            .collect::<Result<Vec<_>, _>>()?,
        other => return Err(format!("its storage keys are {}, not a list", other.kind())),
    };
    let entries = match root {
        Value::Dict(items) => items,
        Value::Build { object, .. } => match *object {
            Value::Dict(items) => items,
            other => return Err(format!("it holds {}, not a state dict", other.kind())),
        },
        other => return Err(format!("it holds {}, not a state dict", other.kind())),
    };
    let specs = entries
        .into_iter()
        .map(|(key, value)| {
            let name = match key {
                Value::Str(s) => s,
                other => return Err(format!("a key of the dict is {}, not a str", other.kind())),
            };
            let spec = TensorSpec::of(&value).map_err(|e| format!("`{name}`: {e}"))?;
            Ok((name, spec))
        })
        .collect::<Result<Vec<_>, String>>()?;
    // The storages follow, in the order of the keys, each as its element
    // count (u64) and its elements; their element size is their type's.
    let mut storages: Vec<(String, Vec<f32>)> = Vec::with_capacity(keys.len());
    for key in keys {
        let element = specs
            .iter()
            .find(|(_, s)| s.storage == key)
            .map(|(_, s)| s.element)
            .ok_or_else(|| format!("storage {key} is listed but no tensor uses it"))?;
        let header = bytes
            .get(pos..pos + 8)
            .ok_or_else(|| format!("the file ends before storage {key}"))?;
        let count = u64::from_le_bytes(header.try_into().expect("8 bytes"));
        pos += 8;
        let size = usize::try_from(count)
            .ok()
            .and_then(|c| c.checked_mul(element.size()))
            .filter(|&size| size <= bytes.len() - pos)
            .ok_or_else(|| {
                format!(
                    "storage {key} of {count} elements does not fit in the {} bytes left",
                    bytes.len() - pos
                )
            })?;
        storages.push((key, element.decode(&bytes[pos..pos + size])));
        pos += size;
    }
    if pos != bytes.len() {
        return Err(format!(
            "{} bytes follow the last storage (damaged, or not a single torch.save)",
            bytes.len() - pos
        ));
    }
    specs
        .into_iter()
        .map(|(name, spec)| {
            let storage = storages
                .iter()
                .find(|(k, _)| *k == spec.storage)
                .map(|(_, s)| s)
                .ok_or_else(|| format!("`{name}`: storage {} is not in the file", spec.storage))?;
            let data = spec.gather(storage).map_err(|e| format!("`{name}`: {e}"))?;
            Ok((
                name,
                TorchTensor {
                    shape: spec.shape,
                    data,
                },
            ))
        })
        .collect()
}

/// The element types a storage may hold.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Element {
    F32,
    F64,
}

impl Element {
    fn of(storage_type: &Value) -> Result<Element, String> {
        if storage_type.is_global("torch", "FloatStorage") {
            Ok(Element::F32)
        } else if storage_type.is_global("torch", "DoubleStorage") {
            Ok(Element::F64)
        } else {
            Err(format!(
                "its storage is {}, not torch.FloatStorage or torch.DoubleStorage",
                storage_type.kind()
            ))
        }
    }

    fn size(self) -> usize {
        match self {
            Element::F32 => 4,
            Element::F64 => 8,
        }
    }

    fn decode(self, bytes: &[u8]) -> Vec<f32> {
        match self {
            Element::F32 => bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect(),
            Element::F64 => bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")) as f32)
                .collect(),
        }
    }
}

/// A tensor as the pickle describes it: a view of a storage.
#[derive(Debug, Clone)]
struct TensorSpec {
    storage: String,
    element: Element,
    offset: usize,
    shape: Vec<usize>,
    stride: Vec<usize>,
}

impl TensorSpec {
    /// Reads `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)`.
    fn of(value: &Value) -> Result<TensorSpec, String> {
        let (callable, args) = match value {
            Value::Call { callable, args } => (callable, args),
            other => return Err(format!("{}, not a tensor", other.kind())),
        };
        if !callable.is_global("torch._utils", "_rebuild_tensor_v2")
            && !callable.is_global("torch._utils", "_rebuild_tensor")
        {
            return Err(format!("{}, not a tensor", callable.kind()));
        }
        let args = match args.as_ref() {
            Value::Tuple(args) if args.len() >= 4 => args,
            other => return Err(format!("a tensor rebuilt from {}", other.kind())),
        };
        let (storage, element) = match &args[0] {
            Value::Persistent(id) => match id.as_ref() {
                Value::Tuple(id) if id.len() >= 5 && id[0] == Value::Str("storage".into()) => {
                    let key = match &id[2] {
                        Value::Str(key) => key.clone(),
                        other => return Err(format!("a storage key that is {}", other.kind())),
                    };
                    (key, Element::of(&id[1])?)
                }
                other => return Err(format!("a storage id that is {}", other.kind())),
            },
            other => return Err(format!("a storage that is {}", other.kind())),
        };
        let index = |v: &Value| match v {
            Value::Int(i) => usize::try_from(*i).map_err(|_| format!("a negative size {i}")),
            other => Err(format!("a size that is {}", other.kind())),
        };
        let indices = |v: &Value| match v {
            Value::Tuple(items) => items.iter().map(index).collect::<Result<Vec<_>, _>>(),
            other => Err(format!("a shape that is {}", other.kind())),
        };
        let spec = TensorSpec {
            storage,
            element,
            offset: index(&args[1])?,
            shape: indices(&args[2])?,
            stride: indices(&args[3])?,
        };
        if spec.shape.len() != spec.stride.len() {
            return Err(format!(
                "shape {:?} and stride {:?} differ in rank",
                spec.shape, spec.stride
            ));
        }
        Ok(spec)
    }

    /// The view's values, row-major.
    fn gather(&self, storage: &[f32]) -> Result<Vec<f32>, String> {
        let past = || {
            format!(
                "a view of shape {:?}, stride {:?} at offset {} reaches past its storage of {}",
                self.shape,
                self.stride,
                self.offset,
                storage.len()
            )
        };
        // Checked arithmetic throughout: a file's numbers are not trusted
        // to fit, and the view is checked against its storage before
        // anything is allocated for it.
        let count = self
            .shape
            .iter()
            .try_fold(1usize, |count, &n| count.checked_mul(n))
            .ok_or_else(past)?;
        if count == 0 {
            return Ok(Vec::new());
        }
        let last = self
            .shape
            .iter()
            .zip(&self.stride)
            .try_fold(self.offset, |last, (&n, &s)| {
                (n - 1)
                    .checked_mul(s)
                    .and_then(|step| last.checked_add(step))
            })
            .ok_or_else(past)?;
        if last >= storage.len() {
            return Err(past());
        }
        if count > storage.len() {
            // Only a view that repeats elements (a zero stride) can; no
            // network's parameter is one.
            return Err(format!(
                "a view of shape {:?}, stride {:?} holds {count} elements, more than its storage of {}",
                self.shape,
                self.stride,
                storage.len()
            ));
        }
        let mut out = Vec::with_capacity(count);
        let mut index = vec![0; self.shape.len()];
        for _ in 0..count {
            let at = self.offset
                + index
                    .iter()
                    .zip(&self.stride)
                    .map(|(i, s)| i * s)
                    .sum::<usize>();
            out.push(storage[at]);
            for d in (0..index.len()).rev() {
                index[d] += 1;
                if index[d] < self.shape[d] {
                    break;
                }
                index[d] = 0;
            }
        }
        Ok(out)
    }
}
