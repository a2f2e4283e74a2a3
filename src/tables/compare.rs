//! Each variant against the baseline ([`Comparison`]) and the grasps a run needs to
//! resolve a difference ([`GraspsNeeded`]), from the stored per-grasp outcomes.
use super::{Comparison, GraspsNeeded, McNemar, Rate, VariantData};
use crate::energy::Variant;
use crate::stats::{
    bootstrap_difference, mcnemar_exact, two_proportion_sample_size, PairedCluster,
    BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED,
};
use crate::validate::ObjectValidation;

/// The difference [`grasps_needed`] sizes runs for, percentage points.
pub const NEEDED_DIFFERENCE_PP: f64 = 5.0;

/// Where a variant's grasps start, which decides whether its grasp `i` of an object pairs
/// with the baseline's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// The optimiser's two-hand initialisation, drawn from the stream of (seed, object,
    /// index) (`optimize::grasp_rng`): the baseline's.
    TwoHands,
    /// Each hand optimised from its own single-hand stream.
    SingleHands,
    /// Sampled by the diffusion model from its own noise stream of (seed, object, index),
    /// then polished: nothing is shared with the baseline's start.
    Sampled,
}

/// Where `v`'s grasps start.
pub fn start(v: Variant) -> Start {
    match v {
        Variant::Left | Variant::Right | Variant::Uni2bim => Start::SingleHands,
        Variant::Diffusion => Start::Sampled,
        Variant::Baseline
        | Variant::Sep
        | Variant::Gravity
        | Variant::All
        | Variant::Stability
        | Variant::Convex
        | Variant::Spring
        | Variant::Uncer
        | Variant::WrenchQp => Start::TwoHands,
    }
}

/// Whether a variant's grasp `i` of an object starts from the same initial grasp as the
/// baseline's, so that McNemar's test on the pairs applies: the two-hand optimised
/// variants do; the single-hand variants and the sampled ones do not.
pub fn paired_with_baseline(v: Variant) -> bool {
    start(v) == start(Variant::Baseline)
}

/// The validated objects of a variant, by name.
pub(super) fn validated(vd: &VariantData) -> Vec<(&str, &ObjectValidation)> {
    vd.objects
        .iter()
        .filter_map(|(name, cell)| {
            cell.as_ref()
                .ok()
                .and_then(|(_, v)| v.as_ref())
                .map(|v| (name.as_str(), v))
        })
        .collect()
}

/// Grasps of `v` that held at density index `k`.
pub(super) fn held(v: &ObjectValidation, k: usize) -> usize {
    v.grasps
        .iter()
        .filter(|g| g.densities.get(k).is_some_and(|d| d.success))
        .count()
}

/// `vd` against `base` (the baseline under the same condition) at each of `densities`, on
/// the objects validated under both, in `vd`'s object order.
pub fn compare(
    vd: &VariantData,
    base: &VariantData,
    base_key: &str,
    densities: &[f64],
) -> Vec<Comparison> {
    let base_objects = validated(base);
    let pairs: Vec<(&ObjectValidation, &ObjectValidation)> = validated(vd)
        .into_iter()
        .filter_map(|(name, v)| {
            base_objects
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, b)| (v, *b))
        })
        .collect();
    let paired = paired_with_baseline(vd.variant);
    let mut out = Vec::new();
    for (k, &density) in densities.iter().enumerate() {
        let clusters: Vec<PairedCluster> = pairs
            .iter()
            .map(|(v, b)| PairedCluster {
                held: held(v, k),
                grasps: v.grasps.len(),
                reference_held: held(b, k),
                reference_grasps: b.grasps.len(),
            })
            .collect();
        let Some((d, (lo, hi))) =
            bootstrap_difference(&clusters, BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED)
        else {
            continue;
        };
        let success = Rate {
            count: clusters.iter().map(|c| c.held).sum(),
            total: clusters.iter().map(|c| c.grasps).sum(),
        };
        let baseline_success = Rate {
            count: clusters.iter().map(|c| c.reference_held).sum(),
            total: clusters.iter().map(|c| c.reference_grasps).sum(),
        };
        let mcnemar = paired.then(|| {
            let (mut only_variant, mut only_baseline) = (0, 0);
            for (v, b) in &pairs {
                for g in &v.grasps {
                    let Some(h) = b.grasps.iter().find(|h| h.index == g.index) else {
                        continue;
                    };
                    let ok = |x: &crate::validate::GraspOutcome| {
                        x.densities.get(k).is_some_and(|d| d.success)
                    };
                    match (ok(g), ok(h)) {
                        (true, false) => only_variant += 1,
                        (false, true) => only_baseline += 1,
                        _ => {}
                    }
                }
            }
            McNemar {
                only_variant,
                only_baseline,
                p: mcnemar_exact(only_variant, only_baseline),
            }
        });
        let (d, lo, hi) = (100.0 * d, 100.0 * lo, 100.0 * hi);
        let resolved = (lo > 0.0 || hi < 0.0) && mcnemar.is_none_or(|m| m.p < 0.05);
        out.push(Comparison {
            density,
            baseline: base_key.to_string(),
            objects: pairs.len(),
            success,
            baseline_success,
            difference_pp: d,
            ci95_pp: [lo, hi],
            mcnemar,
            resolved,
        });
    }
    out
}

/// Grasps per variant and per object to resolve [`NEEDED_DIFFERENCE_PP`] from the
/// baseline's success `rates` (one per density, over `objects` objects): the rate 5
/// points above (below when that passes 100 %) against it.
pub fn grasps_needed(densities: &[f64], rates: &[Rate], objects: usize) -> Vec<GraspsNeeded> {
    let delta = NEEDED_DIFFERENCE_PP / 100.0;
    densities
        .iter()
        .zip(rates)
        .filter(|(_, r)| r.total > 0 && objects > 0)
        .filter_map(|(&density, &baseline)| {
            let p = baseline.count as f64 / baseline.total as f64;
            let other = if p + delta <= 1.0 {
                p + delta
            } else {
                p - delta
            };
            let per_variant = two_proportion_sample_size(p, other)?;
            Some(GraspsNeeded {
                density,
                baseline,
                difference_pp: NEEDED_DIFFERENCE_PP,
                per_variant,
                objects,
                per_object: per_variant.div_ceil(objects),
            })
        })
        .collect()
}
