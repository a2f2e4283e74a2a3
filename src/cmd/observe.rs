//! `pipeline observe`: what a depth camera sees of each object from 1, 2 or 3 viewpoints
//! (ray cast on the true mesh, with depth noise), and how well a GPIS fitted to that cloud
//! matches the true object. The clouds and GPIS are the ones `pipeline run --observe`
//! plans on; this command shows them without optimising anything.
//!
//! Writes into `--out`, per object `<object>/`:
//! - `cloud_<k>views.ply`: the cloud seen from k views (ASCII PLY, `x y z nx ny nz`, object
//!   frame, metres);
//! - `observe.json`: the settings, and per view count the viewpoints, the number of points
//!   (per view too) and the GPIS quality figures ([`GpisQuality`]);
//! - `observe.html`: self-contained and offline, the figures and, per view count, the true
//!   mesh with the cloud drawn over it;
//!
//! or `error.txt` for an object that could not be prepared or observed; the others go on
//! and the exit code is 1. Files hold no wall-clock timings, and every draw is seeded, so
//! a rerun with the same settings writes the same bytes. Every file is written atomically.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use dualgrasp::files::write_atomically;
use dualgrasp::object::{point_cloud_ply, ObjectModel, ObjectRef};
use dualgrasp::partial::observe::{default_views, Projection, Sensor, MAX_DEFAULT_VIEWS};
use dualgrasp::partial::{
    GpisQuality, PartialObject, PartialSettings, PROBE_MARGIN, PROBE_OFFSET, QUALITY_POINTS,
    SEEN_RADIUS,
};
use dualgrasp::report::{escape, Page, Scene, ViewOptions};
use serde::Serialize;

use super::common::{object_list, ObjectArgs};
use super::progress::Terminal;
use dualgrasp::progress::{Progress as _, Stage, Update};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Objects: a folder of OBJ/STL/PLY files (or of one folder per object), one mesh
    /// file, `embedded` (the objects that ship with the program) or one embedded name.
    #[arg(long, default_value = "embedded")]
    pub objects: String,
    /// Numbers of views to observe from, comma-separated (1–3: the default viewpoints,
    /// 120° apart around the object, 30° above it).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub views: Vec<usize>,
    /// Depth noise (standard deviation), metres; 0 for exact hits [default: 0.001, or the
    /// config's].
    #[arg(long, allow_negative_numbers = true)]
    pub noise: Option<f64>,
    /// Rays per image side [default: 64, or the config's].
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Camera distance from the object centre, metres [default: 0.5, or the config's].
    #[arg(long, allow_negative_numbers = true)]
    pub distance: Option<f64>,
    /// Seed of the depth noise [default: 0, or the config's].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Partial-view settings (JSON, as `partial` in a run's run.json): `{"sensor": {...},
    /// "gpis": {...}, "seed": N}`, every key optional, unknown keys refused. The options
    /// above override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/observe")]
    pub out: PathBuf,
    /// No progress bar (also off when standard error is not a terminal).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub object: ObjectArgs,
}

/// `observe.json`.
#[derive(Serialize)]
struct ObserveFile<'a> {
    program: String,
    object: &'a str,
    source: ObjectRef,
    settings: &'a PartialSettings,
    /// How the quality figures were taken.
    quality_method: QualityMethod,
    observations: Vec<Observation>,
}

#[derive(Serialize)]
struct QualityMethod {
    surface_points: usize,
    probe_offset: f64,
    probe_margin: f64,
    seen_radius: f64,
    distance: &'static str,
}

/// One view count of one object.
#[derive(Serialize)]
struct Observation {
    views: usize,
    /// Unit directions from the object centre toward each camera.
    directions: Vec<[f64; 3]>,
    points: usize,
    points_per_view: Vec<usize>,
    cloud: String,
    gpis_training_points: usize,
    gpis_surface_points: usize,
    quality: GpisQuality,
}

/// Point colours, one per view (the object is grey so they stand out).
const VIEW_COLORS: [[u8; 3]; MAX_DEFAULT_VIEWS] = [[215, 60, 40], [40, 110, 215], [235, 165, 20]];
const OBJECT_COLOR: [u8; 3] = [178, 180, 176];

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let settings = settings(&args)?;
    let mut views = args.views.clone();
    views.sort_unstable();
    views.dedup();
    let objects = object_list(&args.objects)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let terminal = Terminal::new(args.quiet, "object×views");
    let total = (objects.len() * views.len()) as u64;
    let mut rows: Vec<(String, Result<Vec<Observation>, String>)> = Vec::new();
    for (k, (name, spec)) in objects.iter().enumerate() {
        let done = (k * views.len()) as u64;
        let report = |n: usize| {
            terminal.update(&Update {
                stage: Stage::Run,
                done: done + n as u64,
                total,
                message: name,
            })
        };
        report(0);
        let dir = args.out.join(name);
        let result = observe_object(name, spec, &views, &settings, &args, &dir, &report)
            .map_err(|e| format!("{e:#}"));
        if let Err(msg) = &result {
            terminal.println(&format!("observe: {name}: error: {msg}"));
            record_failure(&dir, msg)?;
        }
        report(views.len());
        rows.push((name.clone(), result));
    }
    terminal.finish();
    print_table(&settings, &rows, &args.out);
    let failed = rows.iter().filter(|(_, r)| r.is_err()).count();
    if failed > 0 {
        eprintln!("observe: {failed} of {} objects failed (see above and their error.txt); the others were written", rows.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The partial-view settings: the config file's (or the defaults), then the options given.
/// Bad values are refused here, before any work, naming the option or file that set them.
fn settings(args: &Args) -> anyhow::Result<PartialSettings> {
    if let Some(bad) = args
        .views
        .iter()
        .find(|k| !(1..=MAX_DEFAULT_VIEWS).contains(*k))
    {
        anyhow::bail!(
            "--views takes numbers of views from 1 to {MAX_DEFAULT_VIEWS} (the default viewpoints, 120° apart around the object), got {bad}; e.g. --views 1,2,3"
        );
    }
    if args.views.is_empty() {
        anyhow::bail!("--views is empty; give numbers of views from 1 to {MAX_DEFAULT_VIEWS}, e.g. --views 1,2,3");
    }
    if let Some(noise) = args.noise {
        if !(noise >= 0.0 && noise.is_finite()) {
            anyhow::bail!("--noise is the standard deviation of the depth noise in metres and cannot be negative or infinite, got {noise}; use 0 for exact depths or e.g. 0.001 for 1 mm");
        }
    }
    if let Some(r) = args.resolution {
        if !(1..=4096).contains(&r) {
            anyhow::bail!("--resolution is the number of rays per image side, 1 to 4096, got {r} (64 gives 4096 rays per view)");
        }
    }
    if let Some(d) = args.distance {
        if !(d > 0.0 && d.is_finite()) {
            anyhow::bail!("--distance is the camera distance from the object centre in metres and must be positive, got {d} (e.g. 0.5)");
        }
    }
    let mut s = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read --config {}", path.display()))?;
            let s: PartialSettings = serde_json::from_str(&text).with_context(|| {
                format!("--config {}: not partial-view settings (keys: sensor {{resolution, distance, noise, projection}}, gpis {{...}}, seed)", path.display())
            })?;
            let named = |e: &dyn std::fmt::Display| {
                anyhow::anyhow!("--config {}: {e}; fix the file", path.display())
            };
            s.sensor.check().map_err(|e| named(&e))?;
            s.gpis.check().map_err(|e| named(&e))?;
            s
        }
        None => PartialSettings::default(),
    };
    let sensor = Sensor {
        noise: args.noise.unwrap_or(s.sensor.noise),
        resolution: args.resolution.unwrap_or(s.sensor.resolution),
        distance: args.distance.unwrap_or(s.sensor.distance),
        ..s.sensor
    };
    s.sensor = sensor;
    s.seed = args.seed.unwrap_or(s.seed);
    Ok(s)
}

/// Observes one object from each view count, writes its files, and returns what it found.
fn observe_object(
    name: &str,
    spec: &str,
    views: &[usize],
    settings: &PartialSettings,
    args: &Args,
    dir: &Path,
    views_done: &dyn Fn(usize),
) -> anyhow::Result<Vec<Observation>> {
    let mut object = args.object.load(spec)?;
    object.name = name.to_string();
    let mut observed = Vec::new();
    for &k in views {
        // Its message already holds the cause (which it also names as its source).
        let partial = PartialObject::observe(name, &object.mesh, k, settings)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        observed.push(partial);
        views_done(observed.len());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let _ = std::fs::remove_file(dir.join("error.txt"));
    let mut observations = Vec::new();
    for p in &observed {
        let file = format!("cloud_{}views.ply", p.views);
        let points: Vec<_> = p.cloud.iter().map(|c| c.point).collect();
        let comments = [
            format!(
                "dualgrasp {}: {name} seen from {} view(s), object frame, metres",
                env!("CARGO_PKG_VERSION"),
                p.views
            ),
            format!("sensor {}", serde_json::to_string(&settings.sensor)?),
            format!("seed {}", settings.seed),
        ];
        let comments: Vec<&str> = comments.iter().map(String::as_str).collect();
        write_atomically(
            &dir.join(&file),
            point_cloud_ply(&points, &comments).as_bytes(),
        )?;
        let directions = default_views(p.views)?
            .iter()
            .map(|d| [d.x, d.y, d.z])
            .collect();
        let points_per_view = (0..p.views)
            .map(|v| p.cloud.iter().filter(|c| c.view == v).count())
            .collect();
        observations.push(Observation {
            views: p.views,
            directions,
            points: p.cloud.len(),
            points_per_view,
            cloud: file,
            gpis_training_points: p.gpis.training_points().len(),
            gpis_surface_points: p.gpis.surface_count(),
            quality: p.quality(&object),
        });
    }
    let summary = ObserveFile {
        program: format!("dualgrasp {}", env!("CARGO_PKG_VERSION")),
        object: name,
        source: args.object.object_ref(spec),
        settings,
        quality_method: QualityMethod {
            surface_points: QUALITY_POINTS,
            probe_offset: PROBE_OFFSET,
            probe_margin: PROBE_MARGIN,
            seen_radius: SEEN_RADIUS,
            distance: "the GPIS's ObjectField distance (posterior mean × distance_scale, extended past its box)",
        },
        observations,
    };
    write_atomically(
        &dir.join("observe.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    write_atomically(
        &dir.join("observe.html"),
        page(&object, &summary, &observed).as_bytes(),
    )?;
    Ok(summary.observations)
}

/// An object that failed: its error in `error.txt`, and no summary left from an earlier run
/// that would claim otherwise.
fn record_failure(dir: &Path, message: &str) -> anyhow::Result<()> {
    for stale in ["observe.json", "observe.html"] {
        let _ = std::fs::remove_file(dir.join(stale));
    }
    dualgrasp::files::record_failure(dir, message)
}

fn mm(metres: f64) -> String {
    format!("{:.2}", metres * 1000.0)
}

fn pct(fraction: f64) -> String {
    format!("{:.1}", 100.0 * fraction)
}

fn variance(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.2e}"))
}

/// Azimuth and elevation of a viewing direction, degrees.
fn angles(d: &[f64; 3]) -> (f64, f64) {
    (
        d[1].atan2(d[0]).to_degrees().rem_euclid(360.0),
        d[2].atan2(d[0].hypot(d[1])).to_degrees(),
    )
}

fn sensor_text(s: &PartialSettings) -> String {
    let r = s.sensor.resolution;
    let projection = match s.sensor.projection {
        Projection::Pinhole => "pinhole",
        Projection::Orthographic => "orthographic",
    };
    format!(
        "{r}×{r} rays {projection} at {} m, depth noise σ = {} mm, seed {}",
        s.sensor.distance,
        s.sensor.noise * 1000.0,
        s.seed
    )
}

/// `observe.html`: the figures, then one viewer per view count (true mesh, cloud by view).
fn page(object: &ObjectModel, summary: &ObserveFile, observed: &[PartialObject]) -> String {
    let mut page = Page::new(format!("dualgrasp observe: {}", summary.object));
    page.section("Point clouds and the GPIS fitted to them");
    page.paragraph(&format!(
        "{}: ray cast on the true mesh from the default viewpoints (120° apart in azimuth, 30° above the horizontal); {}. A GPIS (SpringGrasp, appendix F) is fitted to each cloud.",
        summary.object,
        sensor_text(summary.settings)
    ));
    let headers = [
        "views",
        "points",
        "true surface seen %",
        "mean |d| mm",
        "max |d| mm",
        "sign right %",
        "inside %",
        "outside %",
        "variance seen m³",
        "variance unseen m³",
    ];
    let rows: Vec<Vec<String>> = summary
        .observations
        .iter()
        .map(|o| {
            let q = &o.quality;
            vec![
                o.views.to_string(),
                o.points.to_string(),
                pct(q.seen_points as f64 / q.surface_points.max(1) as f64),
                mm(q.mean_abs_distance),
                mm(q.max_abs_distance),
                pct(q.sign_accuracy),
                pct(q.sign_accuracy_inside),
                pct(q.sign_accuracy_outside),
                variance(q.variance_seen),
                variance(q.variance_unseen),
            ]
        })
        .collect();
    page.table(&headers, &rows);
    page.paragraph(&format!(
        "Measured on {} true surface points (a farthest-point sample of the mesh), which the fit never saw: d is the GPIS distance the planner's energy reads; \"sign right\" counts the points moved {} mm in and out along the true normal where the GPIS has the true mesh's sign (probes within {} mm of the true surface left out); a point is seen when a cloud point lies within {} mm. Variance is the GPIS posterior variance (m³).",
        summary.quality_method.surface_points,
        summary.quality_method.probe_offset * 1000.0,
        summary.quality_method.probe_margin * 1000.0,
        summary.quality_method.seen_radius * 1000.0,
    ));
    page.raw("<p style=\"font-size:13px;color:#555\">Grey: the true mesh. Dots: the observed points, coloured by the view that saw them. Drag to turn, wheel to zoom, double-click to reset.</p>");
    let options = ViewOptions {
        width: 380,
        height: 320,
        object_color: OBJECT_COLOR,
        max_object_faces: 6000,
        // About a third of the rays' spacing on the object (the image spans its bounding
        // sphere plus 10 %), so dots neither vanish on a large object nor merge on a small one.
        point_radius: 0.35 * 2.2 * (0.5 * object.mesh.bounds().diagonal())
            / summary.settings.sensor.resolution as f64,
        // Noisy points lie up to a few σ under the surface; points facing away are not drawn,
        // so the lift can exceed a thin wall.
        point_lift: 0.002 + 3.0 * summary.settings.sensor.noise,
        ..ViewOptions::default()
    };
    let mut figures = String::from("<div>");
    for (o, p) in summary.observations.iter().zip(observed) {
        let mut scene = Scene::object_only(&object.mesh, &options);
        for (v, color) in VIEW_COLORS.iter().enumerate().take(p.views) {
            let points: Vec<_> = p
                .cloud
                .iter()
                .filter(|c| c.view == v)
                .map(|c| c.point)
                .collect();
            let (az, el) = angles(&o.directions[v]);
            scene.add_surface_points(
                format!("view {} ({az:.0}°, {el:.0}°): {}", v + 1, points.len()),
                &points,
                *color,
            );
        }
        figures.push_str(&format!(
            "<figure style=\"display:inline-block;width:{}px;margin:0 4px 10px 0;vertical-align:top\"><figcaption style=\"font-weight:600\">{}</figcaption>{}</figure>",
            options.width + 12,
            escape(&format!("{} view{}: {} points", o.views, if o.views == 1 { "" } else { "s" }, o.points)),
            scene.to_html()
        ));
    }
    figures.push_str("</div>");
    page.raw(&figures);
    page.finish()
}

/// The one-screen table on the terminal.
fn print_table(
    settings: &PartialSettings,
    rows: &[(String, Result<Vec<Observation>, String>)],
    out: &Path,
) {
    println!("observe: {}", sensor_text(settings));
    let w = rows
        .iter()
        .map(|(name, _)| name.chars().count())
        .max()
        .unwrap_or(0)
        .max(6);
    println!(
        "{:<w$} {:>5} {:>7} {:>7} {:>10} {:>10} {:>7} {:>10} {:>10}",
        "object",
        "views",
        "points",
        "seen %",
        "mean |d|",
        "max |d|",
        "sign %",
        "var seen",
        "var unseen"
    );
    for (name, result) in rows {
        match result {
            Ok(observations) => {
                for o in observations {
                    let q = &o.quality;
                    println!(
                        "{:<w$} {:>5} {:>7} {:>7} {:>7} mm {:>7} mm {:>7} {:>10} {:>10}",
                        name,
                        o.views,
                        o.points,
                        pct(q.seen_points as f64 / q.surface_points.max(1) as f64),
                        mm(q.mean_abs_distance),
                        mm(q.max_abs_distance),
                        pct(q.sign_accuracy),
                        variance(q.variance_seen),
                        variance(q.variance_unseen)
                    );
                }
            }
            Err(_) => println!(
                "{name:<w$} failed (see {})",
                out.join(name).join("error.txt").display()
            ),
        }
    }
    println!(
        "|d|: GPIS distance on {QUALITY_POINTS} true surface points; sign %: points moved {} mm in/out along the true normal with the true sign; variance in m³. Files in {}/<object>/ (observe.html to look)",
        PROBE_OFFSET * 1000.0,
        out.display()
    );
}
