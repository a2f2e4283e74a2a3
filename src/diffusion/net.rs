//! The denoiser, its noise schedule and its optimiser, in our own f32 code.
//!
//! A residual MLP predicts the noise ε in a noisy normalised grasp x_t, given the diffusion
//! time t (sinusoidal embedding) and the object feature (basis point set): the feature and
//! the time are each projected to `cond` numbers, summed, and added into every residual
//! block. The forward pass, its gradients (written out layer by layer) and AdamW are plain
//! loops over f32 numbers whose order is fixed in the source: matrix products sum in
//! increasing k ([`super::gemm`]), SiLU's exponential and every other transcendental
//! function is [`super::detmath`]'s, and nothing picks code by the CPU's features. So the
//! same weights and inputs give the same bits on every x86-64 CPU and with any number of
//! threads. Every random number (initial weights, batches, times, noise) comes from our
//! ChaCha8 streams and the variables are kept in a map sorted by name: the same seed gives
//! the same weights.
use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::detmath;
use super::gemm::{matmul, matmul_packed, MatRef, Packed};

mod adamw;

pub use adamw::AdamW;

/// An f32 array with a shape, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl Tensor {
    /// `data` with `shape` (their sizes must agree).
    pub fn new(shape: Vec<usize>, data: Vec<f32>) -> Tensor {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "a tensor of shape {shape:?}"
        );
        Tensor { shape, data }
    }

    /// Zeros of `shape`.
    pub fn zeros(shape: Vec<usize>) -> Tensor {
        let n = shape.iter().product();
        Tensor::new(shape, vec![0.0; n])
    }

    /// A `rows × cols` matrix.
    pub fn matrix(rows: usize, cols: usize, data: Vec<f32>) -> Tensor {
        Tensor::new(vec![rows, cols], data)
    }

    /// The first dimension (1 for a scalar).
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(1)
    }

    /// Numbers per row.
    pub fn cols(&self) -> usize {
        self.shape.iter().skip(1).product()
    }

    fn view(&self) -> MatRef<'_> {
        MatRef::new(&self.data, self.rows(), self.cols())
    }
}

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
pub fn initial_weights(arch: &Architecture, seed: u64) -> Weights {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = Weights::new();
    for (name, inputs, outputs) in arch.layers() {
        let bound = 1.0 / (inputs as f64).sqrt() * if name == "output" { 0.1 } else { 1.0 };
        let values: Vec<f32> = (0..inputs * outputs)
            .map(|_| ((rng.random::<f64>() * 2.0 - 1.0) * bound) as f32)
            .collect();
        w.insert(
            format!("{name}.weight"),
            Tensor::matrix(outputs, inputs, values),
        );
        w.insert(format!("{name}.bias"), Tensor::zeros(vec![outputs]));
    }
    w
}

/// The sinusoidal embedding of diffusion times, `[n, dim]`.
pub fn time_embedding(times: &[f64], dim: usize) -> Tensor {
    let half = dim / 2;
    let ln_10000 = detmath::ln(10000.0);
    let freq: Vec<f64> = (0..half)
        .map(|j| detmath::exp(-ln_10000 * j as f64 / half as f64))
        .collect();
    let mut v = Vec::with_capacity(times.len() * dim);
    for &t in times {
        v.extend(freq.iter().map(|f| detmath::sin(t * f) as f32));
        v.extend(freq.iter().map(|f| detmath::cos(t * f) as f32));
        v.resize(v.len() + dim - 2 * half, 0.0);
    }
    Tensor::matrix(times.len(), dim, v)
}

fn weight<'a>(w: &'a Weights, name: &str) -> &'a Tensor {
    w.get(&format!("{name}.weight"))
        .unwrap_or_else(|| panic!("the weights have no layer {name}"))
}

fn bias<'a>(w: &'a Weights, name: &str) -> &'a Tensor {
    w.get(&format!("{name}.bias"))
        .unwrap_or_else(|| panic!("the weights have no layer {name}"))
}

/// The weights a forward pass reads, with each layer's Wᵀ packed for the product when
/// they are read many times (the sampler's).
#[derive(Clone, Copy)]
struct Net<'a> {
    w: &'a Weights,
    packed: Option<&'a BTreeMap<String, Packed>>,
}

/// x · Wᵀ + b of layer `name`, `[x.rows, outputs]`.
fn linear(net: Net, name: &str, x: MatRef) -> Vec<f32> {
    let b = bias(net.w, name);
    let mut y = match net.packed.and_then(|p| p.get(name)) {
        Some(p) => matmul_packed(x, p),
        None => matmul(x, weight(net.w, name).view().t()),
    };
    for row in y.chunks_exact_mut(b.data.len()) {
        for (v, b) in row.iter_mut().zip(&b.data) {
            *v += b;
        }
    }
    y
}

/// Elementwise work is split between threads in pieces of this many numbers, and only
/// when there are at least `PARALLEL_FROM` of them (each number is computed on its own, so
/// the split never changes a bit).
const CHUNK: usize = 4096;
const PARALLEL_FROM: usize = 8 * CHUNK;

/// `f(i, out)` for every piece of `out` of `CHUNK` numbers, `i` its first index.
fn elementwise(out: &mut [f32], f: impl Fn(usize, &mut [f32]) + Sync) {
    if out.len() < PARALLEL_FROM {
        for (c, o) in out.chunks_mut(CHUNK).enumerate() {
            f(c * CHUNK, o);
        }
    } else {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, o)| f(c * CHUNK, o));
    }
}

fn silu(x: &[f32]) -> Vec<f32> {
    let mut out = vec![0f32; x.len()];
    elementwise(&mut out, |at, o| {
        for (o, &x) in o.iter_mut().zip(&x[at..]) {
            *o = x * detmath::sigmoid(x);
        }
    });
    out
}

/// The gradient at the input of SiLU(x) from the gradient `g` at its output:
/// g · σ(x) (1 + x (1 − σ(x))).
fn silu_backward(x: &[f32], g: &[f32]) -> Vec<f32> {
    let mut out = vec![0f32; x.len()];
    elementwise(&mut out, |at, o| {
        for ((o, &x), &g) in o.iter_mut().zip(&x[at..]).zip(&g[at..]) {
            let s = detmath::sigmoid(x);
            *o = g * (s * (1.0 + x * (1.0 - s)));
        }
    });
    out
}

fn add(a: &[f32], b: &[f32]) -> Vec<f32> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// `a[i] + b[i mod b.len()]`: a matrix plus one row broadcast (or plus a matrix).
fn add_rows(a: &[f32], b: &[f32]) -> Vec<f32> {
    if a.len() == b.len() {
        return add(a, b);
    }
    a.chunks_exact(b.len())
        .flat_map(|row| row.iter().zip(b).map(|(x, y)| x + y))
        .collect()
}

/// Sum over the rows, in row order.
fn column_sums(v: &[f32], cols: usize) -> Vec<f32> {
    let mut s = vec![0f32; cols];
    for row in v.chunks_exact(cols) {
        for (s, x) in s.iter_mut().zip(row) {
            *s += x;
        }
    }
    s
}

/// What the forward pass keeps for the gradients.
struct Trace {
    /// Conditioning before and after SiLU (one row when shared by every grasp).
    cond_pre: Vec<f32>,
    cond: Vec<f32>,
    /// The input layer's input, [x, cond].
    input: Vec<f32>,
    /// The residual stream before each block and after the last.
    h: Vec<Vec<f32>>,
    /// Each block's a + c, before SiLU.
    u: Vec<Vec<f32>>,
    out: Vec<f32>,
}

/// The forward pass on `n` grasps `x`; `time` and `feature` have `n` rows, or one that every
/// grasp shares (then the conditioning is computed once: the same bits, as each row of a
/// product is computed on its own).
fn forward(arch: &Architecture, w: Net, x: &Tensor, time: &Tensor, feature: &Tensor) -> Trace {
    let n = x.rows();
    let cond_rows = time.rows();
    assert_eq!(x.cols(), arch.grasp_dim, "grasp numbers");
    assert_eq!(time.cols(), arch.time_dim, "time-embedding numbers");
    assert_eq!(feature.cols(), arch.feature_dim, "feature numbers");
    assert!(
        feature.rows() == cond_rows && (cond_rows == n || cond_rows == 1),
        "time and feature rows: one, or one a grasp"
    );
    let cond_pre = add(
        &linear(w, "cond", feature.view()),
        &linear(w, "time", time.view()),
    );
    let cond = silu(&cond_pre);
    let (g, c) = (arch.grasp_dim, arch.cond_dim);
    let mut input = Vec::with_capacity(n * (g + c));
    for i in 0..n {
        input.extend_from_slice(&x.data[i * g..(i + 1) * g]);
        let r = if cond_rows == 1 { 0 } else { i };
        input.extend_from_slice(&cond[r * c..(r + 1) * c]);
    }
    let mut h = vec![linear(w, "input", MatRef::new(&input, n, g + c))];
    let mut u = Vec::with_capacity(arch.blocks);
    let hidden = arch.hidden;
    let cond_view = MatRef::new(&cond, cond_rows, c);
    for b in 0..arch.blocks {
        let last = &h[b];
        let s1 = silu(last);
        let a = linear(w, &format!("block{b}.a"), MatRef::new(&s1, n, hidden));
        let cb = linear(w, &format!("block{b}.c"), cond_view);
        let ub = add_rows(&a, &cb);
        let s2 = silu(&ub);
        let next = add(
            last,
            &linear(w, &format!("block{b}.b"), MatRef::new(&s2, n, hidden)),
        );
        u.push(ub);
        h.push(next);
    }
    let s = silu(h.last().expect("the input layer's output"));
    let out = linear(w, "output", MatRef::new(&s, n, hidden));
    Trace {
        cond_pre,
        cond,
        input,
        h,
        u,
        out,
    }
}

/// ε̂(x_t, t, feature): `x` `[n, grasp_dim]`, `time` `[n, time_dim]`, `feature`
/// `[n, feature_dim]` (or one row of each, shared by all n grasps).
pub fn predict_noise(
    arch: &Architecture,
    w: &Weights,
    x: &Tensor,
    time: &Tensor,
    feature: &Tensor,
) -> Tensor {
    let net = Net { w, packed: None };
    Tensor::matrix(
        x.rows(),
        arch.grasp_dim,
        forward(arch, net, x, time, feature).out,
    )
}

/// A denoiser ready for many forward passes: its weights, each layer's matrix packed once
/// for the product. Its predictions are [`predict_noise`]'s, bit for bit.
pub struct Denoiser {
    pub arch: Architecture,
    weights: Weights,
    packed: BTreeMap<String, Packed>,
}

impl Denoiser {
    /// `weights` (every layer of `arch`) packed.
    pub fn new(arch: Architecture, weights: Weights) -> Denoiser {
        let packed = arch
            .layers()
            .into_iter()
            .map(|(name, _, _)| {
                let p = Packed::new(weight(&weights, &name).view().t());
                (name, p)
            })
            .collect();
        Denoiser {
            arch,
            weights,
            packed,
        }
    }

    /// The weights.
    pub fn weights(&self) -> &Weights {
        &self.weights
    }

    /// ε̂ as [`predict_noise`] gives it.
    pub fn predict_noise(&self, x: &Tensor, time: &Tensor, feature: &Tensor) -> Tensor {
        let net = Net {
            w: &self.weights,
            packed: Some(&self.packed),
        };
        Tensor::matrix(
            x.rows(),
            self.arch.grasp_dim,
            forward(&self.arch, net, x, time, feature).out,
        )
    }
}

/// The gradient of a layer's weight and bias from the gradient `dy` at its output and its
/// input `x` (`n` rows each).
fn layer_gradients(
    grads: &mut Weights,
    name: &str,
    dy: &[f32],
    x: &[f32],
    n: usize,
    inputs: usize,
) {
    let outputs = dy.len() / n;
    let dw = matmul(MatRef::new(dy, n, outputs).t(), MatRef::new(x, n, inputs));
    grads.insert(
        format!("{name}.weight"),
        Tensor::matrix(outputs, inputs, dw),
    );
    grads.insert(
        format!("{name}.bias"),
        Tensor::new(vec![outputs], column_sums(dy, outputs)),
    );
}

/// The gradient at a layer's input, dy · W.
fn input_gradient(w: &Weights, name: &str, dy: &[f32], n: usize) -> Vec<f32> {
    let wt = weight(w, name);
    matmul(MatRef::new(dy, n, wt.rows()), wt.view())
}

/// Every weight's gradient of a loss whose gradient at the output is `dout`, by the chain
/// rule through the layers of [`forward`] in reverse (time and feature one row a grasp).
fn backward(
    arch: &Architecture,
    w: &Weights,
    time: &Tensor,
    feature: &Tensor,
    t: &Trace,
    dout: &[f32],
) -> Weights {
    let n = time.rows();
    let (g, c, hidden) = (arch.grasp_dim, arch.cond_dim, arch.hidden);
    let mut grads = Weights::new();
    let h_last = t.h.last().expect("the input layer's output");
    layer_gradients(&mut grads, "output", dout, &silu(h_last), n, hidden);
    let mut dh = silu_backward(h_last, &input_gradient(w, "output", dout, n));
    let mut dcond = vec![0f32; n * c];
    for b in (0..arch.blocks).rev() {
        let (h_in, u) = (&t.h[b], &t.u[b]);
        // h_{b+1} = h_b + SiLU(u)·W_bᵀ + b_b, u = SiLU(h_b)·W_aᵀ + b_a + cond·W_cᵀ + b_c.
        let name = |l: &str| format!("block{b}.{l}");
        layer_gradients(&mut grads, &name("b"), &dh, &silu(u), n, hidden);
        let du = silu_backward(u, &input_gradient(w, &name("b"), &dh, n));
        layer_gradients(&mut grads, &name("a"), &du, &silu(h_in), n, hidden);
        layer_gradients(&mut grads, &name("c"), &du, &t.cond, n, c);
        dcond = add(&dcond, &input_gradient(w, &name("c"), &du, n));
        dh = add(
            &dh,
            &silu_backward(h_in, &input_gradient(w, &name("a"), &du, n)),
        );
    }
    layer_gradients(&mut grads, "input", &dh, &t.input, n, g + c);
    let din = input_gradient(w, "input", &dh, n);
    for (i, row) in din.chunks_exact(g + c).enumerate() {
        for (d, x) in dcond[i * c..(i + 1) * c].iter_mut().zip(&row[g..]) {
            *d += x;
        }
    }
    let dpre = silu_backward(&t.cond_pre, &dcond);
    layer_gradients(
        &mut grads,
        "cond",
        &dpre,
        &feature.data,
        n,
        arch.feature_dim,
    );
    layer_gradients(&mut grads, "time", &dpre, &time.data, n, arch.time_dim);
    grads
}

/// The mean squared error of ε̂ against `noise` (summed in f64, in order) and the
/// gradient at the output, 2 (ε̂ − noise) / N in f32.
fn mse(out: &[f32], noise: &[f32]) -> (f64, Vec<f32>) {
    assert_eq!(out.len(), noise.len());
    let count = out.len();
    let diff: Vec<f32> = out.iter().zip(noise).map(|(o, e)| o - e).collect();
    let loss = diff.iter().map(|&d| d as f64 * d as f64).sum::<f64>() / count as f64;
    let scale = (2.0 / count as f64) as f32;
    (loss, diff.iter().map(|d| d * scale).collect())
}

/// The ε-prediction loss of a batch (mean squared error over every number).
pub fn loss(
    arch: &Architecture,
    w: &Weights,
    x: &Tensor,
    time: &Tensor,
    feature: &Tensor,
    noise: &Tensor,
) -> f64 {
    let net = Net { w, packed: None };
    mse(&forward(arch, net, x, time, feature).out, &noise.data).0
}

/// The loss of a batch and its gradient for every weight (`time` and `feature` one row a
/// grasp).
pub fn loss_and_gradients(
    arch: &Architecture,
    w: &Weights,
    x: &Tensor,
    time: &Tensor,
    feature: &Tensor,
    noise: &Tensor,
) -> (f64, Weights) {
    assert_eq!(time.rows(), x.rows(), "one time a grasp");
    let trace = forward(arch, Net { w, packed: None }, x, time, feature);
    let (l, dout) = mse(&trace.out, &noise.data);
    (l, backward(arch, w, time, feature, &trace, &dout))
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
            let c =
                detmath::cos((t / self.steps as f64 + 0.008) / 1.008 * std::f64::consts::PI / 2.0);
            c * c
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
    (-2.0 * detmath::ln(u1)).sqrt() * detmath::cos(2.0 * std::f64::consts::PI * u2)
}

#[cfg(test)]
mod tests;
