//! A small builder of one self-contained HTML page: title, sections (with a table of
//! contents when there are several), paragraphs, tables and raw fragments (plots,
//! viewers), with a little inline CSS so it reads well offline.
use std::fmt::Write as _;

use super::escape;

const CSS: &str =
    "body{font:14px/1.45 system-ui,sans-serif;color:#222;max-width:1240px;margin:24px auto;padding:0 16px}\
h1{font-size:22px;margin:0 0 12px}h2{font-size:18px;margin:28px 0 10px;border-bottom:1px solid #ddd;padding-bottom:4px}\
nav{font-size:13px;margin-bottom:12px}nav a{margin-right:14px}\
table{border-collapse:collapse;margin:8px 0 14px;font-size:13px}\
th,td{border:1px solid #ccc;padding:3px 8px;text-align:left}th{background:#f2f2f2}\
td.num{text-align:right;font-variant-numeric:tabular-nums}tr:nth-child(even) td{background:#fafafa}\
pre{background:#f6f6f6;padding:8px;overflow:auto}svg.plot{max-width:100%;height:auto;margin:6px 4px}";

/// An HTML page being built: [`Page::new`], then sections and content in order, then
/// [`Page::finish`].
#[derive(Clone, Debug, Default)]
pub struct Page {
    title: String,
    body: String,
    sections: Vec<(String, String)>,
    open: bool,
}

impl Page {
    /// An empty page titled `title` (shown as its `<h1>`).
    pub fn new(title: impl Into<String>) -> Self {
        Page {
            title: title.into(),
            ..Default::default()
        }
    }

    /// Starts a new section headed `heading` (closing the previous one).
    pub fn section(&mut self, heading: &str) -> &mut Self {
        self.close();
        let id = format!("s{}-{}", self.sections.len() + 1, slug(heading));
        let _ = writeln!(
            self.body,
            "<section id=\"{id}\"><h2>{}</h2>",
            escape(heading)
        );
        self.sections.push((id, heading.to_string()));
        self.open = true;
        self
    }

    /// A paragraph of plain text (escaped).
    pub fn paragraph(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
        self
    }

    /// A table; cells are plain text (escaped), numbers right-aligned. Rows shorter than
    /// the header are padded with empty cells.
    pub fn table<H: AsRef<str>, C: AsRef<str>>(
        &mut self,
        headers: &[H],
        rows: &[Vec<C>],
    ) -> &mut Self {
        self.body.push_str("<table><thead><tr>");
        for h in headers {
            let _ = write!(self.body, "<th>{}</th>", escape(h.as_ref()));
        }
        self.body.push_str("</tr></thead><tbody>\n");
        for row in rows {
            self.body.push_str("<tr>");
            let n = row.len().max(headers.len());
            for k in 0..n {
                let cell = row.get(k).map_or("", |c| c.as_ref());
                let class = if looks_numeric(cell) {
                    " class=\"num\""
                } else {
                    ""
                };
                let _ = write!(self.body, "<td{class}>{}</td>", escape(cell));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table>\n");
        self
    }

    /// A GitHub-style markdown pipe table (`| a | b |`, a `|---|` line, rows) as a
    /// table; other non-empty lines become paragraphs, so a short markdown summary with
    /// a table reads as intended.
    pub fn markdown_table(&mut self, markdown: &str) -> &mut Self {
        let cells = |line: &str| -> Vec<String> {
            let t = line.trim();
            let t = t.strip_prefix('|').unwrap_or(t);
            let t = t.strip_suffix('|').unwrap_or(t);
            t.split('|').map(|c| c.trim().to_string()).collect()
        };
        let is_rule = |line: &str| {
            let t = line.trim();
            t.contains('-') && t.chars().all(|c| matches!(c, '|' | '-' | ':' | ' '))
        };
        let mut lines = markdown.lines().peekable();
        while let Some(line) = lines.next() {
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            if t.starts_with('|') && lines.peek().is_some_and(|l| is_rule(l)) {
                let headers = cells(t);
                lines.next();
                let mut rows = Vec::new();
                while let Some(l) = lines.peek().filter(|l| l.trim().starts_with('|')) {
                    rows.push(cells(l));
                    lines.next();
                }
                self.table(&headers, &rows);
            } else {
                self.paragraph(t);
            }
        }
        self
    }

    /// Preformatted text (escaped), e.g. a log or a command line.
    pub fn pre(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<pre>{}</pre>", escape(text));
        self
    }

    /// A fragment of HTML inserted as it is (a plot's SVG, a viewer).
    pub fn raw(&mut self, html: &str) -> &mut Self {
        self.body.push_str(html);
        self.body.push('\n');
        self
    }

    /// The whole document.
    pub fn finish(&self) -> String {
        let title = escape(&self.title);
        let mut s = format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
             <title>{title}</title><style>{CSS}</style></head>\n<body><h1>{title}</h1>\n"
        );
        if self.sections.len() > 1 {
            s.push_str("<nav>");
            for (id, heading) in &self.sections {
                let _ = write!(s, "<a href=\"#{id}\">{}</a>", escape(heading));
            }
            s.push_str("</nav>\n");
        }
        s.push_str(&self.body);
        if self.open {
            s.push_str("</section>\n");
        }
        s.push_str("</body></html>\n");
        s
    }

    fn close(&mut self) {
        if self.open {
            self.body.push_str("</section>\n");
            self.open = false;
        }
    }
}

/// Lower-case ASCII letters and digits of `text`, runs of anything else as one `-`.
fn slug(text: &str) -> String {
    let mut s = String::new();
    for c in text.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    s.trim_matches('-').to_string()
}

/// A number (sign and exponent allowed), possibly followed by `%`.
fn looks_numeric(cell: &str) -> bool {
    let t = cell.trim().trim_end_matches('%').trim();
    !t.is_empty() && t.parse::<f64>().is_ok()
}
