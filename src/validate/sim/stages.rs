//! The grasp stages without load: placing the hands at the grasp, the squeeze targets
//! (the grasp's own, scaled joints, or DexGraspNet's contact-normal step) and closing the fingers onto them.
use mujoco_rs::prelude::*;

use super::*;

impl Validator {
    /// The squeeze targets of the config's [`Squeeze`] mode.
    pub(super) fn squeeze_targets(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
    ) -> Vec<[f64; NUM_JOINTS]> {
        match (self.config.stages.squeeze, &grasp.closing) {
            (Squeeze::Designed, Some(closing)) => closing.iter().map(|c| c.1).collect(),
            (Squeeze::Scale | Squeeze::Designed, _) => joints
                .iter()
                .map(|js| js.map(|q| q * self.config.stages.squeeze_scale))
                .collect(),
            (Squeeze::ContactNormal, _) => self.contact_normal_targets(grasp, data).0,
        }
    }

    /// DexGraspNet's contact-normal squeeze: at the grasp pose, every hand link (body)
    /// whose closest point to the object is within `stages.contact_reach` (or inside it)
    /// gets a target `stages.contact_push` inside the object along the outward normal at
    /// that point; then the finger joints take one gradient step on
    /// L = Σ‖p_i(q) − target_i‖², per hand: Δq = −α ∇L with ∇L = 2·push·Σ J_iᵀ n_i (J_i the
    /// point's translational Jacobian over that hand's finger joints). DexGraspNet uses a
    /// fixed step (500) tuned to its hand model and units, meant to push the contacts about
    /// 1 mm in; here α is set so that, to first order, the links that can move (not the
    /// palm) go in by `contact_push` on average, whatever the hand's lever arms. Targets
    /// are clamped to the joint ranges. Returns the targets per hand and the links used.
    ///
    /// Closest points from `mj_geomDistance` between each collision geom of the link and
    /// each convex piece of the object: fromto runs from the object's point to the link's,
    /// and (to − from)/distance is the object's outward normal for a separated and a
    /// penetrating pair alike.
    pub(super) fn contact_normal_targets(
        &self,
        grasp: &GraspPoses,
        data: &mut MjData<&MjModel>,
    ) -> (Vec<[f64; NUM_JOINTS]>, Vec<SqueezeContact>) {
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        self.place(grasp, &joints, data);
        let reach = self.config.stages.contact_reach;
        let push = self.config.stages.contact_push;
        // Every density's model has the same bodies and geoms.
        let model = &self.models[0].model;
        let body_of = model.geom_bodyid().to_vec();
        let (contype, conaff) = (
            model.geom_contype().to_vec(),
            model.geom_conaffinity().to_vec(),
        );
        let nv = model.ffi().nv as usize;
        let mut contacts = Vec::new();
        let mut targets = Vec::with_capacity(self.sides.len());
        for (h, geoms) in self.hand_geoms.iter().enumerate() {
            // Per body: the closest (distance, point on the link, normal) over its geoms.
            let mut best: Vec<(usize, f64, [f64; 3], [f64; 3])> = Vec::new();
            for &g in geoms {
                if contype[g] == 0 && conaff[g] == 0 {
                    continue;
                }
                for &o in &self.object_geoms {
                    let mut ft = [0.0; 6];
                    let d = data.geom_distance(o, g, reach, Some(&mut ft));
                    if d > reach || d.abs() < 1e-12 {
                        continue;
                    }
                    let n = Vector3::new(ft[3] - ft[0], ft[4] - ft[1], ft[5] - ft[2]) / d;
                    if !(n.norm() > 0.5) {
                        continue;
                    }
                    let n = n.normalize();
                    let b = body_of[g] as usize;
                    let entry = (b, d, [ft[3], ft[4], ft[5]], [n.x, n.y, n.z]);
                    match best.iter_mut().find(|e| e.0 == b) {
                        Some(e) if d < e.1 => *e = entry,
                        Some(_) => {}
                        None => best.push(entry),
                    }
                }
            }
            best.sort_by_key(|e| e.0);
            // ∇L/2push = Σ J_iᵀ n_i over this hand's finger joints; the line search needs J_i.
            let dofs = &self.dofs[h];
            let mut jac: Vec<[[f64; NUM_JOINTS]; 3]> = Vec::with_capacity(best.len());
            let mut g = [0.0; NUM_JOINTS];
            for &(b, d, p, n) in &best {
                let (jp, _) = data.jac(true, false, &p, b);
                let mut j = [[0.0; NUM_JOINTS]; 3];
                for r in 0..3 {
                    for (k, &dof) in dofs.iter().enumerate() {
                        j[r][k] = jp[r * nv + dof];
                    }
                }
                for k in 0..NUM_JOINTS {
                    g[k] += j[0][k] * n[0] + j[1][k] * n[1] + j[2][k] * n[2];
                }
                jac.push(j);
                let xpos = data.xpos()[b];
                let xmat = data.xmat()[b];
                let rel = [p[0] - xpos[0], p[1] - xpos[1], p[2] - xpos[2]];
                // local = Rᵀ (p − x), R row-major.
                let local = std::array::from_fn(|c| (0..3).map(|r| xmat[3 * r + c] * rel[r]).sum());
                let body = model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                    .unwrap_or("")
                    .to_string();
                contacts.push(SqueezeContact {
                    hand: h,
                    body,
                    point: p,
                    local,
                    normal: n,
                    distance: d,
                });
            }
            // Step direction −g: the linearised inward motion of contact i is α·(J_i g)·n_i.
            // α makes the mean over the links that can move (a palm is held by its wrist
            // and has no finger joints) equal to `push`.
            let (mut inward, mut moving) = (0.0, 0usize);
            for (j, &(_, _, _, n)) in jac.iter().zip(&best) {
                if j.iter().all(|row| row.iter().all(|x| *x == 0.0)) {
                    continue;
                }
                let jg: [f64; 3] =
                    std::array::from_fn(|r| (0..NUM_JOINTS).map(|k| j[r][k] * g[k]).sum());
                inward += jg[0] * n[0] + jg[1] * n[1] + jg[2] * n[2];
                moving += 1;
            }
            let alpha = if inward > 1e-18 {
                push * moving as f64 / inward
            } else {
                0.0
            };
            let q = &joints[h];
            let target: [f64; NUM_JOINTS] = std::array::from_fn(|k| {
                let [lo, hi] = self.layout.range[h][k];
                (q[k] - alpha * g[k]).clamp(lo, hi)
            });
            targets.push(target);
        }
        (targets, contacts)
    }

    /// The contact-normal squeeze of `grasp` (see [`Squeeze::ContactNormal`]): the joint
    /// targets per hand, in the validator's side order, and the links that took part. For
    /// inspection and tests.
    pub fn contact_normal_squeeze(
        &self,
        grasp: &GraspPoses,
        ws: &mut Workspace,
    ) -> Result<(Vec<[f64; NUM_JOINTS]>, Vec<SqueezeContact>), ValidateError> {
        self.check_grasp(grasp)?;
        Ok(self.contact_normal_targets(grasp, &mut ws.data[0]))
    }

    /// The pregrasp joint angles and the squeeze targets the validator closes `grasp` with,
    /// per hand in the validator's side order (the replay's keyframes).
    pub fn closing_targets(
        &self,
        grasp: &GraspPoses,
        ws: &mut Workspace,
    ) -> Result<(Vec<[f64; NUM_JOINTS]>, Vec<[f64; NUM_JOINTS]>), ValidateError> {
        self.check_grasp(grasp)?;
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        Ok((
            self.pregrasp_joints(grasp, &joints),
            self.squeeze_targets(grasp, &joints, &mut ws.data[0]),
        ))
    }

    /// The pregrasp's joint angles (the stages start there, and `penetration.gate_at:
    /// pregrasp` gates there): the grasp's own under [`Squeeze::Designed`] when it has one,
    /// else `stages.pregrasp_scale` × the grasp's.
    pub(super) fn pregrasp_joints(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
    ) -> Vec<[f64; NUM_JOINTS]> {
        if let (Squeeze::Designed, Some(closing)) = (self.config.stages.squeeze, &grasp.closing) {
            return closing.iter().map(|c| c.0).collect();
        }
        let s = self.config.stages.pregrasp_scale;
        joints.iter().map(|js| js.map(|q| q * s)).collect()
    }

    /// Puts the scene at the start of a simulation: fresh reset, wrists at the grasp poses,
    /// finger joints and targets at `joints`, object at its planned pose, at rest.
    pub(super) fn place(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
    ) {
        data.reset();
        for (pose, wrist) in grasp.hands.iter().zip(&self.wrists) {
            match wrist {
                Wrist::Mocap(m) => {
                    let q = UnitQuaternion::from_matrix(&pose.rotation());
                    data.mocap_pos_mut()[*m] =
                        [pose.translation.x, pose.translation.y, pose.translation.z];
                    data.mocap_quat_mut()[*m] = [q.w, q.i, q.j, q.k];
                }
                Wrist::Arm(arm) => {
                    // The palm's pose through the arm's joints, held there by its drives.
                    let q = crate::dummy_arm::joint_values(&pose.rotation(), &pose.translation);
                    for (k, v) in q.iter().enumerate() {
                        data.qpos_mut()[arm.qpos[k]] = *v;
                        data.ctrl_mut()[arm.actuator[k]] = *v;
                    }
                }
            }
        }
        // Joint angles and targets clamped exactly as a saved scene's keyframes hold them.
        self.layout.write_positions(joints, data.qpos_mut());
        self.layout.write_targets(joints, data.ctrl_mut());
        data.forward();
    }

    /// The stages without load, from a fresh start: the fingers close from pregrasp to the
    /// grasp, then to the `squeeze` targets. A stage of zero duration is skipped; the
    /// targets are the squeeze's at the end either way. Err: why the simulation diverged.
    pub(super) fn close_hand(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        squeeze: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
    ) -> Result<(), String> {
        self.close_hand_stepping(grasp, joints, squeeze, data, &mut |data| {
            data.step();
            self.diverged(data).map_or(Ok(()), Err)
        })
    }

    /// The grasp stages of [`Validator::close_hand`], each simulated step taken by `step`.
    pub(super) fn close_hand_stepping(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        squeeze: &[[f64; NUM_JOINTS]],
        data: &mut MjData<&MjModel>,
        step: &mut impl FnMut(&mut MjData<&MjModel>) -> Result<(), String>,
    ) -> Result<(), String> {
        let cfg = &self.config;
        let pregrasp = self.pregrasp_joints(grasp, joints);
        self.place(grasp, &pregrasp, data);
        let dt = cfg.physics.timestep;
        let mut target = pregrasp.clone();
        let squeeze_steps = (cfg.stages.squeeze_seconds / dt).round() as usize;
        for (from, to, seconds) in [
            (&pregrasp[..], joints, cfg.stages.grasp_seconds),
            (joints, squeeze, cfg.stages.squeeze_seconds),
        ] {
            let steps = (seconds / dt).round() as usize;
            for i in 1..=steps {
                // A new target every step, or (`target_levels`) a staircase of equal steps,
                // each level held for its share of the stage.
                let t = match cfg.stages.target_levels {
                    None => i as f64 / steps as f64,
                    Some(n) => ((i * n).div_ceil(steps)) as f64 / n as f64,
                };
                for ((out_h, a), b) in target.iter_mut().zip(from).zip(to) {
                    *out_h = std::array::from_fn(|k| a[k] + t * (b[k] - a[k]));
                }
                self.layout.write_targets(&target, data.ctrl_mut());
                step(data)?;
            }
        }
        if squeeze_steps == 0 {
            // No squeeze stage (`bimangrasp`): the hold tests start with its targets.
            self.layout.write_targets(squeeze, data.ctrl_mut());
        }
        Ok(())
    }
}
