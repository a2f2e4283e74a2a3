//! The energy's terms, declared once: each term's name (the field of [`EnergyBreakdown`]
//! and its CSV column), its weight (the field of [`EnergyWeights`] and its config key) and
//! the part of the evaluation that computes its value and gradient ([`Group`]). The
//! breakdown's name and value lists, the weight list the config checks, the total and the
//! partial sums of the early stop all derive from this one list, in its order.
use super::config::EnergyWeights;
use super::evaluate::EnergyBreakdown;

/// The part of [`crate::energy::BimanualEnergy::evaluate`] that computes a term's value and
/// its gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// From the active contacts' positions and normals (`terms::contact` and SpringGrasp's
    /// terms), the gradient chained to the poses through the contact points.
    Contacts,
    /// From the hands' collision geometry (E_pen, E_spen, E_bimpen), chained directly to the
    /// poses.
    Penetration,
    /// From the joint angles (E_joint).
    JointLimits,
}

/// Declares the terms: `Variant { breakdown field, weight field, group }`, in the order of
/// the breakdown, its CSV columns and the total's sum.
macro_rules! declare_terms {
    ($($term:ident { value: $value:ident, weight: $weight:ident, group: $group:ident }),* $(,)?) => {
        /// One energy term.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Term {
            $(
                #[doc = concat!("E_", stringify!($value), ", weighted by `", stringify!($weight), "`.")]
                $term,
            )*
        }

        impl Term {
            /// Every term, in the order of the breakdown and the total's sum.
            pub const ALL: [Term; [$(stringify!($term)),*].len()] = [$(Term::$term),*];

            /// Its name: the [`EnergyBreakdown`] field and CSV column.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Term::$term => stringify!($value),)*
                }
            }

            /// Its weight's name: the [`EnergyWeights`] field and config key.
            pub const fn weight_key(self) -> &'static str {
                match self {
                    $(Term::$term => stringify!($weight),)*
                }
            }

            /// The part of the evaluation that computes it.
            pub const fn group(self) -> Group {
                match self {
                    $(Term::$term => Group::$group,)*
                }
            }

            /// Its weight in `w`.
            pub fn weight(self, w: &EnergyWeights) -> f64 {
                match self {
                    $(Term::$term => w.$weight,)*
                }
            }

            /// Its weight in `w`, to set.
            pub fn weight_mut(self, w: &mut EnergyWeights) -> &mut f64 {
                match self {
                    $(Term::$term => &mut w.$weight,)*
                }
            }

            /// Its unweighted value in `b`.
            pub fn value(self, b: &EnergyBreakdown) -> f64 {
                match self {
                    $(Term::$term => b.$value,)*
                }
            }
        }

        impl EnergyBreakdown {
            /// Field names in the order of [`EnergyBreakdown::values`] (also the CSV column
            /// names): every term's, then `total`.
            pub const NAMES: [&'static str; Term::ALL.len() + 1] =
                [$(stringify!($value),)* "total"];

            /// Every field, in the order of [`EnergyBreakdown::NAMES`].
            pub fn values(&self) -> [f64; Term::ALL.len() + 1] {
                [$(self.$value,)* self.total]
            }

            /// Every field, mutably, in the order of [`EnergyBreakdown::NAMES`].
            pub fn values_mut(&mut self) -> [&mut f64; Term::ALL.len() + 1] {
                [$(&mut self.$value,)* &mut self.total]
            }
        }
    };
}

declare_terms! {
    Dis { value: dis, weight: w_dis, group: Contacts },
    Fc { value: fc, weight: w_fc, group: Contacts },
    Vew { value: vew, weight: w_vew, group: Contacts },
    Pen { value: pen, weight: w_pen, group: Penetration },
    Spen { value: spen, weight: w_spen, group: Penetration },
    Bimpen { value: bimpen, weight: w_bimpen, group: Penetration },
    Joints { value: joints, weight: w_joints, group: JointLimits },
    Sep { value: sep, weight: w_contact_sep, group: Contacts },
    Div { value: div, weight: w_div, group: Contacts },
    GravitySupport { value: gravity_support, weight: w_gravity_support, group: Contacts },
    VerticalStability { value: vertical_stability, weight: w_vertical_stability, group: Contacts },
    Uncer { value: uncer, weight: w_uncer, group: Contacts },
    Spring { value: spring, weight: w_spring, group: Contacts },
}

impl Term {
    /// The term a weight multiplies, by the weight's name (`w_dis` → [`Term::Dis`]).
    pub fn of_weight(key: &str) -> Option<Term> {
        Term::ALL.into_iter().find(|t| t.weight_key() == key)
    }

    /// The term of a breakdown name (`dis` → [`Term::Dis`]).
    pub fn named(name: &str) -> Option<Term> {
        Term::ALL.into_iter().find(|t| t.name() == name)
    }
}

/// Σ w · E over `terms` in their order, summed left to right from the first (`None` when
/// there are none); the one way the evaluation adds terms up.
pub fn weighted_sum(
    w: &EnergyWeights,
    b: &EnergyBreakdown,
    terms: impl IntoIterator<Item = Term>,
) -> Option<f64> {
    terms
        .into_iter()
        .map(|t| t.weight(w) * t.value(b))
        .reduce(|sum, x| sum + x)
}

/// The terms of `group`, in their declared order.
pub fn in_group(group: Group) -> impl Iterator<Item = Term> {
    Term::ALL.into_iter().filter(move |t| t.group() == group)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(v: serde_json::Value) -> Vec<String> {
        let mut keys: Vec<String> = v.as_object().expect("an object").keys().cloned().collect();
        keys.sort();
        keys
    }

    #[test]
    fn every_breakdown_field_and_every_weight_is_a_declared_term() {
        let mut names: Vec<String> = EnergyBreakdown::NAMES
            .iter()
            .map(|s| s.to_string())
            .collect();
        names.sort();
        assert_eq!(
            keys(serde_json::to_value(EnergyBreakdown::default()).unwrap()),
            names
        );
        let mut weights: Vec<String> = Term::ALL
            .iter()
            .map(|t| t.weight_key().to_string())
            .collect();
        weights.sort();
        assert_eq!(
            keys(serde_json::to_value(EnergyWeights::default()).unwrap()),
            weights
        );
        for t in Term::ALL {
            assert_eq!(Term::of_weight(t.weight_key()), Some(t));
            assert_eq!(Term::named(t.name()), Some(t));
        }
    }
}
