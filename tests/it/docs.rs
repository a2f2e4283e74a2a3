//! The documentation cannot drift from the committed runs. README's headline tables (and
//! any table in docs/ or results/README.md marked the same way) are compared number by
//! number with the committed `summary.json` they name; README stays a guide of at most
//! about 300 lines; the docs carry no development history (numbered rounds, issue numbers);
//! their relative links resolve.
//!
//! A table is marked by an HTML comment on the line before it:
//! `<!-- headline: results/ycb_dexycb bimangrasp -->` (README's tables, which must list every
//! variant of the run) or `<!-- checked: results/ycb_dexycb gravity6 -->` (other tables,
//! whose rows are checked as far as they go). In a marked table a column headed
//! `ours ρ = 5000` holds our success at that density, `61.6` or `61.6 [56.3, 66.6]` (the rate
//! and its 95 % Wilson interval, percent), and `—` where we have no such row; a column
//! headed `paper ρ = 5000` holds the BimanGrasp paper's figure. A row names its variant in
//! backticks in its first cell (`` Both Hands (`baseline`) ``).
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::common::repo_root;

/// BimanGrasp's published success rates (percent) at ρ = 5000 / 2500 / 500, keyed by the
/// variant of ours that corresponds to each row.
const PAPER: [(&str, [f64; 3]); 5] = [
    ("baseline", [41.02, 54.03, 71.42]),
    ("uni2bim", [32.87, 45.26, 56.69]),
    ("left", [23.38, 41.48, 68.42]),
    ("right", [21.85, 41.95, 68.48]),
    ("diffusion", [42.39, 54.06, 69.87]),
];
const PAPER_DENSITIES: [f64; 3] = [5000.0, 2500.0, 500.0];

/// README's tables that must be there.
const HEADLINES: [(&str, &str); 2] = [
    ("results/ycb_dexycb", "bimangrasp"),
    ("results/embedded", "gravity6"),
];

/// README's length limit, lines.
const README_MAX_LINES: usize = 320;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// README.md, CHANGELOG.md, results/README.md and every docs/*.md.
fn doc_files() -> Vec<PathBuf> {
    let root = repo_root();
    let mut files = vec![root.join("README.md"), root.join("results/README.md")];
    if root.join("CHANGELOG.md").is_file() {
        files.push(root.join("CHANGELOG.md"));
    }
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// A marked table: where it is, what it names, its header and data rows (cells trimmed).
struct Table {
    place: String,
    headline: bool,
    folder: String,
    protocol: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|').trim_end_matches('|');
    inner.split('|').map(|c| c.trim().to_string()).collect()
}

fn marked_tables(file: &Path) -> Vec<Table> {
    let text = read(file);
    let lines: Vec<&str> = text.lines().collect();
    let mut tables = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let line = line.trim();
        let (headline, rest) = if let Some(rest) = line.strip_prefix("<!-- headline:") {
            (true, rest)
        } else if let Some(rest) = line.strip_prefix("<!-- checked:") {
            (false, rest)
        } else {
            continue;
        };
        let place = format!("{}:{}", file.display(), i + 1);
        let words: Vec<&str> = rest.trim_end_matches("-->").split_whitespace().collect();
        assert_eq!(
            words.len(),
            2,
            "{place}: a table marker names a results folder and a protocol: {line}"
        );
        let body: Vec<&str> = lines[i + 1..]
            .iter()
            .skip_while(|l| l.trim().is_empty())
            .take_while(|l| l.trim_start().starts_with('|'))
            .copied()
            .collect();
        assert!(
            body.len() >= 3,
            "{place}: no table (header, separator, rows) after the marker"
        );
        assert!(
            body[1].contains("---"),
            "{place}: the table's second line is not a separator"
        );
        tables.push(Table {
            place,
            headline,
            folder: words[0].to_string(),
            protocol: words[1].to_string(),
            header: cells(body[0]),
            rows: body[2..].iter().map(|l| cells(l)).collect(),
        });
    }
    tables
}

/// The committed summary of `folder` under `protocol`: the file's top level when that is
/// its protocol, else the entry of `protocols[]` that is.
fn summary_under(folder: &str, protocol: &str) -> Value {
    let path = repo_root().join(folder).join("summary.json");
    let top: Value =
        serde_json::from_str(&read(&path)).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if top["protocol"] == protocol {
        return top;
    }
    top["protocols"]
        .as_array()
        .and_then(|all| all.iter().find(|s| s["protocol"] == protocol))
        .cloned()
        .unwrap_or_else(|| panic!("{}: no summary under protocol {protocol}", path.display()))
}

/// Every number in a cell, with the count of its printed decimals (`−` read as minus).
fn numbers(cell: &str) -> Vec<(f64, usize)> {
    let text = cell.replace('−', "-");
    let mut out = Vec::new();
    let mut token = String::new();
    for c in text.chars().chain(std::iter::once(' ')) {
        if c.is_ascii_digit() || c == '.' || (c == '-' && token.is_empty()) {
            token.push(c);
            continue;
        }
        let t = token.trim_end_matches('.');
        if t.chars().any(|c| c.is_ascii_digit()) {
            let decimals = t.split_once('.').map_or(0, |(_, d)| d.len());
            out.push((
                t.parse::<f64>()
                    .unwrap_or_else(|e| panic!("{t:?} in {cell:?}: {e}")),
                decimals,
            ));
        }
        token.clear();
    }
    out
}

/// Whether `printed`, written with `decimals` decimals, is `value` rounded.
fn agrees(printed: f64, decimals: usize, value: f64) -> bool {
    (printed - value).abs() <= 0.5 * 10f64.powi(-(decimals as i32)) + 1e-9
}

/// The columns headed `<prefix> ρ = N`: (column, N).
fn density_columns(header: &[String], prefix: &str) -> Vec<(usize, f64)> {
    header
        .iter()
        .enumerate()
        .filter_map(|(i, h)| {
            let rest = h.strip_prefix(prefix)?.trim().strip_prefix("ρ =")?;
            Some((i, rest.trim().parse::<f64>().ok()?))
        })
        .collect()
}

/// The variant a row names in backticks in its first cell.
fn row_key(first: &str) -> Option<&str> {
    let (_, rest) = first.split_once('`')?;
    Some(rest.split_once('`')?.0)
}

/// Every failure of one table against its summary, as messages.
fn check(table: &Table) -> Vec<String> {
    let summary = summary_under(&table.folder, &table.protocol);
    let densities: Vec<f64> = summary["densities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_f64().unwrap())
        .collect();
    let variants = summary["variants"].as_array().unwrap();
    let ours = density_columns(&table.header, "ours");
    let paper = density_columns(&table.header, "paper");
    let mut errors = Vec::new();
    let place = &table.place;
    if ours.is_empty() {
        errors.push(format!("{place}: no column headed `ours ρ = N`"));
    }
    let mut seen = BTreeSet::new();
    for row in &table.rows {
        let first = &row[0];
        let key = row_key(first);
        for &(col, density) in &ours {
            let Some(cell) = row.get(col) else {
                errors.push(format!("{place}: row {first:?} has no column {col}"));
                continue;
            };
            let got = numbers(cell);
            let Some(key) = key else {
                if !got.is_empty() {
                    errors.push(format!("{place}: row {first:?} names no variant (`key`) but has our number {cell:?}"));
                }
                continue;
            };
            let Some(variant) = variants.iter().find(|v| v["key"] == key) else {
                errors.push(format!(
                    "{place}: {}/summary.json has no variant {key}",
                    table.folder
                ));
                continue;
            };
            let Some(k) = densities.iter().position(|&d| d == density) else {
                errors.push(format!(
                    "{place}: {} has no density {density}",
                    table.folder
                ));
                continue;
            };
            let s = &variant["success"][k];
            let (count, total) = (s["count"].as_f64().unwrap(), s["total"].as_f64().unwrap());
            let rate = 100.0 * count / total;
            let low = s["ci95_pct"][0].as_f64().unwrap();
            let high = s["ci95_pct"][1].as_f64().unwrap();
            let ok = match got.as_slice() {
                [(r, d)] => agrees(*r, *d, rate),
                [(r, d), (l, dl), (h, dh)] => {
                    agrees(*r, *d, rate) && agrees(*l, *dl, low) && agrees(*h, *dh, high)
                }
                _ => false,
            };
            if !ok {
                errors.push(format!(
                    "{place}: {key} at ρ = {density} reads {cell:?}; {}/summary.json ({}) says {rate:.1} [{low:.1}, {high:.1}] ({count}/{total})",
                    table.folder, table.protocol
                ));
            }
        }
        if let Some(key) = key {
            if !seen.insert(key.to_string()) {
                errors.push(format!("{place}: variant {key} appears twice"));
            }
        }
        let paper_id = key.or(first.contains("Diffusion").then_some("diffusion"));
        for &(col, density) in &paper {
            let got = numbers(row.get(col).map_or("", |c| c.as_str()));
            let published = paper_id.and_then(|id| PAPER.iter().find(|(k, _)| *k == id));
            let k = PAPER_DENSITIES.iter().position(|&d| d == density);
            match (published, k, got.as_slice()) {
                (None, _, []) => {}
                (Some((_, values)), Some(k), [(p, d)]) if agrees(*p, *d, values[k]) && *d == 2 => {}
                _ => errors.push(format!("{place}: row {first:?}, paper ρ = {density}: {got:?} is not the paper's figure")),
            }
        }
    }
    if table.headline {
        let all: BTreeSet<String> = variants
            .iter()
            .map(|v| v["key"].as_str().unwrap().to_string())
            .collect();
        if seen != all {
            errors.push(format!(
                "{place}: the table lists {seen:?}; {}/summary.json has {all:?}",
                table.folder
            ));
        }
    }
    errors
}

/// Every number of README's headline tables, and of the tables marked `checked` in the other
/// docs, is the committed summary.json's to the printed rounding (rate and interval); the
/// paper's figures are the paper's.
#[test]
fn the_docs_tables_are_the_committed_summaries() {
    let readme = repo_root().join("README.md");
    let headlines: Vec<(String, String)> = marked_tables(&readme)
        .into_iter()
        .filter(|t| t.headline)
        .map(|t| (t.folder, t.protocol))
        .collect();
    for (folder, protocol) in HEADLINES {
        assert!(
            headlines.iter().any(|(f, p)| f == folder && p == protocol),
            "README.md has no table marked <!-- headline: {folder} {protocol} -->"
        );
    }
    let mut errors = Vec::new();
    let mut checked = 0;
    for file in doc_files() {
        for table in marked_tables(&file) {
            assert!(
                table.headline == (file == readme),
                "{}: `headline` marks README's tables, `checked` the others'",
                table.place
            );
            errors.extend(check(&table));
            checked += 1;
        }
    }
    assert!(
        errors.is_empty(),
        "{} disagreements between the docs' tables and the committed runs:\n{}",
        errors.len(),
        errors.join("\n")
    );
    eprintln!("docs: {checked} marked tables agree with the committed summaries");
}

/// The checker itself: one number changed by more than its printed rounding is found, one
/// within it is not.
#[test]
fn the_table_check_finds_a_changed_number() {
    let dir = crate::common::temp_dir("docs_changed_number");
    let summary = summary_under("results/embedded", "gravity6");
    let baseline = summary["variants"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["key"] == "baseline")
        .unwrap();
    let s = &baseline["success"][0];
    let rate = 100.0 * s["count"].as_f64().unwrap() / s["total"].as_f64().unwrap();
    for (printed, ok) in [
        (format!("{rate:.1}"), true),
        (format!("{:.1}", rate + 0.1), false),
        (format!("{rate:.0}"), true),
        (format!("{:.0}", rate + 1.0), false),
    ] {
        let file = dir.join("t.md");
        std::fs::write(&file, format!("<!-- checked: results/embedded gravity6 -->\n| method | ours ρ = 5000 |\n|---|---|\n| Both Hands (`baseline`) | {printed} |\n")).unwrap();
        let tables = marked_tables(&file);
        assert_eq!(tables.len(), 1);
        assert_eq!(check(&tables[0]).is_empty(), ok, "{printed} against {rate}");
    }
}

/// README is a guide: at most about 300 lines, the paper's table with ours on its first
/// screen.
#[test]
fn readme_is_a_short_guide() {
    let text = read(&repo_root().join("README.md"));
    let lines = text.lines().count();
    assert!(
        lines <= README_MAX_LINES,
        "README.md has {lines} lines; the depth belongs in docs/ (at most {README_MAX_LINES})"
    );
    let first_table = text
        .find("<!-- headline:")
        .expect("README.md has a headline table");
    let first_screen = text[..first_table].lines().count();
    assert!(
        first_screen <= 40,
        "README.md's headline table starts at line {first_screen}: keep it on the first screen"
    );
}

/// The docs, scripts and tests carry no development history: no numbered rounds or issue
/// numbers (the words session or issue followed by a number, or "this" before round or
/// session), dates instead.
#[test]
fn no_development_history_in_the_docs() {
    let root = repo_root();
    let mut files = doc_files();
    for dir in ["scripts", "scripts/slurm", "tests/it"] {
        let mut more: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        more.sort();
        files.extend(more);
    }
    let mut found = Vec::new();
    for file in &files {
        for (n, line) in read(file).lines().enumerate() {
            let lower = line.to_lowercase();
            let numbered = ["session", "issue"].iter().any(|word| {
                lower.match_indices(word).any(|(at, _)| {
                    let after = lower[at + word.len()..]
                        .trim_start_matches('s')
                        .trim_start_matches([' ', '#', '-']);
                    after.starts_with(|c: char| c.is_ascii_digit())
                })
            });
            let phrase = [concat!("this", " round"), concat!("this", " session")]
                .iter()
                .any(|p| lower.contains(p));
            if numbered || phrase {
                found.push(format!(
                    "{}:{}: {}",
                    file.strip_prefix(&root).unwrap().display(),
                    n + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(
        found.is_empty(),
        "development history in the product (use dates):\n{}",
        found.join("\n")
    );
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a Markdown file's headings.
fn anchors(file: &Path) -> BTreeSet<String> {
    read(file)
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| anchor(l.trim_start_matches('#')))
        .collect()
}

/// Every relative link of the docs (`[text](path)`, `![alt](path)`, `(path#heading)`)
/// names a file or folder that exists, and a heading that exists in it.
#[test]
fn the_docs_links_resolve() {
    let mut broken = Vec::new();
    for file in doc_files() {
        let text = read(&file);
        let dir = file.parent().unwrap();
        for (at, _) in text.match_indices("](") {
            let rest = &text[at + 2..];
            let Some(end) = rest.find(')') else { continue };
            let target = rest[..end].split_whitespace().next().unwrap_or("");
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (path, heading) = target
                .split_once('#')
                .map_or((target, None), |(p, h)| (p, Some(h)));
            let linked = if path.is_empty() {
                file.clone()
            } else {
                dir.join(path)
            };
            if !linked.exists() {
                broken.push(format!("{}: {target}", file.display()));
            } else if let Some(heading) = heading {
                if linked.extension().is_some_and(|e| e == "md")
                    && !anchors(&linked).contains(heading)
                {
                    broken.push(format!("{}: {target} (no such heading)", file.display()));
                }
            }
        }
    }
    assert!(
        broken.is_empty(),
        "links to nothing:\n{}",
        broken.join("\n")
    );
}

/// The anchor rule on the kinds of heading the docs use.
#[test]
fn anchors_follow_githubs_rule() {
    assert_eq!(anchor(" The paper's table"), "the-papers-table");
    assert_eq!(anchor(" `pipeline observe`"), "pipeline-observe");
    assert_eq!(
        anchor(" Do the seed's new terms beat the baseline?"),
        "do-the-seeds-new-terms-beat-the-baseline"
    );
}
