//! Many grasps on worker threads: one MjData set per worker, the models shared.
use rayon::prelude::*;

use super::outcome::GraspOutcome;
use super::sim::{GraspPoses, MotionSample, ValidateError, Validator};
use crate::progress::{Progress, Stage, Update};

/// Where a batch reports each validated grasp (as the [`Stage::Validate`] stage), and what
/// the batch is called there.
pub type BatchProgress<'a> = (&'a dyn Progress, &'a str);

/// Validates `grasps` on `threads` workers (0: one per core). Outcomes come back in input
/// order and do not depend on the thread count.
pub fn validate_batch(
    validator: &Validator,
    grasps: &[GraspPoses],
    threads: usize,
    progress: Option<BatchProgress>,
) -> Result<Vec<GraspOutcome>, ValidateError> {
    Ok(run_batch(validator, grasps, threads, progress, false)?
        .into_iter()
        .map(|(o, _)| o)
        .collect())
}

/// [`validate_batch`], also recording every hold test's object motion: per grasp, its
/// outcome (the same as without recording) and its samples.
pub fn validate_batch_recording(
    validator: &Validator,
    grasps: &[GraspPoses],
    threads: usize,
    progress: Option<BatchProgress>,
) -> Result<Vec<(GraspOutcome, Vec<MotionSample>)>, ValidateError> {
    run_batch(validator, grasps, threads, progress, true)
}

fn run_batch(
    validator: &Validator,
    grasps: &[GraspPoses],
    threads: usize,
    progress: Option<BatchProgress>,
    record: bool,
) -> Result<Vec<(GraspOutcome, Vec<MotionSample>)>, ValidateError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    let done = std::sync::atomic::AtomicUsize::new(0);
    pool.install(|| {
        grasps
            .par_iter()
            .map_init(
                || {
                    if record {
                        validator.recording_workspace()
                    } else {
                        validator.workspace()
                    }
                },
                |ws, g| {
                    let r = validator.validate(g, ws).map(|o| (o, ws.take_motion()));
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    if let Some((p, message)) = progress {
                        p.update(&Update {
                            stage: Stage::Validate,
                            done: n as u64,
                            total: grasps.len() as u64,
                            message,
                        });
                    }
                    r
                },
            )
            .collect()
    })
}

/// Validates every grasp of one optimiser result on the object's convex `pieces`: the
/// hands are those of the records (one for single-hand variants). With `record_motion`,
/// also every hold test's object motion, in grasp order (else none).
pub fn validate_result(
    result: &crate::run::record::OptimizeResult,
    pieces: &[crate::object::Mesh],
    densities: &[f64],
    config: &super::ValidationConfig,
    threads: usize,
    progress: Option<BatchProgress>,
    record_motion: bool,
) -> Result<(super::ObjectValidation, Vec<MotionSample>), ValidateError> {
    let t0 = std::time::Instant::now();
    let (sides, poses) = super::poses_from_records(&result.grasps)?;
    let unclosed = poses.iter().filter(|p| p.closing.is_none()).count();
    if config.stages.squeeze == super::Squeeze::Designed && unclosed > 0 {
        log::warn!(
            "{}: {unclosed} of {} grasps carry no pregrasp and squeeze of their own (written before grasps had them); they close by {} × and {} × their finger angles",
            result.object,
            poses.len(),
            config.stages.pregrasp_scale,
            config.stages.squeeze_scale
        );
    }
    let validator = Validator::new(&result.object, pieces, &sides, densities, config)?;
    let (grasps, motion): (Vec<GraspOutcome>, Vec<Vec<MotionSample>>) =
        run_batch(&validator, &poses, threads, progress, record_motion)?
            .into_iter()
            .unzip();
    let validation = super::ObjectValidation {
        object: result.object.clone(),
        densities: validator.densities(),
        masses: validator.masses(),
        tests: validator
            .tests()
            .iter()
            .map(|t| t.name.to_string())
            .collect(),
        grasps,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((validation, motion.concat()))
}
