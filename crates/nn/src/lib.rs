//! A minimal tensor and reverse-mode autodiff tape on `faer`, for the paper's
//! small networks.
//!
//! The principal types:
//! - [`Tensor`]: a dense 2-D matrix, column-major, one sample per row.
//! - [`Graph`] and [`Var`]: a tape of operations for one step. Ops on `Var`s
//!   (matrix products, broadcasting arithmetic, `tanh`, `exp`, reductions...)
//!   append nodes; [`Graph::backward`] walks the tape once in reverse.
//! - [`Params`]: the trainable tensors, which persist across steps and
//!   accumulate gradients; [`Mlp`] and [`Linear`] keep [`ParamId`]s into it,
//!   and [`Adam`] updates it.
//!
//! Training uses `f32`; gradient checks use `f64` (see [`Float`]). All
//! randomness comes from an RNG passed in, and every matrix product runs on
//! one thread (`faer::Par::Seq`), so a run is the same bit for bit on a given
//! machine whatever its thread count.
//!
//! Fitting `y = 2x + 1` with one linear layer:
//!
//! ```
//! use nn::{Adam, AdamConfig, Graph, Linear, Params, Tensor};
//! use rand::SeedableRng;
//!
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let mut params = Params::<f32>::new();
//! let layer = Linear::new(&mut params, "fit", 1, 1, &mut rng);
//! let mut adam = Adam::new(AdamConfig { lr: 0.1, ..AdamConfig::default() }, &params);
//!
//! let x = Tensor::from_fn(32, 1, |i, _| i as f32 / 16.0 - 1.0);
//! let y = x.map(|v| 2.0 * v + 1.0);
//! let mut g = Graph::new();
//! for _ in 0..300 {
//!     g.reset(); // reuses the buffers of the last step
//!     let prediction = layer.forward(&params, g.input(&x));
//!     let loss = (prediction - g.input(&y)).square().mean();
//!     params.zero_grad();
//!     g.backward(loss, &mut params);
//!     adam.step(&mut params);
//! }
//! let w = params.value(layer.weight).item();
//! let b = params.value(layer.bias).item();
//! assert!((w - 2.0).abs() < 1e-3 && (b - 1.0).abs() < 1e-3, "w {w}, b {b}");
//!
//! // Inference needs no tape.
//! let out = layer.infer(&params, &Tensor::from_rows(&[[0.5f32]]));
//! assert!((out.item() - 2.0).abs() < 1e-3);
//! ```

mod adam;
mod dist;
mod float;
mod graph;
mod kernels;
mod layers;
mod mse;
mod params;
mod row_product;
mod tensor;

pub use adam::{Adam, AdamConfig};
pub use dist::{gaussian_entropy, gaussian_log_prob, gaussian_log_prob_values, sample_gaussian};
pub use float::{Float, tanh_f32};
pub use graph::{Graph, Var};
pub use layers::{Activation, Linear, Mlp};
pub use mse::MseBuffers;
pub use params::{ParamId, Params};
pub use tensor::Tensor;
