//! MuJoCo scenes: two hands plus an object.
