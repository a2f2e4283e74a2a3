//! BimanDexGraspBench's dummy arm (`dual_dummy_arm_shadow.xml` at 48ef8a6, l.36–60 and
//! 453–460): each hand rides a chain from a fixed base of three slides along x, y, z and then
//! three hinges about x, y, z, each body inside the last, every joint held by a position
//! actuator (slides kp 1000 N/m with damping 100 N·s/m, hinges kp 100 N·m/rad with damping
//! 10, armature 0.01, links of 1 g); the palm sits [`PALM_OFFSET`] along the last frame's z,
//! unrotated. So the last frame is at `base + (tx, ty, tz)` with rotation
//! `Rx(rx)·Ry(ry)·Rz(rz)`. The export writes these joints for the benchmark, and the
//! validator's `wrists: arms` holds the hands on the same chain: under load the wrists give
//! as the benchmark's do, where mocap wrists give nothing.
use std::fmt::Write as _;

use nalgebra::{Matrix3, Rotation3, Vector3};

/// The palm's offset along the arm's last frame's z, metres (`rh_palm pos="0 0 0.034"`).
pub const PALM_OFFSET: f64 = 0.034;

/// The six arm joints, unprefixed, base to palm (the benchmark's names).
pub const ARM_JOINTS: [&str; 6] = ["TransXJ", "TransYJ", "TransZJ", "RotXJ", "RotYJ", "RotZJ"];

/// Position gain and joint damping of the slides (N/m, N·s/m) and hinges (N·m/rad, N·m·s/rad).
pub const SLIDE_KP: f64 = 1000.0;
pub const SLIDE_DAMPING: f64 = 100.0;
pub const HINGE_KP: f64 = 100.0;
pub const HINGE_DAMPING: f64 = 10.0;
/// Armature of every arm joint; mass (kg) and diagonal inertia (kg·m²) of every arm link.
pub const ARMATURE: f64 = 0.01;
pub const LINK_MASS: f64 = 0.001;
pub const LINK_INERTIA: f64 = 0.0001;

/// Intrinsic x-y-z Euler angles of `r`: `r = Rx(a)·Ry(b)·Rz(c)`.
pub fn euler_intrinsic_xyz(r: &Matrix3<f64>) -> [f64; 3] {
    // rᵀ = Rz(−c)·Ry(−b)·Rx(−a): the static x-y-z angles of rᵀ are (−a, −b, −c).
    let (x, y, z) = Rotation3::from_matrix_unchecked(r.transpose()).euler_angles();
    [-x, -y, -z]
}

/// The rotation of intrinsic x-y-z Euler angles, `Rx(a)·Ry(b)·Rz(c)`.
pub fn from_euler_intrinsic_xyz(a: &[f64; 3]) -> Matrix3<f64> {
    (Rotation3::from_axis_angle(&Vector3::x_axis(), a[0])
        * Rotation3::from_axis_angle(&Vector3::y_axis(), a[1])
        * Rotation3::from_axis_angle(&Vector3::z_axis(), a[2]))
    .into_inner()
}

/// The six joint values that put the palm at rotation `r` and position `p`, both relative
/// to the arm's base.
pub fn joint_values(r: &Matrix3<f64>, p: &Vector3<f64>) -> [f64; 6] {
    let t = p - r * Vector3::new(0.0, 0.0, PALM_OFFSET);
    let e = euler_intrinsic_xyz(r);
    [t.x, t.y, t.z, e[0], e[1], e[2]]
}

/// The palm rotation and position (relative to the base) of six joint values.
pub fn palm_of(q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let r = from_euler_intrinsic_xyz(&[q[3], q[4], q[5]]);
    let p = Vector3::new(q[0], q[1], q[2]) + r * Vector3::new(0.0, 0.0, PALM_OFFSET);
    (r, p)
}

/// Name of an arm joint in a scene: `rh_arm_TransXJ`, ….
pub fn joint_name(prefix: &str, joint: &str) -> String {
    format!("{prefix}arm_{joint}")
}

/// Name of the arm's actuator driving `joint`: `rh_arm_A_TransXJ`, ….
pub fn actuator_name(prefix: &str, joint: &str) -> String {
    format!("{prefix}arm_A_{joint}")
}

/// Whether a joint or actuator name is a dummy arm's (the finger drive settings leave them be).
pub fn is_arm_element(name: &str) -> bool {
    ["rh_arm_", "lh_arm_"].iter().any(|p| name.starts_with(p))
}

/// The body the palm is attached to (the last link), at [`PALM_OFFSET`] along its z.
pub fn flange_body(prefix: &str) -> String {
    format!("{prefix}arm_{}", link_suffix(ARM_JOINTS.len() - 1))
}

fn link_suffix(k: usize) -> String {
    ARM_JOINTS[k].trim_end_matches('J').to_string() + "B"
}

/// The arm's MJCF: its bodies (for `<worldbody>`, base at the world origin) and its
/// actuators (for `<actuator>`). Links compensate gravity, as the benchmark's do.
pub fn mjcf(prefix: &str) -> (String, String) {
    let inertial = format!(
        r#"<inertial pos="0 0 0" mass="{LINK_MASS}" diaginertia="{LINK_INERTIA} {LINK_INERTIA} {LINK_INERTIA}"/>"#
    );
    let mut bodies = String::new();
    let _ = writeln!(
        bodies,
        r#"    <body name="{prefix}arm_base" gravcomp="1">{inertial}"#
    );
    for (k, joint) in ARM_JOINTS.iter().enumerate() {
        let axis = ["1 0 0", "0 1 0", "0 0 1"][k % 3];
        let indent = " ".repeat(6 + 2 * k);
        let _ = writeln!(
            bodies,
            r#"{indent}<body name="{prefix}arm_{}" gravcomp="1">{inertial}"#,
            link_suffix(k)
        );
        let (kind, range, damping) = if k < 3 {
            ("slide", "-1 1", SLIDE_DAMPING)
        } else {
            ("hinge", "-6.283 6.283", HINGE_DAMPING)
        };
        let _ = writeln!(
            bodies,
            r#"{indent}  <joint name="{}" type="{kind}" axis="{axis}" range="{range}" damping="{damping}" armature="{ARMATURE}"/>"#,
            joint_name(prefix, joint)
        );
    }
    for k in (0..=ARM_JOINTS.len()).rev() {
        let _ = writeln!(bodies, "{}</body>", " ".repeat(4 + 2 * k));
    }
    let mut actuators = String::new();
    for (k, joint) in ARM_JOINTS.iter().enumerate() {
        let (kp, range) = if k < 3 {
            (SLIDE_KP, "-1 1")
        } else {
            (HINGE_KP, "-6.283 6.283")
        };
        let _ = writeln!(
            actuators,
            r#"    <position name="{}" joint="{}" kp="{kp}" ctrlrange="{range}"/>"#,
            actuator_name(prefix, joint),
            joint_name(prefix, joint)
        );
    }
    (bodies, actuators)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_values_and_the_palm_pose_invert_each_other() {
        let r = from_euler_intrinsic_xyz(&[0.4, -1.1, 2.5]);
        let p = Vector3::new(0.05, -0.2, 0.13);
        let q = joint_values(&r, &p);
        let (r2, p2) = palm_of(&q);
        assert!((r2 - r).norm() < 1e-12 && (p2 - p).norm() < 1e-12);
    }

    #[test]
    fn the_chain_has_six_driven_joints_and_closes_its_bodies() {
        let (bodies, actuators) = mjcf("rh_");
        assert_eq!(bodies.matches("<joint ").count(), 6);
        assert_eq!(
            bodies.matches("<body ").count(),
            bodies.matches("</body>").count()
        );
        assert_eq!(actuators.matches("<position ").count(), 6);
        assert!(bodies.contains(&format!("name=\"{}\"", flange_body("rh_"))));
    }
}
