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
//!
//! This file holds the tape itself (its ops, its storage, the leaves and the
//! driver of `backward`); `backward.rs` holds the one `match` with every
//! op's derivative, `ops.rs` the ops on [`Var`] that record them.

use std::cell::RefCell;
use std::fmt;

use crate::{Activation, Float, ParamId, Params, Tensor};

mod backward;
mod ops;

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
    /// For each node, the first node of the chain of layers it ends (see
    /// [`Tape::push_chain`]), or its own id if it ends none.
    chain_first: Vec<usize>,
    /// Buffers for the gradients `dz` of a chain's pre-activations inside
    /// one backward rule, one per layer.
    dz: Vec<Tensor<T>>,
    /// Running partial sums of the blocked column sums of each `dz`.
    partials: Vec<Tensor<T>>,
    /// Two row blocks of the gradient flowing between a chain's layers.
    blocks: [Vec<T>; 2],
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
                chain_first: Vec::new(),
                dz: Vec::new(),
                partials: Vec::new(),
                blocks: [Vec::new(), Vec::new()],
            }),
        }
    }

    /// Forgets every node but keeps the buffers, so that building the same
    /// graph again allocates nothing.
    pub fn reset(&mut self) {
        let tape = self.tape.get_mut();
        tape.ops.clear();
        tape.needs_grad.clear();
        tape.chain_first.clear();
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
    /// Appends `ops.len()` consecutive nodes (each op with whether it needs
    /// a gradient) whose values are computed together: `compute` receives
    /// the values of the nodes before the first and the new nodes' (reused)
    /// buffers, and fills every one. The nodes are a chain of layers, each
    /// the only reader of the one before, which `backward` may also
    /// differentiate together (see `Tape::chain_at`).
    fn push_chain(
        &mut self,
        ops: &[(Op<T>, bool)],
        compute: impl FnOnce(&[Tensor<T>], &mut [Tensor<T>]),
    ) -> usize {
        let first = self.ops.len();
        while self.values.len() < first + ops.len() {
            self.values.push(Tensor::empty());
            self.grads.push(Tensor::empty());
            self.grad_live.push(false);
        }
        let (before, rest) = self.values.split_at_mut(first);
        compute(before, &mut rest[..ops.len()]);
        for (k, &(op, needs_grad)) in ops.iter().enumerate() {
            self.ops.push(op);
            self.needs_grad.push(needs_grad);
            let last = k + 1 == ops.len();
            self.chain_first.push(if last { first } else { first + k });
            // The buffer may hold a gradient from an earlier step.
            self.grad_live[first + k] = false;
        }
        first
    }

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
        self.chain_first.push(id);
        // The buffer may hold a gradient from an earlier step.
        self.grad_live[id] = false;
        id
    }
}
