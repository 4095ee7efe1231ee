//! Named, flat parameter sets.
//!
//! A policy or loss declares its parameters as a list of [`ParamSpec`]s. Values travel
//! as a [`ParamSet`]: one tensor per spec of shape `[R, numel]`, where `R = 1` for a
//! parameter shared by every task of a meta-batch and `R = N` for per-task copies (the
//! adapted parameters phi of each task). Keeping parameters flat and functional lets the
//! same forward pass run on `B`, `Autodiff<B>` and `Autodiff<Autodiff<B>>`, which is what
//! exact second-order MAML needs, and lets the meta-learner treat every plugin alike.

use std::sync::Arc;

use burn_tensor::{backend::Backend, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{CoreError, Result};

/// How a parameter is initialised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Init {
    /// All zeros.
    Zeros,
    /// All ones.
    Ones,
    /// Every element set to one value.
    Constant {
        /// The value.
        value: f32,
    },
    /// Normal with the given standard deviation.
    Normal {
        /// Standard deviation.
        std: f32,
    },
    /// Uniform in `[-bound, bound]`.
    Uniform {
        /// Half-width of the interval.
        bound: f32,
    },
}

/// Declaration of one named parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Unique name, dotted by layer (`conv.0.weight`); also the safetensors name.
    pub name: String,
    /// Logical shape (the forward pass reshapes the flat tensor to `[R, ..shape]`).
    pub shape: Vec<usize>,
    /// Whether the inner (adaptation) step updates this parameter.
    pub adapt: bool,
    /// Initialisation.
    pub init: Init,
}

impl ParamSpec {
    /// A new spec.
    pub fn new(name: impl Into<String>, shape: &[usize], adapt: bool, init: Init) -> Self {
        ParamSpec {
            name: name.into(),
            shape: shape.to_vec(),
            adapt,
            init,
        }
    }

    /// Number of scalar values.
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

/// Host values of a parameter set (checkpoints, initialisation, export).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamValues {
    /// The specs, in order.
    pub specs: Vec<ParamSpec>,
    /// One flat vector per spec.
    pub values: Vec<Vec<f32>>,
}

impl ParamValues {
    /// Initialises values from specs, deterministically for `seed`.
    pub fn init(specs: &[ParamSpec], seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let values = specs
            .iter()
            .map(|s| {
                let n = s.numel();
                match s.init {
                    Init::Zeros => vec![0.0; n],
                    Init::Ones => vec![1.0; n],
                    Init::Constant { value } => vec![value; n],
                    Init::Normal { std } => {
                        (0..n).map(|_| std * standard_normal(&mut rng)).collect()
                    }
                    Init::Uniform { bound } => {
                        (0..n).map(|_| rng.random_range(-bound..=bound)).collect()
                    }
                }
            })
            .collect();
        ParamValues {
            specs: specs.to_vec(),
            values,
        }
    }

    /// Checks that the values fit the specs (count, lengths, finiteness).
    pub fn validate(&self) -> Result<()> {
        if self.specs.len() != self.values.len() {
            return Err(CoreError::shape(
                "parameter set",
                format!("{} tensors", self.specs.len()),
                self.values.len(),
            ));
        }
        for (s, v) in self.specs.iter().zip(&self.values) {
            if s.numel() != v.len() {
                return Err(CoreError::shape(
                    format!("parameter {}", s.name),
                    format!("{:?} = {} values", s.shape, s.numel()),
                    v.len(),
                ));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(CoreError::NonFinite {
                    what: format!("parameter {}", s.name),
                    value: *x as f64,
                });
            }
        }
        Ok(())
    }

    /// Checks that `self` has exactly the given specs (names and shapes), as when loading
    /// a checkpoint into a model built from a config.
    pub fn check_specs(&self, specs: &[ParamSpec], what: &str) -> Result<()> {
        if self.specs.len() != specs.len() {
            return Err(CoreError::shape(
                what,
                format!("{} parameters", specs.len()),
                self.specs.len(),
            ));
        }
        for (a, b) in self.specs.iter().zip(specs) {
            if a.name != b.name || a.shape != b.shape {
                return Err(CoreError::shape(
                    format!("{what} parameter {}", b.name),
                    format!("{} {:?}", b.name, b.shape),
                    format!("{} {:?}", a.name, a.shape),
                ));
            }
        }
        Ok(())
    }

    /// Total number of scalars.
    pub fn numel(&self) -> usize {
        self.values.iter().map(Vec::len).sum()
    }

    /// Uploads to a backend as a shared (`R = 1`) parameter set.
    pub fn to_param_set<B: Backend>(&self, device: &B::Device) -> ParamSet<B> {
        let tensors = self
            .values
            .iter()
            .map(|v| Tensor::from_data(TensorData::new(v.clone(), [1, v.len()]), device))
            .collect();
        ParamSet::new(Arc::from(self.specs.clone()), tensors)
    }
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f32 {
    // Box-Muller; deterministic and dependency-free.
    let u1: f32 = rng.random_range(f32::EPSILON..1.0);
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Parameter tensors on a backend, one `[R, numel]` tensor per spec.
#[derive(Debug, Clone)]
pub struct ParamSet<B: Backend> {
    specs: Arc<[ParamSpec]>,
    tensors: Vec<Tensor<B, 2>>,
}

impl<B: Backend> ParamSet<B> {
    /// Wraps tensors; panics in debug builds if the count does not match the specs.
    pub fn new(specs: Arc<[ParamSpec]>, tensors: Vec<Tensor<B, 2>>) -> Self {
        debug_assert_eq!(specs.len(), tensors.len());
        ParamSet { specs, tensors }
    }

    /// The specs.
    pub fn specs(&self) -> &Arc<[ParamSpec]> {
        &self.specs
    }

    /// The flat tensors `[R, numel]`.
    pub fn tensors(&self) -> &[Tensor<B, 2>] {
        &self.tensors
    }

    /// Consumes the set into its tensors.
    pub fn into_tensors(self) -> Vec<Tensor<B, 2>> {
        self.tensors
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.tensors.len()
    }

    /// True when there is no parameter.
    pub fn is_empty(&self) -> bool {
        self.tensors.is_empty()
    }

    /// Index of the parameter called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.specs.iter().position(|s| s.name == name)
    }

    /// Parameter `i` reshaped to `[R, ..shape]`, `D = 1 + shape.len()`.
    pub fn get<const D: usize>(&self, i: usize) -> Tensor<B, D> {
        let spec = &self.specs[i];
        debug_assert_eq!(
            D,
            spec.shape.len() + 1,
            "parameter {} has rank {}",
            spec.name,
            spec.shape.len()
        );
        let r = self.tensors[i].dims()[0];
        let mut shape = [0usize; D];
        shape[0] = r;
        shape[1..].copy_from_slice(&spec.shape);
        self.tensors[i].clone().reshape(shape)
    }

    /// Parameter called `name` reshaped to `[R, ..shape]`. Panics if absent (a programming error:
    /// names come from the same component's specs).
    pub fn named<const D: usize>(&self, name: &str) -> Tensor<B, D> {
        let i = self
            .index_of(name)
            .unwrap_or_else(|| panic!("no parameter named {name}"));
        self.get(i)
    }

    /// Applies `f` to every tensor.
    pub fn map<B2: Backend>(
        &self,
        mut f: impl FnMut(&ParamSpec, Tensor<B, 2>) -> Tensor<B2, 2>,
    ) -> ParamSet<B2> {
        let tensors = self
            .specs
            .iter()
            .zip(&self.tensors)
            .map(|(s, t)| f(s, t.clone()))
            .collect();
        ParamSet {
            specs: self.specs.clone(),
            tensors,
        }
    }

    /// Downloads the values (of the first row of each tensor).
    pub fn to_values(&self) -> ParamValues {
        let values = self
            .tensors
            .iter()
            .map(|t| {
                let n = t.dims()[1];
                t.clone()
                    .slice([0..1, 0..n])
                    .into_data()
                    .convert::<f32>()
                    .to_vec::<f32>()
                    .expect("f32 data")
            })
            .collect();
        ParamValues {
            specs: self.specs.to_vec(),
            values,
        }
    }
}
