//! dualgrasp: bimanual dexterous grasp synthesis for two Shadow hands, validated in MuJoCo.
pub mod hand;
pub mod object;
pub mod scene;
