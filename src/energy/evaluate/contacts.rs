//! The contact half of an evaluation: reading the active contacts off the object, the
//! terms computed from them (the [`Group::Contacts`] terms), the early rejection before
//! BODex's QP, and chaining the contact gradient to the poses.
use super::{BimanualEnergy, EnergyBreakdown, EnergyScratch, GraspState, CONTACTS_PER_HAND};
use crate::energy::config::{FcForm, VewForm};
use crate::energy::term::{self, Group, Term};
use crate::energy::terms::{self, contact, ContactGrad, Contacts, NUM_CONTACTS};
use crate::energy::Active;
use crate::object::ObjectField;
use crate::V3;

impl<F: ObjectField> BimanualEnergy<'_, F> {
    /// With BODex's QP as E_fc (six small QPs, most of an evaluation), whether the other
    /// contact terms alone already exceed `limit`: the QP is ≥ 0 and so are the terms after
    /// the contacts, so such a proposal is rejected whatever the QP gives. Values only, no
    /// gradient; when it does not stop, the evaluation goes on exactly as without it (the
    /// margin keeps rounding from ever stopping one the full sum would not).
    pub(super) fn rejected_before_the_qp(
        &self,
        state: &GraspState,
        s: &EnergyScratch,
        limit: f64,
    ) -> bool {
        let w = &self.config.weights;
        if self.config.fc_form != FcForm::WrenchQp
            || !(limit < f64::INFINITY)
            || w.w_fc < 0.0
            || !self.later_terms_never_negative()
            || w.w_uncer != 0.0
            || w.w_spring != 0.0
        {
            return false;
        }
        // E_fc is left 0, and E_uncer and E_sp are 0 at weight 0: they add nothing.
        let b = self.contact_terms(&s.contacts, &state.log_gains, None, None, false);
        let partial = term::weighted_sum(w, &b, term::in_group(Group::Contacts))
            .expect("there are contact terms");
        partial > limit + 1e-9 * (1.0 + limit.abs())
    }

    /// Whether every term computed after the contact terms has a weight ≥ 0, so that the
    /// contact terms' sum is a lower bound on the total.
    pub(super) fn later_terms_never_negative(&self) -> bool {
        Term::ALL
            .into_iter()
            .filter(|t| t.group() != Group::Contacts)
            .all(|t| t.weight(&self.config.weights) >= 0.0)
    }

    /// The [`Group::Contacts`] terms of the contacts `c` (the other fields 0), in the order
    /// their gradients accumulate into `g` (and E_sp's into `gain_grad`); without `with_fc`
    /// E_fc is left 0. E_sep and the cross-hand part of E_div need both hands; E_uncer and
    /// E_sp are computed only at a weight > 0.
    pub(super) fn contact_terms(
        &self,
        c: &Contacts,
        log_gains: &[f64; NUM_CONTACTS],
        mut g: Option<&mut ContactGrad>,
        gain_grad: Option<&mut [f64; NUM_CONTACTS]>,
        with_fc: bool,
    ) -> EnergyBreakdown {
        let w = self.config.weights;
        let cfg = &self.config;
        let span = self.span();
        let mut b = EnergyBreakdown {
            dis: contact::distance_over(c, span.clone(), w.w_dis, g.as_deref_mut()),
            ..EnergyBreakdown::default()
        };
        if with_fc {
            b.fc = self.force_closure(c, g.as_deref_mut());
        }
        let p = match cfg.vew_form {
            VewForm::InverseSqrtDet => 0.5,
            VewForm::ProductPow => 0.05,
        };
        let eps = cfg.gram_regularization;
        b.vew = contact::wrench_volume_over(c, span.clone(), p, eps, w.w_vew, g.as_deref_mut());
        if self.active == Active::Both {
            let threshold = cfg.separation_threshold;
            b.sep = contact::separation(c, threshold, w.w_contact_sep, g.as_deref_mut());
            b.div = contact::diversity(c, cfg.div_alpha, cfg.div_beta, w.w_div, g.as_deref_mut());
        } else {
            b.div =
                contact::diversity_single(c, span.clone(), cfg.div_beta, w.w_div, g.as_deref_mut());
        }
        b.gravity_support = contact::gravity_support_over(
            c,
            span.clone(),
            cfg.gravity_threshold,
            w.w_gravity_support,
            g.as_deref_mut(),
        );
        if w.w_uncer > 0.0 {
            b.uncer = terms::uncertainty::uncertainty_over(
                c,
                span.clone(),
                &self.centre,
                self.field,
                w.w_uncer,
                g.as_deref_mut(),
            );
        }
        if w.w_spring > 0.0 {
            b.spring = terms::spring::spring_energy_over(
                c,
                span.clone(),
                log_gains,
                &cfg.spring,
                w.w_spring,
                g.as_deref_mut(),
                gain_grad,
            );
        }
        b.vertical_stability = contact::vertical_stability_over(c, span, w.w_vertical_stability, g);
        b
    }

    /// E_fc in the form of the config.
    fn force_closure(&self, c: &Contacts, g: Option<&mut ContactGrad>) -> f64 {
        let w_fc = self.config.weights.w_fc;
        let span = self.span();
        match self.config.fc_form {
            FcForm::DexGraspNet => contact::force_closure_dexgraspnet_over(c, span, w_fc, g),
            FcForm::LogCondition => contact::force_closure_log_condition_over(
                c,
                span,
                self.config.gram_regularization,
                w_fc,
                g,
            ),
            FcForm::Convex => terms::convex_fc::convex_force_closure_energy(
                c,
                span,
                &self.config.convex_fc,
                w_fc,
                g,
            ),
            FcForm::WrenchQp => terms::wrench_qp::wrench_qp_energy(
                c,
                span,
                self.length,
                &self.config.wrench_qp,
                w_fc,
                g,
            ),
        }
    }

    /// Fills `s.contacts` from the active candidates.
    pub(super) fn read_contacts(&self, state: &GraspState, s: &mut EnergyScratch) {
        for (h, side) in self.sides() {
            let cands = self.hands[side].contact_candidates();
            for (k, &idx) in state.contacts[side].iter().enumerate() {
                let cp = &cands[idx];
                let world = s.frames[side].point(cp.link, &cp.position);
                let f = self.field.sample(&world);
                let i = h * CONTACTS_PER_HAND + k;
                s.contacts.x[i] = world - self.centre;
                s.contacts.n[i] = f.normal;
                s.contacts.d[i] = f.distance;
                s.contacts.g[i] = f.gradient;
                s.contacts.link[i] = cp.link;
            }
        }
    }

    /// Chains the contact gradient (positions, and normals through ∂n/∂x when the
    /// field gives it) to the poses.
    pub(super) fn chain_contacts(&self, state: &GraspState, s: &mut EnergyScratch) {
        for (h, side) in self.sides() {
            let hand = self.hands[side];
            let cands = hand.contact_candidates();
            for (k, &idx) in state.contacts[side].iter().enumerate() {
                let i = h * CONTACTS_PER_HAND + k;
                let world = s.contacts.x[i] + self.centre;
                let mut gx = s.contact_grad.x[i];
                let gn = s.contact_grad.n[i];
                if gn != V3::zeros() {
                    if let Some(j) = self.field.sample(&world).normal_jacobian {
                        gx += j.transpose() * gn;
                    }
                }
                hand.accumulate_point_gradient(
                    &s.frames[side],
                    cands[idx].link,
                    &world,
                    &gx,
                    &mut s.grad[side],
                );
            }
        }
    }
}
