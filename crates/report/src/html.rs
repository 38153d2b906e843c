//! A self-contained HTML report: one file with its style sheet and its figures inline (SVG),
//! readable from disk in any browser, without a server or a network.
//!
//! The report is a [`Document`] of [`Section`]s, each a list of [`Block`]s: paragraphs,
//! notes (a passed check, a warning, a failure), tables whose cells carry the same
//! [`Tone`], figures (the text of an SVG file, inlined) and preformatted text. The crate
//! knows nothing of what the sections mean; the caller builds them from its results and
//! [`render`] turns them into HTML. Every text is escaped; only figure SVG is inserted as
//! markup, after a check that it is one `<svg>` element without scripts.
//!
//! ```
//! use canalid_report::html::{render, Block, Document, Section, Tone};
//!
//! let doc = Document {
//!     title: "Bocal pool".into(),
//!     subtitle: Some("study.toml".into()),
//!     sections: vec![Section {
//!         id: "model".into(),
//!         title: "Chosen model".into(),
//!         blocks: vec![
//!             Block::Paragraph("ARMAX(2, 2, 2, 6), FIT 97.9 %".into()),
//!             Block::Note(Tone::Bad, "the estimate did not converge".into()),
//!         ],
//!     }],
//!     footer: None,
//! };
//! let page = render(&doc);
//! assert!(page.starts_with("<!DOCTYPE html>"));
//! assert!(page.contains("id=\"model\"") && page.contains("did not converge"));
//! ```

use std::fmt::Write as _;

/// How a note or a cell reads: neutral, a passed check, a caution, or a failure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tone {
    /// Neutral.
    #[default]
    Plain,
    /// A check that passed.
    Good,
    /// Something to know before trusting a number.
    Warning,
    /// A failure: a step that gave no result, an unstable loop.
    Bad,
}

impl Tone {
    fn class(self) -> &'static str {
        match self {
            Tone::Plain => "plain",
            Tone::Good => "good",
            Tone::Warning => "warn",
            Tone::Bad => "bad",
        }
    }
}

/// One cell of a [`Table`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cell {
    /// The text shown.
    pub text: String,
    /// Its tone.
    pub tone: Tone,
}

impl Cell {
    /// A neutral cell.
    pub fn new(text: impl Into<String>) -> Self {
        Cell {
            text: text.into(),
            tone: Tone::Plain,
        }
    }

    /// A cell with a tone.
    pub fn toned(text: impl Into<String>, tone: Tone) -> Self {
        Cell {
            text: text.into(),
            tone,
        }
    }
}

impl From<String> for Cell {
    fn from(text: String) -> Self {
        Cell::new(text)
    }
}

impl From<&str> for Cell {
    fn from(text: &str) -> Self {
        Cell::new(text)
    }
}

/// A table with a header row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Caption above the table.
    pub caption: Option<String>,
    /// Column titles.
    pub header: Vec<String>,
    /// The rows (a row shorter than the header is padded with empty cells).
    pub rows: Vec<Vec<Cell>>,
}

/// A piece of a section.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A sub-heading.
    Heading(String),
    /// A paragraph of text.
    Paragraph(String),
    /// A highlighted note.
    Note(Tone, String),
    /// A list of short items.
    List(Vec<String>),
    /// A table.
    Table(Table),
    /// A figure: the text of an SVG file (inlined) and its caption.
    Figure {
        /// The SVG document.
        svg: String,
        /// What it shows.
        caption: String,
    },
    /// Preformatted text (command lines).
    Code(String),
    /// Links to files beside the page, `(relative path, text)`: model files, report.json.
    /// A path with a URL scheme or an absolute path is shown as text, not linked, so the
    /// page never points outside its folder.
    Links(Vec<(String, String)>),
}

/// A section, with an anchor `id` for the table of contents.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// Anchor (letters, digits, `-`; anything else is replaced by `-`).
    pub id: String,
    /// Title.
    pub title: String,
    /// Content.
    pub blocks: Vec<Block>,
}

/// A whole report.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    /// Title of the page.
    pub title: String,
    /// A line under the title.
    pub subtitle: Option<String>,
    /// The sections, listed in a table of contents at the top.
    pub sections: Vec<Section>,
    /// A line at the bottom (e.g. the program and version that wrote the report).
    pub footer: Option<String>,
}

/// `text` with `& < > " '` escaped for HTML text and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn anchor(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// The `<svg>...</svg>` element of an SVG file (an XML declaration or comment before it is
/// dropped), or `None` when the text is not one SVG element or holds a script or an
/// external reference, which a self-contained report must not carry.
pub fn inline_svg(svg: &str) -> Option<&str> {
    let start = svg.find("<svg")?;
    let end = svg.rfind("</svg>")? + "</svg>".len();
    let body = svg.get(start..end)?;
    let lower = body.to_ascii_lowercase();
    let has_event = lower
        .match_indices(" on")
        .any(|(i, _)| is_event_attribute(&lower[i + 1..]));
    let unsafe_markup = has_event
        || ["<script", "<foreignobject", "href=\"http", "href='http"]
            .iter()
            .any(|m| lower.contains(m));
    (!unsafe_markup).then_some(body)
}

/// `onload=`, `onclick=`...: an event attribute (not a word such as "on" in a label).
fn is_event_attribute(rest: &str) -> bool {
    let name: String = rest
        .chars()
        .take_while(|c| c.is_ascii_alphabetic())
        .collect();
    name.len() > 2 && rest[name.len()..].starts_with('=')
}

const STYLE: &str = "\
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,'DejaVu Sans',sans-serif;\
margin:0 auto;max-width:1100px;padding:1.5em 2em 3em;color:#1d1d1f;line-height:1.45}\
h1{margin-bottom:0.1em}h2{border-bottom:2px solid #d0d7de;padding-bottom:0.2em;margin-top:2em}\
h3{margin-top:1.4em}.subtitle{color:#57606a;margin-top:0}\
nav ol{columns:2;padding-left:1.4em}nav a{text-decoration:none}\
table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:0.92em}\
caption{text-align:left;font-weight:600;padding-bottom:0.3em}\
th,td{border:1px solid #d0d7de;padding:0.25em 0.6em;text-align:left;vertical-align:top}\
th{background:#f6f8fa}td.n{text-align:right;font-variant-numeric:tabular-nums}\
td.good{background:#dafbe1}td.warn{background:#fff8c5}td.bad{background:#ffebe9;font-weight:600}\
.note{border-left:4px solid #8c959f;background:#f6f8fa;padding:0.4em 0.8em;margin:0.6em 0}\
.note.good{border-color:#1a7f37;background:#dafbe1}.note.warn{border-color:#bf8700;background:#fff8c5}\
.note.bad{border-color:#cf222e;background:#ffebe9}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;border:1px solid #d0d7de}\
figcaption{color:#57606a;font-size:0.9em}\
pre{background:#f6f8fa;padding:0.8em;overflow-x:auto;font-size:0.85em}\
footer{margin-top:3em;color:#57606a;font-size:0.85em}\
@media print{nav{display:none}h2{break-before:auto}figure{break-inside:avoid}}";

/// The whole page.
pub fn render(doc: &Document) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(h, "<title>{}</title>", escape(&doc.title));
    let _ = writeln!(h, "<style>{STYLE}</style>\n</head>\n<body>");
    let _ = writeln!(h, "<h1>{}</h1>", escape(&doc.title));
    if let Some(s) = &doc.subtitle {
        let _ = writeln!(h, "<p class=\"subtitle\">{}</p>", escape(s));
    }
    if doc.sections.len() > 1 {
        h.push_str("<nav><ol>\n");
        for s in &doc.sections {
            let _ = writeln!(
                h,
                "<li><a href=\"#{}\">{}</a></li>",
                anchor(&s.id),
                escape(&s.title)
            );
        }
        h.push_str("</ol></nav>\n");
    }
    for s in &doc.sections {
        let _ = writeln!(
            h,
            "<section id=\"{}\">\n<h2>{}</h2>",
            anchor(&s.id),
            escape(&s.title)
        );
        for b in &s.blocks {
            block(&mut h, b);
        }
        h.push_str("</section>\n");
    }
    if let Some(f) = &doc.footer {
        let _ = writeln!(h, "<footer>{}</footer>", escape(f));
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn block(h: &mut String, b: &Block) {
    match b {
        Block::Heading(t) => {
            let _ = writeln!(h, "<h3>{}</h3>", escape(t));
        }
        Block::Paragraph(t) => {
            let _ = writeln!(h, "<p>{}</p>", escape(t));
        }
        Block::Note(tone, t) => {
            let _ = writeln!(
                h,
                "<div class=\"note {}\">{}</div>",
                tone.class(),
                escape(t)
            );
        }
        Block::List(items) => {
            h.push_str("<ul>\n");
            for i in items {
                let _ = writeln!(h, "<li>{}</li>", escape(i));
            }
            h.push_str("</ul>\n");
        }
        Block::Table(t) => table(h, t),
        Block::Figure { svg, caption } => match inline_svg(svg) {
            Some(body) => {
                let _ = writeln!(
                    h,
                    "<figure>\n{body}\n<figcaption>{}</figcaption>\n</figure>",
                    escape(caption)
                );
            }
            None => {
                let _ = writeln!(
                    h,
                    "<div class=\"note bad\">figure missing ({}): not a self-contained SVG</div>",
                    escape(caption)
                );
            }
        },
        Block::Code(t) => {
            let _ = writeln!(h, "<pre>{}</pre>", escape(t));
        }
        Block::Links(links) => {
            h.push_str("<ul class=\"links\">\n");
            for (path, text) in links {
                if is_relative_file(path) {
                    let _ = writeln!(
                        h,
                        "<li><a href=\"{}\">{}</a></li>",
                        escape(path),
                        escape(text)
                    );
                } else {
                    let _ = writeln!(h, "<li>{} ({})</li>", escape(text), escape(path));
                }
            }
            h.push_str("</ul>\n");
        }
    }
}

/// A path relative to the page's folder: no scheme (`x:`), not absolute, no `..`.
fn is_relative_file(path: &str) -> bool {
    !path.is_empty()
        && !path.contains(':')
        && !path.starts_with('/')
        && !path.starts_with('\\')
        && !path.split(['/', '\\']).any(|c| c == "..")
}

fn table(h: &mut String, t: &Table) {
    h.push_str("<table>\n");
    if let Some(c) = &t.caption {
        let _ = writeln!(h, "<caption>{}</caption>", escape(c));
    }
    if !t.header.is_empty() {
        h.push_str("<thead><tr>");
        for c in &t.header {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("</tr></thead>\n");
    }
    h.push_str("<tbody>\n");
    for row in &t.rows {
        h.push_str("<tr>");
        for c in row {
            let mut class: Vec<&str> = Vec::new();
            if c.tone != Tone::Plain {
                class.push(c.tone.class());
            }
            if looks_numeric(&c.text) {
                class.push("n");
            }
            if class.is_empty() {
                let _ = write!(h, "<td>{}</td>", escape(&c.text));
            } else {
                let _ = write!(
                    h,
                    "<td class=\"{}\">{}</td>",
                    class.join(" "),
                    escape(&c.text)
                );
            }
        }
        for _ in row.len()..t.header.len() {
            h.push_str("<td></td>");
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n");
}

/// Numbers (and numbers with units or a ± part) are right-aligned, words left-aligned.
fn looks_numeric(text: &str) -> bool {
    let mut c = text.trim_start().chars();
    match c.next() {
        Some(d) if d.is_ascii_digit() => true,
        Some('-' | '+' | '.') => c.next().is_some_and(|d| d.is_ascii_digit()),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_stay_inside_the_folder() {
        let mut h = String::new();
        block(
            &mut h,
            &Block::Links(vec![
                ("models/a b.json".into(), "model <a>".into()),
                ("https://example.org/x".into(), "web".into()),
                ("/etc/passwd".into(), "abs".into()),
                ("../up.json".into(), "up".into()),
            ]),
        );
        assert!(
            h.contains("<a href=\"models/a b.json\">model &lt;a&gt;</a>"),
            "{h}"
        );
        assert_eq!(h.matches("<a ").count(), 1, "{h}");
        assert!(h.contains("web (https://example.org/x)"), "{h}");
    }

    #[test]
    fn text_is_escaped_and_svg_inlined() {
        let doc = Document {
            title: "a < b & \"c\"".into(),
            subtitle: None,
            sections: vec![Section {
                id: "s 1".into(),
                title: "S".into(),
                blocks: vec![
                    Block::Table(Table {
                        caption: Some("t".into()),
                        header: vec!["x".into(), "y".into()],
                        rows: vec![vec![Cell::toned("<1>", Tone::Bad)]],
                    }),
                    Block::Figure {
                        svg: "<?xml version=\"1.0\"?>\n<svg width=\"1\"><text>on the left</text></svg>\n"
                            .into(),
                        caption: "fig".into(),
                    },
                ],
            }],
            footer: Some("f".into()),
        };
        let p = render(&doc);
        assert!(p.contains("<title>a &lt; b &amp; &quot;c&quot;</title>"));
        assert!(p.contains("<td class=\"bad\">&lt;1&gt;</td><td></td>"));
        assert!(looks_numeric("-1.5e-3") && looks_numeric("300 / 120") && !looks_numeric("stable"));
        assert!(p.contains("<svg width=\"1\"><text>on the left</text></svg>"));
        assert!(!p.contains("<?xml"));
        assert!(p.contains("id=\"s-1\""));
    }

    #[test]
    fn unsafe_svg_is_refused() {
        assert!(inline_svg("<svg onload=\"x()\"></svg>").is_none());
        assert!(inline_svg("<svg><script>x()</script></svg>").is_none());
        assert!(inline_svg("<svg><image href=\"http://x/y.png\"/></svg>").is_none());
        assert!(inline_svg("not svg").is_none());
        assert_eq!(inline_svg("<svg></svg>"), Some("<svg></svg>"));
    }
}
