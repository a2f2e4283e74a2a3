//! The denoiser's matrix product, C = A · B in f32, in an order fixed in this source.
//!
//! Every element is `c[i][j] = (((0 + a[i][0]·b[0][j]) + a[i][1]·b[1][j]) + …)`: one f32
//! product and one f32 sum per k, in increasing k, each rounded (Rust neither reorders nor
//! fuses floating-point operations, and no code here picks kernels by CPU features). So the
//! blocked, vectorised product below gives exactly the bits of the naive triple loop
//! ([`matmul_naive`]) on every CPU, with any number of threads: the work is split by
//! blocks of output columns, each computed whole by one thread.
//!
//! The speed comes from register blocking: a micro-kernel keeps an `MR × NR` tile of C in
//! registers while it runs through k, reading A and B from panels packed contiguously; on
//! x86-64 it is written with SSE instructions (four lanes, part of the baseline target, so
//! nothing is chosen at run time), elsewhere in plain Rust with the same arithmetic.
use rayon::prelude::*;

/// A read-only matrix view: element (r, c) is `data[r * row_stride + c * col_stride]`, so a
/// transpose is a view with the strides swapped.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub row_stride: usize,
    pub col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows × cols` matrix.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> MatRef<'a> {
        assert_eq!(data.len(), rows * cols, "a {rows} × {cols} matrix");
        MatRef {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> MatRef<'a> {
        MatRef {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }

    #[inline]
    fn at(&self, r: usize, c: usize) -> f32 {
        self.data[r * self.row_stride + c * self.col_stride]
    }
}

/// Rows of the register tile.
const MR: usize = 4;
/// Columns of the register tile.
const NR: usize = 8;
/// Output columns a task computes (a multiple of `NR`).
const NC: usize = 128;
/// Copies of each number of A's panels: on x86-64 each is stored four times, so that the
/// kernel loads it as a register of four equal lanes (one load, no shuffle).
const A_COPIES: usize = if cfg!(target_arch = "x86_64") { 4 } else { 1 };

/// C = A · B, row-major `a.rows × b.cols`.
pub fn matmul(a: MatRef, b: MatRef) -> Vec<f32> {
    assert_eq!(a.cols, b.rows, "inner dimensions");
    run_blocks(a, b.cols, |j0, j1| {
        column_block(a, &pack_columns(b, j0, j1), j1 - j0)
    })
}

/// A right-hand factor B packed once for many products (the sampler's weights): its
/// columns in panels of `NR`, k-major, zero past the last column.
#[derive(Clone, Debug)]
pub struct Packed {
    k: usize,
    n: usize,
    panels: Vec<f32>,
}

impl Packed {
    /// `b` packed.
    pub fn new(b: MatRef) -> Packed {
        Packed {
            k: b.rows,
            n: b.cols,
            panels: pack_columns(b, 0, b.cols),
        }
    }
}

/// C = A · B with B packed: the same bits as [`matmul`].
pub fn matmul_packed(a: MatRef, b: &Packed) -> Vec<f32> {
    assert_eq!(a.cols, b.k, "inner dimensions");
    run_blocks(a, b.n, |j0, j1| {
        // Column blocks start at multiples of NC, a multiple of NR: whole panels.
        let panel = b.k * NR;
        let (p0, p1) = (j0 / NR, j1.div_ceil(NR));
        column_block(a, &b.panels[p0 * panel..p1 * panel], j1 - j0)
    })
}

/// Products of fewer multiply-adds than this run on the calling thread: handing them to
/// rayon's threads costs more than they do. (Where a block runs never changes its bits.)
const PARALLEL_FROM: usize = 1 << 20;

/// The `a.rows × n` product assembled from blocks of `NC` columns, each computed whole by
/// `block(j0, j1)` on one of rayon's threads.
fn run_blocks(a: MatRef, n: usize, block: impl Fn(usize, usize) -> Vec<f32> + Sync) -> Vec<f32> {
    let m = a.rows;
    let mut c = vec![0f32; m * n];
    if m == 0 || n == 0 {
        return c;
    }
    let one = |blk: usize| {
        let j0 = blk * NC;
        (j0, block(j0, (j0 + NC).min(n)))
    };
    let count = n.div_ceil(NC);
    let blocks: Vec<(usize, Vec<f32>)> = if m * n * a.cols < PARALLEL_FROM {
        (0..count).map(one).collect()
    } else {
        (0..count).into_par_iter().map(one).collect()
    };
    for (j0, block) in blocks {
        let w = block.len() / m;
        for i in 0..m {
            c[i * n + j0..i * n + j0 + w].copy_from_slice(&block[i * w..(i + 1) * w]);
        }
    }
    c
}

/// Columns `j0..j1` of `b` in panels of `NR`, k-major, zero beyond `j1`.
fn pack_columns(b: MatRef, j0: usize, j1: usize) -> Vec<f32> {
    let k = b.rows;
    let panels = (j1 - j0).div_ceil(NR);
    let mut bp = vec![0f32; panels * k * NR];
    for p in 0..panels {
        let dst = &mut bp[p * k * NR..(p + 1) * k * NR];
        for jj in 0..NR {
            let j = j0 + p * NR + jj;
            if j < j1 {
                for kk in 0..k {
                    dst[kk * NR + jj] = b.at(kk, j);
                }
            }
        }
    }
    bp
}

/// A times the `w` columns packed in `bp`, row-major `a.rows × w`.
fn column_block(a: MatRef, bp: &[f32], w: usize) -> Vec<f32> {
    let (m, k) = (a.rows, a.cols);
    let panels = w.div_ceil(NR);
    debug_assert_eq!(bp.len(), panels * k * NR);
    let mut out = vec![0f32; m * w];
    let mut ap = vec![0f32; k * MR * A_COPIES];
    for i0 in (0..m).step_by(MR) {
        let rows = MR.min(m - i0);
        // A's rows i0.. in a panel, k-major, each number A_COPIES times, zero beyond m.
        ap.fill(0.0);
        for ii in 0..rows {
            for kk in 0..k {
                let at = (kk * MR + ii) * A_COPIES;
                ap[at..at + A_COPIES].fill(a.at(i0 + ii, kk));
            }
        }
        for p in 0..panels {
            let tile = kernel(&ap, &bp[p * k * NR..(p + 1) * k * NR], k);
            let cols = NR.min(w - p * NR);
            for ii in 0..rows {
                let o = (i0 + ii) * w + p * NR;
                out[o..o + cols].copy_from_slice(&tile[ii][..cols]);
            }
        }
    }
    out
}

/// The MR × NR tile of a panel of A (k × MR, each number `A_COPIES` times) times a panel of
/// B (k × NR), summed in
/// increasing k from 0. On x86-64 by the SSE instructions every x86-64 CPU has (part of the
/// baseline target, so nothing is chosen at run time), four columns a register; elsewhere
/// by the same arithmetic in plain Rust. Each lane is one element's own product and sum:
/// the bits are the scalar loop's.
#[inline(always)]
fn kernel(ap: &[f32], bp: &[f32], k: usize) -> [[f32; NR]; MR] {
    assert!(
        ap.len() >= k * MR * A_COPIES && bp.len() >= k * NR,
        "packed panels"
    );
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{
            __m128, _mm_add_ps, _mm_loadu_ps, _mm_mul_ps, _mm_setzero_ps, _mm_storeu_ps,
        };
        const _: () = assert!(MR == 4 && NR == 8, "the SSE kernel is 4 × 8");
        let mut out = [[0f32; NR]; MR];
        // SAFETY: SSE is part of the x86-64 baseline; every load reads inside the panels
        // (checked above: k steps of MR · A_COPIES and NR numbers), every store inside `out`.
        unsafe {
            let zero = _mm_setzero_ps();
            let mut acc: [[__m128; 2]; MR] = [[zero; 2]; MR];
            let (pa, pb) = (ap.as_ptr(), bp.as_ptr());
            for kk in 0..k {
                let b0 = _mm_loadu_ps(pb.add(kk * NR));
                let b1 = _mm_loadu_ps(pb.add(kk * NR + 4));
                for (i, acc) in acc.iter_mut().enumerate() {
                    let a = _mm_loadu_ps(pa.add((kk * MR + i) * A_COPIES));
                    acc[0] = _mm_add_ps(acc[0], _mm_mul_ps(a, b0));
                    acc[1] = _mm_add_ps(acc[1], _mm_mul_ps(a, b1));
                }
            }
            for (o, acc) in out.iter_mut().zip(&acc) {
                _mm_storeu_ps(o.as_mut_ptr(), acc[0]);
                _mm_storeu_ps(o.as_mut_ptr().add(4), acc[1]);
            }
        }
        out
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut acc = [[0f32; NR]; MR];
        for (a, b) in ap
            .chunks_exact(MR * A_COPIES)
            .zip(bp.chunks_exact(NR))
            .take(k)
        {
            for i in 0..MR {
                for j in 0..NR {
                    acc[i][j] += a[i * A_COPIES] * b[j];
                }
            }
        }
        acc
    }
}

/// The same product by the plain triple loop: the definition [`matmul`] is tested against.
pub fn matmul_naive(a: MatRef, b: MatRef) -> Vec<f32> {
    assert_eq!(a.cols, b.rows, "inner dimensions");
    let mut c = vec![0f32; a.rows * b.cols];
    for i in 0..a.rows {
        for j in 0..b.cols {
            let mut s = 0f32;
            for kk in 0..a.cols {
                s += a.at(i, kk) * b.at(kk, j);
            }
            c[i * b.cols + j] = s;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect()
    }

    #[test]
    fn the_blocked_product_has_the_bits_of_the_naive_loop() {
        // Sizes around the tile and block edges, and transposed views.
        for &(m, k, n) in &[
            (1, 1, 1),
            (3, 5, 7),
            (4, 8, 8),
            (5, 9, 65),
            (17, 318, 130),
            (64, 33, 63),
            (2, 1024, 256),
        ] {
            let a = random(m * k, 1);
            let b = random(k * n, 2);
            let (am, bm) = (MatRef::new(&a, m, k), MatRef::new(&b, k, n));
            let want = matmul_naive(am, bm);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&matmul(am, bm)), bits(&want), "{m}×{k}×{n}");
            let packed = Packed::new(bm);
            assert_eq!(
                bits(&matmul_packed(am, &packed)),
                bits(&want),
                "{m}×{k}×{n} packed"
            );
            // The same numbers stored transposed.
            let at: Vec<f32> = (0..k * m).map(|x| a[(x % m) * k + x / m]).collect();
            let bt: Vec<f32> = (0..n * k).map(|x| b[(x % k) * n + x / k]).collect();
            let got = matmul(MatRef::new(&at, k, m).t(), MatRef::new(&bt, n, k).t());
            assert_eq!(bits(&got), bits(&want), "{m}×{k}×{n} transposed");
            // Within f32 rounding of the f64 product.
            for i in 0..m {
                for j in 0..n {
                    let exact: f64 = (0..k)
                        .map(|kk| a[i * k + kk] as f64 * b[kk * n + j] as f64)
                        .sum();
                    let scale: f64 = (0..k)
                        .map(|kk| (a[i * k + kk] as f64 * b[kk * n + j] as f64).abs())
                        .sum();
                    assert!(
                        (want[i * n + j] as f64 - exact).abs() <= 1.2e-7 * k as f64 * scale + 1e-30,
                        "{m}×{k}×{n} at ({i}, {j})"
                    );
                }
            }
        }
    }

    #[test]
    fn the_thread_count_does_not_change_a_bit() {
        let (m, k, n) = (37, 200, 300);
        let a = random(m * k, 3);
        let b = random(k * n, 4);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| matmul(MatRef::new(&a, m, k), MatRef::new(&b, k, n)))
        };
        let one = run(1);
        for threads in [2, 3, 7] {
            assert!(
                one.iter()
                    .zip(run(threads))
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{threads} threads"
            );
        }
    }
}

#[cfg(test)]
mod speed {
    use super::*;

    /// CPU time of this process's threads so far, seconds (Linux; 0 elsewhere), so that the
    /// throughput below does not depend on what else the machine runs.
    fn cpu_seconds() -> f64 {
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return 0.0;
        };
        tasks
            .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
            .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
            .sum::<f64>()
            / 1e9
    }

    /// Throughput of the shapes the denoiser multiplies, per second of wall time and of CPU
    /// time (`cargo test --release --lib gemm_speed -- --ignored --nocapture`).
    #[test]
    #[ignore]
    fn gemm_speed() {
        for &(m, k, n, label) in &[
            (32, 512, 512, "sample: block"),
            (256, 512, 512, "train: block forward"),
            (512, 256, 512, "train: block dW"),
            (256, 1024, 256, "train: cond forward"),
        ] {
            let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
            let w: Vec<f32> = (0..n * k).map(|i| (i % 5) as f32 * 0.1).collect();
            let flops = 2.0 * (m * n * k) as f64;
            let reps = (4e9 / flops).ceil() as usize;
            let (t, c) = (std::time::Instant::now(), cpu_seconds());
            for _ in 0..reps {
                std::hint::black_box(matmul(MatRef::new(&a, m, k), MatRef::new(&w, n, k).t()));
            }
            let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
            println!(
                "{label:24} {m}×{k}×{n}: {:.2} ms, {:.1} GFLOP/s, {:.1} GFLOP per CPU-second ({} threads)",
                wall / reps as f64 * 1e3,
                flops * reps as f64 / wall / 1e9,
                flops * reps as f64 / cpu / 1e9,
                rayon::current_num_threads()
            );
        }
    }
}
