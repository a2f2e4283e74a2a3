//! Validation in MuJoCo: every grasp is replayed with the hands held at its wrist poses and
//! the fingers position-controlled, the object a free body of density ρ.
//!
//! Per grasp: the penetration depths at the grasp pose (gates reject deep hand–object,
//! inter-hand and self penetration: such grasps are never simulated); then per density the
//! stages pregrasp → grasp → squeeze, without load; then the protocol's hold tests, each
//! from the same saved post-squeeze state ("fresh reset"). A test passes when after the
//! hold the object is within 5 cm and 15° of its planned pose (unless the protocol sets no
//! pose limits, as `bimangrasp`) and still touches a hand; a grasp passes at ρ when every
//! test passes.
//!
//! Deterministic: every simulation starts from a full reset, so an outcome depends only on
//! the grasp, the density and the config, not on the worker or the order.
mod batch;
mod config;
mod outcome;
mod sim;

pub use batch::{validate_batch, validate_batch_recording, validate_result, BatchProgress};
pub use config::{
    ConfigError, ConvexFcSettings, Criteria, FingerDrive, FingerGains, GatePose, LoadTest, Loads,
    Penetration, Protocol, Squeeze, Stages, ValidationConfig, LOST_WITHOUT_LIMITS,
};
pub use outcome::{
    motion_csv, tests_csv, ClosureMu, ConvexFcOutcome, DensityOutcome, FailurePattern, FcMissing,
    Gate, GraspOutcome, ObjectValidation, PenetrationDepths, TestOutcome, MOTION_CSV_HEADER,
    TESTS_CSV_HEADER,
};
pub use sim::{
    build_at_object_mass, drive_fingers, poses_from_records, BareReplay, GraspPoses, MotionSample,
    SqueezeContact, ValidateError, Validator, Workspace,
};
