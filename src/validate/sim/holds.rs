//! The hold tests: each from the saved post-squeeze state, its load applied, the object
//! checked every few steps until it is decided; and the bare replay the bench compares with.
use mujoco_rs::prelude::*;

use super::*;

impl Validator {
    /// Replays `grasp` as [`Validator::validate`] simulated it (`outcome` is that result),
    /// calling bare `mj_step`: the same stages, then per hold test the same number of steps
    /// from the same saved state, without the validator's checks, early stops, metric and
    /// bookkeeping. Returns the steps, the wall seconds spent inside them, and whether every
    /// test ended with the object where the validator's did (bit for bit). The reference of
    /// `pipeline bench validate`'s overhead ratio; never part of an outcome.
    pub fn replay_bare(
        &self,
        grasp: &GraspPoses,
        outcome: &GraspOutcome,
        ws: &mut Workspace,
    ) -> Result<BareReplay, ValidateError> {
        self.check_grasp(grasp)?;
        if outcome.gated {
            return Ok(BareReplay {
                steps: 0,
                seconds: 0.0,
                same: true,
                contacts: 0,
            });
        }
        let joints: Vec<[f64; NUM_JOINTS]> = grasp.hands.iter().map(|h| h.joints).collect();
        let squeeze = self.squeeze_targets(grasp, &joints, &mut ws.data[0]);
        let dt = self.config.physics.timestep;
        let (mut steps, mut seconds, mut same, mut contacts) = (0usize, 0.0f64, true, 0usize);
        for (k, dm) in self.models.iter().enumerate() {
            // A fixed mass simulates the first density only (the others are its copies).
            if k > 0 && self.config.object_mass.is_some() {
                break;
            }
            let data = &mut ws.data[k];
            let mut timed = |data: &mut MjData<&MjModel>| {
                let t0 = std::time::Instant::now();
                data.step();
                seconds += t0.elapsed().as_secs_f64();
                steps += 1;
                contacts += data.ncon() as usize;
                Ok(())
            };
            let _ = self.close_hand_stepping(grasp, &joints, &squeeze, data, &mut timed);
            if outcome.densities[k].tests.is_empty() {
                continue;
            }
            data.read_state_into(STATE, &mut ws.saved);
            for (test, result) in self.tests.iter().zip(&outcome.densities[k].tests) {
                data.set_state(&ws.saved, STATE)
                    .expect("a state read from the same model");
                self.apply_load(test, &dm.body_mass, data);
                let n = (result.seconds / dt).round() as usize;
                let t0 = std::time::Instant::now();
                for _ in 0..n {
                    data.step();
                    contacts += data.ncon() as usize;
                }
                seconds += t0.elapsed().as_secs_f64();
                steps += n;
                same &= self.object_motion(data).0 == result.displacement;
            }
        }
        Ok(BareReplay {
            steps,
            seconds,
            same,
            contacts,
        })
    }

    /// The grasp stages and hold tests at one density.
    pub(super) fn simulate(
        &self,
        grasp: &GraspPoses,
        joints: &[[f64; NUM_JOINTS]],
        squeeze: &[[f64; NUM_JOINTS]],
        dm: &DensityModel,
        penetration: &PenetrationDepths,
        data: &mut MjData<&MjModel>,
        saved: &mut [f64],
        fc: &mut FcScratch,
        mut motion: Option<&mut Vec<MotionSample>>,
    ) -> DensityOutcome {
        let cfg = &self.config;
        let mut out = DensityOutcome {
            density: dm.density,
            mass: dm.body_mass[self.object_body],
            success: false,
            failure: None,
            stage_displacement: 0.0,
            stage_contacts: 0,
            tests: Vec::new(),
            convex_fc: self
                .config
                .convex_fc
                .enabled
                .then(|| ConvexFcOutcome::missing(FcMissing::Diverged)),
        };
        if let Err(reason) = self.close_hand(grasp, joints, squeeze, data) {
            out.failure = Some(FailurePattern::Unstable(format!(
                "closing the hand: {reason}"
            )));
            return out;
        }
        let dt = cfg.physics.timestep;
        let (disp, _) = self.object_motion(data);
        out.stage_displacement = disp;
        out.stage_contacts = self.hand_object_contacts(data);
        data.read_state_into(STATE, saved);
        if self.config.convex_fc.enabled {
            // After the state is saved: the metric's forward pass changes nothing the hold
            // tests see, each restores the saved state first.
            out.convex_fc = Some(self.convex_fc(data, fc));
        }

        let hold_steps = (cfg.stages.hold_seconds / dt).round().max(1.0) as usize;
        let check_steps = cfg
            .criteria
            .check_every
            .map(|t| ((t / dt).round() as usize).max(1));
        let lost = if cfg.criteria.pose_limits {
            cfg.criteria.max_displacement * cfg.criteria.early_stop_factor
        } else {
            LOST_WITHOUT_LIMITS
        };
        for test in &self.tests {
            data.set_state(saved, STATE)
                .expect("a state read from the same model");
            self.apply_load(test, &dm.body_mass, data);
            let mut result = TestOutcome {
                test: test.name.to_string(),
                passed: false,
                displacement: 0.0,
                rotation_deg: 0.0,
                contacts: 0,
                seconds: 0.0,
                stopped_early: false,
                unstable: None,
            };
            for i in 1..=hold_steps {
                data.step();
                if let Some(reason) = self.diverged(data) {
                    result.unstable = Some(reason);
                    result.seconds = i as f64 * dt;
                    break;
                }
                if let Some(m) = motion.as_deref_mut() {
                    if i % CHECK_EVERY == 0 || i == hold_steps {
                        m.push(self.motion_sample(
                            grasp.index,
                            dm.density,
                            test.name,
                            i as f64 * dt,
                            data,
                        ));
                    }
                }
                // Checked every 10 steps: the object moves at most a few mm in between.
                if i % CHECK_EVERY == 0 && i < hold_steps && self.object_motion(data).0 > lost {
                    result.stopped_early = true;
                    result.seconds = i as f64 * dt;
                    break;
                }
                // DexGraspBench's checks during the hold: the first beyond the limits fails.
                if check_steps.is_some_and(|n| i % n == 0 && i < hold_steps) {
                    let (disp, rot) = self.object_motion(data);
                    if cfg.criteria.pose_limits
                        && !(disp < cfg.criteria.max_displacement
                            && rot < cfg.criteria.max_rotation_deg)
                    {
                        result.stopped_early = true;
                        result.seconds = i as f64 * dt;
                        break;
                    }
                }
                result.seconds = i as f64 * dt;
            }
            let (disp, rot) = self.object_motion(data);
            result.displacement = disp;
            result.rotation_deg = rot;
            result.contacts = self.hand_object_contacts(data);
            let within = !cfg.criteria.pose_limits
                || (disp < cfg.criteria.max_displacement && rot < cfg.criteria.max_rotation_deg);
            result.passed = result.unstable.is_none()
                && !result.stopped_early
                && within
                && (!cfg.criteria.require_contact || self.hand_touches(result.contacts, data));
            let failed = !result.passed;
            out.tests.push(result);
            if failed && cfg.criteria.stop_at_first_failure {
                break;
            }
        }
        out.success = out.tests.iter().all(|t| t.passed);
        if !out.success {
            out.failure = Some(self.blame(&out, penetration));
        }
        out
    }

    /// Gravity on every body along the test's direction, plus the test's extra force on the
    /// object, as Cartesian forces at the bodies' centres of mass. Hands on dummy arms are
    /// gravity-compensated, as the benchmark's (`gravcomp`): only the object feels it.
    pub(super) fn apply_load(&self, test: &LoadTest, masses: &[f64], data: &mut MjData<&MjModel>) {
        let g = Vector3::from(test.gravity_dir) * self.gravity;
        let magnitude = match self.config.loads {
            super::super::Loads::Protocol => {
                self.config.force_scale * masses[self.object_body] * self.gravity
            }
            super::super::Loads::ForceOnly { newtons } => newtons,
        };
        let extra = Vector3::from(test.force_dir) * magnitude;
        let xfrc = data.xfrc_applied_mut();
        let compensated = self.config.physics.wrists == crate::scene::Wrists::Arms;
        for (b, m) in masses.iter().enumerate() {
            let mut f = if compensated && b != self.object_body {
                Vector3::zeros()
            } else {
                g * *m
            };
            if b == self.object_body {
                f += extra;
            }
            xfrc[b] = [f.x, f.y, f.z, 0.0, 0.0, 0.0];
        }
    }

    /// Why the simulation can no longer be trusted, if it cannot: MuJoCo's bad-acceleration
    /// reset, a non-finite state, or the object flying off faster than 20 m/s.
    pub(super) fn diverged(&self, data: &MjData<&MjModel>) -> Option<String> {
        if data.warning()[MjtWarning::mjWARN_BADQACC as usize].number > 0 {
            return Some("MuJoCo reported a NaN/huge acceleration and reset".into());
        }
        if !data.qpos().iter().all(|v| v.is_finite()) || !data.qvel().iter().all(|v| v.is_finite())
        {
            return Some("non-finite state".into());
        }
        let v = data.qvel();
        let adr = self.object_dof;
        let speed = (v[adr] * v[adr] + v[adr + 1] * v[adr + 1] + v[adr + 2] * v[adr + 2]).sqrt();
        if speed > 20.0 {
            return Some(format!("object speed {speed:.0} m/s"));
        }
        None
    }
}
