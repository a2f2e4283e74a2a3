//! Exact references (point–mesh distance, generalised winding number) and a hierarchical
//! winding number used by the grid builder to settle ambiguous signs.
use super::mesh::Mesh;
use nalgebra::{Point3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;

/// Exact unsigned distance from `p` to the surface (parry3d point projection).
pub fn exact_distance(mesh: &TriMesh, p: &Point3<f64>) -> f64 {
    (mesh.project_local_point(p, false).point - p).norm()
}

/// Solid angle of triangle `abc` seen from `p`, divided by 4π (Van Oosterom–Strackee);
/// positive when `p` is behind the counter-clockwise face.
fn triangle_winding(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>, p: &Point3<f64>) -> f64 {
    let (a, b, c) = (a - p, b - p, c - p);
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c));
    let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    num.atan2(den) / (2.0 * std::f64::consts::PI)
}

/// Generalised winding number of the mesh at `p`, by brute force over all faces: 1 inside
/// a closed outward mesh, 0 outside, in between near holes.
pub fn winding_number(mesh: &Mesh, p: &Point3<f64>) -> f64 {
    (0..mesh.faces.len())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            triangle_winding(&a, &b, &c, p)
        })
        .sum()
}

/// A bounding-volume tree over the faces, each node carrying its area-weighted normal sum,
/// so that far clusters count as one dipole (Barill et al. 2018, first order).
pub(crate) struct WindingTree<'a> {
    mesh: &'a Mesh,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

struct Node {
    center: Point3<f64>,
    radius: f64,
    normal: Vector3<f64>,
    /// Children (internal node) or a range in `order` (leaf).
    kind: Kind,
}

enum Kind {
    Inner(u32, u32),
    Leaf(u32, u32),
}

/// A cluster is treated as a dipole beyond this many radii.
const BETA: f64 = 3.0;
const LEAF: usize = 8;

impl<'a> WindingTree<'a> {
    pub(crate) fn new(mesh: &'a Mesh) -> Self {
        let mut tree = WindingTree {
            mesh,
            order: (0..mesh.faces.len() as u32).collect(),
            nodes: Vec::new(),
        };
        let centroids: Vec<Point3<f64>> = (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                Point3::from((a.coords + b.coords + c.coords) / 3.0)
            })
            .collect();
        tree.build(0, mesh.faces.len(), &centroids);
        tree
    }

    fn build(&mut self, lo: usize, hi: usize, centroids: &[Point3<f64>]) -> u32 {
        let faces = &self.order[lo..hi];
        let mut normal = Vector3::zeros();
        let mut weighted = Vector3::zeros();
        let mut area = 0.0;
        for &f in faces {
            let n = 0.5 * self.mesh.face_cross(f as usize);
            normal += n;
            area += n.norm();
            weighted += n.norm() * centroids[f as usize].coords;
        }
        let center = if area > 0.0 {
            Point3::from(weighted / area)
        } else {
            centroids[faces[0] as usize]
        };
        let radius = faces
            .iter()
            .flat_map(|&f| self.mesh.triangle(f as usize))
            .map(|v| (v - center).norm())
            .fold(0.0, f64::max);
        let id = self.nodes.len() as u32;
        self.nodes.push(Node {
            center,
            radius,
            normal,
            kind: Kind::Leaf(lo as u32, hi as u32),
        });
        if hi - lo > LEAF {
            let (mut min, mut max) = (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            );
            for &f in &self.order[lo..hi] {
                let c = centroids[f as usize];
                min = min.inf(&c);
                max = max.sup(&c);
            }
            let axis = (max - min).imax();
            let mid = (lo + hi) / 2;
            self.order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| {
                centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
            });
            let left = self.build(lo, mid, centroids);
            let right = self.build(mid, hi, centroids);
            self.nodes[id as usize].kind = Kind::Inner(left, right);
        }
        id
    }

    /// Approximate winding number at `p` (exact near the surface, dipoles far away).
    pub(crate) fn winding_number(&self, p: &Point3<f64>) -> f64 {
        let mut stack = vec![0u32];
        let mut w = 0.0;
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            let r = node.center - p;
            let dist = r.norm();
            if dist > BETA * node.radius {
                w += node.normal.dot(&r) / (4.0 * std::f64::consts::PI * dist * dist * dist);
                continue;
            }
            match node.kind {
                Kind::Inner(a, b) => stack.extend([a, b]),
                Kind::Leaf(lo, hi) => {
                    for &f in &self.order[lo as usize..hi as usize] {
                        let [a, b, c] = self.mesh.triangle(f as usize);
                        w += triangle_winding(&a, &b, &c, p);
                    }
                }
            }
        }
        w
    }
}
