fn main() {
    let m = mujoco_rs::prelude::MjModel::from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>").unwrap();
    println!("nq={}", m.ffi().nq);
}
