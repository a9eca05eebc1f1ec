//! One flat buffer for all parameters (and one of the same layout for their gradients and the
//! optimiser's moments), with named tensors laid out in it.
//!
//! Layers hold [`TensorId`]s, not data: a forward pass borrows the flat parameter slice, a
//! backward pass the flat gradient slice. Adam, clipping, checkpoints and the reduction of
//! per-thread gradients then each work on one contiguous `[f32]`.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// Where one named tensor lives in the flat buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TensorId {
    /// First element in the flat buffer.
    pub offset: usize,
    /// Number of elements.
    pub len: usize,
}

impl TensorId {
    /// The tensor's elements in a flat buffer.
    pub fn of<'a>(&self, flat: &'a [f32]) -> &'a [f32] {
        &flat[self.offset..self.offset + self.len]
    }

    /// The tensor's elements in a flat buffer, mutably.
    pub fn of_mut<'a>(&self, flat: &'a mut [f32]) -> &'a mut [f32] {
        &mut flat[self.offset..self.offset + self.len]
    }
}

/// Name and shape of one tensor; names and shapes mirror a PyTorch `state_dict` of the same model.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorSpec {
    /// `state_dict` key, e.g. `sv_enc.weight_ih_l0`.
    pub name: String,
    /// Shape in PyTorch's order (e.g. `[out, in]` for a linear weight).
    pub shape: Vec<usize>,
    /// Offset in the flat buffer.
    pub offset: usize,
}

impl TensorSpec {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// True for a tensor without elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// How a tensor is initialised (PyTorch's defaults for each layer kind).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Uniform in `(-bound, bound)`.
    Uniform { bound: f32 },
}

/// Builds the parameter layout; layers register their tensors here at construction.
#[derive(Debug, Clone, Default)]
pub struct ParamLayout {
    specs: Vec<TensorSpec>,
    inits: Vec<Init>,
    total: usize,
}

impl ParamLayout {
    /// Registers a tensor and returns where it lives.
    pub fn add(&mut self, name: impl Into<String>, shape: &[usize], init: Init) -> TensorId {
        let len: usize = shape.iter().product();
        let id = TensorId {
            offset: self.total,
            len,
        };
        self.specs.push(TensorSpec {
            name: name.into(),
            shape: shape.to_vec(),
            offset: self.total,
        });
        self.inits.push(init);
        self.total += len;
        id
    }

    /// Total number of parameters.
    pub fn len(&self) -> usize {
        self.total
    }

    /// True when no tensor was registered.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The registered tensors in registration order.
    pub fn specs(&self) -> &[TensorSpec] {
        &self.specs
    }

    /// A freshly initialised flat parameter buffer.
    pub fn init(&self, rng: &mut impl Rng) -> Vec<f32> {
        let mut flat = vec![0.0f32; self.total];
        for (spec, init) in self.specs.iter().zip(&self.inits) {
            let Init::Uniform { bound } = *init;
            for v in &mut flat[spec.offset..spec.offset + spec.len()] {
                *v = rng.random_range(-bound..=bound);
            }
        }
        flat
    }
}
