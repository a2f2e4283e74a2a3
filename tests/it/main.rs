//! One integration-test binary (links once: cheap on 2 cores).
#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays; test tables of closures
mod calibrate;
mod cli;
mod closing;
mod common;
mod diffusion;
mod docs;
mod energy;
mod experiment;
mod formats;
mod friction;
mod gpis;
mod hand;
mod object;
mod observe;
mod optimize;
mod penetration;
mod protocols;
mod report;
mod run;
mod scene;
mod slurm;
mod stored;
mod sweep;
mod validate;
