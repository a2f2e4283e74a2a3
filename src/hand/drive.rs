//! The finger drives of BimanDexGraspBench's bimanual Shadow hand: the position gains and
//! force limits its evaluation closes the fingers with. The validator's `dexgraspbench`
//! finger gains set them in the scene; the closing design (`crate::optimize::closing`)
//! plans the squeeze against them, so that the forces it asks for are the ones these
//! drives give.
use super::{JOINT_NAMES, NUM_JOINTS};

/// (kp N·m/rad, force limit N·m) of a finger joint or its actuator by name (`rh_FFJ2`,
/// `FFJ2`): kp 0.4 (THJ5), 1 (THJ4, THJ1, LFJ5, J4, J3), 0.5 (THJ3, J2, J1), 1.5 (THJ2);
/// force ±3 (THJ5), ±2 (THJ4), ±1 the rest.
pub fn dexgraspbench_drive(joint: &str) -> (f64, f64) {
    let j = joint.rsplit('_').next().unwrap_or(joint);
    match j {
        "THJ5" => (0.4, 3.0),
        "THJ4" => (1.0, 2.0),
        "THJ3" => (0.5, 1.0),
        "THJ2" => (1.5, 1.0),
        "THJ1" => (1.0, 1.0),
        _ if j.ends_with("J2") || j.ends_with("J1") => (0.5, 1.0),
        _ => (1.0, 1.0),
    }
}

/// [`dexgraspbench_drive`] of every finger joint in [`JOINT_NAMES`] order: (gains, limits).
pub fn dexgraspbench_drives() -> ([f64; NUM_JOINTS], [f64; NUM_JOINTS]) {
    (
        JOINT_NAMES.map(|j| dexgraspbench_drive(j).0),
        JOINT_NAMES.map(|j| dexgraspbench_drive(j).1),
    )
}
