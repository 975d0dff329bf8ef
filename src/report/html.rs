//! A self-contained HTML report: one file with its figures embedded (SVG inline, PNG as base64
//! data URIs), readable offline and attachable to an e-mail or a CI artefact.

use std::fmt::Write as _;
use std::path::Path;

/// A table: a header row and body rows of preformatted cells.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Caption above the table.
    pub caption: String,
    /// Column headers.
    pub header: Vec<String>,
    /// Body rows.
    pub rows: Vec<Vec<String>>,
}

/// A figure embedded in the page.
#[derive(Debug, Clone)]
pub enum Figure {
    /// An SVG document, inlined.
    Svg {
        /// Caption below the figure.
        caption: String,
        /// The SVG text.
        svg: String,
    },
    /// A PNG, embedded as a data URI.
    Png {
        /// Caption below the figure.
        caption: String,
        /// The PNG bytes.
        png: Vec<u8>,
    },
}

impl Figure {
    /// Reads an SVG (preferred) or PNG file into a figure.
    pub fn from_file(path: &Path, caption: &str) -> std::io::Result<Figure> {
        let caption = caption.to_string();
        match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => Ok(Figure::Svg {
                caption,
                svg: std::fs::read_to_string(path)?,
            }),
            _ => Ok(Figure::Png {
                caption,
                png: std::fs::read(path)?,
            }),
        }
    }
}

/// One section of the report.
#[derive(Debug, Clone, Default)]
pub struct Section {
    /// Heading.
    pub heading: String,
    /// Paragraphs of plain text (escaped on output).
    pub paragraphs: Vec<String>,
    /// Tables.
    pub tables: Vec<Table>,
    /// Figures.
    pub figures: Vec<Figure>,
}

/// The whole page.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Page title.
    pub title: String,
    /// Lines shown under the title (tool version, seed, scene).
    pub provenance: Vec<String>,
    /// The sections, in order.
    pub sections: Vec<Section>,
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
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

/// Standard base64 (RFC 4648) with padding.
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

const STYLE: &str = "body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .6em;text-align:right}\
th{background:#eef}caption{caption-side:top;text-align:left;font-weight:bold;padding:.3em 0}\
figure{margin:1em 0}figure svg,figure img{max-width:100%;height:auto}figcaption{font-size:.9em;color:#555}\
.prov{color:#666;font-size:.85em}";

impl Report {
    /// The page as HTML text.
    pub fn to_html(&self) -> String {
        let mut h = String::new();
        let _ = write!(
            h,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>\n<h1>{}</h1>\n",
            escape(&self.title),
            escape(&self.title)
        );
        for p in &self.provenance {
            let _ = writeln!(h, "<p class=\"prov\">{}</p>", escape(p));
        }
        for s in &self.sections {
            let _ = writeln!(h, "<h2>{}</h2>", escape(&s.heading));
            for p in &s.paragraphs {
                let _ = writeln!(h, "<p>{}</p>", escape(p));
            }
            for t in &s.tables {
                let _ = write!(h, "<table><caption>{}</caption><tr>", escape(&t.caption));
                for c in &t.header {
                    let _ = write!(h, "<th>{}</th>", escape(c));
                }
                h.push_str("</tr>\n");
                for r in &t.rows {
                    h.push_str("<tr>");
                    for c in r {
                        let _ = write!(h, "<td>{}</td>", escape(c));
                    }
                    h.push_str("</tr>\n");
                }
                h.push_str("</table>\n");
            }
            for f in &s.figures {
                match f {
                    Figure::Svg { caption, svg } => {
                        // Drop an XML declaration; the SVG element itself is inlined.
                        let body = svg.find("<svg").map(|i| &svg[i..]).unwrap_or(svg);
                        let _ = writeln!(
                            h,
                            "<figure>{body}<figcaption>{}</figcaption></figure>",
                            escape(caption)
                        );
                    }
                    Figure::Png { caption, png } => {
                        let _ = writeln!(
                            h,
                            "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
                            escape(caption),
                            base64(png),
                            escape(caption)
                        );
                    }
                }
            }
        }
        h.push_str("</body></html>\n");
        h
    }

    /// Writes the page to `path` (through a temporary file renamed into place).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let tmp = path.with_extension("html.partial");
        std::fs::write(&tmp, self.to_html())?;
        std::fs::rename(tmp, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        // RFC 4648 §10 test vectors.
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn page_escapes_text_and_embeds_figures() {
        let r = Report {
            title: "Run <MID 15>".into(),
            provenance: vec!["shaketrack 0.1.0, seed 0".into()],
            sections: vec![Section {
                heading: "Errors".into(),
                paragraphs: vec!["RMSE < 8 mm & peak < 10 %".into()],
                tables: vec![Table {
                    caption: "per pattern".into(),
                    header: vec!["pattern".into(), "RMSE [mm]".into()],
                    rows: vec![vec!["Type 1".into(), "2.1".into()]],
                }],
                figures: vec![
                    Figure::Svg {
                        caption: "series".into(),
                        svg: "<?xml version=\"1.0\"?><svg width=\"1\"></svg>".into(),
                    },
                    Figure::Png {
                        caption: "overlay".into(),
                        png: vec![137, 80, 78, 71],
                    },
                ],
            }],
        };
        let h = r.to_html();
        assert!(h.contains("<h1>Run &lt;MID 15&gt;</h1>"));
        assert!(h.contains("RMSE &lt; 8 mm &amp; peak"));
        assert!(h.contains("<figure><svg width=\"1\"></svg>") && !h.contains("<?xml"));
        assert!(h.contains("data:image/png;base64,iVBORw=="));
        assert!(h.contains("<td>Type 1</td><td>2.1</td>"));
    }
}
