//! The grid's storage: node values in cache-line blocks, and the coarse minimum that bounds
//! the distance cheaply.
/// One storage block of [`Blocks`]: 4 × 2 × 2 node values, x fastest, on one cache line.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub(super) struct Block(pub(super) [f32; 16]);

/// Node values in blocks of 4 × 2 × 2 (x, y, z), the blocks x fastest, then y, then z.
/// Node (i, j, k) is value `(i & 3) | (j & 1) << 2 | (k & 1) << 3` of block
/// `(i >> 2, j >> 1, k >> 1)`. The blocks past the last node hold zeros, never read.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Blocks {
    pub(super) blocks: Vec<Block>,
    /// Blocks along x, and blocks along x times along y.
    pub(super) stride: [usize; 2],
}

impl Blocks {
    /// `values` of a grid with `dims` nodes, x fastest.
    pub(super) fn new(dims: [usize; 3], values: &[f32]) -> Blocks {
        let nb = [
            dims[0].div_ceil(4),
            dims[1].div_ceil(2),
            dims[2].div_ceil(2),
        ];
        let mut b = Blocks {
            blocks: vec![Block([0.0; 16]); nb[0] * nb[1] * nb[2]],
            stride: [nb[0], nb[0] * nb[1]],
        };
        for ([i, j, k], &v) in nodes(dims).zip(values) {
            let at = b.index(i, j, k);
            b.data_mut()[at] = v;
        }
        b
    }

    /// The flat position of node (i, j, k) in [`Blocks::data`].
    #[inline]
    pub(super) fn index(&self, i: usize, j: usize, k: usize) -> usize {
        16 * ((i >> 2) + self.stride[0] * (j >> 1) + self.stride[1] * (k >> 1))
            + ((i & 3) | (j & 1) << 2 | (k & 1) << 3)
    }

    /// The eight node values of cell `c` (its nodes c + (x, y, z), x, y, z ∈ {0, 1}), in
    /// the order 000, 100, 010, 110, 001, 101, 011, 111.
    #[inline]
    pub(super) fn cell(&self, c: [usize; 3]) -> [f64; 8] {
        let v = self.data();
        let [i, j, k] = c;
        // index() is a sum of independent x, y and z parts; each axis's part for node
        // + 1 is its part for the node plus a step (to the next lane, or to the next
        // block's first lane).
        let x0 = ((i >> 2) << 4) | (i & 3);
        let x1 = x0 + if i & 3 == 3 { 13 } else { 1 };
        let y0 = 16 * self.stride[0] * (j >> 1) + ((j & 1) << 2);
        let y1 = y0
            + if j & 1 == 1 {
                16 * self.stride[0] - 4
            } else {
                4
            };
        let z0 = 16 * self.stride[1] * (k >> 1) + ((k & 1) << 3);
        let z1 = z0
            + if k & 1 == 1 {
                16 * self.stride[1] - 8
            } else {
                8
            };
        // Every step is positive, so x1 + y1 + z1 is the largest of the eight positions:
        // one bounds check for all of them.
        assert!(x1 + y1 + z1 < v.len(), "cell {c:?} outside the grid");
        // SAFETY: each position is at most x1 + y1 + z1, checked above.
        let at = |x: usize, y: usize, z: usize| unsafe { *v.get_unchecked(x + y + z) } as f64;
        [
            at(x0, y0, z0),
            at(x1, y0, z0),
            at(x0, y1, z0),
            at(x1, y1, z0),
            at(x0, y0, z1),
            at(x1, y0, z1),
            at(x0, y1, z1),
            at(x1, y1, z1),
        ]
    }

    #[inline]
    pub(super) fn data(&self) -> &[f32] {
        // SAFETY: a Block is 16 f32 with no padding (repr(C), 64 bytes, align 64).
        unsafe {
            std::slice::from_raw_parts(self.blocks.as_ptr().cast::<f32>(), 16 * self.blocks.len())
        }
    }

    pub(super) fn data_mut(&mut self) -> &mut [f32] {
        // SAFETY: as in `data`.
        unsafe {
            std::slice::from_raw_parts_mut(
                self.blocks.as_mut_ptr().cast::<f32>(),
                16 * self.blocks.len(),
            )
        }
    }
}

/// Cells of [`CoarseMin`] are 2^COARSE_SHIFT voxels wide.
pub(super) const COARSE_SHIFT: usize = 3;

/// Subtracted from [`CoarseMin`]'s bound, metres: far more than the rounding of the
/// interpolation in f64 (which can dip an ulp below its smallest node), far less than
/// any distance a caller culls at.
pub(super) const COARSE_ROUNDING: f64 = 1e-6;

/// The smallest node value over each block of 8 × 8 × 8 cells (its 9 × 9 × 9 nodes, so a
/// block's minimum bounds the interpolant in every cell of the block). 1/512 of the grid:
/// a few kB to a few hundred, in cache where the grid is not.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CoarseMin {
    pub(super) min: Vec<f32>,
    pub(super) dims: [usize; 2],
}

impl CoarseMin {
    pub(super) fn new(dims: [usize; 3], values: &[f32]) -> CoarseMin {
        // Cells run 0..dims − 1 along each axis, blocks over cells.
        let nb = dims.map(|n| (n - 1).div_ceil(1 << COARSE_SHIFT));
        let mut min = vec![f32::INFINITY; nb[0] * nb[1] * nb[2]];
        for ([i, j, k], &v) in nodes(dims).zip(values) {
            // A node belongs to the blocks of the cells it is a corner of: on a block's
            // face it belongs to both sides.
            for bk in blocks_of(k, dims[2]) {
                for bj in blocks_of(j, dims[1]) {
                    for bi in blocks_of(i, dims[0]) {
                        let m = &mut min[bi + nb[0] * (bj + nb[1] * bk)];
                        *m = m.min(v);
                    }
                }
            }
        }
        CoarseMin {
            min,
            dims: [nb[0], nb[1]],
        }
    }

    /// The bound for the cell whose lowest node is `c`.
    #[inline]
    pub(super) fn min_around(&self, c: [usize; 3]) -> f32 {
        let [bi, bj, bk] = c.map(|x| x >> COARSE_SHIFT);
        self.min[bi + self.dims[0] * (bj + self.dims[1] * bk)]
    }
}

/// The node indices of a grid with `dims` nodes, x fastest, then y, then z (the order of
/// [`SdfGrid::values`] and of the cache file).
pub(super) fn nodes(dims: [usize; 3]) -> impl Iterator<Item = [usize; 3]> {
    (0..dims[2])
        .flat_map(move |k| (0..dims[1]).flat_map(move |j| (0..dims[0]).map(move |i| [i, j, k])))
}

/// The blocks whose cells have node `i` (of `nodes` along an axis) as a corner: those of
/// cells i − 1 and i, where they exist.
fn blocks_of(i: usize, nodes: usize) -> std::ops::RangeInclusive<usize> {
    let first = if i > 0 { (i - 1) >> COARSE_SHIFT } else { 0 };
    let last = if i + 1 < nodes {
        i >> COARSE_SHIFT
    } else {
        (i - 1) >> COARSE_SHIFT
    };
    first..=last
}
