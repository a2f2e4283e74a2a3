//! A uniform grid over fixed points (the object's surface samples) for sphere queries.
use nalgebra::Vector3;

/// Points binned into cubic cells (CSR layout: `start[c]..start[c + 1]` indexes
/// `order`). Built once per object; queries do not allocate.
#[derive(Clone, Debug)]
pub struct PointGrid {
    points: Vec<Vector3<f64>>,
    origin: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    order: Vec<u32>,
}

impl PointGrid {
    /// Bins `points` into cells of side `cell` metres (> 0).
    pub fn new(points: Vec<Vector3<f64>>, cell: f64) -> Self {
        assert!(cell > 0.0 && cell.is_finite(), "cell size must be positive");
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in &points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if points.is_empty() {
            lo = Vector3::zeros();
            hi = Vector3::zeros();
        }
        let dims = [0, 1, 2].map(|a| (((hi[a] - lo[a]) / cell).floor() as usize + 1).max(1));
        let mut grid = PointGrid {
            points,
            origin: lo,
            cell,
            dims,
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
            order: Vec::new(),
        };
        let cells: Vec<usize> = grid.points.iter().map(|p| grid.cell_of(p)).collect();
        for &c in &cells {
            grid.start[c + 1] += 1;
        }
        for c in 0..grid.start.len() - 1 {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        grid.order = vec![0; grid.points.len()];
        for (i, &c) in cells.iter().enumerate() {
            grid.order[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        grid
    }

    fn cell_of(&self, p: &Vector3<f64>) -> usize {
        let i = [0, 1, 2].map(|a| {
            (((p[a] - self.origin[a]) / self.cell).floor().max(0.0) as usize).min(self.dims[a] - 1)
        });
        i[0] + self.dims[0] * (i[1] + self.dims[1] * i[2])
    }

    /// The points, in input order.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Calls `f(index, point)` for every point of the cells overlapping the box
    /// `[lo, hi]` (a superset of the points inside it).
    #[inline]
    pub fn for_each_in_box(
        &self,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        mut f: impl FnMut(usize, &Vector3<f64>),
    ) {
        let mut a0 = [0usize; 3];
        let mut a1 = [0usize; 3];
        for a in 0..3 {
            let l = ((lo[a] - self.origin[a]) / self.cell).floor();
            let h = ((hi[a] - self.origin[a]) / self.cell).floor();
            if h < 0.0 || l > (self.dims[a] - 1) as f64 {
                return;
            }
            a0[a] = l.max(0.0) as usize;
            a1[a] = (h as usize).min(self.dims[a] - 1);
        }
        for k in a0[2]..=a1[2] {
            for j in a0[1]..=a1[1] {
                let row = self.dims[0] * (j + self.dims[1] * k);
                let (s, e) = (
                    self.start[row + a0[0]] as usize,
                    self.start[row + a1[0] + 1] as usize,
                );
                for &i in &self.order[s..e] {
                    f(i as usize, &self.points[i as usize]);
                }
            }
        }
    }
}
