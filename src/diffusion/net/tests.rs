//! The network against an f64 reference, finite differences and committed bits.
use super::*;
use sha2::{Digest, Sha256};

fn small() -> Architecture {
    Architecture {
        grasp_dim: 6,
        feature_dim: 10,
        time_dim: 8,
        cond_dim: 5,
        hidden: 12,
        blocks: 2,
    }
}

fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> Tensor {
    Tensor::matrix(
        rows,
        cols,
        (0..rows * cols).map(|_| normal(rng) as f32).collect(),
    )
}

/// Weights with nonzero biases (the initial ones are zero) and a batch, all from `seed`.
fn case(arch: &Architecture, n: usize, seed: u64) -> (Weights, [Tensor; 4]) {
    let mut w = initial_weights(arch, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
    for (k, t) in w.iter_mut() {
        if k.ends_with(".bias") {
            for v in &mut t.data {
                *v = 0.1 * normal(&mut rng) as f32;
            }
        }
    }
    let x = random(n, arch.grasp_dim, &mut rng);
    let times: Vec<f64> = (0..n).map(|i| (i * 37 % 1000) as f64).collect();
    let time = time_embedding(&times, arch.time_dim);
    let feature = random(n, arch.feature_dim, &mut rng);
    let noise = random(n, arch.grasp_dim, &mut rng);
    (w, [x, time, feature, noise])
}

/// The same network in f64 by plain loops, from the definition.
fn reference(
    arch: &Architecture,
    w: &Weights,
    x: &Tensor,
    time: &Tensor,
    feature: &Tensor,
) -> Vec<f64> {
    let lin = |name: &str, input: &[f64]| -> Vec<f64> {
        let (wt, b) = (weight(w, name), bias(w, name));
        let (o, i) = (wt.rows(), wt.cols());
        (0..o)
            .map(|j| {
                b.data[j] as f64
                    + (0..i)
                        .map(|k| wt.data[j * i + k] as f64 * input[k])
                        .sum::<f64>()
            })
            .collect()
    };
    let silu =
        |v: Vec<f64>| -> Vec<f64> { v.into_iter().map(|x| x / (1.0 + (-x).exp())).collect() };
    let row = |t: &Tensor, i: usize| -> Vec<f64> {
        t.data[i * t.cols()..(i + 1) * t.cols()]
            .iter()
            .map(|&v| v as f64)
            .collect()
    };
    let mut out = Vec::new();
    for i in 0..x.rows() {
        let cond = silu(add64(
            &lin("cond", &row(feature, i)),
            &lin("time", &row(time, i)),
        ));
        let mut input = row(x, i);
        input.extend(&cond);
        let mut h = lin("input", &input);
        for b in 0..arch.blocks {
            let a = lin(&format!("block{b}.a"), &silu(h.clone()));
            let c = lin(&format!("block{b}.c"), &cond);
            let r = lin(&format!("block{b}.b"), &silu(add64(&a, &c)));
            h = add64(&h, &r);
        }
        out.extend(lin("output", &silu(h)));
    }
    out
}

fn add64(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

#[test]
fn the_forward_pass_is_the_network_computed_in_f64() {
    let arch = small();
    let (w, [x, time, feature, _]) = case(&arch, 9, 1);
    let got = predict_noise(&arch, &w, &x, &time, &feature);
    let want = reference(&arch, &w, &x, &time, &feature);
    let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(scale > 0.1, "a test that computes something: {scale}");
    for (g, r) in got.data.iter().zip(&want) {
        assert!((*g as f64 - r).abs() < 1e-5 * scale, "{g} against {r}");
    }
}

#[test]
fn shared_conditioning_gives_the_bits_of_repeated_rows() {
    let arch = small();
    let (w, [x, time, feature, _]) = case(&arch, 5, 2);
    let one = |t: &Tensor| Tensor::matrix(1, t.cols(), t.data[..t.cols()].to_vec());
    let repeat = |t: &Tensor| Tensor::matrix(5, t.cols(), t.data[..t.cols()].repeat(5));
    let shared = predict_noise(&arch, &w, &x, &one(&time), &one(&feature));
    let full = predict_noise(&arch, &w, &x, &repeat(&time), &repeat(&feature));
    assert_eq!(shared, full);
    // The packed weights the sampler reads give the same bits.
    let packed = Denoiser::new(arch, w.clone()).predict_noise(&x, &one(&time), &one(&feature));
    assert_eq!(packed, shared);
    // And a grasp does not depend on the others in its batch.
    let first = predict_noise(
        &arch,
        &w,
        &Tensor::matrix(1, arch.grasp_dim, x.data[..arch.grasp_dim].to_vec()),
        &one(&time),
        &one(&feature),
    );
    assert_eq!(first.data, shared.data[..arch.grasp_dim]);
}

#[test]
fn the_gradients_are_the_loss_s_finite_differences() {
    let arch = small();
    let (w, [x, time, feature, noise]) = case(&arch, 7, 3);
    let (l0, grads) = loss_and_gradients(&arch, &w, &x, &time, &feature, &noise);
    assert!(l0 > 0.0);
    // The f64 loss of the f64 network, for central differences at f64 precision.
    let loss64 = |w: &Weights| -> f64 {
        let out = reference(&arch, w, &x, &time, &feature);
        out.iter()
            .zip(&noise.data)
            .map(|(o, e)| (o - *e as f64).powi(2))
            .sum::<f64>()
            / out.len() as f64
    };
    let mut checked = 0;
    for (name, g) in &grads {
        assert_eq!(g.shape, w[name].shape, "{name}");
        // A few entries of every tensor, spread over it.
        let n = g.data.len();
        for idx in [0, n / 3, n / 2, n - 1] {
            let h = 1e-3f32;
            let mut plus = w.clone();
            plus.get_mut(name).unwrap().data[idx] += h;
            let mut minus = w.clone();
            minus.get_mut(name).unwrap().data[idx] -= h;
            let step = plus[name].data[idx] as f64 - minus[name].data[idx] as f64;
            let fd = (loss64(&plus) - loss64(&minus)) / step;
            let got = g.data[idx] as f64;
            assert!(
                (got - fd).abs() <= 2e-4 * fd.abs().max(1e-2),
                "{name}[{idx}]: backprop {got}, finite difference {fd}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 4 * 2 * arch.layers().len());
}

#[test]
fn the_thread_count_does_not_change_a_training_step() {
    let arch = Architecture {
        grasp_dim: 62,
        feature_dim: 64,
        time_dim: 16,
        cond_dim: 32,
        hidden: 96,
        blocks: 2,
    };
    let (w, [x, time, feature, noise]) = case(&arch, 40, 4);
    let step = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let (l, g) = loss_and_gradients(&arch, &w, &x, &time, &feature, &noise);
                let mut adam = AdamW::new(w.clone());
                adam.step(&g, 1e-3);
                (l.to_bits(), bits(&adam.weights), bits(&g))
            })
    };
    let one = step(1);
    assert_eq!(one, step(2));
    assert_eq!(one, step(5));
    assert_ne!(one.1, bits(&w), "the step moved the weights");
}

fn bits(w: &Weights) -> Vec<u32> {
    w.values()
        .flat_map(|t| t.data.iter().map(|v| v.to_bits()))
        .collect()
}

fn sha(values: impl Iterator<Item = f32>) -> String {
    let mut h = Sha256::new();
    for v in values {
        h.update(v.to_le_bytes());
    }
    super::super::model::hex(&h.finalize())
}

/// The exact bits of a forward pass and of one training step, fixed here: a CPU, thread
/// count or build that computed any number differently fails this test.
#[test]
fn a_forward_pass_and_a_training_step_give_the_committed_bits() {
    let arch = Architecture {
        grasp_dim: 62,
        feature_dim: 64,
        time_dim: 16,
        cond_dim: 32,
        hidden: 64,
        blocks: 2,
    };
    let (w, [x, time, feature, noise]) = case(&arch, 24, 5);
    let out = predict_noise(&arch, &w, &x, &time, &feature);
    let (l, g) = loss_and_gradients(&arch, &w, &x, &time, &feature, &noise);
    let mut adam = AdamW::new(w);
    adam.step(&g, 1e-3);
    adam.step(&g, 2e-3);
    let weights = sha(adam.weights.values().flat_map(|t| t.data.iter().copied()));
    let moments = sha(adam.v.values().flat_map(|t| t.data.iter().copied()));
    assert_eq!(
        (sha(out.data.iter().copied()), l.to_bits(), weights, moments),
        (
            String::from("72bcc2f811730c2a34e692f001940eb6f685ccfe87599a119e9cf709655a3846"),
            0x3ff0_0728_1a13_a8b6u64,
            String::from("098001aaf2d0d8b30dd0b1d1cc4fd1da6d267811eae040bcc60a47668e539e33"),
            String::from("a63f457e04de7adaa16e8cd7360fd44dfb4e1c139afda264bc11547953404e2d")
        )
    );
}
