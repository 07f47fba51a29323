//! `Linear` and `Mlp`, on the tape or tape-free for inference.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::{Float, ParamId, Params, Tensor, Var, kernels};

/// The nonlinearity between the hidden layers of an [`Mlp`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// `tanh`, as in the paper's networks.
    Tanh,
    /// `max(x, 0)`.
    Relu,
    /// None: the network is affine.
    Identity,
}

impl Activation {
    /// Applies the activation on the tape.
    pub fn apply<'g, T: Float>(self, x: Var<'g, T>) -> Var<'g, T> {
        match self {
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.relu(),
            Activation::Identity => x,
        }
    }
}

/// An affine layer `y = x W + b`: `W` is `(in, out)`, `b` is `(1, out)`.
///
/// Initialised as PyTorch's `nn.Linear`: every entry of `W` and `b` uniform
/// in `[-1/sqrt(in), 1/sqrt(in))`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Linear {
    /// The `(in, out)` weight.
    pub weight: ParamId,
    /// The `(1, out)` bias.
    pub bias: ParamId,
    /// Input features.
    pub in_features: usize,
    /// Output features.
    pub out_features: usize,
}

impl Linear {
    /// Adds the layer's weight (`"{name}.weight"`) and bias (`"{name}.bias"`)
    /// to `params`, drawing them from `rng` (weight first, column by column).
    pub fn new<T: Float, R: Rng + ?Sized>(
        params: &mut Params<T>,
        name: &str,
        in_features: usize,
        out_features: usize,
        rng: &mut R,
    ) -> Self {
        let bound = 1.0 / (in_features as f64).sqrt();
        let weight = params.add(
            format!("{name}.weight"),
            Tensor::uniform(in_features, out_features, -bound, bound, rng),
        );
        let bias = params.add(
            format!("{name}.bias"),
            Tensor::uniform(1, out_features, -bound, bound, rng),
        );
        Linear {
            weight,
            bias,
            in_features,
            out_features,
        }
    }

    /// Tags the layer's ids in `params`, the store it was read with (ids
    /// read from a file are untagged: see [`ParamId`]).
    pub fn retag<T>(&mut self, params: &Params<T>) {
        self.weight = self.weight.retagged(params);
        self.bias = self.bias.retagged(params);
    }

    /// The layer's weight and bias in `params`.
    ///
    /// # Panics
    /// If they are not of the layer's shapes: `params` is another store
    /// than the one the layer was added to (or a value changed shape).
    #[track_caller]
    pub(crate) fn tensors<'p, T: Float>(
        &self,
        params: &'p Params<T>,
    ) -> (&'p Tensor<T>, &'p Tensor<T>) {
        let (w, b) = (params.value(self.weight), params.value(self.bias));
        assert!(
            w.shape() == (self.in_features, self.out_features)
                && b.shape() == (1, self.out_features),
            "Linear: a layer of {} inputs and {} outputs finds a weight {:?} (`{}`) and a bias {:?} (`{}`) in this store: is it the store the layer was made in?",
            self.in_features,
            self.out_features,
            w.shape(),
            params.name(self.weight),
            b.shape(),
            params.name(self.bias)
        );
        (w, b)
    }

    /// `x W + b` on the tape, for `x` of shape `(n, in)`.
    #[track_caller]
    pub fn forward<'g, T: Float>(&self, params: &Params<T>, x: Var<'g, T>) -> Var<'g, T> {
        self.tensors(params);
        let g = x.graph();
        x.linear(g.param(params, self.weight), g.param(params, self.bias))
    }

    /// `x W + b` without a tape.
    #[track_caller]
    pub fn infer<T: Float>(&self, params: &Params<T>, x: &Tensor<T>) -> Tensor<T> {
        let mut out = Tensor::empty();
        self.infer_into(params, x, Activation::Identity, &mut out);
        out
    }

    /// `act(x W + b)` on the tape, in one node (see [`Var::linear_act`]).
    #[track_caller]
    pub fn forward_act<'g, T: Float>(
        &self,
        params: &Params<T>,
        x: Var<'g, T>,
        activation: Activation,
    ) -> Var<'g, T> {
        self.tensors(params);
        let g = x.graph();
        x.linear_act(
            g.param(params, self.weight),
            g.param(params, self.bias),
            activation,
        )
    }

    /// `act(x W + b)` into a reused buffer, with the arithmetic of the tape.
    #[track_caller]
    fn infer_into<T: Float>(
        &self,
        params: &Params<T>,
        x: &Tensor<T>,
        activation: Activation,
        out: &mut Tensor<T>,
    ) {
        assert_eq!(
            x.cols(),
            self.in_features,
            "Linear::infer: input {:?} does not fit a layer of {} inputs",
            x.shape(),
            self.in_features
        );
        let (w, b) = self.tensors(params);
        kernels::linear_act_forward(x, w, b, activation, out);
    }
}

/// A multilayer perceptron: [`Linear`] layers of the given `sizes`, with
/// `activation` after every layer but the last.
///
/// `Mlp::new(&mut params, "pi", &[8, 64, 64, 2], Activation::Tanh, &mut rng)`
/// is the paper's policy network: 8 inputs, two hidden layers of 64 with
/// `tanh`, and 2 linear outputs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mlp {
    /// Layer widths, inputs first and outputs last.
    pub sizes: Vec<usize>,
    /// The nonlinearity after each hidden layer.
    pub activation: Activation,
    /// The `sizes.len() - 1` layers, first to last.
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// Adds the layers to `params` (named `"{name}.0"`, `"{name}.1"`, ...),
    /// drawn from `rng` in order.
    #[track_caller]
    pub fn new<T: Float, R: Rng + ?Sized>(
        params: &mut Params<T>,
        name: &str,
        sizes: &[usize],
        activation: Activation,
        rng: &mut R,
    ) -> Self {
        assert!(
            sizes.len() >= 2,
            "Mlp::new: sizes {sizes:?} needs inputs and outputs"
        );
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(k, pair)| Linear::new(params, &format!("{name}.{k}"), pair[0], pair[1], rng))
            .collect();
        Mlp {
            sizes: sizes.to_vec(),
            activation,
            layers,
        }
    }

    /// Tags every layer's ids in `params`, the store it was read with.
    pub fn retag<T>(&mut self, params: &Params<T>) {
        for layer in &mut self.layers {
            layer.retag(params);
        }
    }

    /// The ids of its parameters: each layer's weight, then its bias, first
    /// layer first.
    pub fn ids(&self) -> impl Iterator<Item = ParamId> + '_ {
        self.layers
            .iter()
            .flat_map(|layer| [layer.weight, layer.bias])
    }

    /// The number of inputs.
    pub fn input_size(&self) -> usize {
        self.sizes[0]
    }

    /// The number of outputs.
    pub fn output_size(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Checks that a network read from a file fits `params`, the store it
    /// was read with: its widths chain from layer to layer, and each layer's
    /// weight and bias are tensors of `params` of the layer's shapes. The
    /// error names the first layer that does not. (A network built by
    /// [`Mlp::new`] in `params` always passes.)
    pub fn check<T: Float>(&self, params: &Params<T>) -> Result<(), String> {
        if self.sizes.len() < 2 || self.layers.len() + 1 != self.sizes.len() {
            return Err(format!(
                "a network of widths {:?} has {} layers",
                self.sizes,
                self.layers.len()
            ));
        }
        for (k, layer) in self.layers.iter().enumerate() {
            let (inputs, outputs) = (self.sizes[k], self.sizes[k + 1]);
            if (layer.in_features, layer.out_features) != (inputs, outputs) {
                return Err(format!(
                    "layer {k} is {} x {}, but the network's widths {:?} make it {inputs} x {outputs}",
                    layer.in_features, layer.out_features, self.sizes
                ));
            }
            for (what, id, shape) in [
                ("weight", layer.weight, (inputs, outputs)),
                ("bias", layer.bias, (1, outputs)),
            ] {
                if id.index() >= params.len() {
                    return Err(format!(
                        "layer {k}'s {what} is tensor {} of a store of {}",
                        id.index(),
                        params.len()
                    ));
                }
                let found = params.value(id.retagged(params)).shape();
                if found != shape {
                    return Err(format!("layer {k}'s {what} is {found:?}, not {shape:?}"));
                }
            }
        }
        Ok(())
    }

    /// The forward pass on the tape: `x` is `(n, inputs)`, the result
    /// `(n, outputs)`. One node per layer, as [`Linear::forward_act`] and
    /// [`Linear::forward`] record them (after the parameters' nodes), whose
    /// values are computed a row block at a time through all the layers.
    #[track_caller]
    pub fn forward<'g, T: Float>(&self, params: &Params<T>, x: Var<'g, T>) -> Var<'g, T> {
        let last = self.layers.len() - 1;
        let g = x.graph();
        let layers: Vec<_> = self
            .layers
            .iter()
            .enumerate()
            .map(|(k, layer)| {
                layer.tensors(params);
                let activation = (k < last).then_some(self.activation);
                (
                    g.param(params, layer.weight),
                    g.param(params, layer.bias),
                    activation,
                )
            })
            .collect();
        x.linear_chain(&layers)
    }

    /// The forward pass without a tape, for rollouts and evaluation: the
    /// same arithmetic as [`Mlp::forward`], so the same bits, with no
    /// recording. Rows go through all the layers a block at a time, so the
    /// hidden activations stay in cache (see `kernels::mlp_forward`).
    #[track_caller]
    pub fn infer<T: Float>(&self, params: &Params<T>, x: &Tensor<T>) -> Tensor<T> {
        assert_eq!(
            x.cols(),
            self.input_size(),
            "Mlp::infer: input {:?} does not fit a network of {} inputs",
            x.shape(),
            self.input_size()
        );
        let last = self.layers.len() - 1;
        let layers: Vec<kernels::Layer<'_, T>> = self
            .layers
            .iter()
            .enumerate()
            .map(|(k, layer)| {
                let (w, b) = layer.tensors(params);
                let activation = if k < last {
                    self.activation
                } else {
                    Activation::Identity
                };
                (w, b, activation)
            })
            .collect();
        let mut out = Tensor::empty();
        kernels::mlp_forward(x, &layers, &mut out);
        out
    }
}
