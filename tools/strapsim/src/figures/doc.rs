//! Tables and the two documents of a report: `report.html` (self-contained, SVGs inline) and
//! `report.md` (linking the SVG files).

/// A table with a caption, rendered as HTML or Markdown.
#[derive(Debug, Clone, Default)]
pub struct Table {
    pub caption: String,
    /// Header rows; a cell `name|n` spans `n` columns in HTML (Markdown repeats it as `name`
    /// then blanks).
    pub head: Vec<Vec<String>>,
    pub rows: Vec<Vec<String>>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn span(cell: &str) -> (&str, usize) {
    match cell.rsplit_once('|') {
        Some((name, n)) => n.parse().map_or((cell, 1), |n| (name, n)),
        None => (cell, 1),
    }
}

impl Table {
    pub fn html(&self) -> String {
        let mut out = format!("<table>\n<caption>{}</caption>\n", esc(&self.caption));
        for row in &self.head {
            out += "<tr>";
            for c in row {
                let (name, n) = span(c);
                if n > 1 {
                    out += &format!("<th colspan=\"{n}\">{}</th>", esc(name));
                } else {
                    out += &format!("<th>{}</th>", esc(name));
                }
            }
            out += "</tr>\n";
        }
        for row in &self.rows {
            out += "<tr>";
            for (i, c) in row.iter().enumerate() {
                if i == 0 {
                    out += &format!("<th>{}</th>", esc(c));
                } else {
                    out += &format!("<td>{}</td>", esc(c));
                }
            }
            out += "</tr>\n";
        }
        out + "</table>\n"
    }

    pub fn markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|");
        // Markdown has one header row: the header rows are merged per column (`group: name`).
        let expanded: Vec<Vec<String>> = self
            .head
            .iter()
            .map(|row| {
                row.iter()
                    .flat_map(|c| {
                        let (name, n) = span(c);
                        std::iter::repeat_n(cell(name), n)
                    })
                    .collect()
            })
            .collect();
        let cols = expanded.iter().map(Vec::len).chain(self.rows.iter().map(Vec::len)).max().unwrap_or(1);
        let head: Vec<String> = (0..cols)
            .map(|i| {
                let parts: Vec<&str> = expanded
                    .iter()
                    .filter_map(|r| r.get(i))
                    .map(String::as_str)
                    .filter(|c| !c.is_empty())
                    .collect();
                parts.join(": ")
            })
            .collect();
        let line = |cells: &[String]| {
            let mut cells = cells.to_vec();
            cells.resize(cols, String::new());
            format!("| {} |\n", cells.join(" | "))
        };
        let mut out = format!("*{}*\n\n", self.caption);
        out += &line(&head);
        out += &format!("|{}\n", vec![" --- |"; cols].concat());
        for r in &self.rows {
            out += &line(&r.iter().map(|c| cell(c)).collect::<Vec<_>>());
        }
        out + "\n"
    }
}

/// A figure of the report, with the numbers shown beside it.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem: `report/<name>.svg`.
    pub name: &'static str,
    pub title: String,
    pub svg: String,
    /// What it shows, one or two sentences.
    pub caption: String,
    pub tables: Vec<Table>,
    /// Preformatted text beside the figure (Allan noise identification).
    pub text: Option<String>,
}

const CSS: &str = "body{font-family:sans-serif;margin:16px;color:#222}\
h1{font-size:20px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ddd}\
.row{display:flex;flex-wrap:wrap;gap:18px;align-items:flex-start}\
.fig{flex:1 1 760px;max-width:1100px}.fig svg{width:100%;height:auto}\
.side{flex:0 1 520px}\
table{border-collapse:collapse;font-size:13px;margin-bottom:14px}\
caption{text-align:left;font-weight:bold;padding:4px 0}\
td,th{border:1px solid #ccc;padding:2px 7px}td{text-align:right;font-family:monospace}\
th{background:#f4f4f4;text-align:left}pre{font-size:12px;background:#f8f8f8;padding:8px;overflow-x:auto}\
p.cap{font-size:13px;color:#444;max-width:1100px}";

/// The SVG document as an element to inline in HTML (without an XML declaration).
fn inline_svg(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

/// `report.html`: everything in one file.
pub fn html(title: &str, intro: &[Table], figures: &[Figure]) -> String {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{}</h1>\n<div class=\"row\">\n",
        esc(title),
        esc(title)
    );
    for t in intro {
        out += &format!("<div class=\"side\">\n{}</div>\n", t.html());
    }
    out += "</div>\n";
    for f in figures {
        out += &format!(
            "<h2 id=\"{}\">{}</h2>\n<p class=\"cap\">{}</p>\n",
            f.name,
            esc(&f.title),
            esc(&f.caption)
        );
        out +=
            &format!("<div class=\"row\">\n<div class=\"fig\">\n{}\n</div>\n", inline_svg(&f.svg).trim_end());
        if !f.tables.is_empty() || f.text.is_some() {
            out += "<div class=\"side\">\n";
            for t in &f.tables {
                out += &t.html();
            }
            if let Some(text) = &f.text {
                out += &format!("<pre>{}</pre>\n", esc(text));
            }
            out += "</div>\n";
        }
        out += "</div>\n";
    }
    out + "</body>\n</html>\n"
}

/// `report.md`: the same tables, the figures as links to `folder/<name>.svg`.
pub fn markdown(title: &str, intro: &[Table], figures: &[Figure], folder: &str) -> String {
    let mut out = format!("# {title}\n\n");
    for t in intro {
        out += &t.markdown();
    }
    for f in figures {
        out += &format!("## {}\n\n{}\n\n![{}]({folder}/{}.svg)\n\n", f.title, f.caption, f.title, f.name);
        for t in &f.tables {
            out += &t.markdown();
        }
        if let Some(text) = &f.text {
            out += &format!("```text\n{}\n```\n\n", text.trim_end());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_render_spans_in_both_forms() {
        let t = Table {
            caption: "c".into(),
            head: vec![vec!["".into(), "nav|2".into()], vec!["q".into(), "a".into(), "b".into()]],
            rows: vec![vec!["lat <deg>".into(), "1".into(), "2".into()]],
        };
        let h = t.html();
        assert!(h.contains("<th colspan=\"2\">nav</th>") && h.contains("lat &lt;deg&gt;"), "{h}");
        let m = t.markdown();
        assert!(m.contains("| q | nav: a | nav: b |\n| --- | --- | --- |\n| lat <deg> | 1 | 2 |"), "{m}");
    }
}
