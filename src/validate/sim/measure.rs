//! What the validator measures: penetration at the grasp pose and its gates, the object's
//! motion and contacts, the convex force-closure metric and the least friction closing the
//! grasp, and the failure pattern of a failed grasp.
use mujoco_rs::prelude::*;

use super::*;

impl Validator {
    /// The first penetration gate the grasp pose fails, in the order hand–object,
    /// inter-hand, self.
    pub(super) fn gate(&self, p: &PenetrationDepths) -> Option<Gate> {
        let cfg = &self.config.penetration;
        if p.hand_object > cfg.gate {
            Some(Gate::HandObject)
        } else if cfg.inter_hand_gate.is_some_and(|t| p.inter_hand > t) {
            Some(Gate::InterHand)
        } else if cfg.self_gate.is_some_and(|t| p.self_collision > t) {
            Some(Gate::SelfCollision)
        } else {
            None
        }
    }

    /// The deepest hand–object, self and inter-hand penetrations of `grasp` at its pose, as
    /// [`Validator::validate`] measures them before any step (for comparing with the
    /// energy's own measure).
    pub fn penetration_at(
        &self,
        grasp: &GraspPoses,
        ws: &mut Workspace,
    ) -> Result<PenetrationDepths, ValidateError> {
        self.check_grasp(grasp)?;
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        Ok(self.penetration(grasp, &joints, &mut ws.data[0]))
    }

    /// Deepest penetrations at the grasp pose, from MuJoCo's contacts (hand–object, self)
    /// and from pairwise geom distances (hand–hand, which also covers the two palms that
    /// MuJoCo does not collide with each other).
    pub(super) fn penetration(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
    ) -> PenetrationDepths {
        self.place(grasp, joints, data);
        let mut p = PenetrationDepths::default();
        for c in data.contact() {
            let (a, b) = (
                self.owner[c.geom[0] as usize],
                self.owner[c.geom[1] as usize],
            );
            let depth = (-c.dist).max(0.0);
            match (a, b) {
                (Owner::Object, Owner::Hand(_)) | (Owner::Hand(_), Owner::Object) => {
                    p.hand_object = p.hand_object.max(depth);
                    p.contacts += 1;
                }
                (Owner::Hand(i), Owner::Hand(j)) if i == j => {
                    p.self_collision = p.self_collision.max(depth)
                }
                (Owner::Hand(_), Owner::Hand(_)) => p.inter_hand = p.inter_hand.max(depth),
                _ => {}
            }
        }
        if self.hand_geoms.len() == 2 {
            for &g1 in &self.hand_geoms[0] {
                for &g2 in &self.hand_geoms[1] {
                    let d = data.geom_distance(g1, g2, 0.01, None);
                    p.inter_hand = p.inter_hand.max(-d);
                }
            }
        }
        p
    }

    /// The contacts the force-closure metric of `validate` uses for `grasp` at density
    /// `k` (in [`Validator::densities`] order): positions relative to the object's centre
    /// of mass and the object's outward normals at the post-squeeze state, world axes.
    /// None when the simulation diverged closing the hand. For inspection and tests: it
    /// replays the stages (200 of the 3200 steps of a `gravity6` density).
    pub fn convex_fc_contacts(
        &self,
        grasp: &GraspPoses,
        k: usize,
        ws: &mut Workspace,
    ) -> Result<Option<(Vec<Vector3<f64>>, Vec<Vector3<f64>>)>, ValidateError> {
        self.check_grasp(grasp)?;
        if k >= self.models.len() {
            return Err(ValidateError::BadGrasp {
                index: grasp.index,
                message: format!(
                    "density index {k} for a validator of {} densities",
                    self.models.len()
                ),
            });
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let squeeze = self.squeeze_targets(grasp, &joints, &mut ws.data[0]);
        let data = &mut ws.data[k];
        if self.close_hand(grasp, &joints, &squeeze, data).is_err() {
            return Ok(None);
        }
        self.convex_fc_contact_set(data, &mut ws.fc);
        Ok(Some((ws.fc.p.clone(), ws.fc.n.clone())))
    }

    /// The convex force-closure metric at the current (post-squeeze) state, from MuJoCo's
    /// hand–object contacts: positions relative to the object's centre of mass, normals the
    /// object's outward ones. MuJoCo's contact normal (`frame[0..3]`) points from
    /// `geom[0]` to `geom[1]`, so it is outward when the object is `geom[0]` and is flipped
    /// otherwise.
    ///
    /// The contact set, deterministic: one contact per hand geom, its deepest (MuJoCo makes
    /// one contact per hand geom × convex piece, so a link across a seam of the
    /// decomposition would otherwise count twice, at nearly the same point); then at most
    /// `max_contacts` of them, the deepest (ties by geom id), in geom order.
    pub(super) fn convex_fc(
        &self,
        data: &mut MjData<&MjModel>,
        fc: &mut FcScratch,
    ) -> ConvexFcOutcome {
        let t0 = std::time::Instant::now();
        let settings = &self.config.convex_fc;
        let (contacts, mu) = self.convex_fc_contact_set(data, fc);
        let used = fc.p.len();
        let mut out = ConvexFcOutcome {
            value: None,
            missing: None,
            contacts,
            used,
            mu,
            closure_mu: None,
        };
        if used < 2 {
            out.missing = Some(FcMissing::FewContacts);
            return out;
        }
        let closed = |mu: f64| {
            convex_force_closure(
                &fc.p,
                &fc.n,
                &ConvexFcParams {
                    mu,
                    f_min: settings.f_min,
                },
            )
            .map(|r| r.value < FC_ZERO * settings.f_min)
        };
        match convex_force_closure(
            &fc.p,
            &fc.n,
            &ConvexFcParams {
                mu,
                f_min: settings.f_min,
            },
        ) {
            Ok(r) => {
                out.value = Some(if r.value < FC_ZERO * settings.f_min {
                    0.0
                } else {
                    r.value
                })
            }
            Err(e) => out.missing = Some(FcMissing::Solver(e.to_string())),
        }
        fc.solves += 1;
        out.closure_mu = match out.value {
            None => None,
            Some(v) if v > 0.0 => Some(ClosureMu::Above(mu)),
            Some(_) => {
                // Bisection on [0, μ]: closure holds at `hi`, not at `lo`. A solver
                // failure on the way counts as no closure there (the interval stays honest).
                let (mut lo, mut hi) = (0.0, mu);
                for _ in 0..CLOSURE_MU_BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if closed(mid).unwrap_or(false) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                Some(ClosureMu::At(hi))
            }
        };
        fc.seconds += t0.elapsed().as_secs_f64();
        out
    }

    /// Fills `fc.p`, `fc.n` with the metric's contact set at the current state (see
    /// [`Validator::convex_fc`]); returns MuJoCo's hand–object contact count and the μ
    /// of the cones.
    pub(super) fn convex_fc_contact_set(
        &self,
        data: &mut MjData<&MjModel>,
        fc: &mut FcScratch,
    ) -> (usize, f64) {
        let settings = &self.config.convex_fc;
        // Contacts and centre of mass at exactly the saved state (a step leaves the ones of
        // its start).
        data.forward();
        fc.pick.clear();
        for (i, c) in data.contact().iter().enumerate() {
            let hand_geom = match (
                self.owner[c.geom[0] as usize],
                self.owner[c.geom[1] as usize],
            ) {
                (Owner::Object, Owner::Hand(_)) => c.geom[1],
                (Owner::Hand(_), Owner::Object) => c.geom[0],
                _ => continue,
            };
            fc.pick.push((hand_geom as usize, c.dist, i));
        }
        let contacts = fc.pick.len();
        fc.pick
            .sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        fc.pick.dedup_by_key(|e| e.0);
        if fc.pick.len() > settings.max_contacts {
            fc.pick
                .sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            fc.pick.truncate(settings.max_contacts);
            fc.pick.sort_by_key(|e| e.0);
        }
        let all = data.contact();
        let com = Vector3::from(data.xipos()[self.object_body]);
        fc.p.clear();
        fc.n.clear();
        let mut mu = f64::INFINITY;
        for &(_, _, i) in &fc.pick {
            let c = &all[i];
            let normal = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let outward = if self.owner[c.geom[0] as usize] == Owner::Object {
                normal
            } else {
                -normal
            };
            fc.p.push(Vector3::from(c.pos) - com);
            fc.n.push(outward);
            mu = mu.min(c.friction[0]);
        }
        if let Some(fixed) = settings.mu {
            mu = fixed;
        }
        (contacts, if mu.is_finite() { mu } else { 0.0 })
    }

    /// The failure pattern of a failed density outcome, in the documented order.
    pub(super) fn blame(&self, out: &DensityOutcome, p: &PenetrationDepths) -> FailurePattern {
        if let Some(t) = out.tests.iter().find(|t| t.unstable.is_some()) {
            return FailurePattern::Unstable(format!(
                "test {}: {}",
                t.test,
                t.unstable.as_deref().unwrap_or("")
            ));
        }
        let depth = self.config.penetration.pattern_depth;
        if p.inter_hand > depth {
            return FailurePattern::InterHandPenetration;
        }
        if p.self_collision > depth {
            return FailurePattern::SelfPenetration;
        }
        if out.stage_contacts == 0 {
            return FailurePattern::NoContact;
        }
        let failed: Vec<&str> = out
            .tests
            .iter()
            .filter(|t| !t.passed)
            .map(|t| t.test.as_str())
            .collect();
        FailurePattern::Slipped(failed.join(" "))
    }

    /// Object displacement (m) and rotation (degrees) from its planned pose (the origin).
    pub(super) fn object_motion(&self, data: &MjData<&MjModel>) -> (f64, f64) {
        let q = &data.qpos()[self.object_qpos..self.object_qpos + 7];
        let disp = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        let w = (q[3] / norm).abs().min(1.0);
        (disp, (2.0 * w.acos()).to_degrees())
    }

    pub(super) fn motion_sample(
        &self,
        grasp: usize,
        density: f64,
        test: &'static str,
        seconds: f64,
        data: &MjData<&MjModel>,
    ) -> MotionSample {
        let (displacement, rotation_deg) = self.object_motion(data);
        let v = &data.qvel()[self.object_dof..self.object_dof + 6];
        MotionSample {
            grasp,
            density,
            test,
            seconds,
            displacement,
            rotation_deg,
            speed: Vector3::new(v[0], v[1], v[2]).norm(),
            angular_speed_deg: Vector3::new(v[3], v[4], v[5]).norm().to_degrees(),
            contacts: self.hand_object_contacts(data),
        }
    }

    /// Whether a hand touches the object: one of MuJoCo's `contacts` between them, or, with
    /// `criteria.contact_distance` > 0, a hand geom nearer than that to an object piece.
    pub(super) fn hand_touches(&self, contacts: usize, data: &mut MjData<&MjModel>) -> bool {
        let reach = self.config.criteria.contact_distance;
        if contacts > 0 || reach <= 0.0 {
            return contacts > 0;
        }
        self.hand_geoms.iter().flatten().any(|&g| {
            self.object_geoms
                .iter()
                .any(|&o| data.geom_distance(o, g, reach, None) < reach)
        })
    }

    pub(super) fn hand_object_contacts(&self, data: &MjData<&MjModel>) -> usize {
        data.contact()
            .iter()
            .filter(|c| {
                let (a, b) = (
                    self.owner[c.geom[0] as usize],
                    self.owner[c.geom[1] as usize],
                );
                matches!(
                    (a, b),
                    (Owner::Object, Owner::Hand(_)) | (Owner::Hand(_), Owner::Object)
                )
            })
            .count()
    }
}
