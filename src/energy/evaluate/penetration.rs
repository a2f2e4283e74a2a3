//! The penetration terms of the bimanual energy on the hands' collision primitives (and in
//! BimanGrasp's released point form): E_pen's search for each geom's depth in the object,
//! E_spen's and E_bimpen's geom pairs, and the deepest depths the validator compares with.
use super::{BimanualEnergy, EnergyScratch, GraspState, CULL_EPS};
use crate::hand::{
    field_depth, pair_distance, pieces_depth, Active, Bimanual, GeomShape, Side, NUM_LINKS,
    POSE_DIM,
};
use crate::object::ObjectField;
use crate::V3;
use nalgebra::Matrix3;

impl<F: ObjectField> BimanualEnergy<'_, F> {
    /// The deepest hand–object, self and inter-hand penetrations of `state` on the collision
    /// primitives, metres (0 when apart), whatever [`EnergyConfig::penetration`] says: what
    /// the simulator's penetration check measures, for comparing the two.
    pub fn deepest_penetrations(&self, state: &GraspState, s: &mut EnergyScratch) -> Depths {
        let mut out = Depths::default();
        self.place_hands(state, s);
        self.object_depths(s, 0.0, false, Some(&mut out.hand_object), f64::INFINITY);
        for (_, side) in self.sides() {
            self.self_overlap(side, s, 0.0, false, Some(&mut out.self_collision));
        }
        if self.active == Active::Both {
            self.inter_hand_overlap(s, 0.0, false, Some(&mut out.inter_hand));
        }
        out
    }

    /// The deepest hand–object depth of `state` on the primitives (as
    /// [`Self::deepest_penetrations`] measures it) and, for each active hand,
    /// −∂E_pen/∂(wrist translation) at weight 1: the sum of the object's outward normals at
    /// its geoms' deepest points, the direction that takes the hand out of the object
    /// fastest (zero when it is outside). One pass over the geoms gives both.
    pub fn way_out(&self, state: &GraspState, s: &mut EnergyScratch) -> (f64, Bimanual<V3>) {
        self.place_hands(state, s);
        for (_, side) in self.sides() {
            s.grad[side] = [0.0; POSE_DIM];
        }
        let mut deepest = 0.0;
        self.object_depths(s, 1.0, true, Some(&mut deepest), f64::INFINITY);
        let push = |side: Side| {
            if self.active.includes(side) {
                -V3::new(s.grad[side][0], s.grad[side][1], s.grad[side][2])
            } else {
                V3::zeros()
            }
        };
        (deepest, Bimanual::new(push(Side::Left), push(Side::Right)))
    }

    /// E_pen on the primitives: Σ over the geoms of both hands of their depth in the object
    /// ([`field_depth`]: r − d at the deepest core point), geoms whose bounding sphere
    /// cannot reach the object skipped. ∂E/∂x = −∇d(p*)ᵀ J(p*) at the deepest point p*
    /// (fixed on the link; the envelope theorem drops the search). With
    /// [`EnergyConfig::hand_in_object`] the hand's surface points inside the object are
    /// added as in the released form (that is where the uncertain margin of a fitted shape
    /// acts). `deepest` collects the largest primitive depth (and skips the points).
    /// Returns the sum and whether it is complete: the sum stops, partial, once it exceeds
    /// `stop_above`.
    pub(super) fn object_depths(
        &self,
        s: &mut EnergyScratch,
        w: f64,
        want: bool,
        mut deepest: Option<&mut f64>,
        stop_above: f64,
    ) -> (f64, bool) {
        let slack = self.field.cull_margin() + CULL_EPS;
        let queries = std::cell::Cell::new(0u64);
        let field = |p: &V3| {
            queries.set(queries.get() + 1);
            self.field.distance_gradient(p)
        };
        let (mut geoms, mut boxes) = (0u64, 0u64);
        let mut e = 0.0;
        for (_, side) in self.sides() {
            let hand = self.hands[side];
            for (k, geom) in hand.geoms().iter().enumerate() {
                let (_, r) = s.geom_sphere[side][k];
                if s.geom_dobj[side][k] - r > slack {
                    continue;
                }
                let placed = hand.placed_geom(&s.frames[side], k);
                let exact_box =
                    matches!(geom.shape, GeomShape::Box { .. }) && !self.pieces.is_empty();
                geoms += 1;
                boxes += exact_box as u64;
                let hit = if exact_box {
                    // A box within reach of the object is measured against the pieces
                    // exactly: a face slicing a thin piece overlaps it far more than its
                    // deepest point in the grid says, and the grid's search can miss it.
                    pieces_depth(&placed, self.pieces)
                } else {
                    let centre = if self.field.metric_inside() {
                        (s.geom_dobj[side][k], s.geom_gobj[side][k])
                    } else {
                        self.field.distance_gradient(&placed.centre)
                    };
                    field_depth(&placed, centre, &field, 0.0, slack)
                };
                let Some(hit) = hit else { continue };
                if hit.depth <= 0.0 {
                    continue;
                }
                e += hit.depth;
                if e > stop_above {
                    return (e, false);
                }
                if let Some(m) = deepest.as_deref_mut() {
                    *m = m.max(hit.depth);
                }
                if want {
                    hand.accumulate_point_gradient(
                        &s.frames[side],
                        geom.link,
                        &hit.point,
                        &(-w * hit.gradient),
                        &mut s.grad[side],
                    );
                }
            }
            if self.config.hand_in_object && deepest.is_none() {
                e += self.hand_in_object(side, s, w, want);
            }
        }
        if s.profile {
            s.timings.pen_queries += queries.get();
            s.timings.pen_geoms += geoms;
            s.timings.pen_boxes += boxes;
        }
        (e, true)
    }

    /// E_spen on the primitives for one hand: Σ max(0, −distance) over the geom pairs MuJoCo
    /// collides within the hand ([`HandModel::self_pairs`]).
    pub(super) fn self_overlap(
        &self,
        side: Side,
        s: &mut EnergyScratch,
        w: f64,
        want: bool,
        deepest: Option<&mut f64>,
    ) -> f64 {
        let hand = self.hands[side];
        let spheres = &s.geom_sphere[side];
        let mut e = 0.0;
        let mut worst = 0.0f64;
        for &[a, b] in hand.self_pairs() {
            let ((ca, ra), (cb, rb)) = (spheres[a], spheres[b]);
            let lim = ra + rb + CULL_EPS;
            if (ca - cb).norm_squared() >= lim * lim {
                continue;
            }
            let frames = &s.frames[side];
            let Some(c) = pair_distance(
                &hand.placed_geom(frames, a),
                &hand.placed_geom(frames, b),
                0.0,
            ) else {
                continue;
            };
            e -= c.distance;
            worst = worst.max(-c.distance);
            if want {
                let geoms = hand.geoms();
                hand.accumulate_point_gradient(
                    &s.frames[side],
                    geoms[a].link,
                    &c.point_a,
                    &(w * c.normal),
                    &mut s.grad[side],
                );
                hand.accumulate_point_gradient(
                    &s.frames[side],
                    geoms[b].link,
                    &c.point_b,
                    &(-w * c.normal),
                    &mut s.grad[side],
                );
            }
        }
        if let Some(m) = deepest {
            *m = m.max(worst);
        }
        e
    }

    /// E_bimpen on the primitives: Σ max(0, margin − distance) over all left × right geom
    /// pairs (the palms included), both poses get gradients.
    pub(super) fn inter_hand_overlap(
        &self,
        s: &mut EnergyScratch,
        w: f64,
        want: bool,
        deepest: Option<&mut f64>,
    ) -> f64 {
        let margin = self.config.bimpen_margin;
        let ((cl, rl), (cr, rr)) = (s.hand_sphere.left, s.hand_sphere.right);
        if (cl - cr).norm() > rl + rr + margin + CULL_EPS {
            return 0.0;
        }
        let (left, right) = (self.hands.left, self.hands.right);
        // The right geoms that can reach the left hand's sphere at all (in order, so the
        // sum is the same as over all of them).
        let mut near = [0usize; 64];
        let mut n_near = 0;
        for (b, (cb, rb)) in s.geom_sphere.right.iter().enumerate() {
            if (cb - cl).norm() <= rb + rl + margin + CULL_EPS {
                near[n_near] = b;
                n_near += 1;
            }
        }
        let mut e = 0.0;
        let mut worst = 0.0f64;
        for a in 0..left.geoms().len() {
            let (ca, ra) = s.geom_sphere.left[a];
            if (ca - cr).norm() > ra + rr + margin + CULL_EPS {
                continue;
            }
            for &b in &near[..n_near] {
                let (cb, rb) = s.geom_sphere.right[b];
                let lim = ra + rb + margin + CULL_EPS;
                if (ca - cb).norm_squared() >= lim * lim {
                    continue;
                }
                let pa = left.placed_geom(&s.frames.left, a);
                let pb = right.placed_geom(&s.frames.right, b);
                let Some(c) = pair_distance(&pa, &pb, margin) else {
                    continue;
                };
                e += margin - c.distance;
                worst = worst.max(-c.distance);
                if want {
                    left.accumulate_point_gradient(
                        &s.frames.left,
                        left.geoms()[a].link,
                        &c.point_a,
                        &(w * c.normal),
                        &mut s.grad.left,
                    );
                    right.accumulate_point_gradient(
                        &s.frames.right,
                        right.geoms()[b].link,
                        &c.point_b,
                        &(-w * c.normal),
                        &mut s.grad.right,
                    );
                }
            }
        }
        if let Some(m) = deepest {
            *m = m.max(worst);
        }
        e
    }

    /// E_pen: Σ max(0, −d_hand(p)) over object surface points p inside either hand.
    /// Per geom: skip it if it cannot reach the object surface (|d_obj| at its centre
    /// beyond its bounding radius, or for a capsule at its centre and both segment ends
    /// beyond radius + half length/2, by the 1-Lipschitz bound plus the field's margin);
    /// otherwise test the object points in its bounding sphere against that geom alone.
    /// A point's depth is the largest over the geoms that contain it (the hand is their
    /// union). Optionally adds hand surface points inside the object.
    pub(super) fn penetration(&self, s: &mut EnergyScratch, w: f64, want: bool) -> f64 {
        let mut e = 0.0;
        let margin = self.field.cull_margin() + CULL_EPS;
        let pts = self.object_points.points();
        for (_, side) in self.sides() {
            let hand = self.hands[side];
            s.generation = s.generation.wrapping_add(1);
            if s.generation == 0 {
                s.stamp.fill(0);
                s.generation = 1;
            }
            s.candidates.clear();
            let frames = &s.frames[side];
            let (stamp, cand, gen) = (&mut s.stamp, &mut s.candidates, s.generation);
            let (best_d, best_g, best_n) = (&mut s.best_d, &mut s.best_geom, &mut s.best_grad);
            for (k, geom) in hand.geoms().iter().enumerate() {
                let (c, r) = s.geom_sphere[side][k];
                let dc = s.geom_dobj[side][k].abs();
                if dc > r + margin {
                    continue;
                }
                let rot = frames.rotation(geom.link) * geom.rot;
                // Candidates: the object points in the cells overlapping the geom's world
                // box, kept if a cheap exact inside test passes; then the full distance.
                let mut visit = |i: usize, p: &V3| {
                    let (d, g) = hand.geom_signed_distance(frames, k, p);
                    if d >= 0.0 {
                        return;
                    }
                    if stamp[i] != gen {
                        stamp[i] = gen;
                        cand.push(i as u32);
                    } else if d >= best_d[i] {
                        return;
                    }
                    best_d[i] = d;
                    best_g[i] = k as u32;
                    best_n[i] = g;
                };
                self.object_points_in_geom(&geom.shape, &rot, (c, dc), margin, &mut visit);
            }
            for &i in s.candidates.iter() {
                let i = i as usize;
                e -= s.best_d[i];
                if want {
                    // E = −d(p) with p fixed in the world: ∂E/∂x = +(∇d)ᵀ J_link(p).
                    let link = hand.geoms()[s.best_geom[i] as usize].link;
                    hand.accumulate_point_gradient(
                        frames,
                        link,
                        &pts[i],
                        &(s.best_grad[i] * w),
                        &mut s.grad[side],
                    );
                }
            }
            if self.config.hand_in_object {
                e += self.hand_in_object(side, s, w, want);
            }
        }
        e
    }

    /// Calls `visit` on the object points inside a geom of `shape` at centre `c` with
    /// rotation `rot`, whose centre is `dc` from the object: for a capsule none when the
    /// object is out of reach of its centre and both segment ends too.
    fn object_points_in_geom(
        &self,
        shape: &GeomShape,
        rot: &Matrix3<f64>,
        (c, dc): (V3, f64),
        margin: f64,
        visit: &mut impl FnMut(usize, &V3),
    ) {
        match *shape {
            GeomShape::Capsule {
                radius,
                half_length,
            } => {
                let u: V3 = rot.column(2).into_owned();
                let reach = radius + 0.5 * half_length + margin;
                if dc > reach
                    && self.field.distance(&(c + u * half_length)).abs() > reach
                    && self.field.distance(&(c - u * half_length)).abs() > reach
                {
                    return;
                }
                let ext = u.abs() * half_length + V3::repeat(radius);
                let r2 = radius * radius;
                self.object_points
                    .for_each_in_box(&(c - ext), &(c + ext), |i, p| {
                        let v = p - c;
                        let t = u.dot(&v).clamp(-half_length, half_length);
                        if (v - u * t).norm_squared() < r2 {
                            visit(i, p);
                        }
                    });
            }
            GeomShape::Box { half } => {
                let ext = rot.abs() * half;
                self.object_points
                    .for_each_in_box(&(c - ext), &(c + ext), |i, p| {
                        let l = rot.tr_mul(&(p - c));
                        if l.x.abs() < half.x && l.y.abs() < half.y && l.z.abs() < half.z {
                            visit(i, p);
                        }
                    });
            }
            GeomShape::Sphere { radius } => {
                let r2 = radius * radius;
                self.object_points.for_each_in_box(
                    &(c - V3::repeat(radius)),
                    &(c + V3::repeat(radius)),
                    |i, p| {
                        if (p - c).norm_squared() < r2 {
                            visit(i, p);
                        }
                    },
                );
            }
        }
    }

    /// Σ max(0, −d_obj(p)) over the hand's surface points, skipping links none of whose
    /// geoms reaches into the object. With the uncertain margin k > 0
    /// ([`EnergyConfig::uncertain_margin`]) d_obj is the conservative d − k·σ, gradient
    /// ∇d − k∇σ, and the culling widens by k times the field's bound on σ (the geom test
    /// is a Lipschitz bound on d; d − kσ ≥ d − k·σ_max).
    pub(super) fn hand_in_object(
        &self,
        side: Side,
        s: &mut EnergyScratch,
        w: f64,
        want: bool,
    ) -> f64 {
        let hand = self.hands[side];
        let k = self.config.uncertain_margin;
        let mut margin = self.field.cull_margin() + CULL_EPS;
        let mut seen_std = 0.0;
        if k > 0.0 {
            margin += k * self.field.distance_std_bound();
            seen_std = self.field.observed_std();
        }
        let mut e = 0.0;
        for hp in &self.hand_points[side] {
            let near = hand.geoms().iter().enumerate().any(|(k, g)| {
                g.link == hp.link && s.geom_dobj[side][k] <= s.geom_sphere[side][k].1 + margin
            });
            if !near {
                continue;
            }
            let p = s.frames[side].point(hp.link, &hp.position);
            let (mut d, mut grad) = self.field.distance_gradient(&p);
            if k > 0.0 {
                if let Some((sd, gsd)) = self.field.distance_std_gradient(&p) {
                    let excess = sd - seen_std;
                    if excess > 0.0 {
                        d -= k * excess;
                        grad -= gsd * k;
                    }
                }
            }
            if d < 0.0 {
                e -= d;
                if want {
                    hand.accumulate_point_gradient(
                        &s.frames[side],
                        hp.link,
                        &p,
                        &(-w * grad),
                        &mut s.grad[side],
                    );
                }
            }
        }
        e
    }

    /// E_bimpen: Σ max(0, margin − d_B(p)) over surface points p of hand A against hand
    /// B, for (A, B) = (left, right) and (right, left). Both poses get gradients: p
    /// moves with A, the distance field with B.
    pub(super) fn inter_hand(&self, s: &mut EnergyScratch, w: f64, want: bool) -> f64 {
        let margin = self.config.bimpen_margin;
        let ((cl, rl), (cr, rr)) = (s.hand_sphere.left, s.hand_sphere.right);
        if (cl - cr).norm() > rl + rr + margin + CULL_EPS {
            return 0.0;
        }
        let mut e = 0.0;
        for a in Side::BOTH {
            let bs = a.other();
            let (hand_a, hand_b) = (self.hands[a], self.hands[bs]);
            let (cb, rb) = s.hand_sphere[bs];
            let reach = rb + margin + CULL_EPS;
            // Per link of A: the geoms of B whose bounding spheres meet one of its geoms'.
            let mut near = [0u64; NUM_LINKS];
            for (ga, &(ca, ra)) in hand_a.geoms().iter().zip(&s.geom_sphere[a]) {
                for (kb, &(c, r)) in s.geom_sphere[bs].iter().enumerate() {
                    let lim = ra + r + margin + CULL_EPS;
                    if (ca - c).norm_squared() < lim * lim {
                        near[ga.link] |= 1 << kb;
                    }
                }
            }
            for hp in self.hand_points[a].iter() {
                let mut mask = near[hp.link];
                if mask == 0 {
                    continue;
                }
                let p = s.frames[a].point(hp.link, &hp.position);
                if (p - cb).norm_squared() >= reach * reach {
                    continue;
                }
                // Distance to the union of the candidate geoms of B (the others are
                // farther than the margin: p lies inside one of A's bounding spheres).
                let (mut best, mut best_k, mut best_g) = (margin, usize::MAX, V3::zeros());
                while mask != 0 {
                    let kb = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (c, r) = s.geom_sphere[bs][kb];
                    let lim = best + r;
                    if lim <= 0.0 || (p - c).norm_squared() >= lim * lim {
                        continue;
                    }
                    let (d, g) = hand_b.geom_signed_distance(&s.frames[bs], kb, &p);
                    if d < best {
                        (best, best_k, best_g) = (d, kb, g);
                    }
                }
                if best_k == usize::MAX {
                    continue;
                }
                e += margin - best;
                if want {
                    hand_a.accumulate_point_gradient(
                        &s.frames[a],
                        hp.link,
                        &p,
                        &(-w * best_g),
                        &mut s.grad[a],
                    );
                    let link_b = hand_b.geoms()[best_k].link;
                    hand_b.accumulate_point_gradient(
                        &s.frames[bs],
                        link_b,
                        &p,
                        &(w * best_g),
                        &mut s.grad[bs],
                    );
                }
            }
        }
        e
    }
}

/// Deepest penetrations of one grasp on the collision primitives, metres (0 when apart):
/// [`BimanualEnergy::deepest_penetrations`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Depths {
    /// Deepest hand geom in the object.
    pub hand_object: f64,
    /// Deepest overlap of two geoms of one hand that MuJoCo collides.
    pub self_collision: f64,
    /// Deepest overlap of a left and a right geom.
    pub inter_hand: f64,
}
