//! Reverse mode: the one `match` over [`Op`]s, each arm the derivative of
//! its op (stated in a comment), sending contributions to the op's inputs
//! through a [`GradSink`].

use super::{Op, Tape};
use crate::kernels::{self, broadcast_grad, unary_grad};
use crate::{Float, Params, Tensor};

impl<T: Float> Tape<T> {
    pub(super) fn backward(&mut self, loss: usize, params: &mut Params<T>) {
        let Tape {
            ops,
            needs_grad,
            values,
            grads,
            grad_live,
            has_grads,
            chain_first,
            dz,
            partials,
            blocks,
        } = self;
        if dz.is_empty() {
            dz.push(Tensor::empty());
            partials.push(Tensor::empty());
        }
        let values: &[Tensor<T>] = values;
        let live = ops.len();
        grad_live[..live].fill(false);
        grads[loss].reshape_for_overwrite(1, 1);
        grads[loss].as_mut_slice()[0] = T::ONE;
        grad_live[loss] = true;
        *has_grads = true;

        for i in (0..=loss).rev() {
            if !grad_live[i] || !needs_grad[i] {
                continue;
            }
            let chain = chain_at(ops, needs_grad, grad_live, chain_first[i], i);
            let (before, rest) = grads.split_at_mut(i);
            let dy = &rest[0];
            let y = &values[i];
            let mut sink = GradSink {
                grads: before,
                live: &mut grad_live[..i],
                needs: &needs_grad[..i],
                values,
            };
            if let Some(first) = chain {
                // Layers y_k = act_k(y_{k-1} w_k + b_k), k = first..=i, y_{first-1}
                // the chain's input x: dz_k = dy_k act'_k(z_k) (for tanh,
                // dy_k (1 - y_k^2); dz = dy for a last layer without one),
                // dy_{k-1} = dz_k w_k^T, and dw_k = y_{k-1}^T dz_k, db_k =
                // column sums of dz_k. One row-blocked pass through every
                // layer computes each dz_k, its column sums and dx (see
                // `kernels::chain_backward`); each dw_k needs every row.
                let layers: Vec<kernels::BackLayer<'_, T>> = (first..=i)
                    .map(|n| match ops[n] {
                        Op::LinearAct(_, w, _, act) => (&values[n], &values[w], Some(act)),
                        Op::Linear(_, w, _) => (&values[n], &values[w], None),
                        _ => unreachable!("chain_at admits layers only"),
                    })
                    .collect();
                if dz.len() < layers.len() {
                    dz.resize_with(layers.len(), Tensor::empty);
                    partials.resize_with(layers.len(), Tensor::empty);
                }
                let x = layer_input(&ops[first]);
                let mut run = |dx: Option<(&mut Tensor<T>, bool)>| {
                    kernels::chain_backward(
                        &layers,
                        dy,
                        (&mut dz[..], &mut partials[..]),
                        blocks,
                        dx,
                    );
                };
                if sink.needs(x) {
                    sink.add(x, |dx, acc| run(Some((dx, acc))));
                } else {
                    run(None);
                }
                for n in (first..=i).rev() {
                    let (dz, partials) = (&dz[n - first], &partials[n - first]);
                    match ops[n] {
                        Op::LinearAct(x, w, b, _) => {
                            let vx = &values[x];
                            sink.add(b, |db, acc| {
                                kernels::finish_col_sums(partials, db.as_mut_slice(), acc)
                            });
                            sink.add(w, |dw, acc| {
                                kernels::matmul(dw, acc, vx.as_mat().transpose(), dz.as_mat())
                            });
                        }
                        Op::Linear(x, w, b) => {
                            let vx = &values[x];
                            sink.add(w, |dw, acc| {
                                kernels::matmul(dw, acc, vx.as_mat().transpose(), dy.as_mat())
                            });
                            sink.add(b, |db, acc| kernels::col_sums(dy, db.as_mut_slice(), acc));
                        }
                        _ => unreachable!("chain_at admits layers only"),
                    }
                }
                continue;
            }
            match ops[i] {
                Op::Leaf => {}
                Op::Param(id) => params.accumulate_grad(id.index(), dy),
                Op::MatMul(a, b) => {
                    // y = a b: da = dy b^T, db = a^T dy.
                    let (va, vb) = (&values[a], &values[b]);
                    sink.add(a, |da, acc| {
                        kernels::matmul(da, acc, dy.as_mat(), vb.as_mat().transpose())
                    });
                    sink.add(b, |db, acc| {
                        kernels::matmul(db, acc, va.as_mat().transpose(), dy.as_mat())
                    });
                }
                Op::Linear(x, w, b) => {
                    // y = x w + 1 b: dx = dy w^T, dw = x^T dy, db = column sums of dy.
                    let (vx, vw) = (&values[x], &values[w]);
                    sink.add(x, |dx, acc| {
                        kernels::matmul(dx, acc, dy.as_mat(), vw.as_mat().transpose())
                    });
                    sink.add(w, |dw, acc| {
                        kernels::matmul(dw, acc, vx.as_mat().transpose(), dy.as_mat())
                    });
                    sink.add(b, |db, acc| kernels::col_sums(dy, db.as_mut_slice(), acc));
                }
                Op::LinearAct(x, w, b, activation) => {
                    // The rule of a chain above, for a layer whose x, w and b
                    // are not three distinct nodes, one contribution after
                    // the other: dz and its column sums, then dx = dz w^T and
                    // dw = x^T dz.
                    let scratch = &mut dz[0];
                    let (vx, vw) = (&values[x], &values[w]);
                    let mut dz_done = false;
                    sink.add(b, |db, acc| {
                        kernels::activation_grad_and_col_sums(
                            activation,
                            y,
                            dy,
                            scratch,
                            Some((db.as_mut_slice(), acc)),
                        );
                        dz_done = true;
                    });
                    if !dz_done {
                        kernels::activation_grad_and_col_sums(activation, y, dy, scratch, None);
                    }
                    let dz = &*scratch;
                    sink.add(x, |dx, acc| {
                        kernels::matmul(dx, acc, dz.as_mat(), vw.as_mat().transpose())
                    });
                    sink.add(w, |dw, acc| {
                        kernels::matmul(dw, acc, vx.as_mat().transpose(), dz.as_mat())
                    });
                }
                Op::Add(a, b) => {
                    // d(a + b)/da = 1, d(a + b)/db = 1, summed over broadcast dimensions.
                    sink.binary(a, (a, b, y, dy), |_, _, _, g| g);
                    sink.binary(b, (a, b, y, dy), |_, _, _, g| g);
                }
                Op::Sub(a, b) => {
                    // d(a - b)/da = 1, d(a - b)/db = -1.
                    sink.binary(a, (a, b, y, dy), |_, _, _, g| g);
                    sink.binary(b, (a, b, y, dy), |_, _, _, g| -g);
                }
                Op::Mul(a, b) => {
                    // d(a b)/da = b, d(a b)/db = a.
                    sink.binary(a, (a, b, y, dy), |_, vb, _, g| g * vb);
                    sink.binary(b, (a, b, y, dy), |va, _, _, g| g * va);
                }
                Op::Div(a, b) => {
                    // d(a / b)/da = 1 / b, d(a / b)/db = -a / b^2 = -y / b.
                    sink.binary(a, (a, b, y, dy), |_, vb, _, g| g / vb);
                    sink.binary(b, (a, b, y, dy), |_, vb, vy, g| -(g * vy) / vb);
                }
                Op::Minimum(a, b) => {
                    // d min(a, b)/da = 1 where a < b, 0 where a > b, and 1/2 at
                    // a tie, as PyTorch splits it; likewise for b.
                    sink.binary(a, (a, b, y, dy), |va, vb, _, g| tie_share(va, vb, g));
                    sink.binary(b, (a, b, y, dy), |va, vb, _, g| tie_share(vb, va, g));
                }
                Op::Maximum(a, b) => {
                    // d max(a, b)/da = 1 where a > b, 0 where a < b, 1/2 at a tie.
                    sink.binary(a, (a, b, y, dy), |va, vb, _, g| tie_share(vb, va, g));
                    sink.binary(b, (a, b, y, dy), |va, vb, _, g| tie_share(va, vb, g));
                }
                Op::Neg(x) => {
                    // d(-x)/dx = -1.
                    sink.unary(x, dy, dy, |_, g| -g);
                }
                Op::AddScalar(x, _) => {
                    // d(x + c)/dx = 1.
                    sink.unary(x, dy, dy, |_, g| g);
                }
                Op::MulScalar(x, c) => {
                    // d(c x)/dx = c.
                    sink.unary(x, dy, dy, |_, g| c * g);
                }
                Op::Tanh(x) => {
                    // d tanh(x)/dx = 1 - tanh(x)^2 = 1 - y^2.
                    sink.unary(x, y, dy, |vy, g| g * (T::ONE - vy * vy));
                }
                Op::Relu(x) => {
                    // d max(x, 0)/dx = 1 where x > 0, else 0.
                    sink.unary(
                        x,
                        &values[x],
                        dy,
                        |vx, g| if vx > T::ZERO { g } else { T::ZERO },
                    );
                }
                Op::Exp(x) => {
                    // d e^x/dx = e^x = y.
                    sink.unary(x, y, dy, |vy, g| g * vy);
                }
                Op::Log(x) => {
                    // d ln(x)/dx = 1 / x.
                    sink.unary(x, &values[x], dy, |vx, g| g / vx);
                }
                Op::Square(x) => {
                    // d x^2/dx = 2 x.
                    sink.unary(x, &values[x], dy, |vx, g| (vx + vx) * g);
                }
                Op::Sqrt(x) => {
                    // d sqrt(x)/dx = 1 / (2 sqrt(x)) = 1 / (2 y).
                    sink.unary(x, y, dy, |vy, g| g / (vy + vy));
                }
                Op::Clamp(x, low, high) => {
                    // d clamp(x)/dx = 1 inside [low, high] (ends included, as
                    // in PyTorch), else 0.
                    sink.unary(x, &values[x], dy, |vx, g| {
                        if vx >= low && vx <= high { g } else { T::ZERO }
                    });
                }
                Op::Sum(x) => {
                    // d sum(x)/dx_ij = 1.
                    let g = dy.item();
                    sink.fill(x, |_, _| g);
                }
                Op::Mean(x) => {
                    // d mean(x)/dx_ij = 1 / (rows cols).
                    let g = dy.item() / T::from_usize(values[x].len());
                    sink.fill(x, |_, _| g);
                }
                Op::RowSums(x) => {
                    // d (sum_j x_ij)/dx_ij = 1, for row i's gradient.
                    let dy = dy.as_slice();
                    sink.fill(x, |i, _| dy[i]);
                }
                Op::ColSums(x) => {
                    // d (sum_i x_ij)/dx_ij = 1, for column j's gradient.
                    let dy = dy.as_slice();
                    sink.fill(x, |_, j| dy[j]);
                }
                Op::RowMeans(x) => {
                    // d (sum_j x_ij / cols)/dx_ij = 1 / cols.
                    let scale = T::ONE / T::from_usize(values[x].cols());
                    let dy = dy.as_slice();
                    sink.fill(x, |i, _| dy[i] * scale);
                }
                Op::ColMeans(x) => {
                    // d (sum_i x_ij / rows)/dx_ij = 1 / rows.
                    let scale = T::ONE / T::from_usize(values[x].rows());
                    let dy = dy.as_slice();
                    sink.fill(x, |_, j| dy[j] * scale);
                }
            }
        }
    }
}

/// The first node of the layers that [`Tape::backward`] differentiates
/// together at node `last`, if `last` ends a layer: the chain's first node
/// `first` ([`Tape::push_chain`]) when every layer but the last has an
/// activation, every inner node needs a gradient and has none yet (each is
/// read by the next layer only), and the chain's input and its weights and
/// biases are distinct nodes, so that every contribution lands where and in
/// the order that the layers one at a time would put it; else `last` itself
/// if it is a layer with an activation and distinct inputs; else `None`.
fn chain_at<T>(
    ops: &[Op<T>],
    needs_grad: &[bool],
    grad_live: &[bool],
    first: usize,
    last: usize,
) -> Option<usize> {
    let single = match ops[last] {
        Op::LinearAct(x, w, b, _) => (x != w && x != b && w != b).then_some(last),
        _ => None,
    };
    if first == last {
        return single;
    }
    let inner_ok = (first..last)
        .all(|n| matches!(ops[n], Op::LinearAct(..)) && needs_grad[n] && !grad_live[n]);
    let mut inputs = vec![layer_input(&ops[first])];
    for op in &ops[first..=last] {
        match *op {
            Op::LinearAct(_, w, b, _) | Op::Linear(_, w, b) => inputs.extend([w, b]),
            _ => return single,
        }
    }
    inputs.sort_unstable();
    let distinct = inputs.windows(2).all(|p| p[0] != p[1]) && inputs[inputs.len() - 1] < first;
    if inner_ok && distinct {
        Some(first)
    } else {
        single
    }
}

/// The input `x` of a layer op.
fn layer_input<T>(op: &Op<T>) -> usize {
    match *op {
        Op::LinearAct(x, ..) | Op::Linear(x, ..) => x,
        _ => unreachable!("a layer op"),
    }
}

/// The gradient share of `mine` in `min(mine, other)`: all of `g` if it is
/// smaller, none if larger, half at a tie.
#[inline(always)]
fn tie_share<T: Float>(mine: T, other: T, g: T) -> T {
    if mine < other {
        g
    } else if mine == other {
        g * T::from_f64(0.5)
    } else {
        T::ZERO
    }
}

/// Where one node's backward rule sends its contributions: the gradients of
/// the nodes before it.
struct GradSink<'a, T> {
    grads: &'a mut [Tensor<T>],
    live: &'a mut [bool],
    needs: &'a [bool],
    values: &'a [Tensor<T>],
}

impl<T: Float> GradSink<'_, T> {
    /// Whether `input` gets a gradient, so that [`GradSink::add`] would call
    /// its `write`.
    fn needs(&self, input: usize) -> bool {
        self.needs[input]
    }

    /// The one accumulation helper: calls `write(dst, accumulate)` with the
    /// gradient buffer of `input`, shaped like its value, if `input` needs a
    /// gradient. `accumulate` is false for the first contribution, which
    /// overwrites the stale buffer, and true after, when it must add.
    fn add(&mut self, input: usize, write: impl FnOnce(&mut Tensor<T>, bool)) {
        if !self.needs[input] {
            return;
        }
        let dst = &mut self.grads[input];
        let accumulate = self.live[input];
        if !accumulate {
            let (rows, cols) = self.values[input].shape();
            dst.reshape_for_overwrite(rows, cols);
        }
        write(dst, accumulate);
        self.live[input] = true;
    }

    /// A unary rule `dx = f(s, dy)`, entry by entry, where `s` is whichever
    /// value the derivative needs: the op's input, its output, or `dy` again
    /// when it needs neither.
    fn unary(&mut self, input: usize, s: &Tensor<T>, dy: &Tensor<T>, f: impl Fn(T, T) -> T) {
        self.add(input, |dx, acc| {
            unary_grad(dx.as_mut_slice(), acc, s.as_slice(), dy.as_slice(), f)
        });
    }

    /// A broadcasting binary rule for operand `input` of `y = op(a, b)`.
    fn binary(
        &mut self,
        input: usize,
        (a, b, y, dy): (usize, usize, &Tensor<T>, &Tensor<T>),
        f: impl Fn(T, T, T, T) -> T,
    ) {
        let values = self.values;
        self.add(input, |dst, acc| {
            broadcast_grad(dst, acc, (&values[a], &values[b], y, dy), f)
        });
    }

    /// A rule that spreads a reduced gradient back: `dx_ij = f(i, j)`.
    fn fill(&mut self, input: usize, f: impl Fn(usize, usize) -> T) {
        self.add(input, |dx, acc| {
            for j in 0..dx.cols() {
                let col = dx.col_mut(j);
                if acc {
                    for (i, d) in col.iter_mut().enumerate() {
                        *d += f(i, j);
                    }
                } else {
                    for (i, d) in col.iter_mut().enumerate() {
                        *d = f(i, j);
                    }
                }
            }
        });
    }
}
