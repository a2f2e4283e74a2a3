//! Points fixed on the hand: contact candidates, self-penetration keypoints, surface
//! samples. All positions and normals are in the frame of their link.
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::distance::shape_distance;
use super::{link_index, GeomShape, HandModel, LinkFrames, Side, POSE_DIM};

/// A point fixed on a link, with an outward unit normal (both in the link frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandPoint {
    /// Link index ([`super::LINK_NAMES`] order).
    pub link: usize,
    /// Position in the link frame, metres.
    pub position: Vector3<f64>,
    /// Outward unit normal of the hand surface at the point, in the link frame.
    pub normal: Vector3<f64>,
}

/// A self-penetration keypoint: a sphere fixed on a link (link frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Link index.
    pub link: usize,
    /// Centre in the link frame, metres.
    pub position: Vector3<f64>,
    /// Radius, metres. Two keypoints on different links penetrate when closer than the
    /// sum of their radii.
    pub radius: f64,
}

/// Radius of every self-penetration keypoint, metres. Pairs are penalised below
/// 2 × 0.01 = 0.02 m, BimanGrasp's Σ max(0, 0.02 − ‖k_i − k_j‖).
pub const SELF_PENETRATION_RADIUS: f64 = 0.01;

/// Links that carry contact candidates: the proximal, middle and distal phalanges of
/// the four fingers and the thumb's middle and distal phalanges (14 links).
const CONTACT_LINKS: [&str; 14] = [
    "ffproximal",
    "ffmiddle",
    "ffdistal", //
    "mfproximal",
    "mfmiddle",
    "mfdistal", //
    "rfproximal",
    "rfmiddle",
    "rfdistal", //
    "lfproximal",
    "lfmiddle",
    "lfdistal", //
    "thmiddle",
    "thdistal",
];

/// Half-angle (rad) of the palmar strip on which contact candidates lie, either side of
/// the palmar direction.
const CANDIDATE_HALF_ANGLE: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// Self-penetration keypoints of the right hand (link name, position in the link frame);
/// the left hand uses the mirror image (x → −x). 19 points: 4 on the palm, one on each
/// proximal, middle and distal phalanx of the fingers and the thumb.
const KEYPOINTS_RIGHT: [(&str, [f64; 3]); 19] = [
    ("palm", [-0.012, -0.006, 0.03]),
    ("palm", [0.01, -0.006, 0.03]),
    ("palm", [-0.012, -0.006, 0.062]),
    ("palm", [0.01, -0.006, 0.062]),
    ("ffproximal", [0.0, 0.0, 0.022]),
    ("ffmiddle", [0.0, 0.0, 0.0125]),
    ("ffdistal", [0.0, 0.0, 0.018]),
    ("mfproximal", [0.0, 0.0, 0.022]),
    ("mfmiddle", [0.0, 0.0, 0.0125]),
    ("mfdistal", [0.0, 0.0, 0.018]),
    ("rfproximal", [0.0, 0.0, 0.022]),
    ("rfmiddle", [0.0, 0.0, 0.0125]),
    ("rfdistal", [0.0, 0.0, 0.018]),
    ("lfproximal", [0.0, 0.0, 0.022]),
    ("lfmiddle", [0.0, 0.0, 0.0125]),
    ("lfdistal", [0.0, 0.0, 0.018]),
    ("thproximal", [0.0, 0.0, 0.02]),
    ("thmiddle", [0.0, 0.0, 0.016]),
    ("thdistal", [0.0, 0.0, 0.018]),
];

/// Seed of [`HandModel::surface_points`] (fixed: the samples are part of the model).
const SURFACE_SEED: u64 = 0x5348_4144_4f57; // "SHADOW"

fn link(name: &str) -> Result<usize, String> {
    link_index(name).ok_or_else(|| format!("unknown link {name}"))
}

/// See [`HandModel::contact_candidates`].
pub(crate) fn build_contact_candidates(hand: &HandModel) -> Result<Vec<HandPoint>, String> {
    let mut out = Vec::with_capacity(CONTACT_LINKS.len() * 10);
    for name in CONTACT_LINKS {
        let l = link(name)?;
        let j = hand.links[l]
            .joint
            .ok_or_else(|| format!("{name} has no joint"))?;
        let a = hand.joints[j].axis;
        let d = a.cross(&Vector3::z());
        if d.norm() < 1e-6 {
            return Err(format!("the joint of {name} is parallel to its z axis"));
        }
        let d = d.normalize();
        let capsules: Vec<_> = hand
            .geoms
            .iter()
            .filter(|g| g.link == l && matches!(g.shape, GeomShape::Capsule { .. }))
            .collect();
        let [geom] = capsules.as_slice() else {
            return Err(format!(
                "{name} must have exactly one capsule geom, has {}",
                capsules.len()
            ));
        };
        let GeomShape::Capsule {
            radius,
            half_length,
        } = geom.shape
        else {
            unreachable!()
        };
        // Capsule axis, oriented toward the fingertip (the link's +z); MuJoCo may point
        // the geom frame's z either way along the segment.
        let mut u: Vector3<f64> = geom.rot.column(2).into_owned();
        if u.z < 0.0 {
            u = -u;
        }
        // Palmar direction made perpendicular to the capsule axis.
        let d = (d - u * u.dot(&d)).normalize();
        // Lateral direction; flipped on the left hand so that its candidate k is the
        // mirror image of the right hand's candidate k.
        let e = if hand.side == Side::Left {
            d.cross(&u)
        } else {
            u.cross(&d)
        };
        let fingertip = !hand.links.iter().any(|k| k.parent == Some(l));
        let heights = [0.1, 0.3, 0.5, 0.7, 0.9];
        for (row, h) in heights.iter().enumerate() {
            for side in [-1.0, 1.0] {
                let phi = side * CANDIDATE_HALF_ANGLE;
                let radial = d * phi.cos() + e * phi.sin();
                let (centre, normal) = if fingertip && row == heights.len() - 1 {
                    let n = (radial + u).normalize();
                    (geom.pos + u * half_length, n)
                } else {
                    (geom.pos + u * ((2.0 * h - 1.0) * half_length), radial)
                };
                out.push(HandPoint {
                    link: l,
                    position: centre + normal * radius,
                    normal,
                });
            }
        }
    }
    Ok(out)
}

pub(crate) fn build_keypoints(hand: &HandModel) -> Result<Vec<Keypoint>, String> {
    let mirror = hand.side == Side::Left;
    KEYPOINTS_RIGHT
        .iter()
        .map(|(name, p)| {
            let x = if mirror { -p[0] } else { p[0] };
            Ok(Keypoint {
                link: link(name)?,
                position: Vector3::new(x, p[1], p[2]),
                radius: SELF_PENETRATION_RADIUS,
            })
        })
        .collect()
}

fn unit_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let s = (1.0 - z * z).sqrt();
    Vector3::new(s * phi.cos(), s * phi.sin(), z)
}

/// A uniform sample on the surface of `shape` in its own frame: (position, normal).
fn sample_shape(shape: &GeomShape, rng: &mut ChaCha8Rng) -> (Vector3<f64>, Vector3<f64>) {
    match *shape {
        GeomShape::Sphere { radius } => {
            let n = unit_vector(rng);
            (n * radius, n)
        }
        GeomShape::Capsule {
            radius,
            half_length,
        } => {
            let side = 4.0 * half_length;
            let caps = 4.0 * radius;
            if rng.random_range(0.0..side + caps) < side {
                let z = rng.random_range(-half_length..half_length);
                let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let n = Vector3::new(phi.cos(), phi.sin(), 0.0);
                (n * radius + Vector3::z() * z, n)
            } else {
                let n = unit_vector(rng);
                let c = if n.z >= 0.0 {
                    half_length
                } else {
                    -half_length
                };
                (n * radius + Vector3::z() * c, n)
            }
        }
        GeomShape::Box { half } => {
            let areas = [half.y * half.z, half.z * half.x, half.x * half.y];
            let mut pick = rng.random_range(0.0..areas.iter().sum::<f64>());
            let mut axis = 2;
            for (k, a) in areas.iter().enumerate() {
                if pick < *a {
                    axis = k;
                    break;
                }
                pick -= a;
            }
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let mut p = Vector3::zeros();
            for k in 0..3 {
                p[k] = if k == axis {
                    sign * half[k]
                } else {
                    rng.random_range(-half[k]..half[k])
                };
            }
            let mut n = Vector3::zeros();
            n[axis] = sign;
            (p, n)
        }
    }
}

impl HandModel {
    /// Contact candidates: 10 points on the palmar side of the capsule of each of 14
    /// links (first, middle, ring and little finger proximal/middle/distal phalanges,
    /// thumb middle and distal phalanges). The palmar direction of a link is
    /// `d = normalize(a × z)`, with `a` its own joint axis and `z` the link's z axis
    /// (toward the fingertip): the direction in which flexing that joint moves the link.
    /// For the finger phalanges (axis +x) and the thumb's distal phalanx (THJ1, axis +x)
    /// it is −y of the link frame; for the thumb's middle phalanx (THJ2, axis −y) it is
    /// −x; the left hand's mirrored axes give the mirrored
    /// directions. Points: at 5 heights along the capsule core × 2 angles (±30° about d);
    /// on a fingertip link (no child) the top row moves onto the tip cap (45° up from the
    /// side), so that the pads of the fingertips are candidates.
    ///
    /// 140 points in total, ordered by link (in the order above), then by height from
    /// the joint, then by angle. Candidate `k` of the left hand is the mirror image of
    /// candidate `k` of the right hand. Deterministic (no randomness).
    pub fn contact_candidates(&self) -> &[HandPoint] {
        &self.contact_candidates
    }

    /// The 19 self-penetration keypoints (radius [`SELF_PENETRATION_RADIUS`] each).
    pub fn penetration_keypoints(&self) -> &[Keypoint] {
        &self.keypoints
    }

    /// `n` points sampled uniformly by area on the collision geoms (deterministic: fixed
    /// seed), skipping points buried inside another geom of the same link. Normals are
    /// the outward normals of the sampled geom.
    pub fn surface_points(&self, n: usize) -> Vec<HandPoint> {
        let mut rng = ChaCha8Rng::seed_from_u64(SURFACE_SEED);
        let areas: Vec<f64> = self.geoms.iter().map(|g| g.shape.area()).collect();
        let total: f64 = areas.iter().sum();
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let mut pick = rng.random_range(0.0..total);
            let mut g = areas.len() - 1;
            for (k, a) in areas.iter().enumerate() {
                if pick < *a {
                    g = k;
                    break;
                }
                pick -= a;
            }
            let geom = &self.geoms[g];
            let (p, nrm) = sample_shape(&geom.shape, &mut rng);
            let position = geom.rot * p + geom.pos;
            let buried = self.geoms.iter().enumerate().any(|(k, other)| {
                k != g
                    && other.link == geom.link
                    && shape_distance(&other.shape, &other.rot, &(position - other.pos)) < -1e-9
            });
            if !buried {
                out.push(HandPoint {
                    link: geom.link,
                    position,
                    normal: geom.rot * nrm,
                });
            }
        }
        out
    }

    /// BimanGrasp's self-penetration energy Σ max(0, r_i + r_j − ‖k_i − k_j‖) over pairs
    /// of keypoints on different links, in metres, for the pose of `frames`. If `grad`
    /// is given, `∂E/∂x` (31) is added to it.
    pub fn self_penetration(
        &self,
        frames: &LinkFrames,
        mut grad: Option<&mut [f64; POSE_DIM]>,
    ) -> f64 {
        let kp = &self.keypoints;
        let mut world = [Vector3::zeros(); KEYPOINTS_RIGHT.len()];
        for (w, k) in world.iter_mut().zip(kp) {
            *w = frames.point(k.link, &k.position);
        }
        let mut e = 0.0;
        for i in 0..kp.len() {
            for j in i + 1..kp.len() {
                if kp[i].link == kp[j].link {
                    continue;
                }
                let diff = world[i] - world[j];
                let dist = diff.norm();
                let reach = kp[i].radius + kp[j].radius;
                if dist >= reach {
                    continue;
                }
                e += reach - dist;
                if let Some(g) = grad.as_deref_mut() {
                    if dist > 1e-12 {
                        let dir = diff / dist;
                        self.accumulate_point_gradient(frames, kp[i].link, &world[i], &(-dir), g);
                        self.accumulate_point_gradient(frames, kp[j].link, &world[j], &dir, g);
                    }
                }
            }
        }
        e
    }
}

#[allow(dead_code)]
fn _assert_send_sync() {
    fn check<T: Send + Sync>() {}
    check::<HandModel>();
    check::<LinkFrames>();
}
