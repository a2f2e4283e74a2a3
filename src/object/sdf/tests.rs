//! The grid's storage against the node values it was given, and the coarse bound.
use super::storage::Block;
use super::*;

/// The blocked layout reads back the values it was given, node for node, and a cell
/// reads its eight nodes, on dims that are not multiples of the block (partial blocks
/// at every far face).
#[test]
fn blocks_hold_the_nodes_they_were_given() {
    let dims = [7, 5, 3];
    let linear: Vec<f32> = (0..dims.iter().product::<usize>())
        .map(|n| n as f32 * 0.5 - 20.0)
        .collect();
    let b = Blocks::new(dims, &linear);
    let at = |i: usize, j: usize, k: usize| linear[i + dims[0] * (j + dims[1] * k)] as f64;
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                assert_eq!(
                    b.data()[b.index(i, j, k)] as f64,
                    at(i, j, k),
                    "node ({i}, {j}, {k})"
                );
                if i + 1 < dims[0] && j + 1 < dims[1] && k + 1 < dims[2] {
                    let want = [
                        at(i, j, k),
                        at(i + 1, j, k),
                        at(i, j + 1, k),
                        at(i + 1, j + 1, k),
                        at(i, j, k + 1),
                        at(i + 1, j, k + 1),
                        at(i, j + 1, k + 1),
                        at(i + 1, j + 1, k + 1),
                    ];
                    assert_eq!(b.cell([i, j, k]), want, "cell ({i}, {j}, {k})");
                }
            }
        }
    }
    let g = SdfGrid::from_parts(
        Point3::origin(),
        0.001,
        dims,
        linear.clone(),
        SignStats::default(),
    )
    .unwrap();
    assert_eq!(g.values(), linear);
    assert_eq!(std::mem::align_of::<Block>(), 64);
    assert_eq!(std::mem::size_of::<Block>(), 64);
}

/// The coarse bound never exceeds the query, anywhere in or around the grid (dims not
/// multiples of the block, points past every face), and it is close: the field here is
/// 1-Lipschitz (a sphere's distance), so the bound is within a block's diagonal of it.
#[test]
fn coarse_bound_is_below_the_query_and_close_to_it() {
    let dims = [27, 19, 12];
    let voxel = 0.002;
    let centre = Vector3::new(0.026, 0.02, 0.01);
    let mut linear = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = Vector3::new(i as f64, j as f64, k as f64) * voxel;
                linear.push(((p - centre).norm() - 0.012) as f32);
            }
        }
    }
    let g =
        SdfGrid::from_parts(Point3::origin(), voxel, dims, linear, SignStats::default()).unwrap();
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let diagonal = 8.0 * voxel * 3f64.sqrt();
    for _ in 0..20_000 {
        let p = Point3::new(
            uniform() * 0.07 - 0.009,
            uniform() * 0.05 - 0.007,
            uniform() * 0.04 - 0.008,
        );
        let (d, bound) = (g.distance(&p), g.distance_lower_bound(&p));
        assert!(bound <= d, "bound {bound} above the query {d} at {p}");
        assert!(
            d - bound < diagonal + 1e-5,
            "bound {bound} too loose for {d} at {p}"
        );
    }
}
