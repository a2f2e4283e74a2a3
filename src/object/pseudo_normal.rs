//! Angle-weighted pseudo-normals (Bærentzen & Aanæs 2005): the sign of (p − c)·n at the
//! closest point c is the sign of the distance for a closed, consistently oriented mesh.
use super::mesh::Mesh;
use nalgebra::{Point3, Vector3};
use parry3d_f64::shape::TrianglePointLocation;
use std::collections::HashMap;

/// Per-face, per-edge and per-vertex outward directions.
pub(crate) struct PseudoNormals {
    face: Vec<Vector3<f64>>,
    /// Edge k of face [a, b, c] in parry's order: 0 = ab, 1 = bc, 2 = ac.
    edge: Vec<[Vector3<f64>; 3]>,
    vertex: Vec<Vector3<f64>>,
}

fn edge_key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

const EDGES: [(usize, usize); 3] = [(0, 1), (1, 2), (0, 2)];

impl PseudoNormals {
    pub(crate) fn new(mesh: &Mesh) -> Self {
        let face: Vec<Vector3<f64>> = (0..mesh.faces.len())
            .map(|f| {
                mesh.face_cross(f)
                    .try_normalize(0.0)
                    .unwrap_or_else(Vector3::zeros)
            })
            .collect();
        let mut vertex = vec![Vector3::zeros(); mesh.vertices.len()];
        let mut edges = HashMap::<(u32, u32), Vector3<f64>>::new();
        for (f, idx) in mesh.faces.iter().enumerate() {
            let p = mesh.triangle(f);
            for k in 0..3 {
                let (u, v) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                let angle = u.angle(&v);
                if angle.is_finite() {
                    vertex[idx[k] as usize] += angle * face[f];
                }
            }
            for (i, j) in EDGES {
                *edges
                    .entry(edge_key(idx[i], idx[j]))
                    .or_insert_with(Vector3::zeros) += face[f];
            }
        }
        let edge = mesh
            .faces
            .iter()
            .map(|idx| EDGES.map(|(i, j)| edges[&edge_key(idx[i], idx[j])]))
            .collect();
        PseudoNormals { face, edge, vertex }
    }

    /// The outward direction at the closest point of face `f` at `location`.
    pub(crate) fn at(&self, mesh: &Mesh, f: u32, location: &TrianglePointLocation) -> Vector3<f64> {
        match *location {
            TrianglePointLocation::OnVertex(i) => {
                self.vertex[mesh.faces[f as usize][i as usize] as usize]
            }
            TrianglePointLocation::OnEdge(i, _) => self.edge[f as usize][i as usize],
            _ => self.face[f as usize],
        }
    }

    /// +1 outside, −1 inside, from the closest point `c` on face `f`.
    pub(crate) fn sign(
        &self,
        mesh: &Mesh,
        p: &Point3<f64>,
        c: &Point3<f64>,
        f: u32,
        location: &TrianglePointLocation,
    ) -> i8 {
        if (p - c).dot(&self.at(mesh, f, location)) < 0.0 {
            -1
        } else {
            1
        }
    }
}
