//! SVG line plots without dependencies: axes with round ticks (linear, or decades on a log
//! y axis), a legend, one polyline per series. Points that cannot be drawn (not finite,
//! or ≤ 0 on a log axis) are left out and counted in a note, never turned into NaN.
use std::fmt::Write as _;

use super::escape;
use crate::energy::EnergyBreakdown;
use crate::optimize::HistoryRow;

/// One named line.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) in drawing order.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from its name and points.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
        }
    }
}

const WIDTH: f64 = 680.0;
const HEIGHT: f64 = 380.0;
const LEFT: f64 = 72.0;
const RIGHT: f64 = WIDTH - 180.0;
const TOP: f64 = 36.0;
const BOTTOM: f64 = HEIGHT - 52.0;

/// Distinguishable line colours (Tableau 10, then two more), reused cyclically.
const PALETTE: [&str; 12] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#000000", "#b8860b",
];

/// A line plot of `series` as a standalone `<svg>` element (680 × 380), with `log_y` a
/// base-10 y axis (non-positive values are left out and counted in a note).
pub fn line_plot(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> String {
    let mut dropped = 0usize;
    let drawable: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .filter_map(|&(x, y)| {
                    let y = if log_y && y > 0.0 {
                        y.log10()
                    } else if log_y {
                        f64::NAN
                    } else {
                        y
                    };
                    let ok = x.is_finite() && y.is_finite();
                    dropped += usize::from(!ok);
                    ok.then_some((x, y))
                })
                .collect()
        })
        .collect();
    let all = drawable.iter().flatten();
    let range = |f: fn(&(f64, f64)) -> f64| {
        all.clone().map(f).fold(None, |r: Option<(f64, f64)>, v| {
            Some(r.map_or((v, v), |(a, b)| (a.min(v), b.max(v))))
        })
    };
    let (xr, yr) = (range(|p| p.0), range(|p| p.1));
    let x_axis = linear_axis(xr.unwrap_or((0.0, 1.0)));
    let y_axis = if log_y {
        log_axis(yr.unwrap_or((0.0, 1.0)))
    } else {
        linear_axis(yr.unwrap_or((0.0, 1.0)))
    };
    let sx = |x: f64| LEFT + (x - x_axis.lo) / (x_axis.hi - x_axis.lo) * (RIGHT - LEFT);
    let sy = |y: f64| BOTTOM - (y - y_axis.lo) / (y_axis.hi - y_axis.lo) * (BOTTOM - TOP);

    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {WIDTH} {HEIGHT}\" width=\"{WIDTH}\" height=\"{HEIGHT}\" \
         font-family=\"sans-serif\" font-size=\"11\" class=\"plot\">\
         <rect x=\"0\" y=\"0\" width=\"{WIDTH}\" height=\"{HEIGHT}\" fill=\"#fff\"/>\
         <text x=\"{}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>",
        (LEFT + RIGHT) / 2.0,
        escape(title)
    );
    // Grid and ticks.
    for t in &x_axis.ticks {
        let x = sx(t.value);
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{TOP}\" x2=\"{x:.1}\" y2=\"{BOTTOM}\" stroke=\"#e4e4e4\"/>\
             <line x1=\"{x:.1}\" y1=\"{BOTTOM}\" x2=\"{x:.1}\" y2=\"{}\" stroke=\"#333\"/>\
             <text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            BOTTOM + 5.0,
            BOTTOM + 17.0,
            t.label
        );
    }
    for t in &y_axis.ticks {
        let y = sy(t.value);
        let (grid, len) = if t.label.is_empty() {
            ("#f2f2f2", 3.0)
        } else {
            ("#e4e4e4", 5.0)
        };
        let _ = write!(
            s,
            "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{RIGHT}\" y2=\"{y:.1}\" stroke=\"{grid}\"/>\
             <line x1=\"{}\" y1=\"{y:.1}\" x2=\"{LEFT}\" y2=\"{y:.1}\" stroke=\"#333\"/>",
            LEFT - len
        );
        if !t.label.is_empty() {
            let _ = write!(
                s,
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                LEFT - 8.0,
                y + 4.0,
                t.label
            );
        }
    }
    let _ = write!(
        s,
        "<rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#333\"/>\
         <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\
         <text transform=\"translate(16 {}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        RIGHT - LEFT,
        BOTTOM - TOP,
        (LEFT + RIGHT) / 2.0,
        HEIGHT - 14.0,
        escape(x_label),
        (TOP + BOTTOM) / 2.0,
        escape(y_label)
    );
    // Lines and legend.
    for (k, (series, points)) in series.iter().zip(&drawable).enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        if !points.is_empty() {
            let coords: Vec<String> = points
                .iter()
                .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
                .collect();
            let _ = write!(
                s,
                "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"1.6\" points=\"{}\"/>",
                coords.join(" ")
            );
            if let [(x, y)] = points[..] {
                let _ = write!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"{color}\"/>",
                    sx(x),
                    sy(y)
                );
            }
        }
        let y = TOP + 8.0 + 18.0 * k as f64;
        let name = if points.is_empty() {
            format!("{} (no data)", series.name)
        } else {
            series.name.clone()
        };
        let _ = write!(
            s,
            "<line x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"{color}\" stroke-width=\"2\"/>\
             <text x=\"{}\" y=\"{}\">{}</text>",
            RIGHT + 14.0,
            RIGHT + 34.0,
            RIGHT + 40.0,
            y + 4.0,
            escape(&name)
        );
    }
    if xr.is_none() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#888\">no data</text>",
            (LEFT + RIGHT) / 2.0,
            (TOP + BOTTOM) / 2.0
        );
    }
    if dropped > 0 {
        let why = if log_y {
            "not finite or ≤ 0 on the log scale"
        } else {
            "not finite"
        };
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"#888\">{dropped} point(s) left out ({why})</text>",
            RIGHT,
            TOP - 4.0
        );
    }
    s.push_str("</svg>");
    s
}

/// The batch mean of every energy term of `history` (one row every `record_every`
/// iterations) over iterations, terms that are zero throughout left out (they are
/// switched off or cannot occur), with `E_` names; `total` last.
pub fn energy_history_series(history: &[HistoryRow]) -> Vec<Series> {
    EnergyBreakdown::NAMES
        .iter()
        .enumerate()
        .filter_map(|(k, name)| {
            let points: Vec<(f64, f64)> = history
                .iter()
                .map(|r| (r.iteration as f64, r.mean.values()[k]))
                .collect();
            let name = if *name == "total" {
                "total (weighted)".to_string()
            } else {
                format!("E_{name}")
            };
            points
                .iter()
                .any(|p| p.1 != 0.0)
                .then(|| Series::new(name, points))
        })
        .collect()
}

/// [`energy_history_series`] as a log-scale plot.
pub fn energy_history_plot(title: &str, history: &[HistoryRow]) -> String {
    line_plot(
        title,
        "iteration",
        "batch mean (log)",
        &energy_history_series(history),
        true,
    )
}

struct Tick {
    value: f64,
    label: String,
}

struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<Tick>,
}

/// Round bounds around `(min, max)` with about five ticks at 1, 2 or 5 × 10ᵏ.
fn linear_axis((min, max): (f64, f64)) -> Axis {
    let (mut min, mut max) = (min, max);
    if max - min <= 1e-12 * max.abs().max(min.abs()) {
        let pad = if min.abs() > 0.0 {
            0.1 * min.abs()
        } else {
            1.0
        };
        min -= pad;
        max += pad;
    }
    let raw = (max - min) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let lo = (min / step).floor() * step;
    let hi = (max / step).ceil() * step;
    let n = ((hi - lo) / step).round() as usize;
    let decimals = (-step.log10()).ceil().max(0.0) as usize;
    let ticks = (0..=n)
        .map(|i| {
            let v = lo + i as f64 * step;
            let label = if v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
                format!("{v:.1e}")
            } else {
                format!("{:.*}", decimals, v + 0.0)
            };
            Tick { value: v, label }
        })
        .collect();
    Axis { lo, hi, ticks }
}

/// Whole decades around `(min, max)` (already log10), labelled 10ᵏ, every decade up to 8
/// of them; unlabelled 2…9 minor ticks when there are at most three.
fn log_axis((min, max): (f64, f64)) -> Axis {
    let lo = min.floor();
    let mut hi = max.ceil();
    if hi <= lo {
        hi = lo + 1.0;
    }
    let decades = (hi - lo) as usize;
    let stride = decades.div_ceil(8).max(1);
    let mut ticks = Vec::new();
    for d in (0..=decades).step_by(stride) {
        let k = lo as i64 + d as i64;
        ticks.push(Tick {
            value: k as f64,
            label: format!("10<tspan dy=\"-5\" font-size=\"8\">{k}</tspan>"),
        });
    }
    if decades <= 3 {
        for d in 0..decades {
            for m in 2..10 {
                ticks.push(Tick {
                    value: lo + d as f64 + (m as f64).log10(),
                    label: String::new(),
                });
            }
        }
    }
    Axis { lo, hi, ticks }
}
