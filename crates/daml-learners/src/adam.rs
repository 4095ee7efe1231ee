//! Adam over flat parameter tensors, with a serialisable state for checkpoints.

use burn_tensor::{backend::Backend, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::LrSchedule;

/// Adam hyper-parameters (defaults: lr 1e-3, betas 0.9 / 0.999, eps 1e-8, no schedule).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    /// Learning rate (the paper's beta).
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator epsilon.
    pub eps: f64,
    /// Later learning rates (see [`LrSchedule`]; default none: `lr` throughout).
    #[serde(skip_serializing_if = "LrSchedule::is_empty")]
    pub schedule: LrSchedule,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            schedule: LrSchedule::default(),
        }
    }
}

/// Moments of every parameter tensor.
#[derive(Debug, Clone)]
pub struct Adam<B: Backend> {
    config: AdamConfig,
    m: Vec<Tensor<B, 2>>,
    v: Vec<Tensor<B, 2>>,
    t: u64,
}

/// Host copy of the Adam state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamState {
    /// First moments.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
    /// Steps taken.
    pub t: u64,
}

impl<B: Backend> Adam<B> {
    /// Zero moments shaped like `params`.
    pub fn new(config: AdamConfig, params: &[Tensor<B, 2>]) -> Self {
        let zeros = |p: &Tensor<B, 2>| Tensor::zeros(p.dims(), &p.device());
        Adam {
            config,
            m: params.iter().map(zeros).collect(),
            v: params.iter().map(zeros).collect(),
            t: 0,
        }
    }

    /// One update of every parameter with its gradient.
    pub fn step(&mut self, params: &mut [Tensor<B, 2>], grads: Vec<Tensor<B, 2>>) {
        let lr = self.config.schedule.lr_at(self.config.lr, self.t);
        self.t += 1;
        let c = &self.config;
        let bc1 = 1.0 - c.beta1.powi(self.t as i32);
        let bc2 = 1.0 - c.beta2.powi(self.t as i32);
        for (i, g) in grads.into_iter().enumerate() {
            let m = self.m[i].clone().mul_scalar(c.beta1) + g.clone().mul_scalar(1.0 - c.beta1);
            let v =
                self.v[i].clone().mul_scalar(c.beta2) + g.powi_scalar(2).mul_scalar(1.0 - c.beta2);
            let update =
                m.clone().div_scalar(bc1) / v.clone().div_scalar(bc2).sqrt().add_scalar(c.eps);
            params[i] = params[i].clone() - update.mul_scalar(lr);
            self.m[i] = m;
            self.v[i] = v;
        }
    }

    /// Downloads the state.
    pub fn state(&self) -> AdamState {
        let host = |t: &Tensor<B, 2>| {
            t.clone()
                .into_data()
                .convert::<f32>()
                .to_vec::<f32>()
                .expect("f32 data")
        };
        AdamState {
            m: self.m.iter().map(host).collect(),
            v: self.v.iter().map(host).collect(),
            t: self.t,
        }
    }

    /// Restores a state for parameters shaped like `params`; `None` if the shapes differ.
    pub fn from_state(
        config: AdamConfig,
        state: &AdamState,
        params: &[Tensor<B, 2>],
    ) -> Option<Self> {
        if state.m.len() != params.len() || state.v.len() != params.len() {
            return None;
        }
        let up = |v: &Vec<f32>, p: &Tensor<B, 2>| {
            (v.len() == p.dims().iter().product::<usize>())
                .then(|| Tensor::from_data(TensorData::new(v.clone(), p.dims()), &p.device()))
        };
        let m = state
            .m
            .iter()
            .zip(params)
            .map(|(v, p)| up(v, p))
            .collect::<Option<Vec<_>>>()?;
        let v = state
            .v
            .iter()
            .zip(params)
            .map(|(v, p)| up(v, p))
            .collect::<Option<Vec<_>>>()?;
        Some(Adam {
            config,
            m,
            v,
            t: state.t,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LrStep;
    use burn_ndarray::NdArray;

    /// With a constant gradient Adam's normalised update is 1 at every step, so each step
    /// moves the parameter by the rate in force: 1.0 for the first two, then 0.25.
    #[test]
    fn steps_follow_the_schedule() {
        let device = Default::default();
        let config = AdamConfig {
            lr: 1.0,
            eps: 0.0,
            schedule: LrSchedule(vec![LrStep { from: 2, lr: 0.25 }]),
            ..AdamConfig::default()
        };
        let mut params = vec![Tensor::<NdArray, 2>::zeros([1, 1], &device)];
        let mut adam = Adam::new(config.clone(), &params);
        let mut seen = Vec::new();
        for _ in 0..4 {
            let grad = Tensor::<NdArray, 2>::ones([1, 1], &device);
            adam.step(&mut params, vec![grad]);
            seen.push(params[0].clone().into_scalar());
        }
        let expected = [-1.0, -2.0, -2.25, -2.5];
        for (s, e) in seen.iter().zip(expected) {
            assert!((s - e).abs() < 1e-5, "{seen:?} against {expected:?}");
        }
        // A restored state carries on at the scheduled rate.
        let mut resumed = Adam::from_state(config, &adam.state(), &params).unwrap();
        resumed.step(&mut params, vec![Tensor::ones([1, 1], &device)]);
        assert!((params[0].clone().into_scalar() + 2.75).abs() < 1e-5);
    }
}
