//! The tape: nodes appended in order, one reverse loop for the gradients.
//!
//! Every op appends a node holding its [`Op`] (which names its inputs by id)
//! and its value. A node's inputs always come before it, so
//! [`Graph::backward`] walks the tape from the loss down to the first node
//! and each node's gradient is complete when it is reached: no graph search,
//! no sorting. Each [`Op`] has one arm in [`Tape::backward`], its derivative
//! stated in a comment.
//!
//! The value and gradient buffers are kept when the graph is [`Graph::reset`]:
//! a training loop that builds the same graph each step allocates nothing
//! after the first.

use std::cell::RefCell;
use std::fmt;

use crate::kernels::{self, broadcast_grad, broadcast_map, map, unary_grad};
use crate::{Activation, Float, ParamId, Params, Tensor};

/// One recorded operation; the `usize`s are the ids of its inputs.
#[derive(Clone, Copy, Debug)]
enum Op<T> {
    /// An input: data, or a [`Graph::variable`] whose gradient is wanted.
    Leaf,
    /// A copy of a parameter from a [`Params`] store.
    Param(ParamId),
    /// Matrix product.
    MatMul(usize, usize),
    /// `x w + b`, with the row vector `b` broadcast over rows.
    Linear(usize, usize, usize),
    /// `act(x w + b)`: a hidden layer in one node.
    LinearAct(usize, usize, usize, Activation),
    /// Elementwise sum, broadcasting.
    Add(usize, usize),
    /// Elementwise difference, broadcasting.
    Sub(usize, usize),
    /// Elementwise product, broadcasting.
    Mul(usize, usize),
    /// Elementwise quotient, broadcasting.
    Div(usize, usize),
    /// Elementwise minimum, broadcasting.
    Minimum(usize, usize),
    /// Elementwise maximum, broadcasting.
    Maximum(usize, usize),
    /// `-x`.
    Neg(usize),
    /// `x + c`.
    AddScalar(usize, T),
    /// `c x`.
    MulScalar(usize, T),
    /// `tanh(x)`.
    Tanh(usize),
    /// `max(x, 0)`.
    Relu(usize),
    /// `e^x`.
    Exp(usize),
    /// `ln x`.
    Log(usize),
    /// `x^2`.
    Square(usize),
    /// `sqrt(x)`.
    Sqrt(usize),
    /// `x` limited to `[low, high]`.
    Clamp(usize, T, T),
    /// The sum of all entries, `1 x 1`.
    Sum(usize),
    /// The mean of all entries, `1 x 1`.
    Mean(usize),
    /// The sum of each row, `rows x 1`.
    RowSums(usize),
    /// The sum of each column, `1 x cols`.
    ColSums(usize),
    /// The mean of each row, `rows x 1`.
    RowMeans(usize),
    /// The mean of each column, `1 x cols`.
    ColMeans(usize),
}

/// The storage behind a [`Graph`].
struct Tape<T> {
    /// The recorded ops, one per live node.
    ops: Vec<Op<T>>,
    /// Whether the loss can depend on each node through a parameter or a
    /// variable; nodes that cannot get no gradient.
    needs_grad: Vec<bool>,
    /// Node values. Buffers past `ops.len()` are spare, kept for reuse.
    values: Vec<Tensor<T>>,
    /// Node gradients, valid where `grad_live` is set.
    grads: Vec<Tensor<T>>,
    /// Whether each gradient buffer holds a contribution yet; a buffer that
    /// does not is overwritten by the first one instead of zeroed first.
    grad_live: Vec<bool>,
    /// Whether `backward` has run since the last reset.
    has_grads: bool,
    /// A buffer for intermediate gradients inside one backward rule.
    scratch: Tensor<T>,
}

/// A tape of operations for one forward and backward pass.
///
/// Build it with [`Graph::input`], [`Graph::param`] and the ops on [`Var`];
/// call [`Graph::backward`] on a `1 x 1` loss; call [`Graph::reset`] before
/// the next step to reuse its buffers.
///
/// ```
/// use nn::{Graph, Params, Tensor};
///
/// let mut params = Params::<f64>::new();
/// let w = params.add("w", Tensor::from_rows(&[[2.0], [3.0]]));
/// let g = Graph::new();
/// let x = g.input(&Tensor::from_rows(&[[1.0, 1.0], [0.5, 2.0]]));
/// // loss = mean((x w)^2) = (5^2 + 7^2) / 2
/// let loss = x.matmul(g.param(&params, w)).square().mean();
/// assert_eq!(loss.item(), 37.0);
/// g.backward(loss, &mut params);
/// // d loss / d w = x^T (x w) = [1*5 + 0.5*7, 1*5 + 2*7]
/// assert_eq!(params.grad(w).as_slice(), &[8.5, 19.0]);
/// ```
pub struct Graph<T: Float> {
    tape: RefCell<Tape<T>>,
}

/// A node on a [`Graph`]: a cheap handle (a reference and an id) that the ops
/// take and return by value.
///
/// Binary ops broadcast: each dimension of the two operands must be equal or
/// 1, and a dimension of 1 repeats. So a `1 x c` row vector applies to every
/// row of an `n x c` batch, an `n x 1` column to every column, and a `1 x 1`
/// scalar to everything. A mismatch panics, naming the op and both shapes, at
/// the line that called the op.
#[derive(Clone, Copy)]
pub struct Var<'g, T: Float> {
    graph: &'g Graph<T>,
    id: usize,
}

impl<T: Float> Default for Graph<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Float> fmt::Debug for Graph<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Graph").field("nodes", &self.len()).finish()
    }
}

impl<T: Float> Graph<T> {
    /// An empty tape.
    pub fn new() -> Self {
        Graph {
            tape: RefCell::new(Tape {
                ops: Vec::new(),
                needs_grad: Vec::new(),
                values: Vec::new(),
                grads: Vec::new(),
                grad_live: Vec::new(),
                has_grads: false,
                scratch: Tensor::empty(),
            }),
        }
    }

    /// Forgets every node but keeps the buffers, so that building the same
    /// graph again allocates nothing.
    pub fn reset(&mut self) {
        let tape = self.tape.get_mut();
        tape.ops.clear();
        tape.needs_grad.clear();
        tape.has_grads = false;
    }

    /// The number of nodes recorded since the last reset.
    pub fn len(&self) -> usize {
        self.tape.borrow().ops.len()
    }

    /// Whether no node has been recorded since the last reset.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A constant input (a batch, targets, advantages...): copied onto the
    /// tape, no gradient.
    pub fn input(&self, value: &Tensor<T>) -> Var<'_, T> {
        self.leaf(Op::Leaf, value, false)
    }

    /// A `1 x 1` constant.
    pub fn scalar(&self, value: T) -> Var<'_, T> {
        self.input(&Tensor::scalar(value))
    }

    /// An input whose gradient [`Graph::grad`] reports after `backward`.
    pub fn variable(&self, value: &Tensor<T>) -> Var<'_, T> {
        self.leaf(Op::Leaf, value, true)
    }

    /// A parameter's current value, copied onto the tape; `backward` adds
    /// its gradient into `params`.
    #[track_caller]
    pub fn param(&self, params: &Params<T>, id: ParamId) -> Var<'_, T> {
        self.leaf(Op::Param(id), params.value(id), true)
    }

    fn leaf(&self, op: Op<T>, value: &Tensor<T>, needs_grad: bool) -> Var<'_, T> {
        let id = self
            .tape
            .borrow_mut()
            .push(op, needs_grad, |_, out| out.copy_from(value));
        Var { graph: self, id }
    }

    /// Computes the gradient of `loss` (which must be `1 x 1`) with respect to
    /// every node it depends on, and adds the gradients of the parameters
    /// into `params`.
    #[track_caller]
    pub fn backward(&self, loss: Var<'_, T>, params: &mut Params<T>) {
        assert!(
            std::ptr::eq(loss.graph, self),
            "backward: the loss belongs to another graph"
        );
        let shape = loss.shape();
        assert_eq!(
            shape,
            (1, 1),
            "backward: the loss has shape {shape:?}, not (1, 1)"
        );
        self.tape.borrow_mut().backward(loss.id, params);
    }

    /// The gradient of the last `backward`'s loss with respect to `var`, if
    /// `var` is a parameter or variable, or depends on one, and the loss
    /// depends on it.
    pub fn grad(&self, var: Var<'_, T>) -> Option<Tensor<T>> {
        let tape = self.tape.borrow();
        (tape.has_grads && tape.grad_live[var.id]).then(|| tape.grads[var.id].clone())
    }
}

impl<T: Float> Tape<T> {
    /// Appends a node: `compute` receives the values of the nodes before it
    /// and the new node's (reused) buffer, and fills the buffer.
    fn push(
        &mut self,
        op: Op<T>,
        needs_grad: bool,
        compute: impl FnOnce(&[Tensor<T>], &mut Tensor<T>),
    ) -> usize {
        let id = self.ops.len();
        if self.values.len() == id {
            self.values.push(Tensor::empty());
            self.grads.push(Tensor::empty());
            self.grad_live.push(false);
        }
        let (before, rest) = self.values.split_at_mut(id);
        compute(before, &mut rest[0]);
        self.ops.push(op);
        self.needs_grad.push(needs_grad);
        // The buffer may hold a gradient from an earlier step.
        self.grad_live[id] = false;
        id
    }

    fn backward(&mut self, loss: usize, params: &mut Params<T>) {
        let Tape {
            ops,
            needs_grad,
            values,
            grads,
            grad_live,
            has_grads,
            scratch,
        } = self;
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
            let (before, rest) = grads.split_at_mut(i);
            let dy = &rest[0];
            let y = &values[i];
            let mut sink = GradSink {
                grads: before,
                live: &mut grad_live[..i],
                needs: &needs_grad[..i],
                values,
            };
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
                    // y = act(z) with z = x w + 1 b: dz = dy act'(z) (for tanh,
                    // dy (1 - y^2)), then as for Linear: dx = dz w^T,
                    // dw = x^T dz, db = column sums of dz, which the pass that
                    // computes dz also sums.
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

/// The shape two operands broadcast to, or a panic naming the op and both
/// shapes.
#[track_caller]
fn broadcast_shape(op: &str, a: (usize, usize), b: (usize, usize)) -> (usize, usize) {
    let dim = |x: usize, y: usize| {
        if x == y || y == 1 {
            Some(x)
        } else if x == 1 {
            Some(y)
        } else {
            None
        }
    };
    match (dim(a.0, b.0), dim(a.1, b.1)) {
        (Some(rows), Some(cols)) => (rows, cols),
        _ => panic!(
            "{op}: shapes {a:?} and {b:?} do not broadcast (each dimension must be equal, or 1 in one of them)"
        ),
    }
}

/// Checks the operands of an affine layer, or panics naming the op and the
/// shapes.
#[track_caller]
fn check_linear_shapes<T: Float>(op: &str, x: Var<'_, T>, weight: Var<'_, T>, bias: Var<'_, T>) {
    x.same_graph(weight, op);
    x.same_graph(bias, op);
    let (x_shape, w_shape, b_shape) = (x.shape(), weight.shape(), bias.shape());
    assert_eq!(
        x_shape.1, w_shape.0,
        "{op}: input {x_shape:?} and weight {w_shape:?} do not chain (the input's columns must equal the weight's rows)"
    );
    assert_eq!(
        b_shape,
        (1, w_shape.1),
        "{op}: bias {b_shape:?} does not fit weight {w_shape:?} (it must be (1, {}))",
        w_shape.1
    );
}

impl<T: Float> fmt::Debug for Var<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Var")
            .field("id", &self.id)
            .field("shape", &self.shape())
            .finish()
    }
}

impl<'g, T: Float> Var<'g, T> {
    /// The graph this node is on.
    pub fn graph(self) -> &'g Graph<T> {
        self.graph
    }

    /// The node's position on the tape.
    pub fn id(self) -> usize {
        self.id
    }

    /// `(rows, cols)` of the value.
    pub fn shape(self) -> (usize, usize) {
        self.graph.tape.borrow().values[self.id].shape()
    }

    /// A copy of the value.
    pub fn value(self) -> Tensor<T> {
        self.graph.tape.borrow().values[self.id].clone()
    }

    /// Calls `f` with the value, without copying it.
    pub fn with_value<R>(self, f: impl FnOnce(&Tensor<T>) -> R) -> R {
        f(&self.graph.tape.borrow().values[self.id])
    }

    /// The value of a `1 x 1` node.
    #[track_caller]
    pub fn item(self) -> T {
        let shape = self.shape();
        assert_eq!(
            shape,
            (1, 1),
            "item: the node has shape {shape:?}, not (1, 1)"
        );
        self.with_value(|v| v.as_slice()[0])
    }

    /// The gradient from the last `backward`, as [`Graph::grad`].
    pub fn grad(self) -> Option<Tensor<T>> {
        self.graph.grad(self)
    }

    /// The same value as a new constant input: gradients stop here.
    pub fn detach(self) -> Self {
        let value = self.value();
        self.graph.input(&value)
    }

    #[track_caller]
    fn same_graph(self, other: Self, op: &str) {
        assert!(
            std::ptr::eq(self.graph, other.graph),
            "{op}: the operands belong to different graphs"
        );
    }

    /// Appends a node whose gradient is needed if any input's is.
    fn push(
        self,
        op: Op<T>,
        inputs: &[usize],
        compute: impl FnOnce(&[Tensor<T>], &mut Tensor<T>),
    ) -> Self {
        let mut tape = self.graph.tape.borrow_mut();
        let needs_grad = inputs.iter().any(|&i| tape.needs_grad[i]);
        let id = tape.push(op, needs_grad, compute);
        Var {
            graph: self.graph,
            id,
        }
    }

    /// An elementwise unary op.
    fn unary(self, op: Op<T>, f: impl Fn(T) -> T) -> Self {
        let x = self.id;
        self.push(op, &[x], |values, out| {
            let input = &values[x];
            out.reshape_for_overwrite(input.rows(), input.cols());
            map(out.as_mut_slice(), input.as_slice(), f);
        })
    }

    /// An elementwise binary op with broadcasting.
    #[track_caller]
    fn binary(self, rhs: Self, name: &str, op: Op<T>, f: impl Fn(T, T) -> T) -> Self {
        self.same_graph(rhs, name);
        let (rows, cols) = broadcast_shape(name, self.shape(), rhs.shape());
        let (a, b) = (self.id, rhs.id);
        self.push(op, &[a, b], |values, out| {
            out.reshape_for_overwrite(rows, cols);
            broadcast_map(&values[a], &values[b], out, f);
        })
    }

    /// A reduction to `rows x cols` computed by `reduce(input, out)`.
    fn reduce(
        self,
        op: Op<T>,
        (rows, cols): (usize, usize),
        reduce: impl FnOnce(&Tensor<T>, &mut [T]),
    ) -> Self {
        let x = self.id;
        self.push(op, &[x], |values, out| {
            out.reshape_for_overwrite(rows, cols);
            reduce(&values[x], out.as_mut_slice());
        })
    }

    /// The matrix product `self * rhs`: `(n, k) x (k, m) -> (n, m)`.
    #[track_caller]
    pub fn matmul(self, rhs: Self) -> Self {
        self.same_graph(rhs, "matmul");
        let (a_shape, b_shape) = (self.shape(), rhs.shape());
        assert_eq!(
            a_shape.1, b_shape.0,
            "matmul: shapes {a_shape:?} and {b_shape:?} do not chain (the left's columns must equal the right's rows)"
        );
        let (a, b) = (self.id, rhs.id);
        self.push(Op::MatMul(a, b), &[a, b], |values, out| {
            out.reshape_for_overwrite(a_shape.0, b_shape.1);
            kernels::matmul(out, false, values[a].as_mat(), values[b].as_mat());
        })
    }

    /// An affine layer `self * weight + bias` in one node: `self` is
    /// `(n, in)`, `weight` `(in, out)`, `bias` `(1, out)`, added to every row.
    #[track_caller]
    pub fn linear(self, weight: Self, bias: Self) -> Self {
        check_linear_shapes("linear", self, weight, bias);
        let (x, w, b) = (self.id, weight.id, bias.id);
        self.push(Op::Linear(x, w, b), &[x, w, b], |values, out| {
            kernels::linear_forward(&values[x], &values[w], &values[b], out);
        })
    }

    /// A hidden layer `act(self * weight + bias)` in one node, shaped as for
    /// [`Var::linear`]. The same values as `activation.apply(x.linear(w, b))`
    /// bit for bit, with one pass over the output instead of two and one
    /// buffer instead of two.
    #[track_caller]
    pub fn linear_act(self, weight: Self, bias: Self, activation: Activation) -> Self {
        check_linear_shapes("linear_act", self, weight, bias);
        let (x, w, b) = (self.id, weight.id, bias.id);
        self.push(
            Op::LinearAct(x, w, b, activation),
            &[x, w, b],
            |values, out| {
                kernels::linear_act_forward(&values[x], &values[w], &values[b], activation, out);
            },
        )
    }

    /// Elementwise `min(self, rhs)`, broadcasting. At a tie each operand
    /// gets half the gradient, as in PyTorch's `torch.minimum`.
    #[track_caller]
    pub fn minimum(self, rhs: Self) -> Self {
        self.binary(rhs, "minimum", Op::Minimum(self.id, rhs.id), |a, b| {
            if b < a { b } else { a }
        })
    }

    /// Elementwise `max(self, rhs)`, broadcasting; ties split the gradient.
    #[track_caller]
    pub fn maximum(self, rhs: Self) -> Self {
        self.binary(rhs, "maximum", Op::Maximum(self.id, rhs.id), |a, b| {
            if b > a { b } else { a }
        })
    }

    /// `self + c` for a constant `c`.
    pub fn add_scalar(self, c: T) -> Self {
        self.unary(Op::AddScalar(self.id, c), |x| x + c)
    }

    /// `c * self` for a constant `c`.
    pub fn mul_scalar(self, c: T) -> Self {
        self.unary(Op::MulScalar(self.id, c), |x| c * x)
    }

    /// `tanh(self)`, elementwise.
    pub fn tanh(self) -> Self {
        self.unary(Op::Tanh(self.id), Float::tanh)
    }

    /// `max(self, 0)`, elementwise.
    pub fn relu(self) -> Self {
        self.unary(Op::Relu(self.id), |x| if x > T::ZERO { x } else { T::ZERO })
    }

    /// `e^self`, elementwise.
    pub fn exp(self) -> Self {
        self.unary(Op::Exp(self.id), Float::exp)
    }

    /// `ln(self)`, elementwise.
    pub fn log(self) -> Self {
        self.unary(Op::Log(self.id), Float::ln)
    }

    /// `self^2`, elementwise.
    pub fn square(self) -> Self {
        self.unary(Op::Square(self.id), |x| x * x)
    }

    /// `sqrt(self)`, elementwise.
    pub fn sqrt(self) -> Self {
        self.unary(Op::Sqrt(self.id), Float::sqrt)
    }

    /// Each entry limited to `[low, high]`; the gradient passes where
    /// `low <= x <= high`, as in PyTorch.
    #[track_caller]
    pub fn clamp(self, low: T, high: T) -> Self {
        assert!(low <= high, "clamp: low {low} is above high {high}");
        self.unary(Op::Clamp(self.id, low, high), move |x| {
            if x < low {
                low
            } else if x > high {
                high
            } else {
                x
            }
        })
    }

    /// The sum of all entries, `1 x 1`.
    pub fn sum(self) -> Self {
        self.reduce(Op::Sum(self.id), (1, 1), |x, out| {
            out[0] = kernels::sum(x.as_slice());
        })
    }

    /// The mean of all entries, `1 x 1`.
    pub fn mean(self) -> Self {
        self.reduce(Op::Mean(self.id), (1, 1), |x, out| {
            out[0] = kernels::sum(x.as_slice()) / T::from_usize(x.len());
        })
    }

    /// The sum of each row, `rows x 1`: for instance log-densities summed
    /// over action dimensions, one per sample.
    pub fn row_sums(self) -> Self {
        let rows = self.shape().0;
        self.reduce(Op::RowSums(self.id), (rows, 1), kernels::row_sums)
    }

    /// The sum of each column, `1 x cols`: over the samples of a batch.
    pub fn col_sums(self) -> Self {
        let cols = self.shape().1;
        self.reduce(Op::ColSums(self.id), (1, cols), |x, out| {
            kernels::col_sums(x, out, false)
        })
    }

    /// The mean of each row, `rows x 1`.
    pub fn row_means(self) -> Self {
        let (rows, cols) = self.shape();
        self.reduce(Op::RowMeans(self.id), (rows, 1), |x, out| {
            kernels::row_sums(x, out);
            let n = T::from_usize(cols);
            kernels::map_in_place(out, |s| s / n);
        })
    }

    /// The mean of each column, `1 x cols`.
    pub fn col_means(self) -> Self {
        let (rows, cols) = self.shape();
        self.reduce(Op::ColMeans(self.id), (1, cols), |x, out| {
            kernels::col_sums(x, out, false);
            let n = T::from_usize(rows);
            kernels::map_in_place(out, |s| s / n);
        })
    }
}

macro_rules! binary_operator {
    ($trait:ident, $method:ident, $op:ident, $doc:literal, $f:expr) => {
        impl<'g, T: Float> std::ops::$trait for Var<'g, T> {
            type Output = Var<'g, T>;
            #[doc = $doc]
            #[track_caller]
            fn $method(self, rhs: Self) -> Self {
                self.binary(rhs, stringify!($method), Op::$op(self.id, rhs.id), $f)
            }
        }
    };
}
binary_operator!(
    Add,
    add,
    Add,
    "Elementwise `self + rhs`, broadcasting.",
    |a, b| a + b
);
binary_operator!(
    Sub,
    sub,
    Sub,
    "Elementwise `self - rhs`, broadcasting.",
    |a, b| a - b
);
binary_operator!(
    Mul,
    mul,
    Mul,
    "Elementwise `self * rhs`, broadcasting.",
    |a, b| a * b
);
binary_operator!(
    Div,
    div,
    Div,
    "Elementwise `self / rhs`, broadcasting.",
    |a, b| a / b
);

impl<'g, T: Float> std::ops::Neg for Var<'g, T> {
    type Output = Var<'g, T>;
    /// `-self`.
    fn neg(self) -> Self {
        self.unary(Op::Neg(self.id), |x| -x)
    }
}

impl<'g, T: Float> std::ops::Add<T> for Var<'g, T> {
    type Output = Var<'g, T>;
    fn add(self, c: T) -> Self {
        self.add_scalar(c)
    }
}

impl<'g, T: Float> std::ops::Sub<T> for Var<'g, T> {
    type Output = Var<'g, T>;
    fn sub(self, c: T) -> Self {
        self.add_scalar(-c)
    }
}

impl<'g, T: Float> std::ops::Mul<T> for Var<'g, T> {
    type Output = Var<'g, T>;
    fn mul(self, c: T) -> Self {
        self.mul_scalar(c)
    }
}

impl<'g, T: Float> std::ops::Div<T> for Var<'g, T> {
    type Output = Var<'g, T>;
    /// Multiplies by `1 / c`.
    fn div(self, c: T) -> Self {
        self.mul_scalar(T::ONE / c)
    }
}

macro_rules! scalar_on_the_left {
    ($float:ty) => {
        impl<'g> std::ops::Add<Var<'g, $float>> for $float {
            type Output = Var<'g, $float>;
            fn add(self, x: Var<'g, $float>) -> Var<'g, $float> {
                x.add_scalar(self)
            }
        }
        impl<'g> std::ops::Sub<Var<'g, $float>> for $float {
            type Output = Var<'g, $float>;
            fn sub(self, x: Var<'g, $float>) -> Var<'g, $float> {
                (-x).add_scalar(self)
            }
        }
        impl<'g> std::ops::Mul<Var<'g, $float>> for $float {
            type Output = Var<'g, $float>;
            fn mul(self, x: Var<'g, $float>) -> Var<'g, $float> {
                x.mul_scalar(self)
            }
        }
    };
}
scalar_on_the_left!(f32);
scalar_on_the_left!(f64);
