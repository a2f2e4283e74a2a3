//! The triangle mesh type, its bounding box, and topology checks.
use nalgebra::{Point3, Vector3};

/// A triangle mesh: vertex positions (metres once prepared) and counter-clockwise
/// triangles (outward normal by the right-hand rule, for meshes that are oriented).
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Smallest corner.
    pub min: Point3<f64>,
    /// Largest corner.
    pub max: Point3<f64>,
}

impl Bounds {
    /// The box's centre.
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }
    /// Edge lengths.
    pub fn extent(&self) -> Vector3<f64> {
        self.max - self.min
    }
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        self.extent().norm()
    }
}

/// Edge statistics of a mesh: an edge used by one face is a boundary (a hole); by more than
/// two, non-manifold. A watertight mesh has neither.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Topology {
    /// Edges used by exactly one face.
    pub boundary_edges: usize,
    /// Edges used by three or more faces.
    pub non_manifold_edges: usize,
    /// Edges used twice in the same direction (neighbouring faces oriented inconsistently).
    pub misoriented_edges: usize,
}

impl Topology {
    /// No holes and no non-manifold edges.
    pub fn is_watertight(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0
    }
}

impl Mesh {
    /// A mesh from its parts (not validated: see [`crate::object::validate_mesh`]).
    pub fn new(vertices: Vec<Point3<f64>>, faces: Vec<[u32; 3]>) -> Self {
        Mesh { vertices, faces }
    }

    /// Bounding box of the vertices (of a non-empty mesh).
    pub fn bounds(&self) -> Bounds {
        let mut min = Point3::from([f64::INFINITY; 3]);
        let mut max = Point3::from([f64::NEG_INFINITY; 3]);
        for v in &self.vertices {
            for i in 0..3 {
                min[i] = min[i].min(v[i]);
                max[i] = max[i].max(v[i]);
            }
        }
        Bounds { min, max }
    }

    /// The three corners of face `f`.
    pub fn triangle(&self, f: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Cross product of the edges of face `f` (length = twice the area, direction = normal).
    pub fn face_cross(&self, f: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangle(f);
        (b - a).cross(&(c - a))
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| 0.5 * self.face_cross(f).norm())
            .sum()
    }

    /// Signed enclosed volume (positive for a closed, outward-oriented mesh).
    pub fn signed_volume(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// Applies `p ↦ scale · p + offset` to every vertex.
    pub fn transform(&mut self, scale: f64, offset: &Vector3<f64>) {
        for v in &mut self.vertices {
            *v = Point3::from(v.coords * scale + offset);
        }
    }

    /// Reverses the orientation of every face.
    pub fn flip(&mut self) {
        for f in &mut self.faces {
            f.swap(1, 2);
        }
    }

    /// Appends another mesh (indices shifted).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.faces
            .extend(other.faces.iter().map(|f| f.map(|i| i + base)));
    }

    /// Merges vertices at exactly the same position (STL files and generated meshes repeat
    /// them) and drops vertices no face uses.
    pub fn welded(&self) -> Mesh {
        let mut map = std::collections::HashMap::<[u64; 3], u32>::new();
        let mut vertices = Vec::new();
        let mut remap = vec![u32::MAX; self.vertices.len()];
        let mut used = vec![false; self.vertices.len()];
        for f in &self.faces {
            for &i in f {
                used[i as usize] = true;
            }
        }
        for (i, v) in self.vertices.iter().enumerate() {
            if !used[i] {
                continue;
            }
            // +0.0 and -0.0 are the same point.
            let key = [v.x + 0.0, v.y + 0.0, v.z + 0.0].map(f64::to_bits);
            remap[i] = *map.entry(key).or_insert_with(|| {
                vertices.push(*v);
                (vertices.len() - 1) as u32
            });
        }
        let faces = self
            .faces
            .iter()
            .map(|f| f.map(|i| remap[i as usize]))
            .collect();
        Mesh { vertices, faces }
    }

    /// Edge statistics (on the mesh as indexed: weld first for STL-like meshes).
    pub fn topology(&self) -> Topology {
        let mut edges = std::collections::HashMap::<(u32, u32), (u32, u32)>::new();
        for f in &self.faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                if a < b {
                    e.0 += 1;
                } else {
                    e.1 += 1;
                }
            }
        }
        let mut t = Topology::default();
        for &(fwd, back) in edges.values() {
            match fwd + back {
                1 => t.boundary_edges += 1,
                2 if fwd != 1 => t.misoriented_edges += 1,
                2 => {}
                _ => t.non_manifold_edges += 1,
            }
        }
        t
    }

    /// The mesh as a parry3d triangle mesh (for exact point projection).
    pub fn to_trimesh(&self) -> parry3d_f64::shape::TriMesh {
        parry3d_f64::shape::TriMesh::new(self.vertices.clone(), self.faces.clone())
            .expect("a validated mesh has at least one face")
    }
}
