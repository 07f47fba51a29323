//! Dense 2-D tensors: a column-major buffer viewed as a `faer` matrix.

use std::ops::{Index, IndexMut};

use faer::{MatMut, MatRef};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::Float;

/// A dense `rows x cols` matrix of `T`, stored column-major in one contiguous
/// buffer.
///
/// Batches put one sample per row, so a batch of 10000 observations of size 8
/// is a `10000 x 8` tensor. The buffer is contiguous (no padding between
/// columns), so elementwise work is one loop over a slice, and [`Tensor::as_mat`]
/// views it as a `faer::MatRef` for matrix products.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TensorData<T>")]
pub struct Tensor<T> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

/// The serialised form of a tensor, checked on the way in.
#[derive(Deserialize)]
struct TensorData<T> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

impl<T> TryFrom<TensorData<T>> for Tensor<T> {
    type Error = String;

    fn try_from(raw: TensorData<T>) -> Result<Self, Self::Error> {
        if raw.rows.checked_mul(raw.cols) != Some(raw.data.len()) {
            return Err(format!(
                "tensor of shape ({}, {}) needs {} values but has {}",
                raw.rows,
                raw.cols,
                raw.rows.saturating_mul(raw.cols),
                raw.data.len()
            ));
        }
        Ok(Tensor {
            rows: raw.rows,
            cols: raw.cols,
            data: raw.data,
        })
    }
}

impl<T: Float> Tensor<T> {
    /// A `rows x cols` tensor of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self::full(rows, cols, T::ZERO)
    }

    /// A `rows x cols` tensor with every entry `value`.
    pub fn full(rows: usize, cols: usize, value: T) -> Self {
        Tensor {
            rows,
            cols,
            data: vec![value; rows * cols],
        }
    }

    /// A `1 x 1` tensor.
    pub fn scalar(value: T) -> Self {
        Self::full(1, 1, value)
    }

    /// A tensor with entry `(i, j)` equal to `f(i, j)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(rows * cols);
        for j in 0..cols {
            for i in 0..rows {
                data.push(f(i, j));
            }
        }
        Tensor { rows, cols, data }
    }

    /// Takes a column-major buffer: entry `(i, j)` is `data[i + j * rows]`.
    #[track_caller]
    pub fn from_col_major(rows: usize, cols: usize, data: Vec<T>) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "Tensor::from_col_major: shape ({rows}, {cols}) needs {} values but got {}",
            rows * cols,
            data.len()
        );
        Tensor { rows, cols, data }
    }

    /// Copies a row-major buffer, the natural layout for a list of samples:
    /// entry `(i, j)` is `data[i * cols + j]`.
    #[track_caller]
    pub fn from_row_major(rows: usize, cols: usize, data: &[T]) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "Tensor::from_row_major: shape ({rows}, {cols}) needs {} values but got {}",
            rows * cols,
            data.len()
        );
        Self::from_fn(rows, cols, |i, j| data[i * cols + j])
    }

    /// Stacks equal-length rows, one sample each.
    #[track_caller]
    pub fn from_rows<R: AsRef<[T]>>(rows: &[R]) -> Self {
        let cols = rows.first().map_or(0, |row| row.as_ref().len());
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(
                row.as_ref().len(),
                cols,
                "Tensor::from_rows: row {i} has {} values but row 0 has {cols}",
                row.as_ref().len()
            );
        }
        Self::from_fn(rows.len(), cols, |i, j| rows[i].as_ref()[j])
    }

    /// Copies a `faer` matrix view.
    pub fn from_mat(mat: MatRef<'_, T>) -> Self {
        Self::from_fn(mat.nrows(), mat.ncols(), |i, j| mat[(i, j)])
    }

    /// Entries drawn uniformly from `[low, high)` with `rng`, column by column.
    pub fn uniform<R: Rng + ?Sized>(
        rows: usize,
        cols: usize,
        low: f64,
        high: f64,
        rng: &mut R,
    ) -> Self {
        Self::from_fn(rows, cols, |_, _| {
            let unit: f64 = rng.random();
            T::from_f64(low + (high - low) * unit)
        })
    }

    /// Entries drawn from the standard normal distribution with `rng`, by the
    /// Box-Muller transform (two draws per pair of entries), column by column.
    pub fn randn<R: Rng + ?Sized>(rows: usize, cols: usize, rng: &mut R) -> Self {
        let len = rows * cols;
        let mut data = Vec::with_capacity(len);
        while data.len() < len {
            // 1 - u lies in (0, 1], so the logarithm is finite.
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random();
            let radius = (-2.0 * u1.ln()).sqrt();
            let angle = std::f64::consts::TAU * u2;
            data.push(T::from_f64(radius * angle.cos()));
            if data.len() < len {
                data.push(T::from_f64(radius * angle.sin()));
            }
        }
        Tensor { rows, cols, data }
    }

    /// The number of rows (samples in a batch).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The number of columns (features).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    /// The number of entries, `rows * cols`.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the tensor has no entries.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All entries, column-major.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All entries, column-major, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Gives up the column-major buffer.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Column `j`, contiguous.
    #[track_caller]
    pub fn col(&self, j: usize) -> &[T] {
        assert!(
            j < self.cols,
            "column {j} out of range for shape {:?}",
            self.shape()
        );
        &self.data[j * self.rows..(j + 1) * self.rows]
    }

    /// Column `j`, contiguous and mutable.
    #[track_caller]
    pub fn col_mut(&mut self, j: usize) -> &mut [T] {
        assert!(
            j < self.cols,
            "column {j} out of range for shape {:?}",
            self.shape()
        );
        &mut self.data[j * self.rows..(j + 1) * self.rows]
    }

    /// Row `i`, copied out.
    #[track_caller]
    pub fn row(&self, i: usize) -> Vec<T> {
        assert!(
            i < self.rows,
            "row {i} out of range for shape {:?}",
            self.shape()
        );
        (0..self.cols)
            .map(|j| self.data[i + j * self.rows])
            .collect()
    }

    /// All entries, row-major (one sample after another).
    pub fn to_row_major(&self) -> Vec<T> {
        let mut out = Vec::with_capacity(self.len());
        for i in 0..self.rows {
            out.extend((0..self.cols).map(|j| self.data[i + j * self.rows]));
        }
        out
    }

    /// The single entry of a `1 x 1` tensor.
    #[track_caller]
    pub fn item(&self) -> T {
        assert_eq!(
            self.shape(),
            (1, 1),
            "item: the tensor has shape {:?}, not (1, 1)",
            self.shape()
        );
        self.data[0]
    }

    /// The rows at `indices`, in that order, as a new tensor: a minibatch
    /// drawn from a buffer of samples.
    #[track_caller]
    pub fn gather_rows(&self, indices: &[usize]) -> Self {
        if let Some(&bad) = indices.iter().find(|&&i| i >= self.rows) {
            panic!(
                "gather_rows: row {bad} out of range for shape {:?}",
                self.shape()
            );
        }
        let mut data = Vec::with_capacity(indices.len() * self.cols);
        if self.rows > 0 {
            for col in self.data.chunks_exact(self.rows) {
                data.extend(indices.iter().map(|&i| col[i]));
            }
        }
        Tensor {
            rows: indices.len(),
            cols: self.cols,
            data,
        }
    }

    /// The sum of all entries (in the fixed order the tape's `sum` uses).
    pub fn sum(&self) -> T {
        crate::kernels::sum(&self.data)
    }

    /// The mean of all entries.
    pub fn mean(&self) -> T {
        self.sum() / T::from_usize(self.len())
    }

    /// Applies `f` to each entry.
    pub fn map(&self, f: impl Fn(T) -> T) -> Self {
        Tensor {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|&x| f(x)).collect(),
        }
    }

    /// Converts each entry to another float type (through `f64`).
    pub fn cast<U: Float>(&self) -> Tensor<U> {
        Tensor {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|&x| U::from_f64(x.to_f64())).collect(),
        }
    }

    /// The largest absolute difference between two tensors of one shape.
    #[track_caller]
    pub fn max_abs_diff(&self, other: &Self) -> T {
        assert_eq!(
            self.shape(),
            other.shape(),
            "max_abs_diff: shapes {:?} and {:?} differ",
            self.shape(),
            other.shape()
        );
        self.data
            .iter()
            .zip(&other.data)
            .fold(T::ZERO, |worst, (&a, &b)| worst.max((a - b).abs()))
    }

    /// A `faer` view of the tensor, for matrix algebra.
    pub fn as_mat(&self) -> MatRef<'_, T> {
        MatRef::from_column_major_slice(&self.data, self.rows, self.cols)
    }

    /// A mutable `faer` view of the tensor.
    pub fn as_mat_mut(&mut self) -> MatMut<'_, T> {
        MatMut::from_column_major_slice_mut(&mut self.data, self.rows, self.cols)
    }

    /// Gives the tensor a new shape for reuse as an output buffer, keeping
    /// its allocation when it is large enough. Entries are left stale: the
    /// caller overwrites every one.
    pub(crate) fn reshape_for_overwrite(&mut self, rows: usize, cols: usize) {
        self.rows = rows;
        self.cols = cols;
        self.data.resize(rows * cols, T::ZERO);
    }

    /// Copies `source` into this buffer, reusing its allocation.
    pub(crate) fn copy_from(&mut self, source: &Self) {
        self.rows = source.rows;
        self.cols = source.cols;
        self.data.clear();
        self.data.extend_from_slice(&source.data);
    }

    /// An empty `0 x 0` tensor, a placeholder for a buffer.
    pub(crate) fn empty() -> Self {
        Tensor {
            rows: 0,
            cols: 0,
            data: Vec::new(),
        }
    }
}

impl<T: Float> Index<(usize, usize)> for Tensor<T> {
    type Output = T;

    #[track_caller]
    fn index(&self, (i, j): (usize, usize)) -> &T {
        assert!(
            i < self.rows && j < self.cols,
            "index ({i}, {j}) out of range for shape {:?}",
            self.shape()
        );
        &self.data[i + j * self.rows]
    }
}

impl<T: Float> IndexMut<(usize, usize)> for Tensor<T> {
    #[track_caller]
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut T {
        assert!(
            i < self.rows && j < self.cols,
            "index ({i}, {j}) out of range for shape {:?}",
            self.shape()
        );
        &mut self.data[i + j * self.rows]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_agree() {
        let t = Tensor::<f64>::from_rows(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(t.shape(), (2, 3));
        assert_eq!(t.as_slice(), &[1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert_eq!(t.to_row_major(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            t,
            Tensor::from_row_major(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        assert_eq!(t[(1, 2)], 6.0);
        assert_eq!(t.row(1), vec![4.0, 5.0, 6.0]);
        assert_eq!(t.col(2), &[3.0, 6.0]);
        assert_eq!(t.as_mat()[(1, 0)], 4.0);
        assert_eq!(Tensor::from_mat(t.as_mat()), t);
        assert_eq!(
            t.gather_rows(&[1, 1, 0]).to_row_major(),
            vec![4.0, 5.0, 6.0, 4.0, 5.0, 6.0, 1.0, 2.0, 3.0]
        );
        assert_eq!(t.sum(), 21.0);
        assert_eq!(t.mean(), 3.5);
    }

    #[test]
    fn deserialising_checks_the_length() {
        let bad = r#"{"rows":2,"cols":2,"data":[1.0,2.0,3.0]}"#;
        let error = serde_json::from_str::<Tensor<f32>>(bad).unwrap_err();
        assert!(
            error.to_string().contains("needs 4 values but has 3"),
            "{error}"
        );
        let good = Tensor::<f32>::from_rows(&[[1.5, -2.0]]);
        let text = serde_json::to_string(&good).unwrap();
        assert_eq!(serde_json::from_str::<Tensor<f32>>(&text).unwrap(), good);
    }

    #[test]
    fn randn_has_unit_moments() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let t = Tensor::<f64>::randn(20_000, 1, &mut rng);
        let mean = t.as_slice().iter().sum::<f64>() / 20_000.0;
        let var = t
            .as_slice()
            .iter()
            .map(|x| (x - mean) * (x - mean))
            .sum::<f64>()
            / 20_000.0;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
    }
}
