//! One integration-test binary (links once: cheap on 2 cores).
mod common;
mod energy;
mod gpis;
mod hand;
mod object;
mod observe;
mod optimize;
mod penetration;
mod report;
mod run;
mod scene;
mod slurm;
mod sweep;
mod validate;
mod cli;
mod calibrate;
mod formats;
