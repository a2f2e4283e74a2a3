//! The denoiser, its noise schedule and its optimiser, on candle's CPU tensors (f32).
//!
//! A residual MLP predicts the noise ε in a noisy normalised grasp x_t, given the diffusion
//! time t (sinusoidal embedding) and the object feature (basis point set): the feature and
//! the time are each projected to `cond` numbers, summed, and added into every residual
//! block. Candle's own generator cannot be seeded, so every random number (initial
//! weights, batches, times, noise) comes from our ChaCha8 streams, and the variables are
//! kept in a map sorted by name: the same seed gives the same weights.
use std::collections::BTreeMap;

use candle_core::{DType, Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The network's sizes (stored in the model's manifest).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Architecture {
    /// Numbers in a grasp (2 × (3 + 6 + 22) = 62).
    pub grasp_dim: usize,
    /// Numbers in the object feature.
    pub feature_dim: usize,
    /// Sinusoidal time-embedding width.
    pub time_dim: usize,
    /// Width of the conditioning vector added into each block.
    pub cond_dim: usize,
    /// Width of the residual blocks.
    pub hidden: usize,
    /// Residual blocks.
    pub blocks: usize,
}

impl Architecture {
    /// The shipped size: about 2.5 M parameters.
    pub fn standard(grasp_dim: usize, feature_dim: usize) -> Architecture {
        Architecture {
            grasp_dim,
            feature_dim,
            time_dim: 128,
            cond_dim: 256,
            hidden: 512,
            blocks: 3,
        }
    }

    /// Every layer as (name, inputs, outputs), sorted by name.
    pub fn layers(&self) -> Vec<(String, usize, usize)> {
        let mut l = vec![
            ("cond".to_string(), self.feature_dim, self.cond_dim),
            ("time".to_string(), self.time_dim, self.cond_dim),
            (
                "input".to_string(),
                self.grasp_dim + self.cond_dim,
                self.hidden,
            ),
            ("output".to_string(), self.hidden, self.grasp_dim),
        ];
        for b in 0..self.blocks {
            l.push((format!("block{b}.a"), self.hidden, self.hidden));
            l.push((format!("block{b}.b"), self.hidden, self.hidden));
            l.push((format!("block{b}.c"), self.cond_dim, self.hidden));
        }
        l.sort();
        l
    }

    /// Parameter count.
    pub fn parameters(&self) -> usize {
        self.layers().iter().map(|(_, i, o)| i * o + o).sum()
    }
}

/// The weights: `<layer>.weight` (outputs × inputs) and `<layer>.bias`, sorted by name.
pub type Weights = BTreeMap<String, Tensor>;

/// Initial weights from `seed`: uniform in ±1/√inputs (PyTorch's default for linear
/// layers), biases 0, the output layer scaled by 0.1 so the first predictions are small;
/// drawn layer by layer in name order.
pub fn initial_weights(arch: &Architecture, seed: u64) -> candle_core::Result<Weights> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = Weights::new();
    for (name, inputs, outputs) in arch.layers() {
        let bound = 1.0 / (inputs as f64).sqrt() * if name == "output" { 0.1 } else { 1.0 };
        let values: Vec<f32> = (0..inputs * outputs)
            .map(|_| ((rng.random::<f64>() * 2.0 - 1.0) * bound) as f32)
            .collect();
        w.insert(
            format!("{name}.weight"),
            Tensor::from_vec(values, (outputs, inputs), &Device::Cpu)?,
        );
        w.insert(
            format!("{name}.bias"),
            Tensor::zeros(outputs, DType::F32, &Device::Cpu)?,
        );
    }
    Ok(w)
}

/// The sinusoidal embedding of diffusion times, `[n, dim]`.
pub fn time_embedding(times: &[f64], dim: usize) -> candle_core::Result<Tensor> {
    let half = dim / 2;
    let freq: Vec<f64> = (0..half)
        .map(|j| (-(10000f64.ln()) * j as f64 / half as f64).exp())
        .collect();
    let mut v = Vec::with_capacity(times.len() * dim);
    for &t in times {
        v.extend(freq.iter().map(|f| (t * f).sin() as f32));
        v.extend(freq.iter().map(|f| (t * f).cos() as f32));
    }
    Tensor::from_vec(v, (times.len(), dim), &Device::Cpu)
}

fn linear(w: &Weights, name: &str, x: &Tensor) -> candle_core::Result<Tensor> {
    let weight = &w[&format!("{name}.weight")];
    let bias = &w[&format!("{name}.bias")];
    x.matmul(&weight.t()?)?.broadcast_add(bias)
}

/// ε̂(x_t, t, feature): `x` `[n, grasp_dim]`, `time` `[n, time_dim]`, `feature`
/// `[n, feature_dim]`.
pub fn predict_noise(
    arch: &Architecture,
    w: &Weights,
    x: &Tensor,
    time: &Tensor,
    feature: &Tensor,
) -> candle_core::Result<Tensor> {
    let cond = (linear(w, "cond", feature)? + linear(w, "time", time)?)?.silu()?;
    let mut h = linear(w, "input", &Tensor::cat(&[x, &cond], 1)?)?;
    for b in 0..arch.blocks {
        let a = linear(w, &format!("block{b}.a"), &h.silu()?)?;
        let c = linear(w, &format!("block{b}.c"), &cond)?;
        h = (h + linear(w, &format!("block{b}.b"), &(a + c)?.silu()?)?)?;
    }
    linear(w, "output", &h.silu()?)
}

/// The DDPM noise schedule: T steps of the cosine schedule (Nichol & Dhariwal 2021),
/// ᾱ_t for t = 0 … T−1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSchedule {
    /// Diffusion steps T.
    pub steps: usize,
}

impl NoiseSchedule {
    /// ᾱ_t, clipped so that β_t ≤ 0.999.
    pub fn alpha_bar(&self) -> Vec<f64> {
        let f = |t: f64| {
            ((t / self.steps as f64 + 0.008) / 1.008 * std::f64::consts::PI / 2.0)
                .cos()
                .powi(2)
        };
        let mut out = Vec::with_capacity(self.steps);
        let mut prod = 1.0;
        for t in 0..self.steps {
            let beta = (1.0 - f(t as f64 + 1.0) / f(t as f64)).min(0.999);
            prod *= 1.0 - beta;
            out.push(prod);
        }
        out
    }
}

/// A standard normal number (Box–Muller on our stream).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Adam with decoupled weight decay, written out so that its state (the moments and the
/// step) can be checkpointed and a resumed training gives the same weights.
pub struct AdamW {
    /// The variables, by name.
    pub vars: BTreeMap<String, Var>,
    /// First moments.
    pub m: BTreeMap<String, Tensor>,
    /// Second moments.
    pub v: BTreeMap<String, Tensor>,
    /// Steps taken.
    pub step: u64,
    /// β₁, β₂, ε, weight decay.
    pub betas: (f64, f64),
    pub eps: f64,
    pub weight_decay: f64,
}

impl AdamW {
    /// Fresh moments for `weights`.
    pub fn new(weights: &Weights) -> candle_core::Result<AdamW> {
        let mut vars = BTreeMap::new();
        let (mut m, mut v) = (BTreeMap::new(), BTreeMap::new());
        for (name, t) in weights {
            vars.insert(name.clone(), Var::from_tensor(t)?);
            m.insert(name.clone(), t.zeros_like()?);
            v.insert(name.clone(), t.zeros_like()?);
        }
        Ok(AdamW {
            vars,
            m,
            v,
            step: 0,
            betas: (0.9, 0.999),
            eps: 1e-8,
            weight_decay: 1e-4,
        })
    }

    /// The variables as tensors the forward pass reads (tracked for the gradient).
    pub fn weights(&self) -> Weights {
        self.vars
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
            .collect()
    }

    /// The variables' current values, detached.
    pub fn values(&self) -> candle_core::Result<Weights> {
        self.vars
            .iter()
            .map(|(k, v)| Ok((k.clone(), v.as_tensor().detach().copy()?)))
            .collect()
    }

    /// One step on `loss` at learning rate `lr`.
    pub fn step(&mut self, loss: &Tensor, lr: f64) -> candle_core::Result<()> {
        let grads = loss.backward()?;
        self.step += 1;
        let (b1, b2) = self.betas;
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        for (name, var) in &self.vars {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((&self.m[name] * b1)? + (g * (1.0 - b1))?)?;
            let v = ((&self.v[name] * b2)? + (g.sqr()? * (1.0 - b2))?)?;
            let update = ((&m / c1)? / ((&v / c2)?.sqrt()? + self.eps)?)?;
            let decayed = (var.as_tensor().detach() * (1.0 - lr * self.weight_decay))?;
            var.set(&(decayed - (update * lr)?)?)?;
            self.m.insert(name.clone(), m);
            self.v.insert(name.clone(), v);
        }
        Ok(())
    }
}
