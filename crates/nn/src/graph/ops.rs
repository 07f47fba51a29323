//! The ops on [`Var`]: each checks its operands' shapes, computes its value
//! and records its [`Op`] on the tape (its derivative is in `backward.rs`).

use super::{Graph, Op, Var};
use crate::kernels::{self, broadcast_map, map};
use std::fmt;

use crate::{Activation, Float, Tensor};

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
    check_shapes(op, x.shape(), weight.shape(), bias.shape());
}

/// The shape rules of an affine layer, or a panic naming the op and the
/// shapes.
#[track_caller]
fn check_shapes(
    op: &str,
    x_shape: (usize, usize),
    w_shape: (usize, usize),
    b_shape: (usize, usize),
) {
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

    /// A chain of layers on `self`, `layer_L(... layer_1(self))`, each
    /// `(weight, bias, activation)` one node as [`Var::linear_act`] records it
    /// (or [`Var::linear`] for `None`), computed row block by row block
    /// through all the layers so that each block of a hidden layer is still
    /// in cache when the next layer reads it (see `kernels::chain_forward`).
    /// The same nodes, values and gradients as the layers one at a time.
    #[track_caller]
    pub(crate) fn linear_chain(self, layers: &[(Self, Self, Option<Activation>)]) -> Self {
        let mut x_shape = self.shape();
        let mut ops = Vec::with_capacity(layers.len());
        let first = self.graph.tape.borrow().ops.len();
        for (k, &(weight, bias, activation)) in layers.iter().enumerate() {
            let name = if activation.is_some() {
                "linear_act"
            } else {
                "linear"
            };
            self.same_graph(weight, name);
            self.same_graph(bias, name);
            let w_shape = weight.shape();
            check_shapes(name, x_shape, w_shape, bias.shape());
            x_shape = (x_shape.0, w_shape.1);
            let x = if k == 0 { self.id } else { first + k - 1 };
            let (w, b) = (weight.id, bias.id);
            let needs_grad = {
                let tape = self.graph.tape.borrow();
                [w, b].iter().any(|&i| tape.needs_grad[i])
                    || if k == 0 {
                        tape.needs_grad[x]
                    } else {
                        ops.last().is_some_and(|&(_, needs)| needs)
                    }
            };
            ops.push(match activation {
                Some(act) => (Op::LinearAct(x, w, b, act), needs_grad),
                None => (Op::Linear(x, w, b), needs_grad),
            });
        }
        let x = self.id;
        let id = self
            .graph
            .tape
            .borrow_mut()
            .push_chain(&ops, |values, outputs| {
                let layers: Vec<kernels::Layer<'_, T>> = layers
                    .iter()
                    .map(|&(w, b, act)| {
                        (
                            &values[w.id],
                            &values[b.id],
                            act.unwrap_or(Activation::Identity),
                        )
                    })
                    .collect();
                kernels::chain_forward(&values[x], &layers, outputs);
            });
        Var {
            graph: self.graph,
            id: id + layers.len() - 1,
        }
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
