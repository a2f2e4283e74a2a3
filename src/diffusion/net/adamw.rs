//! AdamW, the denoiser's optimiser.
use rayon::prelude::*;

use super::{Tensor, Weights, CHUNK};

/// Adam with decoupled weight decay, written out so that its state (the moments and the
/// step) can be checkpointed and a resumed training gives the same weights. Each number is
/// updated on its own in f32, so splitting the work between threads changes nothing.
pub struct AdamW {
    /// The variables, by name.
    pub weights: Weights,
    /// First moments.
    pub m: Weights,
    /// Second moments.
    pub v: Weights,
    /// Steps taken.
    pub step: u64,
    /// β₁, β₂, ε, weight decay.
    pub betas: (f64, f64),
    pub eps: f64,
    pub weight_decay: f64,
}

impl AdamW {
    /// Fresh moments for `weights`.
    pub fn new(weights: Weights) -> AdamW {
        let zeros = |w: &Weights| -> Weights {
            w.iter()
                .map(|(k, t)| (k.clone(), Tensor::zeros(t.shape.clone())))
                .collect()
        };
        AdamW {
            m: zeros(&weights),
            v: zeros(&weights),
            weights,
            step: 0,
            betas: (0.9, 0.999),
            eps: 1e-8,
            weight_decay: 1e-4,
        }
    }

    /// One step along `grads` (one tensor per variable) at learning rate `lr`.
    pub fn step(&mut self, grads: &Weights, lr: f64) {
        self.step += 1;
        let (b1, b2) = self.betas;
        let c1 = (1.0 - b1.powi(self.step as i32)) as f32;
        let c2 = (1.0 - b2.powi(self.step as i32)) as f32;
        let (b1f, b2f) = (b1 as f32, b2 as f32);
        let (a1, a2) = ((1.0 - b1) as f32, (1.0 - b2) as f32);
        let eps = self.eps as f32;
        let decay = (1.0 - lr * self.weight_decay) as f32;
        let lr = lr as f32;
        for (name, w) in self.weights.iter_mut() {
            let g = &grads
                .get(name)
                .unwrap_or_else(|| panic!("no gradient for {name}"))
                .data;
            let m = &mut self.m.get_mut(name).expect("a moment a variable").data;
            let v = &mut self.v.get_mut(name).expect("a moment a variable").data;
            assert_eq!(g.len(), w.data.len(), "{name}: gradient size");
            w.data
                .par_chunks_mut(CHUNK)
                .zip(m.par_chunks_mut(CHUNK))
                .zip(v.par_chunks_mut(CHUNK))
                .zip(g.par_chunks(CHUNK))
                .for_each(|(((w, m), v), g)| {
                    for i in 0..w.len() {
                        m[i] = m[i] * b1f + g[i] * a1;
                        v[i] = v[i] * b2f + g[i] * g[i] * a2;
                        let update = (m[i] / c1) / ((v[i] / c2).sqrt() + eps);
                        w[i] = w[i] * decay - update * lr;
                    }
                });
        }
    }
}
