//! One value per hand.
use serde::{Deserialize, Serialize};

use super::Side;

/// A pair of values, one per hand: the same function is applied to both with
/// [`Bimanual::map`] / [`Bimanual::zip`] instead of being written twice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Bimanual<T> {
    /// The left hand's value.
    pub left: T,
    /// The right hand's value.
    pub right: T,
}

impl<T> Bimanual<T> {
    /// A pair from the two values.
    pub fn new(left: T, right: T) -> Self {
        Bimanual { left, right }
    }

    /// A pair from a function of the side.
    pub fn from_fn(mut f: impl FnMut(Side) -> T) -> Self {
        Bimanual {
            left: f(Side::Left),
            right: f(Side::Right),
        }
    }

    /// The value of `side`.
    pub fn get(&self, side: Side) -> &T {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// The value of `side`, mutably.
    pub fn get_mut(&mut self, side: Side) -> &mut T {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }

    /// Applies `f` to both values.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Bimanual<U> {
        Bimanual {
            left: f(self.left),
            right: f(self.right),
        }
    }

    /// Pairs two pairs.
    pub fn zip<U>(self, other: Bimanual<U>) -> Bimanual<(T, U)> {
        Bimanual {
            left: (self.left, other.left),
            right: (self.right, other.right),
        }
    }

    /// References to both values.
    pub fn as_ref(&self) -> Bimanual<&T> {
        Bimanual {
            left: &self.left,
            right: &self.right,
        }
    }

    /// `[(Left, left), (Right, right)]`.
    pub fn iter(&self) -> impl Iterator<Item = (Side, &T)> {
        [(Side::Left, &self.left), (Side::Right, &self.right)].into_iter()
    }
}

impl<T> std::ops::Index<Side> for Bimanual<T> {
    type Output = T;
    fn index(&self, side: Side) -> &T {
        self.get(side)
    }
}

impl<T> std::ops::IndexMut<Side> for Bimanual<T> {
    fn index_mut(&mut self, side: Side) -> &mut T {
        self.get_mut(side)
    }
}

/// Which hands take part in a grasp: both (bimanual), or one alone (the paper's
/// single-hand rows; the other hand is excluded from the energy and parked far away).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Active {
    /// Both hands.
    #[default]
    Both,
    /// Only the left hand.
    Left,
    /// Only the right hand.
    Right,
}

impl Active {
    /// Whether `side` takes part.
    pub fn includes(self, side: Side) -> bool {
        match self {
            Active::Both => true,
            Active::Left => side == Side::Left,
            Active::Right => side == Side::Right,
        }
    }

    /// The single active side (`None` for [`Active::Both`]).
    pub fn single(self) -> Option<Side> {
        match self {
            Active::Both => None,
            Active::Left => Some(Side::Left),
            Active::Right => Some(Side::Right),
        }
    }

    /// `Active::Left` / `Active::Right` for one side.
    pub fn only(side: Side) -> Active {
        match side {
            Side::Left => Active::Left,
            Side::Right => Active::Right,
        }
    }

    /// The sides that take part, left first (the hands of a grasp record, in scene
    /// order).
    pub fn sides(self) -> Vec<Side> {
        Side::BOTH
            .into_iter()
            .filter(|&s| self.includes(s))
            .collect()
    }

    /// Both flags as a pair.
    pub fn flags(self) -> Bimanual<bool> {
        Bimanual::from_fn(|s| self.includes(s))
    }

    /// The lowercase name (`both`, `left`, `right`).
    pub fn name(self) -> &'static str {
        match self {
            Active::Both => "both",
            Active::Left => "left",
            Active::Right => "right",
        }
    }
}
