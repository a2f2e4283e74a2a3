//! The object as the optimiser plans on it: a full mesh model's
//! ([`PlanningObject::from_model`]) or a partial observation's
//! ([`crate::partial::PartialObject::planning`]).
use nalgebra::Point3;

use super::{Mesh, ObjectField};
use crate::hand::ConvexPiece;

/// What the optimiser needs of an object: a name (it seeds the random streams), points
/// whose convex hull seeds the wrist poses, the signed-distance field the energy reads,
/// and surface points for E_pen. [`PlanningObject::from_model`] takes them from a full
/// mesh model; a partial observation supplies its cloud and a fitted field instead.
pub struct PlanningObject<'a, F: ObjectField> {
    pub name: &'a str,
    /// Only the vertices are used (their convex hull); faces may be empty.
    pub hull: &'a Mesh,
    pub field: &'a F,
    pub surface: Vec<Point3<f64>>,
    /// The convex pieces the simulator collides, when the energy reads them (box geoms'
    /// exact depth, [`crate::energy::BimanualEnergy::with_pieces`]); empty for fitted shapes.
    pub pieces: Vec<ConvexPiece>,
}
