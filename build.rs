//! Checks that MuJoCo has been set up and gives the binaries an rpath to it, so that
//! nothing has to be exported before running them.
use std::path::PathBuf;

const MUJOCO_VERSION: &str = "3.17.0";

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let lib_dir = root.join(".mujoco").join("lib");
    let lib = lib_dir.join(format!("libmujoco.so.{MUJOCO_VERSION}"));
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        panic!(
            "\n\nMuJoCo {MUJOCO_VERSION} is not set up: {} is missing.\n\
             Fix: run `scripts/setup.sh` in {} (it fetches the PyPI wheel mujoco=={MUJOCO_VERSION}).\n",
            lib.display(),
            root.display()
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
}
