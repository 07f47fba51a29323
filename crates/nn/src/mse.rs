//! The fused value step: the forward pass, the mean squared error and the
//! backward pass of an [`Mlp`] with one output, a chunk of rows at a time,
//! so that no hidden activation or gradient but the last hidden layer's
//! output ever leaves the cache. The same bits as the tape's
//! `(mlp.forward(x) - target).square().mean()` and its backward pass.
//!
//! On the tape, a value step of batch 10000 writes every layer's output and
//! gradient in full (2.5 MB each for a 64-wide layer) and reads them back,
//! several passes over memory per step; here a chunk of [`DEPTH_CHUNK`] rows
//! goes forward through every layer, gets its loss gradient, and goes back
//! through every layer while it is still in cache. Its weight gradients
//! `x^T dz` are summed chunk by chunk: faer sums a product's inner
//! dimension [`DEPTH_CHUNK`] rows at a time, so the chunks added one into
//! the last are its own sum, bit for bit, wherever
//! [`kernels::chunks_sum_exactly`] says so (tested). The output head's weight
//! gradient, a matrix-vector product that faer sums in another order, stays
//! one product over the whole batch, from the last hidden layer's output
//! kept in full. Where a shape does not allow this (no hidden layer, more
//! than one output, a last chunk too short), the step runs on the tape.

use faer::MatRef;

use crate::kernels::{
    self, DEPTH_CHUNK, SUM_LANES, act_grad_block, add_to_partials, chunks_sum_exactly,
    combine_partials, depth_chunks, last_depth_chunk, layer_block,
};
use crate::{Activation, Float, Graph, Mlp, Params, Tensor};

/// The buffers of [`Mlp::mse_backward`], kept from step to step so that a
/// training loop allocates them once.
#[derive(Debug)]
pub struct MseBuffers<T> {
    /// One chunk of each hidden layer's output but the last.
    hidden: Vec<Tensor<T>>,
    /// The last hidden layer's output over all rows, for the head's weight
    /// gradient.
    last_hidden: Tensor<T>,
    /// One chunk of the network's output.
    out: Tensor<T>,
    /// The loss gradient with respect to the output, over all rows.
    d_out: Tensor<T>,
    /// One chunk of the gradient flowing into a layer's output.
    incoming: Tensor<T>,
    /// One chunk of a hidden layer's pre-activation gradient.
    dz: Tensor<T>,
    /// Each hidden layer's running column sums of `dz` (16 per column).
    partials: Vec<Tensor<T>>,
    /// Each layer's weight gradient, summed chunk by chunk.
    dw: Vec<Tensor<T>>,
    /// Each layer's bias gradient.
    db: Vec<Tensor<T>>,
}

impl<T: Float> MseBuffers<T> {
    /// Empty buffers; the first step sizes them.
    pub fn new() -> Self {
        MseBuffers {
            hidden: Vec::new(),
            last_hidden: Tensor::empty(),
            out: Tensor::empty(),
            d_out: Tensor::empty(),
            incoming: Tensor::empty(),
            dz: Tensor::empty(),
            partials: Vec::new(),
            dw: Vec::new(),
            db: Vec::new(),
        }
    }
}

impl<T: Float> Default for MseBuffers<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl Mlp {
    /// The loss `mean((f(x) − target)²)` of a network with one output, its
    /// gradient with respect to every layer added into `params`' gradients
    /// (call [`Params::zero_grad`] first, as before
    /// [`Graph::backward`]). Bit for bit the value and gradients of
    /// `(mlp.forward(params, g.input(x)) - g.input(target)).square().mean()`
    /// on the tape, computed a chunk of rows at a time (see the module's
    /// notes); networks it cannot chunk exactly take the tape.
    ///
    /// `x` is `(n, inputs)` and `target` `(n, 1)`.
    #[track_caller]
    pub fn mse_backward<T: Float>(
        &self,
        params: &mut Params<T>,
        x: &Tensor<T>,
        target: &Tensor<T>,
        buffers: &mut MseBuffers<T>,
    ) -> T {
        assert_eq!(
            x.cols(),
            self.input_size(),
            "Mlp::mse_backward: input {:?} does not fit a network of {} inputs",
            x.shape(),
            self.input_size()
        );
        assert_eq!(
            target.shape(),
            (x.rows(), self.output_size()),
            "Mlp::mse_backward: target {:?} for an input of {} rows and a network of {} outputs",
            target.shape(),
            x.rows(),
            self.output_size()
        );
        if !self.chunks_exactly(x.rows()) {
            let g = Graph::new();
            let loss = (self.forward(params, g.input(x)) - g.input(target))
                .square()
                .mean();
            let value = loss.item();
            g.backward(loss, params);
            return value;
        }
        let loss = self.fused_mse(params, x, target, buffers);
        for (k, layer) in self.layers.iter().enumerate() {
            params.accumulate_grad(layer.weight.index(), &buffers.dw[k]);
            params.accumulate_grad(layer.bias.index(), &buffers.db[k]);
        }
        loss
    }

    /// Whether [`Mlp::mse_backward`] can chunk `rows` rows exactly: one
    /// output, at least one hidden layer, and every hidden layer's weight
    /// gradient summed exactly by chunks (which also keeps the last chunk
    /// at two rows or more). A last chunk under 16 rows takes the tape, whose
    /// row blocks are never that short.
    fn chunks_exactly(&self, rows: usize) -> bool {
        let hidden = &self.sizes[..self.sizes.len() - 1];
        rows > 0
            && self.output_size() == 1
            && hidden.len() >= 2
            && (rows <= DEPTH_CHUNK || last_depth_chunk(rows) >= 16)
            && hidden
                .windows(2)
                .all(|pair| chunks_sum_exactly(pair[0], pair[1], rows))
    }

    /// The fused step into `buffers`: each layer's weight and bias gradient
    /// in `dw` and `db`; returns the loss.
    fn fused_mse<T: Float>(
        &self,
        params: &Params<T>,
        x: &Tensor<T>,
        target: &Tensor<T>,
        buffers: &mut MseBuffers<T>,
    ) -> T {
        let rows = x.rows();
        let head = self.layers.len() - 1;
        let tensors: Vec<(&Tensor<T>, &Tensor<T>)> =
            self.layers.iter().map(|l| l.tensors(params)).collect();
        let MseBuffers {
            hidden,
            last_hidden,
            out,
            d_out,
            incoming,
            dz,
            partials,
            dw,
            db,
        } = buffers;
        hidden.resize_with(head.saturating_sub(1), Tensor::empty);
        partials.resize_with(head, Tensor::empty);
        dw.resize_with(head + 1, Tensor::empty);
        db.resize_with(head + 1, Tensor::empty);
        for (partial, &width) in partials.iter_mut().zip(&self.sizes[1..]) {
            partial.reshape_for_overwrite(SUM_LANES, width);
            partial.as_mut_slice().fill(T::ZERO);
        }
        last_hidden.reshape_for_overwrite(rows, self.sizes[head]);
        d_out.reshape_for_overwrite(rows, 1);
        // d mean(s)/ds_i = 1/n, as the tape's mean has it.
        let g = T::ONE / T::from_usize(rows);
        let mut loss_partial = [T::ZERO; SUM_LANES];
        for (start, len) in depth_chunks(rows) {
            // Forward: layer k reads layer k - 1's chunk.
            for (k, &(w, b)) in tensors.iter().enumerate().take(head) {
                let (done, rest) = hidden.split_at_mut(k);
                let input = if k == 0 {
                    x.as_mat().subrows(start, len)
                } else {
                    done[k - 1].as_mat()
                };
                if k + 1 == head {
                    let out_rows = last_hidden.rows();
                    let slice = last_hidden.as_mut_slice();
                    layer_block(slice, out_rows, start, len, input, w, b, self.activation);
                } else {
                    let written = &mut rest[0];
                    written.reshape_for_overwrite(len, w.cols());
                    layer_block(
                        written.as_mut_slice(),
                        len,
                        0,
                        len,
                        input,
                        w,
                        b,
                        self.activation,
                    );
                }
            }
            let (w, b) = tensors[head];
            out.reshape_for_overwrite(len, 1);
            let input = last_hidden.as_mat().subrows(start, len);
            layer_block(
                out.as_mut_slice(),
                len,
                0,
                len,
                input,
                w,
                b,
                Activation::Identity,
            );
            // The loss: d = f(x) - target, s = d² (written over the output),
            // the mean of s; ds/dd = 2d.
            let targets = &target.as_slice()[start..start + len];
            let grads = &mut d_out.as_mut_slice()[start..start + len];
            for ((v, &t), grad) in out.as_mut_slice().iter_mut().zip(targets).zip(grads) {
                let d = *v - t;
                *v = d * d;
                *grad = (d + d) * g;
            }
            add_to_partials(&mut loss_partial, out.as_slice());
            // Backward, from the head down: the head's dz is d_out.
            let d_chunk = d_out.as_mat().subrows(start, len);
            incoming.reshape_for_overwrite(len, w.rows());
            kernels::matmul(incoming, false, d_chunk, w.as_mat().transpose());
            for k in (0..head).rev() {
                let (w, _) = tensors[k];
                let y = if k + 1 == head {
                    (&*last_hidden, start, len)
                } else {
                    (&hidden[k], 0, len)
                };
                dz.reshape_for_overwrite(len, w.cols());
                act_grad_block(
                    self.activation,
                    y,
                    (incoming.as_slice(), len, 0),
                    (dz, 0),
                    &mut partials[k],
                );
                let input: MatRef<'_, T> = if k == 0 {
                    x.as_mat().subrows(start, len)
                } else {
                    hidden[k - 1].as_mat()
                };
                if start == 0 {
                    dw[k].reshape_for_overwrite(w.rows(), w.cols());
                }
                kernels::matmul(&mut dw[k], start > 0, input.transpose(), dz.as_mat());
                if k > 0 {
                    incoming.reshape_for_overwrite(len, w.rows());
                    kernels::matmul(incoming, false, dz.as_mat(), w.as_mat().transpose());
                }
            }
        }
        for ((db, partial), &width) in db.iter_mut().zip(&*partials).zip(&self.sizes[1..]) {
            db.reshape_for_overwrite(1, width);
            kernels::finish_col_sums(partial, db.as_mut_slice(), false);
        }
        let (w, _) = tensors[head];
        dw[head].reshape_for_overwrite(w.rows(), w.cols());
        kernels::matmul(
            &mut dw[head],
            false,
            last_hidden.as_mat().transpose(),
            d_out.as_mat(),
        );
        db[head].reshape_for_overwrite(1, 1);
        kernels::col_sums(d_out, db[head].as_mut_slice(), false);
        combine_partials(&mut loss_partial) / T::from_usize(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::tests::{assert_same_bits, random};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The fused step against the tape, bit for bit: the loss, and every
    /// gradient added onto gradients already there.
    fn fused_matches_the_tape<T: Float>() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let networks: [&[usize]; 6] = [
            &[4, 64, 64, 1],
            &[8, 64, 64, 1],
            &[6, 32, 48, 64, 1],
            &[4, 64, 1],
            &[4, 8, 1],
            &[4, 64, 64, 2],
        ];
        let mut fused = 0;
        let mut buffers = MseBuffers::new();
        for sizes in networks {
            for activation in [Activation::Tanh, Activation::Relu, Activation::Identity] {
                let mut params = Params::<T>::new();
                let mlp = Mlp::new(&mut params, "v", sizes, activation, &mut rng);
                // The paper's batch only for the paper's networks.
                let paper = sizes.len() == 4 && sizes[3] == 1 && activation == Activation::Tanh;
                let batch = if paper { 10_000 } else { 1040 };
                for rows in [1usize, 2, 17, 300, 512, 513, 520, 528, 529, 2053, batch] {
                    fused += usize::from(mlp.chunks_exactly(rows));
                    let x = random::<T>(rows, sizes[0], &mut rng);
                    let target = random::<T>(rows, mlp.output_size(), &mut rng);
                    let ids: Vec<_> = mlp.layers.iter().flat_map(|l| [l.weight, l.bias]).collect();
                    // Gradients already there, as after another loss.
                    for &id in &ids {
                        let shape = params.grad(id).shape();
                        *params.grad_mut(id) = random(shape.0, shape.1, &mut rng);
                    }
                    let mut on_tape = params.clone();
                    let g = Graph::new();
                    let loss = (mlp.forward(&on_tape, g.input(&x)) - g.input(&target))
                        .square()
                        .mean();
                    let expected = loss.item();
                    g.backward(loss, &mut on_tape);
                    let got = mlp.mse_backward(&mut params, &x, &target, &mut buffers);
                    let what = format!("{sizes:?} {activation:?} {rows} rows {}", T::NAME);
                    let (got, expected) = (Tensor::scalar(got), Tensor::scalar(expected));
                    assert_same_bits(&got, &expected, &format!("{what}: loss"));
                    for &id in &ids {
                        assert_same_bits(
                            params.grad(id),
                            on_tape.grad(id),
                            &format!("{what}: gradient of {id:?}"),
                        );
                    }
                }
            }
        }
        assert!(fused > 60, "only {fused} cases took the fused path");
    }

    #[test]
    fn fused_matches_the_tape_f32() {
        fused_matches_the_tape::<f32>();
    }

    #[test]
    fn fused_matches_the_tape_f64() {
        fused_matches_the_tape::<f64>();
    }

    #[test]
    fn the_paper_networks_take_the_fused_path() {
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        for inputs in [4, 6, 8] {
            let mut params = Params::<f32>::new();
            let mlp = Mlp::new(
                &mut params,
                "v",
                &[inputs, 64, 64, 1],
                Activation::Tanh,
                &mut rng,
            );
            for rows in [64, 10_000, 2000, 4000] {
                assert!(mlp.chunks_exactly(rows), "{inputs} inputs, {rows} rows");
            }
            assert!(!mlp.chunks_exactly(512 * 3 + 5), "a last chunk of 5 rows");
        }
        let mut params = Params::<f32>::new();
        let two = Mlp::new(&mut params, "v", &[4, 64, 2], Activation::Tanh, &mut rng);
        assert!(!two.chunks_exactly(10_000), "two outputs");
        let linear = Mlp::new(&mut params, "w", &[4, 1], Activation::Tanh, &mut rng);
        assert!(!linear.chunks_exactly(10_000), "no hidden layer");
    }
}
