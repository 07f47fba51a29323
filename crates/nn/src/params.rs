//! Parameters that persist across steps, with their accumulated gradients.

use serde::{Deserialize, Serialize};

use crate::{Float, Tensor, kernels};

/// One parameter tensor of a [`Params`] store: its position, and a tag of
/// its name, so that an id used on another store whose tensor at that
/// position has another name is refused (a hard error, in release builds
/// too), not read as that tensor.
///
/// It serialises as its index alone (checkpoints keep their layout) and
/// reads back untagged (tag 0, which every store accepts):
/// [`ParamId::retagged`] tags it again in the store it was saved with, as
/// the holders of ids do when they are read ([`Mlp::retag`](crate::Mlp::retag)).
///
/// Ids compare by position only: the tag is a check, not part of the id.
#[derive(Clone, Copy, Debug)]
pub struct ParamId {
    index: usize,
    tag: u32,
}

impl PartialEq for ParamId {
    fn eq(&self, other: &ParamId) -> bool {
        self.index == other.index
    }
}

impl Eq for ParamId {}

impl std::hash::Hash for ParamId {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.index.hash(state);
    }
}

impl PartialOrd for ParamId {
    fn partial_cmp(&self, other: &ParamId) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for ParamId {
    fn cmp(&self, other: &ParamId) -> std::cmp::Ordering {
        self.index.cmp(&other.index)
    }
}

impl ParamId {
    /// The position of the parameter in its store (0 for the first added).
    pub fn index(self) -> usize {
        self.index
    }

    /// The id tagged with the name of its tensor in `params` (untagged if
    /// `params` has no tensor at its position: using it then panics).
    pub fn retagged<T>(self, params: &Params<T>) -> ParamId {
        ParamId {
            index: self.index,
            tag: params
                .names
                .get(self.index)
                .map_or(0, |name| name_tag(name)),
        }
    }
}

/// The tag of a parameter's name: FNV-1a, 32 bits, never 0.
fn name_tag(name: &str) -> u32 {
    let hash = name.bytes().fold(0x811c_9dc5_u32, |hash, byte| {
        (hash ^ u32::from(byte)).wrapping_mul(0x0100_0193)
    });
    hash.max(1)
}

impl Serialize for ParamId {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.index.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ParamId {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<ParamId, D::Error> {
        Ok(ParamId {
            index: usize::deserialize(deserializer)?,
            tag: 0,
        })
    }
}

/// Every trainable tensor of a model, each with a name and a gradient of the
/// same shape.
///
/// Layers add their tensors at construction and keep the [`ParamId`]s. Each
/// step, [`Graph::param`](crate::Graph::param) copies a value onto the tape,
/// [`Graph::backward`](crate::Graph::backward) adds the loss's gradient into
/// the store (`+=`, as PyTorch accumulates into `.grad`), and an optimizer
/// reads the gradients and updates the values. Call [`Params::zero_grad`]
/// before each new step.
///
/// Serialising saves names and values; gradients come back as zeros.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ParamsData<T>", bound(deserialize = "T: Float"))]
pub struct Params<T> {
    names: Vec<String>,
    values: Vec<Tensor<T>>,
    #[serde(skip)]
    grads: Vec<Tensor<T>>,
    /// Each name's tag, computed once: every access checks an id's tag.
    #[serde(skip)]
    tags: Vec<u32>,
}

/// The serialised form of a parameter store.
#[derive(Deserialize)]
struct ParamsData<T> {
    names: Vec<String>,
    values: Vec<Tensor<T>>,
}

impl<T: Float> TryFrom<ParamsData<T>> for Params<T> {
    type Error = String;

    fn try_from(raw: ParamsData<T>) -> Result<Self, Self::Error> {
        if raw.names.len() != raw.values.len() {
            return Err(format!(
                "parameter store has {} names but {} values",
                raw.names.len(),
                raw.values.len()
            ));
        }
        let grads = raw
            .values
            .iter()
            .map(|v| Tensor::zeros(v.rows(), v.cols()))
            .collect();
        Ok(Params {
            tags: raw.names.iter().map(|name| name_tag(name)).collect(),
            names: raw.names,
            values: raw.values,
            grads,
        })
    }
}

impl<T: Float> Params<T> {
    /// An empty store.
    pub fn new() -> Self {
        Params {
            names: Vec::new(),
            values: Vec::new(),
            grads: Vec::new(),
            tags: Vec::new(),
        }
    }

    /// Adds a tensor with a zero gradient, and returns its id.
    pub fn add(&mut self, name: impl Into<String>, value: Tensor<T>) -> ParamId {
        self.grads.push(Tensor::zeros(value.rows(), value.cols()));
        self.values.push(value);
        let name = name.into();
        let tag = name_tag(&name);
        self.names.push(name);
        self.tags.push(tag);
        ParamId {
            index: self.values.len() - 1,
            tag,
        }
    }

    /// Adds a free `1 x len` row vector with every entry `init`: for
    /// instance a state-independent log standard deviation, which broadcasts
    /// over the rows of a batch.
    pub fn add_vector(&mut self, name: impl Into<String>, len: usize, init: T) -> ParamId {
        self.add(name, Tensor::full(1, len, init))
    }

    /// The number of parameter tensors.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the store holds no tensors.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The total number of scalars in all tensors.
    pub fn num_scalars(&self) -> usize {
        self.values.iter().map(Tensor::len).sum()
    }

    /// The ids of all tensors, in the order they were added.
    pub fn ids(&self) -> impl Iterator<Item = ParamId> + use<T> {
        let ids: Vec<ParamId> = self
            .names
            .iter()
            .enumerate()
            .map(|(index, name)| ParamId {
                index,
                tag: name_tag(name),
            })
            .collect();
        ids.into_iter()
    }

    /// The name a tensor was added with.
    #[track_caller]
    pub fn name(&self, id: ParamId) -> &str {
        self.check(id);
        &self.names[id.index]
    }

    /// The id of the first tensor with this name.
    pub fn find(&self, name: &str) -> Option<ParamId> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|index| ParamId {
                index,
                tag: name_tag(name),
            })
    }

    /// A tensor's value.
    #[track_caller]
    pub fn value(&self, id: ParamId) -> &Tensor<T> {
        self.check(id);
        &self.values[id.index]
    }

    /// A tensor's value, mutably (to set it by hand). Its shape must stay:
    /// the next gradient or optimizer step that meets a changed shape
    /// panics, naming the parameter.
    #[track_caller]
    pub fn value_mut(&mut self, id: ParamId) -> &mut Tensor<T> {
        self.check(id);
        &mut self.values[id.index]
    }

    /// A tensor's accumulated gradient.
    #[track_caller]
    pub fn grad(&self, id: ParamId) -> &Tensor<T> {
        self.check(id);
        &self.grads[id.index]
    }

    /// A tensor's accumulated gradient, mutably.
    #[track_caller]
    pub fn grad_mut(&mut self, id: ParamId) -> &mut Tensor<T> {
        self.check(id);
        &mut self.grads[id.index]
    }

    /// A value and its gradient together, for an optimizer.
    ///
    /// # Panics
    /// If the value's shape is no longer its gradient's (changed through
    /// [`Params::value_mut`]).
    #[track_caller]
    pub(crate) fn value_and_grad_mut(&mut self, index: usize) -> (&mut Tensor<T>, &Tensor<T>) {
        self.check_shape(index, self.grads[index].shape());
        (&mut self.values[index], &self.grads[index])
    }

    /// Panics, naming the parameter, unless its value has `shape`.
    #[track_caller]
    pub(crate) fn check_shape(&self, index: usize, shape: (usize, usize)) {
        assert_eq!(
            self.values[index].shape(),
            shape,
            "parameter `{}` has shape {:?} where {:?} was expected: a parameter keeps the shape it was added with",
            self.names[index],
            self.values[index].shape(),
            shape
        );
    }

    /// Sets every gradient to zero.
    pub fn zero_grad(&mut self) {
        for grad in &mut self.grads {
            grad.as_mut_slice().fill(T::ZERO);
        }
    }

    /// The Euclidean norm of all gradients taken as one vector.
    pub fn grad_norm(&self) -> T {
        let squares: f64 = self
            .grads
            .iter()
            .map(|g| {
                let squared: Vec<T> = g.as_slice().iter().map(|&x| x * x).collect();
                kernels::sum(&squared).to_f64()
            })
            .sum();
        T::from_f64(squares.sqrt())
    }

    /// Scales all gradients so that their joint norm is at most `max_norm`,
    /// as PyTorch's `clip_grad_norm_` does: the factor is
    /// `min(1, max_norm / (norm + 1e-6))`. Returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: T) -> T {
        let norm = self.grad_norm();
        let factor = (max_norm.to_f64() / (norm.to_f64() + 1e-6)).min(1.0);
        if factor < 1.0 {
            let factor = T::from_f64(factor);
            for grad in &mut self.grads {
                kernels::map_in_place(grad.as_mut_slice(), |g| g * factor);
            }
        }
        norm
    }

    /// Adds `grad` into the gradient of the tensor at `index`.
    pub(crate) fn accumulate_grad(&mut self, index: usize, grad: &Tensor<T>) {
        self.check_shape(index, self.grads[index].shape());
        let dst = &mut self.grads[index];
        assert_eq!(dst.shape(), grad.shape(), "a gradient of another shape");
        kernels::add_assign(dst.as_mut_slice(), grad.as_slice());
    }

    /// All values flattened into one vector, tensor after tensor.
    pub fn to_flat(&self) -> Vec<T> {
        self.values
            .iter()
            .flat_map(|v| v.as_slice().iter().copied())
            .collect()
    }

    /// Panics unless `id` names a tensor of this store: in range, and (for a
    /// tagged id) under the name it was made for.
    #[track_caller]
    fn check(&self, id: ParamId) {
        assert!(
            id.index < self.values.len(),
            "parameter id {} is not in this store of {} tensors",
            id.index,
            self.values.len()
        );
        let name = &self.names[id.index];
        assert!(
            id.tag == 0 || id.tag == self.tags[id.index],
            "parameter id {} was made for another store: this store's tensor {} is `{name}` (is the layer used with the store it was made in?)",
            id.index,
            id.index
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_grad_norm_scales_like_pytorch() {
        let mut params = Params::<f64>::new();
        let a = params.add("a", Tensor::zeros(1, 2));
        let b = params.add("b", Tensor::zeros(1, 1));
        params
            .grad_mut(a)
            .as_mut_slice()
            .copy_from_slice(&[3.0, 0.0]);
        params.grad_mut(b).as_mut_slice().copy_from_slice(&[4.0]);
        // The joint norm is sqrt(9 + 16) = 5; clipping to 1 scales by
        // 1 / (5 + 1e-6).
        let norm = params.clip_grad_norm(1.0);
        assert_eq!(norm, 5.0);
        let factor = 1.0 / (5.0 + 1e-6);
        assert!((params.grad(a)[(0, 0)] - 3.0 * factor).abs() < 1e-15);
        assert!((params.grad(b)[(0, 0)] - 4.0 * factor).abs() < 1e-15);
        // Below the limit nothing changes.
        let before = params.grad(a).clone();
        params.clip_grad_norm(10.0);
        assert_eq!(params.grad(a), &before);
    }

    #[test]
    fn a_parameter_whose_shape_changed_is_a_hard_error() {
        // Not a silent truncation in a zip: in release builds as in debug.
        let mut params = Params::<f64>::new();
        let w = params.add("w", Tensor::zeros(2, 3));
        let mut adam = crate::Adam::new(crate::AdamConfig::default(), &params);
        *params.value_mut(w) = Tensor::zeros(1, 3);
        let step = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            adam.step(&mut params);
        }));
        let message = *step.unwrap_err().downcast::<String>().unwrap();
        assert!(
            message.contains("parameter `w` has shape (1, 3) where (2, 3) was expected"),
            "{message}"
        );
        let accumulate = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            params.accumulate_grad(0, &Tensor::zeros(1, 3));
        }));
        assert!(accumulate.is_err());
    }

    #[test]
    fn an_id_from_another_store_is_a_hard_error() {
        let mut pi = Params::<f32>::new();
        let pi_w = pi.add("pi.0.weight", Tensor::zeros(4, 64));
        let mut v = Params::<f32>::new();
        v.add("v.0.weight", Tensor::zeros(4, 64));
        // Same position, same shape, another tensor: refused.
        let read = std::panic::catch_unwind(|| v.value(pi_w).len());
        let message = *read.unwrap_err().downcast::<String>().unwrap();
        assert!(message.contains("made for another store"), "{message}");
        assert!(message.contains("`v.0.weight`"), "{message}");
        // A clone of the store, or a store of the same layout, is the same.
        let copy = pi.clone();
        assert_eq!(copy.value(pi_w).len(), 256);
        // Ids found by name or listed are tagged too.
        assert_eq!(pi.find("pi.0.weight"), Some(pi_w));
        assert_eq!(pi.ids().next(), Some(pi_w));
        // An id read from a file is untagged until retagged in its store.
        let read: ParamId = serde_json::from_str(&serde_json::to_string(&pi_w).unwrap()).unwrap();
        assert_eq!(read.index(), 0);
        assert_eq!(v.value(read).len(), 256);
        assert_eq!(read.retagged(&pi).tag, pi_w.tag);
        assert!(std::panic::catch_unwind(|| v.value(read.retagged(&pi)).len()).is_err());
    }

    #[test]
    fn serde_round_trip_keeps_values_and_zeroes_grads() {
        let mut params = Params::<f32>::new();
        let w = params.add("w", Tensor::from_rows(&[[0.1, -0.2], [0.3, 1e-7]]));
        params.grad_mut(w).as_mut_slice().fill(5.0);
        let text = serde_json::to_string(&params).unwrap();
        let back: Params<f32> = serde_json::from_str(&text).unwrap();
        assert_eq!(back.value(w), params.value(w));
        assert_eq!(back.name(w), "w");
        assert_eq!(back.grad(w), &Tensor::zeros(2, 2));
    }
}
