//! Initialisation: BimanGrasp's mirrored convex-hull placement.
//!
//! 1. The object's convex hull (parry) is inflated radially by [`HULL_INFLATION`]
//!    (DexGraspNet's `v += 0.2 · v/‖v‖` about the object centre, then re-hulled).
//! 2. A point `p` is drawn on the inflated hull (area-weighted). Its inward direction
//!    `n` points from `p` to the closest point `c` of the original hull.
//! 3. The left palm faces the object: the approach direction `a` is drawn in a cone of
//!    half-angle [`CONE_HALF_ANGLE`] around `n` (angle uniform in [0, 30°], azimuth
//!    uniform), the palm's −y axis is set to `a`, the roll about `a` is uniform, and the
//!    palm origin ("wrist") is placed at `c − d·a` with `d ~ U[0.2, 0.3]` m, so the
//!    wrist is `d` from the object along the approach.
//! 4. The right hand uses the mirrored point `(−p.x, −p.y, p.z)` (rotation by π about the
//!    vertical z axis) with its own cone, roll and distance draws. The left hand takes
//!    whichever of the pair has `x ≤ 0`, so the left palm starts at `x < 0` and the
//!    right palm at `x > 0`; a pair whose wrists end up within [`SIDE_MARGIN`] of the
//!    x = 0 plane (or on the wrong side, after the cone tilt) is redrawn.
//! 5. Joints: a normal of σ = 0.1 × range around [`crate::hand::FLEXED_POSE`] (the mean
//!    clamped into the range), truncated to the joint range by rejection.
//! 6. Contacts: 4 distinct random indices into each hand's contact candidates.
//!
//! All draws come from the grasp's own random stream, in a fixed order.
use nalgebra::{Matrix3, Point3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;
use rand::Rng;

use crate::energy::{GraspState, CONTACTS_PER_HAND};
use crate::hand::{Bimanual, HandModel, HandPose, Side, FLEXED_POSE, NUM_JOINTS};
use crate::object::Mesh;

/// Radial inflation of the convex hull, metres (DexGraspNet / BimanGrasp: 0.2).
pub const HULL_INFLATION: f64 = 0.2;
/// Wrist distance from the object along the approach, metres: U[lower, upper].
pub const WRIST_DISTANCE: [f64; 2] = [0.2, 0.3];
/// Half-angle of the approach cone around the inward direction, radians (30°).
pub const CONE_HALF_ANGLE: f64 = std::f64::consts::PI / 6.0;
/// σ of the joint initialisation as a fraction of each joint's range.
pub const JOINT_JITTER: f64 = 0.1;

/// Smallest |x| of an initial wrist, metres: the left wrist starts at x ≤ −0.05, the
/// right at x ≥ 0.05 (placements are redrawn until they do).
pub const SIDE_MARGIN: f64 = 0.05;
/// Placement draws before the last one is taken as it is.
const MAX_PLACEMENT_TRIES: usize = 1000;

/// Errors of building the initialiser.
#[derive(Debug, thiserror::Error)]
pub enum InitError {
    /// The convex hull could not be built (too few or degenerate vertices).
    #[error("object {object:?}: convex hull failed: {reason}")]
    Hull {
        /// Object name.
        object: String,
        /// What went wrong.
        reason: String,
    },
}

/// The hull geometry one object's grasps are placed from (built once per object).
pub struct Initializer {
    hull: TriMesh,
    /// Inflated hull triangles and their cumulative areas (for area-weighted draws).
    inflated: Vec<[Point3<f64>; 3]>,
    cumulative_area: Vec<f64>,
    ranges: Bimanual<[[f64; 2]; NUM_JOINTS]>,
    candidates: Bimanual<usize>,
}

impl Initializer {
    /// The initialiser for `mesh` (object frame, centred) and both hands.
    pub fn new(
        mesh: &Mesh,
        name: &str,
        hands: Bimanual<&HandModel>,
    ) -> Result<Initializer, InitError> {
        let err = |reason: String| InitError::Hull {
            object: name.to_string(),
            reason,
        };
        if mesh.vertices.len() < 4 {
            return Err(err(format!("{} vertices", mesh.vertices.len())));
        }
        let (hv, hi) = parry3d_f64::transformation::convex_hull(&mesh.vertices);
        if hi.is_empty() {
            return Err(err("empty hull".into()));
        }
        let inflated_vertices: Vec<Point3<f64>> = hv
            .iter()
            .map(|v| {
                let r = v.coords.norm();
                if r > 0.0 {
                    Point3::from(v.coords * (1.0 + HULL_INFLATION / r))
                } else {
                    *v
                }
            })
            .collect();
        let (iv, ii) = parry3d_f64::transformation::convex_hull(&inflated_vertices);
        let hull = TriMesh::new(hv, hi).map_err(|e| err(format!("{e:?}")))?;
        let mut inflated = Vec::with_capacity(ii.len());
        let mut cumulative_area = Vec::with_capacity(ii.len());
        let mut total = 0.0;
        for f in &ii {
            let t = [iv[f[0] as usize], iv[f[1] as usize], iv[f[2] as usize]];
            total += 0.5 * (t[1] - t[0]).cross(&(t[2] - t[0])).norm();
            inflated.push(t);
            cumulative_area.push(total);
        }
        if !(total > 0.0) {
            return Err(err("inflated hull has no area".into()));
        }
        Ok(Initializer {
            hull,
            inflated,
            cumulative_area,
            ranges: hands.map(|h| h.joint_ranges()),
            candidates: hands.map(|h| h.contact_candidates().len()),
        })
    }

    /// A point on the inflated hull, area-weighted.
    fn sample_inflated(&self, rng: &mut impl Rng) -> Point3<f64> {
        let total = *self.cumulative_area.last().expect("non-empty");
        let x = rng.random::<f64>() * total;
        let f = self
            .cumulative_area
            .partition_point(|&c| c <= x)
            .min(self.inflated.len() - 1);
        let [a, b, c] = self.inflated[f];
        let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
        if u + v > 1.0 {
            u = 1.0 - u;
            v = 1.0 - v;
        }
        a + (b - a) * u + (c - a) * v
    }

    /// The wrist pose for the inflated-hull point `p`.
    fn place_palm(&self, p: Point3<f64>, rng: &mut impl Rng) -> (Vector3<f64>, Matrix3<f64>) {
        let c = self.hull.project_local_point(&p, false).point;
        let n = Unit::try_new(c - p, 1e-12).unwrap_or_else(|| Unit::new_normalize(-p.coords));
        // Approach direction a: tilt n by θ ∈ [0, 30°] about a random axis ⟂ n.
        let theta = rng.random::<f64>() * CONE_HALF_ANGLE;
        let azimuth = rng.random::<f64>() * std::f64::consts::TAU;
        let (e1, e2) = perpendicular_basis(&n);
        let axis = Unit::new_normalize(e1 * azimuth.cos() + e2 * azimuth.sin());
        let a = UnitQuaternion::from_axis_angle(&axis, theta) * n;
        // Palm frame: −y = a, z (toward the fingers) ⟂ a with a random roll.
        let roll = rng.random::<f64>() * std::f64::consts::TAU;
        let (f1, f2) = perpendicular_basis(&a);
        let y = -a.into_inner();
        let z = f1 * roll.cos() + f2 * roll.sin();
        let x = y.cross(&z);
        let rotation = Matrix3::from_columns(&[x, y, z]);
        let lo = WRIST_DISTANCE[0];
        let d = lo + (WRIST_DISTANCE[1] - lo) * rng.random::<f64>();
        (c.coords - a.into_inner() * d, rotation)
    }

    /// Joints around the flexed pose, truncated normal.
    fn sample_joints(&self, side: Side, rng: &mut impl Rng) -> [f64; NUM_JOINTS] {
        let mut q = [0.0; NUM_JOINTS];
        for (j, r) in self.ranges[side].iter().enumerate() {
            let [lo, hi] = *r;
            let mean = FLEXED_POSE[j].clamp(lo, hi);
            let sigma = JOINT_JITTER * (hi - lo);
            q[j] = mean;
            if sigma > 0.0 {
                for _ in 0..100 {
                    let v = mean + sigma * standard_normal(rng);
                    if (lo..=hi).contains(&v) {
                        q[j] = v;
                        break;
                    }
                }
            }
        }
        q
    }

    /// 4 distinct contact indices of `side`'s candidates.
    fn sample_contacts(&self, side: Side, rng: &mut impl Rng) -> [usize; CONTACTS_PER_HAND] {
        let n = self.candidates[side];
        let mut c = [0usize; CONTACTS_PER_HAND];
        for i in 0..CONTACTS_PER_HAND {
            c[i] = draw_distinct(n, &c[..i], rng);
        }
        c
    }

    /// One initial bimanual grasp from `rng` (see the module notes).
    pub fn sample(&self, rng: &mut impl Rng) -> GraspState {
        // Both wrists, redrawn until the left one is at x ≤ −SIDE_MARGIN and the right
        // one at x ≥ SIDE_MARGIN (points near the vertical axis would put both hands in
        // the same place).
        let mut wrists = [(Vector3::zeros(), Matrix3::identity()); 2];
        for _ in 0..MAX_PLACEMENT_TRIES {
            let p = self.sample_inflated(rng);
            let mirrored = Point3::new(-p.x, -p.y, p.z);
            let (pl, pr) = if p.x <= 0.0 {
                (p, mirrored)
            } else {
                (mirrored, p)
            };
            wrists = [self.place_palm(pl, rng), self.place_palm(pr, rng)];
            if wrists[0].0.x <= -SIDE_MARGIN && wrists[1].0.x >= SIDE_MARGIN {
                break;
            }
        }
        let mut poses = Bimanual::new(HandPose::default(), HandPose::default());
        let mut contacts = Bimanual::new([0; CONTACTS_PER_HAND], [0; CONTACTS_PER_HAND]);
        for (i, side) in Side::BOTH.into_iter().enumerate() {
            let (t, r) = wrists[i];
            let q = self.sample_joints(side, rng);
            poses[side] = HandPose::from_rotation(t, &r, q);
            contacts[side] = self.sample_contacts(side, rng);
        }
        GraspState::new(poses, contacts)
    }
}

/// Two unit vectors completing `n` to an orthonormal basis.
fn perpendicular_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.z.abs() < 0.9 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let e1 = n.cross(&helper).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// A standard normal draw (Box–Muller).
pub(crate) fn standard_normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniform index in `0..n` not in `taken` (`n` must exceed `taken.len()`).
pub(crate) fn draw_distinct(n: usize, taken: &[usize], rng: &mut impl Rng) -> usize {
    assert!(
        n > taken.len(),
        "{n} candidates cannot give {} distinct contacts",
        taken.len() + 1
    );
    loop {
        let i = rng.random_range(0..n);
        if !taken.contains(&i) {
            return i;
        }
    }
}
