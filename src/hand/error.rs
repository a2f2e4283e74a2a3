//! Errors of the hand module.
use super::Side;

/// Why a hand model could not be loaded, or a pose vector not be read.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    /// MuJoCo's compiler rejected the embedded MJCF.
    #[error("MuJoCo could not compile the {side} hand model: {message}")]
    Compile {
        /// Which hand.
        side: Side,
        /// MuJoCo's message.
        message: String,
    },
    /// A body, joint or geom the hand module needs is not in the model.
    #[error("the {side} hand model has no {kind} named `{name}`")]
    Missing {
        /// Which hand.
        side: Side,
        /// "body", "joint", ...
        kind: &'static str,
        /// The full (prefixed) name.
        name: String,
    },
    /// The model compiles but does not have the structure the hand module assumes.
    #[error("the {side} hand model is not usable: {message}")]
    Invalid {
        /// Which hand.
        side: Side,
        /// What is wrong.
        message: String,
    },
    /// A pose vector of the wrong length.
    #[error("a hand pose has {expected} numbers, got {got}")]
    PoseLength {
        /// Always [`super::POSE_DIM`].
        expected: usize,
        /// The length given.
        got: usize,
    },
}
