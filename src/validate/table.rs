//! A strict reader for the plain CSV files shaketrack writes (no quoting, one header line):
//! every row must have the header's number of fields, and every error names the file and line.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::ValidateError;

/// A CSV file read whole: its header and its rows, each with its 1-based line number.
///
/// The text is kept as one string and each field as its byte range in it (two `u32`), not as a
/// `String` of its own: a validation reads every series of a test back whole, and one
/// allocation per field took about three times the file's size (`heaptrack`, BENCHMARKS.md).
#[derive(Debug, Clone)]
pub struct CsvTable {
    /// The file.
    pub path: PathBuf,
    /// Column names.
    pub header: Vec<String>,
    /// The file's text.
    text: String,
    /// `(start, end)` byte range of every body field, row after row, `header.len()` a row
    /// (trimmed of surrounding whitespace).
    fields: Vec<(u32, u32)>,
    /// The 1-based line number of every body row.
    lines: Vec<usize>,
    index: HashMap<String, usize>,
}

impl CsvTable {
    /// Reads `path`. Errors: the file is missing or unreadable, it has no header, or a row has
    /// a different number of fields than the header (a truncated file).
    pub fn read(path: &Path) -> Result<CsvTable, ValidateError> {
        let text = std::fs::read_to_string(path).map_err(|source| ValidateError::Io {
            path: path.display().to_string(),
            error: source,
        })?;
        Self::parse_owned(path, text)
    }

    /// Parses CSV text (see [`CsvTable::read`]); `path` is used in errors.
    pub fn parse(path: &Path, text: &str) -> Result<CsvTable, ValidateError> {
        Self::parse_owned(path, text.to_string())
    }

    fn parse_owned(path: &Path, text: String) -> Result<CsvTable, ValidateError> {
        if u32::try_from(text.len()).is_err() {
            return Err(ValidateError::Invalid {
                path: path.display().to_string(),
                message: format!("{} bytes: files over 4 GiB are not supported", text.len()),
            });
        }
        // Byte offset of a subslice of `text` (every line and field below is one).
        let base = text.as_ptr() as usize;
        let range = |f: &str| {
            let start = (f.as_ptr() as usize - base) as u32;
            (start, start + f.len() as u32)
        };
        let mut lines = text.lines().enumerate();
        let header: Vec<String> = loop {
            match lines.next() {
                Some((_, l)) if l.trim().is_empty() => continue,
                Some((_, l)) => break l.split(',').map(|s| s.trim().to_string()).collect(),
                None => {
                    return Err(ValidateError::Invalid {
                        path: path.display().to_string(),
                        message: "empty file: no header line".into(),
                    });
                }
            }
        };
        let mut fields = Vec::new();
        let mut row_lines = Vec::new();
        for (i, l) in lines {
            if l.trim().is_empty() {
                continue;
            }
            let before = fields.len();
            fields.extend(l.split(',').map(|f| range(f.trim())));
            let found = fields.len() - before;
            if found != header.len() {
                return Err(ValidateError::FieldCount {
                    path: path.display().to_string(),
                    line: i + 1,
                    expected: header.len(),
                    found,
                });
            }
            row_lines.push(i + 1);
        }
        let index = header
            .iter()
            .enumerate()
            .map(|(i, h)| (h.clone(), i))
            .collect();
        Ok(CsvTable {
            path: path.to_path_buf(),
            header,
            text,
            fields,
            lines: row_lines,
            index,
        })
    }

    /// The number of body rows.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// True when the file has no body rows.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// The index of column `name`, or an error naming the file and the column.
    pub fn column(&self, name: &str) -> Result<usize, ValidateError> {
        self.index
            .get(name)
            .copied()
            .ok_or_else(|| ValidateError::MissingColumn {
                path: self.path.display().to_string(),
                column: name.to_string(),
            })
    }

    /// True when the file has column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.index.contains_key(name)
    }

    /// Field `col` of row `row` as a number (`NaN`, `nan`, `inf` accepted), or an error naming
    /// the file, line and column.
    pub fn number(&self, row: usize, col: usize) -> Result<f64, ValidateError> {
        let s = self.text(row, col);
        s.parse::<f64>().map_err(|_| ValidateError::BadValue {
            path: self.path.display().to_string(),
            line: self.lines[row],
            column: self.header[col].clone(),
            value: s.to_string(),
        })
    }

    /// Field `col` of row `row` as a non-negative integer.
    pub fn index_at(&self, row: usize, col: usize) -> Result<usize, ValidateError> {
        let s = self.text(row, col);
        s.parse::<usize>().map_err(|_| ValidateError::BadValue {
            path: self.path.display().to_string(),
            line: self.lines[row],
            column: self.header[col].clone(),
            value: s.to_string(),
        })
    }

    /// Field `col` of row `row` as text.
    pub fn text(&self, row: usize, col: usize) -> &str {
        assert!(
            col < self.header.len(),
            "column {col} of {}",
            self.header.len()
        );
        let (a, b) = self.fields[row * self.header.len() + col];
        &self.text[a as usize..b as usize]
    }

    /// The 1-based line number of row `row`.
    pub fn line(&self, row: usize) -> usize {
        self.lines[row]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_rows_and_errors_name_the_line() {
        let p = Path::new("d.csv");
        let t = CsvTable::parse(p, "a,b\n1,NaN\n\n2,3.5\n").unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.text(1, 0), "2");
        assert_eq!(t.line(1), 4);
        assert!(t.number(0, 1).unwrap().is_nan());
        assert_eq!(t.number(1, 1).unwrap(), 3.5);
        let e = CsvTable::parse(p, "a,b\n1,2\n3").unwrap_err().to_string();
        assert!(e.contains("d.csv:3") && e.contains("expected 2"), "{e}");
        let t = CsvTable::parse(p, "a,b\n1,x\n").unwrap();
        let e = t.number(0, 1).unwrap_err().to_string();
        assert!(e.contains("d.csv:2") && e.contains("column b"), "{e}");
        let e = t.column("c").unwrap_err().to_string();
        assert!(e.contains("no column c"), "{e}");
        assert!(CsvTable::parse(p, "").is_err());
        // Fields are trimmed, CRLF line ends and empty fields are kept as empty text.
        let t = CsvTable::parse(p, "a , b,c\r\n 1 ,,x y \r\n").unwrap();
        assert_eq!(t.header, ["a", "b", "c"]);
        assert_eq!((t.text(0, 0), t.text(0, 1), t.text(0, 2)), ("1", "", "x y"));
        assert_eq!(t.number(0, 0).unwrap(), 1.0);
        assert!(!t.is_empty() && t.line(0) == 2);
    }
}
