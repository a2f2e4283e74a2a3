//! The run's report: its tables (`summary.md`, `.csv`, `.json`) and `report.html` (the
//! tables, the run's best grasp and each object's best grasps in 3D, the energy curves),
//! built from what a run folder stores ([`write_report`]).
use anyhow::Context as _;

use super::{energy_history_plot, escape, Page, Scene, ViewOptions};
use crate::energy::EnergyBreakdown;
use crate::estimate::Calibration;
use crate::files::write_atomically;
use crate::hand::{Bimanual, HandModel, Side};
use crate::object::{ObjectInput, PreparedMesh};
use crate::optimize::HistoryRow;
use crate::run::record::{GraspRecord, OptimizeResult};
use crate::run::{RunDir, RunSpec};
use crate::tables::{read_run, summarise_with, Summary, VariantData};
use crate::validate::ObjectValidation;

/// Writes `summary.md`, `summary.csv`, `summary.json` and `report.html` into the run folder
/// from what is stored there, predicting with `cal`, and returns the summary.
pub fn write_report(dir: &RunDir, cal: &Calibration) -> anyhow::Result<Summary> {
    let (spec, data, pending) = read_run(dir)?;
    let summary = summarise_with(&spec, &data, pending, cal);
    let root = &dir.root;
    let markdown = summary.to_markdown() + &collision_note(dir, &spec);
    write_atomically(&root.join("summary.md"), markdown.as_bytes())?;
    write_atomically(&root.join("summary.csv"), summary.to_csv().as_bytes())?;
    write_atomically(&root.join("summary.json"), summary.to_json().as_bytes())?;
    let html = report_html(&spec, &data, &summary).context("cannot draw the report")?;
    write_atomically(&root.join("report.html"), html.as_bytes())?;
    Ok(summary)
}

/// The section of `summary.md` that says which collision pieces each object used, when some
/// object of the run is an object URDF (DexGraspNet/BimanGrasp layout: its CoACD pieces are
/// the simulator's and the energy's collision geometry); empty otherwise, so runs on meshes
/// alone keep their tables unchanged.
fn collision_note(dir: &RunDir, spec: &RunSpec) -> String {
    use crate::object::{urdf, ObjectInput};
    let urdfs: Vec<(&str, std::path::PathBuf)> = spec
        .objects
        .iter()
        .filter_map(|o| match ObjectInput::parse(&o.input) {
            ObjectInput::Urdf(p) => Some((o.name.as_str(), p)),
            _ => None,
        })
        .collect();
    if urdfs.is_empty() {
        return String::new();
    }
    let mut s = String::from("\n## Collision geometry\n\nThe convex pieces the simulator and the energy collided, per object:\n\n");
    for (name, path) in &urdfs {
        let ran = spec.conditions().iter().any(|c| {
            spec.variants
                .iter()
                .any(|&v| dir.grasps_path(&c.folder(v), name).is_file())
        });
        let line = match urdf::piece_files(path) {
            Ok(_) if !ran => format!(
                "- `{name}`: none yet, `{}` could not be used (see the failed objects above)",
                path.display()
            ),
            Ok(files) => format!(
                "- `{name}`: the {} pieces of `{}`: {}",
                files.len(),
                path.display(),
                files
                    .iter()
                    .map(|f| format!("`{f}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Err(e) => format!("- `{name}`: `{}` (unreadable now: {e})", path.display()),
        };
        s.push_str(&line);
        s.push('\n');
    }
    if urdfs.len() < spec.objects.len() {
        s.push_str("- every other object: our VHACD decomposition of its mesh\n");
    }
    s
}

/// How many viewers draw with WebGL before the rest fall back to a 2D canvas (browsers
/// keep about 16 WebGL contexts per page).
const WEBGL_VIEWERS: usize = 12;
/// Object meshes are decimated to this many triangles in the report (a YCB scan has 16k;
/// a run over 21 objects would otherwise weigh several megabytes in meshes alone).
const REPORT_OBJECT_FACES: usize = 6000;
/// Grasps shown per object and variant.
const SHOWN_PER_VARIANT: usize = 2;

fn report_html(spec: &RunSpec, data: &[VariantData], summary: &Summary) -> anyhow::Result<String> {
    let mut page = Page::new("dualgrasp run report");
    page.section("Run");
    page.paragraph(&format!("{}; {}.", summary.program, summary.settings));
    // The tables, from the same Markdown as summary.md; the run's best grasp right after the
    // headline table, so the first screen shows both.
    let md = summary.to_markdown();
    let mut sections: Vec<(String, String)> = Vec::new();
    for line in md.lines().skip_while(|l| !l.starts_with("## ")) {
        if let Some(h) = line.strip_prefix("## ") {
            sections.push((h.to_string(), String::new()));
        } else if let Some((_, body)) = sections.last_mut() {
            body.push_str(line);
            body.push('\n');
        }
    }
    let hands = (HandModel::load(Side::Left)?, HandModel::load(Side::Right)?);
    for (k, (heading, body)) in sections.iter().enumerate() {
        page.section(heading);
        let mut chunk = String::new();
        for line in body.lines() {
            if let Some(h) = line.strip_prefix("### ") {
                if !chunk.trim().is_empty() {
                    page.markdown_table(&chunk);
                }
                chunk.clear();
                page.raw(&format!("<h3>{}</h3>\n", escape(h)));
            } else {
                chunk.push_str(line);
                chunk.push('\n');
            }
        }
        if !chunk.trim().is_empty() {
            page.markdown_table(&chunk);
        }
        if k == 0 {
            if let Some(html) = best_of_run(spec, data, &hands)? {
                page.raw("<a id=\"best-grasp\"></a>\n");
                page.raw(&html);
            }
        }
    }

    prediction_plots(&mut page, summary);

    page.section("Best grasps per object");
    page.raw("<a id=\"grasps\"></a>\n");
    page.paragraph("Drag to turn, wheel to zoom, double-click to reset; the menu picks a grasp. Per variant the two grasps that hold at the most densities (then lowest energy). Hands are drawn with their collision geoms.");
    for (k, o) in spec.objects.iter().enumerate() {
        let mut frames: Vec<(String, &GraspRecord)> = Vec::new();
        for vd in data {
            let Some((_, Ok((opt, val)))) = vd.objects.iter().find(|(n, _)| *n == o.name) else {
                continue;
            };
            for r in best_grasps(opt, val.as_ref(), SHOWN_PER_VARIANT) {
                let g = r.grasp;
                frames.push((
                    format!(
                        "{} · grasp {} · E = {:.3} · {}",
                        vd.seen.folder(vd.variant),
                        g.index,
                        g.energy.total,
                        r.note
                    ),
                    g,
                ));
            }
        }
        if frames.is_empty() {
            continue;
        }
        let mesh = match PreparedMesh::load(
            ObjectInput::parse(&o.input),
            &o.name,
            spec.scaling,
            spec.units,
        ) {
            Ok(p) => p.mesh,
            Err(err) => {
                // The tables stand without the pictures (e.g. a committed run read where the
                // meshes are not installed): say why the picture is missing.
                page.raw(&format!("<h3>{}</h3>\n", escape(&o.name)));
                page.paragraph(&format!("No picture: {err} (install the meshes where the run found them, then `pipeline report` again)."));
                continue;
            }
        };
        let options = ViewOptions {
            force_2d: k + 1 >= WEBGL_VIEWERS,
            max_object_faces: REPORT_OBJECT_FACES,
            ..ViewOptions::default()
        };
        let mut scene = Scene::new(Bimanual::new(&hands.0, &hands.1), &mesh, &options);
        for (label, g) in &frames {
            scene.add_poses(label.clone(), &g.poses()?, g.hands);
        }
        page.raw(&format!("<h3>{}</h3>\n", escape(&o.name)));
        page.raw(&scene.to_html());
    }

    page.section("Energy over iterations");
    page.paragraph("Batch mean of each energy term (unweighted, log scale), averaged over the objects of each variant.");
    for vd in data {
        let histories: Vec<&[HistoryRow]> = vd
            .objects
            .iter()
            .filter_map(|(_, c)| c.as_ref().ok())
            .map(|(opt, _)| opt.history.as_slice())
            .collect();
        if let Some(mean) = mean_history(&histories) {
            page.raw(&energy_history_plot(
                &format!("{} — energy terms", vd.seen.folder(vd.variant)),
                &mean,
            ));
        }
    }
    Ok(page.finish())
}

/// Per protocol with predictions and simulated outcomes: predicted against simulated
/// success, one line per variant through its densities, beside the diagonal where a
/// prediction is exact.
fn prediction_plots(page: &mut Page, summary: &Summary) {
    let all: Vec<&Summary> = std::iter::once(summary).chain(&summary.protocols).collect();
    let shown: Vec<&&Summary> = all
        .iter()
        .filter(|s| s.validated && s.variants.iter().any(|v| !v.predicted.is_empty()))
        .collect();
    if shown.is_empty() {
        return;
    }
    page.section("Predicted against simulated success");
    page.paragraph(
        "Each line is a variant through the run's densities, at (simulated, predicted) success; on the line `exact` the prediction equals the simulator, and points above it flatter the grasps.",
    );
    for s in shown {
        let mut series = vec![super::plot::Series::new(
            "exact",
            vec![(0.0, 0.0), (100.0, 100.0)],
        )];
        for v in &s.variants {
            if v.predicted.is_empty() {
                continue;
            }
            series.push(super::plot::Series::new(
                v.key.clone(),
                v.success
                    .iter()
                    .zip(&v.predicted)
                    .map(|(r, p)| (r.pct(), *p))
                    .collect(),
            ));
        }
        let title = format!(
            "{}: predicted against simulated success",
            s.protocol.as_deref().unwrap_or("?")
        );
        page.raw(&super::plot::line_plot(
            &title,
            "simulated success, %",
            "predicted success, %",
            &series,
            false,
        ));
    }
}

/// A viewer of the run's best grasp: most densities held, then lowest energy, over every
/// variant and object (`None` when nothing finished).
fn best_of_run(
    spec: &RunSpec,
    data: &[VariantData],
    hands: &(HandModel, HandModel),
) -> anyhow::Result<Option<String>> {
    let mut best: Option<(usize, f64, String, &GraspRecord, &str)> = None;
    for vd in data {
        for (name, cell) in &vd.objects {
            let Ok((opt, val)) = cell else { continue };
            for r in best_grasps(opt, val.as_ref(), 1) {
                let g = r.grasp;
                let better = match &best {
                    None => true,
                    Some((h, e, ..)) => r.held > *h || (r.held == *h && g.energy.total < *e),
                };
                if better {
                    let label = format!(
                        "best grasp of the run: {name} · {} · grasp {} · {}",
                        vd.seen.folder(vd.variant),
                        g.index,
                        r.note
                    );
                    best = Some((r.held, g.energy.total, label, g, name.as_str()));
                }
            }
        }
    }
    let Some((_, _, label, g, name)) = best else {
        return Ok(None);
    };
    let Some(o) = spec.objects.iter().find(|o| o.name == name) else {
        return Ok(None);
    };
    let Ok(prepared) = PreparedMesh::load(
        ObjectInput::parse(&o.input),
        &o.name,
        spec.scaling,
        spec.units,
    ) else {
        return Ok(None);
    };
    let mesh = prepared.mesh;
    let options = ViewOptions {
        max_object_faces: REPORT_OBJECT_FACES,
        ..ViewOptions::default()
    };
    let mut scene = Scene::new(Bimanual::new(&hands.0, &hands.1), &mesh, &options);
    scene.add_poses(label, &g.poses()?, g.hands);
    Ok(Some(scene.to_html()))
}

/// A grasp ranked for display: how many densities it holds at, and a note saying where.
struct Ranked<'a> {
    grasp: &'a GraspRecord,
    held: usize,
    note: String,
}

/// The best `n` grasps of one object: most densities held, then lowest total energy.
fn best_grasps<'a>(
    opt: &'a OptimizeResult,
    val: Option<&ObjectValidation>,
    n: usize,
) -> Vec<Ranked<'a>> {
    let mut ranked: Vec<Ranked> = opt
        .grasps
        .iter()
        .map(
            |grasp| match val.and_then(|v| v.grasps.iter().find(|o| o.index == grasp.index)) {
                Some(o) => {
                    let ok: Vec<String> = o
                        .densities
                        .iter()
                        .filter(|d| d.success)
                        .map(|d| d.density.to_string())
                        .collect();
                    let note = if ok.is_empty() {
                        format!(
                            "fails ({})",
                            o.densities
                                .first()
                                .and_then(|d| d.failure.as_ref())
                                .map(|f| f.label())
                                .unwrap_or_default()
                        )
                    } else {
                        format!("holds at ρ = {}", ok.join(", "))
                    };
                    Ranked {
                        grasp,
                        held: ok.len(),
                        note,
                    }
                }
                None => Ranked {
                    grasp,
                    held: 0,
                    note: "not validated".into(),
                },
            },
        )
        .collect();
    ranked.sort_by(|a, b| {
        b.held
            .cmp(&a.held)
            .then(a.grasp.energy.total.total_cmp(&b.grasp.energy.total))
            .then(a.grasp.index.cmp(&b.grasp.index))
    });
    ranked.truncate(n);
    ranked
}

/// The row-wise mean of histories recorded at the same iterations (the shortest length).
fn mean_history(histories: &[&[HistoryRow]]) -> Option<Vec<HistoryRow>> {
    let len = histories.iter().map(|h| h.len()).min()?;
    if len == 0 {
        return None;
    }
    let n = histories.len() as f64;
    Some(
        (0..len)
            .map(|i| {
                let mut row = histories[0][i];
                let mut mean = EnergyBreakdown::default();
                for h in histories {
                    for (m, v) in mean.values_mut().into_iter().zip(h[i].mean.values()) {
                        *m += v / n;
                    }
                }
                row.mean = mean;
                row
            })
            .collect(),
    )
}
