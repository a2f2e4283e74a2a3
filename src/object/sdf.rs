//! A signed distance grid: exact unsigned distances at the nodes, signs robust to open scans,
//! trilinear interpolation. Positive outside, negative inside; gradient = outward normal.
//!
//! Signs, in three steps that also work for scans that are not watertight:
//! 1. every node takes the sign of (p − c)·n, with c its closest surface point and n the
//!    angle-weighted pseudo-normal of the face, edge or vertex c lies on;
//! 2. "outside" is flood-filled from the grid border through nodes farther than 1.5 voxels
//!    from the surface (it enters open cavities such as a cup's, not small scan holes);
//! 3. nodes where step 1 contradicts step 2, or a 6-neighbour that the surface cannot pass
//!    between (d_a + d_b > h), are settled by the generalised winding number (> ½ inside).
//!
//! On the 78 YCB scans step 3 touches at most a handful of nodes; on a mug with faces
//! deleted it repairs the flooded wall interior.
use super::mesh::Mesh;
use super::pseudo_normal::PseudoNormals;
use super::winding::WindingTree;
use nalgebra::{Point3, Vector3};
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use rayon::prelude::*;
use std::collections::VecDeque;

mod storage;

use storage::{nodes, Blocks, CoarseMin, COARSE_ROUNDING};

/// How the grid is laid out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SdfParams {
    /// Node spacing, metres (default 1 mm).
    pub voxel: f64,
    /// Margin around the bounding box covered by the grid, metres (default 2 cm; at least
    /// three voxels are always added).
    pub padding: f64,
    /// Upper bound on the node count; the voxel grows to respect it (default 2^24).
    pub max_nodes: usize,
}

impl Default for SdfParams {
    fn default() -> Self {
        SdfParams {
            voxel: 0.001,
            padding: 0.02,
            max_nodes: 1 << 24,
        }
    }
}

/// How the signs were settled, for reports and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct SignStats {
    /// Nodes whose sign came from the closest-point pseudo-normal alone.
    pub by_normal: usize,
    /// Nodes where normal, flood fill or a neighbour disagreed, settled by the winding number.
    pub by_winding: usize,
    /// Nodes reached by the outside flood fill.
    pub flooded: usize,
}

/// A regular grid of signed distances (f32 at the nodes).
///
/// Node (i, j, k) sits at `origin + voxel · (i, j, k)`. The values are stored in blocks of
/// 4 × 2 × 2 nodes (x, y, z), each one 64-byte cache line ([`Blocks`]): a query reads the
/// 2 × 2 × 2 nodes of its cell, which then span 2.8 lines on average instead of 4.25 with
/// rows stored x fastest, and the energy's queries are bound by those memory reads.
#[derive(Debug, Clone, PartialEq)]
pub struct SdfGrid {
    origin: Point3<f64>,
    voxel: f64,
    inv_voxel: f64,
    dims: [usize; 3],
    values: Blocks,
    /// The smallest node value of each coarse cell, for [`SdfGrid::distance_lower_bound`].
    coarse: CoarseMin,
    /// How the signs were settled when the grid was built.
    pub stats: SignStats,
}

/// Far nodes (flood-fill domain) are farther than this many voxels from the surface.
const FAR_VOXELS: f64 = 1.5;

impl SdfGrid {
    /// Number of nodes along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// Node spacing, metres.
    pub fn voxel(&self) -> f64 {
        self.voxel
    }
    /// Position of node (0, 0, 0).
    pub fn origin(&self) -> Point3<f64> {
        self.origin
    }
    /// The node values (x fastest, then y, then z).
    pub fn values(&self) -> Vec<f32> {
        let data = self.values.data();
        nodes(self.dims)
            .map(|[i, j, k]| data[self.values.index(i, j, k)])
            .collect()
    }
    /// Largest corner of the grid box.
    pub fn max_corner(&self) -> Point3<f64> {
        self.origin + Vector3::from(self.dims.map(|n| (n - 1) as f64)) * self.voxel
    }

    /// Assembles a grid from its parts (used by the cache reader).
    pub(crate) fn from_parts(
        origin: Point3<f64>,
        voxel: f64,
        dims: [usize; 3],
        values: Vec<f32>,
        stats: SignStats,
    ) -> Option<Self> {
        let ok = voxel > 0.0
            && voxel.is_finite()
            && dims.iter().all(|&n| n >= 2)
            && values.len() == dims.iter().product::<usize>();
        ok.then(|| SdfGrid::assemble(origin, voxel, dims, &values, stats))
    }

    fn assemble(
        origin: Point3<f64>,
        voxel: f64,
        dims: [usize; 3],
        values: &[f32],
        stats: SignStats,
    ) -> SdfGrid {
        SdfGrid {
            origin,
            voxel,
            inv_voxel: 1.0 / voxel,
            dims,
            values: Blocks::new(dims, values),
            coarse: CoarseMin::new(dims, values),
            stats,
        }
    }

    /// The cell of `p` clamped into the grid box (its lowest node) and the distance from
    /// `p` to the box along each axis.
    #[inline]
    fn locate(&self, p: &Point3<f64>) -> ([usize; 3], [f64; 3], [bool; 3], Vector3<f64>) {
        let mut cell = [0usize; 3];
        let mut t = [0.0f64; 3];
        let mut outside = Vector3::zeros();
        let mut clamped = [false; 3];
        for a in 0..3 {
            let u = (p[a] - self.origin[a]) * self.inv_voxel;
            let top = (self.dims[a] - 1) as f64;
            let uc = u.clamp(0.0, top);
            if uc != u {
                clamped[a] = true;
                outside[a] = (u - uc) * self.voxel;
            }
            let i = (uc as usize).min(self.dims[a] - 2);
            cell[a] = i;
            t[a] = uc - i as f64;
        }
        (cell, t, clamped, outside)
    }

    /// A lower bound on [`SdfGrid::distance`] at `p` from one read of a small table (the
    /// smallest node value of the 8 × 8 × 8-voxel block around `p`'s cell): the
    /// interpolant is a weighted mean of its cell's nodes, and past the box the distance to
    /// the box is added, as the query does. Lets callers skip the full query where they
    /// only need to know that `p` is far from the object.
    #[inline]
    pub fn distance_lower_bound(&self, p: &Point3<f64>) -> f64 {
        let (cell, _, clamped, outside) = self.locate(p);
        let below = self.coarse.min_around(cell) as f64 - COARSE_ROUNDING;
        if clamped.iter().any(|&c| c) {
            below + outside.norm()
        } else {
            below
        }
    }

    /// Signed distance at `p` (metres; positive outside) and its gradient (≈ unit outward
    /// normal: the exact derivative of the trilinear interpolant). Outside the grid box the
    /// value is the distance to the box plus the value at the clamped point, so it stays
    /// positive and grows away from the object. No allocation.
    #[inline]
    pub fn query(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let (value, grad, clamped, outside) = self.interpolate(p);
        extend_past_box(value, grad, clamped, &outside)
    }

    /// The trilinear interpolant at `p` clamped into the grid box and its exact gradient,
    /// with which axes were clamped and the offset from the clamped point to `p`: the
    /// shared core of [`SdfGrid::query`] and of fields that continue differently past the
    /// box (the GPIS grid's standard deviation stays constant there).
    #[inline]
    pub(crate) fn interpolate(
        &self,
        p: &Point3<f64>,
    ) -> (f64, Vector3<f64>, [bool; 3], Vector3<f64>) {
        let (cell, t, clamped, outside) = self.locate(p);
        let [c000, c100, c010, c110, c001, c101, c011, c111] = self.values.cell(cell);
        let [tx, ty, tz] = t;
        // Along x first, then y, then z.
        let c00 = c000 + tx * (c100 - c000);
        let c10 = c010 + tx * (c110 - c010);
        let c01 = c001 + tx * (c101 - c001);
        let c11 = c011 + tx * (c111 - c011);
        let c0 = c00 + ty * (c10 - c00);
        let c1 = c01 + ty * (c11 - c01);
        let value = c0 + tz * (c1 - c0);
        let dx0 = (c100 - c000) + ty * ((c110 - c010) - (c100 - c000));
        let dx1 = (c101 - c001) + ty * ((c111 - c011) - (c101 - c001));
        let gx = dx0 + tz * (dx1 - dx0);
        let gy = (c10 - c00) + tz * ((c11 - c01) - (c10 - c00));
        let gz = c1 - c0;
        (
            value,
            Vector3::new(gx, gy, gz) * self.inv_voxel,
            clamped,
            outside,
        )
    }

    /// Signed distance only (see [`SdfGrid::query`]).
    #[inline]
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.query(p).0
    }

    /// Builds the grid for `mesh` (see the module notes on signs). Uses all rayon threads.
    pub fn build(mesh: &Mesh, params: &SdfParams) -> SdfGrid {
        let (origin, h, dims) = layout(&mesh.bounds(), params);
        let node = |i: usize| node_position(origin, h, dims, i);
        // 1. Exact unsigned distance and the pseudo-normal sign at every node.
        let (dist, mut sign) = distances_and_normal_signs(mesh, &node, h, dims);
        // 2. Flood "outside" from the border through nodes far from the surface.
        let far = FAR_VOXELS * h;
        let flooded = flood_outside(&dist, dims, far);
        // 3. Where the pseudo-normal disagrees with the flood fill (far nodes) or with a
        //    neighbour it cannot be separated from by the surface (d_a + d_b > h), ask the
        //    winding number.
        let settled = settle_by_winding(mesh, &node, (&dist, &flooded, &mut sign), dims, (far, h));
        let total = dist.len();
        let stats = SignStats {
            by_normal: total - settled,
            by_winding: settled,
            flooded: flooded.iter().filter(|&&f| f).count(),
        };
        let values: Vec<f32> = dist
            .iter()
            .zip(&sign)
            .map(|(&d, &s)| (d * s as f64) as f32)
            .collect();
        SdfGrid::assemble(origin, h, dims, &values, stats)
    }
}

/// Step 1 of the build: each node's exact distance to the mesh and the sign of the
/// pseudo-normal at its closest point (`node(i)` the position of node i, `h` the voxel).
fn distances_and_normal_signs(
    mesh: &Mesh,
    node: &(impl Fn(usize) -> Point3<f64> + Sync),
    h: f64,
    dims: [usize; 3],
) -> (Vec<f64>, Vec<i8>) {
    let trimesh = mesh.to_trimesh();
    let normals = PseudoNormals::new(mesh);
    let total = dims.iter().product::<usize>();
    let mut dist = vec![0.0f64; total];
    let mut sign = vec![0i8; total];
    dist.par_chunks_mut(dims[0])
        .zip(sign.par_chunks_mut(dims[0]))
        .enumerate()
        .for_each(|(row, (d, s))| {
            let mut bound = f64::MAX;
            for x in 0..dims[0] {
                let p = node(row * dims[0] + x);
                // The previous node is one voxel away: the distance grows by at most h.
                let found = trimesh
                    .project_local_point_and_get_location_with_max_dist(&p, false, bound)
                    .or_else(|| {
                        trimesh.project_local_point_and_get_location_with_max_dist(
                            &p,
                            false,
                            f64::MAX,
                        )
                    });
                let (proj, (f, loc)) = found.expect("a mesh with faces has a closest point");
                d[x] = (proj.point - p).norm();
                s[x] = normals.sign(mesh, &p, &proj.point, f, &loc);
                bound = d[x] + h * 1.001 + 1e-12;
            }
        });
    (dist, sign)
}

/// Step 2 of the build: the nodes reached from the grid's border through nodes farther
/// than `far` from the surface.
fn flood_outside(dist: &[f64], dims: [usize; 3], far: f64) -> Vec<bool> {
    let total = dist.len();
    let mut flooded = vec![false; total];
    let mut queue = VecDeque::new();
    for i in 0..total {
        let (x, y, z) = (
            i % dims[0],
            (i / dims[0]) % dims[1],
            i / (dims[0] * dims[1]),
        );
        let border =
            x == 0 || y == 0 || z == 0 || x + 1 == dims[0] || y + 1 == dims[1] || z + 1 == dims[2];
        if border && dist[i] > far {
            flooded[i] = true;
            queue.push_back(i);
        }
    }
    while let Some(i) = queue.pop_front() {
        for j in neighbours(i, dims) {
            if j != usize::MAX && !flooded[j] && dist[j] > far {
                flooded[j] = true;
                queue.push_back(j);
            }
        }
    }
    flooded
}

/// The indices of node i's 6 neighbours in a grid of `dims` nodes (usize::MAX past the
/// border).
fn neighbours(i: usize, dims: [usize; 3]) -> [usize; 6] {
    let strides = [1isize, dims[0] as isize, (dims[0] * dims[1]) as isize];
    let c = [
        i % dims[0],
        (i / dims[0]) % dims[1],
        i / (dims[0] * dims[1]),
    ];
    let mut out = [usize::MAX; 6];
    for a in 0..3 {
        if c[a] > 0 {
            out[2 * a] = (i as isize - strides[a]) as usize;
        }
        if c[a] + 1 < dims[a] {
            out[2 * a + 1] = (i as isize + strides[a]) as usize;
        }
    }
    out
}

/// Step 3 of the build: the signs of the suspect nodes (a far node whose sign contradicts
/// the flood fill, or a node with a neighbour of the other sign the surface cannot pass
/// between) settled by the winding number. Returns how many were settled so.
fn settle_by_winding(
    mesh: &Mesh,
    node: &(impl Fn(usize) -> Point3<f64> + Sync),
    (dist, flooded, sign): (&[f64], &[bool], &mut [i8]),
    dims: [usize; 3],
    (far, h): (f64, f64),
) -> usize {
    let total = dist.len();
    let suspect: Vec<usize> = (0..total)
        .into_par_iter()
        .filter(|&i| {
            if dist[i] > far && (flooded[i] != (sign[i] > 0)) {
                return true;
            }
            neighbours(i, dims)
                .iter()
                .any(|&j| j != usize::MAX && sign[j] != sign[i] && dist[i] + dist[j] > h * 1.0001)
        })
        .collect();
    let tree = WindingTree::new(mesh);
    let settled: Vec<i8> = suspect
        .par_iter()
        .map(|&i| {
            if tree.winding_number(&node(i)) > 0.5 {
                -1
            } else {
                1
            }
        })
        .collect();
    for (&i, &s) in suspect.iter().zip(&settled) {
        sign[i] = s;
    }
    suspect.len()
}

/// The grid's layout over the box `b`: origin, voxel (grown until the node count fits
/// `max_nodes`) and node counts, the box centred in the grid with `padding` around it.
fn layout(b: &super::mesh::Bounds, params: &SdfParams) -> (Point3<f64>, f64, [usize; 3]) {
    let pad_of = |h: f64| params.padding.max(3.0 * h);
    let mut h = params.voxel;
    let count = |h: f64| {
        b.extent()
            .map(|e| ((e + 2.0 * pad_of(h)) / h).ceil() as usize + 1)
    };
    while count(h).iter().product::<usize>() > params.max_nodes {
        h *= 1.05;
    }
    let n = count(h);
    let dims = [n.x, n.y, n.z];
    let origin = b.center() - Vector3::from(dims.map(|k| (k - 1) as f64)) * h * 0.5;
    (origin, h, dims)
}

/// Position of node `i` (x fastest) of a grid laid out by [`layout`].
#[inline]
fn node_position(origin: Point3<f64>, h: f64, dims: [usize; 3], i: usize) -> Point3<f64> {
    let (x, y, z) = (
        i % dims[0],
        (i / dims[0]) % dims[1],
        i / (dims[0] * dims[1]),
    );
    origin + Vector3::new(x as f64, y as f64, z as f64) * h
}

impl SdfGrid {
    /// The grid of what MuJoCo collides: the object as the union of its convex `pieces`
    /// (closed outward hulls, [`super::ConvexDecomposition`]). Outside every piece the value
    /// is the exact distance to the nearest piece; inside, minus the depth in the piece it
    /// is deepest in (min over pieces of each piece's signed distance). That is the depth
    /// MuJoCo reports, since it collides a hand geom with each piece separately and the
    /// deepest pair wins. Inside a convex piece the distance to its boundary is the
    /// smallest distance to its face planes, so no projection is needed there.
    pub fn build_convex_union(pieces: &[Mesh], params: &SdfParams) -> SdfGrid {
        let mut all = Mesh::new(Vec::new(), Vec::new());
        for p in pieces {
            all.append(p);
        }
        let (origin, h, dims) = layout(&all.bounds(), params);
        // Per piece: its bounding box and face planes n·x ≤ c (unit outward n).
        let planes: Vec<(super::mesh::Bounds, Vec<(Vector3<f64>, f64)>)> = pieces
            .iter()
            .map(|m| {
                let pl = (0..m.faces.len())
                    .filter_map(|f| {
                        let n = m.face_cross(f);
                        let len = n.norm();
                        (len > 1e-18).then(|| {
                            let n = n / len;
                            (n, n.dot(&m.triangle(f)[0].coords))
                        })
                    })
                    .collect();
                (m.bounds(), pl)
            })
            .collect();
        let trimesh = all.to_trimesh();
        let total = dims.iter().product::<usize>();
        let mut values = vec![0.0f32; total];
        values
            .par_chunks_mut(dims[0])
            .enumerate()
            .for_each(|(row, out)| {
                // The previous node is one voxel away: its distance bounds this one's search.
                let mut bound = f64::MAX;
                for (x, v) in out.iter_mut().enumerate() {
                    let p = node_position(origin, h, dims, row * dims[0] + x);
                    let mut depth = 0.0f64;
                    for (b, pl) in &planes {
                        if (0..3).any(|a| p[a] < b.min[a] || p[a] > b.max[a]) {
                            continue;
                        }
                        let s = pl
                            .iter()
                            .map(|(n, c)| n.dot(&p.coords) - c)
                            .fold(f64::NEG_INFINITY, f64::max);
                        depth = depth.max(-s);
                    }
                    *v = if depth > 0.0 {
                        bound = f64::MAX;
                        -depth as f32
                    } else {
                        let proj = trimesh
                            .project_local_point_with_max_dist(&p, false, bound)
                            .unwrap_or_else(|| trimesh.project_local_point(&p, false));
                        let d = (proj.point - p).norm();
                        bound = d + h * 1.001 + 1e-12;
                        d as f32
                    };
                }
            });
        SdfGrid::assemble(origin, h, dims, &values, SignStats::default())
    }
}

/// A field read at the point clamped into its box, continued outside: `value` plus the
/// distance `|outside|` to the box, and the gradient with the clamped axes replaced by
/// the direction away from the box. So the field stays positive and grows away from the
/// object wherever it is queried (the grid and the GPIS alike).
#[inline]
pub(crate) fn extend_past_box(
    value: f64,
    mut grad: Vector3<f64>,
    clamped: [bool; 3],
    outside: &Vector3<f64>,
) -> (f64, Vector3<f64>) {
    if !(clamped[0] || clamped[1] || clamped[2]) {
        return (value, grad);
    }
    let e = outside.norm();
    for a in 0..3 {
        if clamped[a] {
            grad[a] = 0.0;
        }
    }
    (value + e, grad + outside / e)
}

#[cfg(test)]
mod tests;
