//! A strict, streaming reader for the plain CSV files shaketrack writes (no quoting, one header
//! line): every row must have the header's number of fields, and every error names the file and
//! line.
//!
//! It holds one line at a time. A validation reads every series of a test, and these files grow
//! with the test's duration (a 10-minute test's `targets.csv` is 180 MB): reading them whole
//! made the end of a run grow by about 19 KB per frame (BENCHMARKS.md, "Memory against
//! duration"). The callers keep only the numbers they need, in compact arrays.

use std::collections::HashMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

use super::ValidateError;

/// A CSV file read row by row.
#[derive(Debug)]
pub struct CsvReader<R> {
    /// The file (for errors).
    pub path: PathBuf,
    /// Column names.
    pub header: Vec<String>,
    index: HashMap<String, usize>,
    reader: R,
    /// The current line, its 1-based number, and its fields' byte ranges in it (trimmed).
    line: String,
    line_no: usize,
    fields: Vec<(usize, usize)>,
}

/// One body row of a [`CsvReader`], valid until the next call to [`CsvReader::next_row`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    path: &'a Path,
    header: &'a [String],
    line: &'a str,
    line_no: usize,
    fields: &'a [(usize, usize)],
}

impl CsvReader<std::io::BufReader<std::fs::File>> {
    /// Opens `path` and reads its header. Errors: the file is missing or unreadable, or it has
    /// no header.
    pub fn open(path: &Path) -> Result<Self, ValidateError> {
        let f = std::fs::File::open(path).map_err(|source| ValidateError::Io {
            path: path.display().to_string(),
            error: source,
        })?;
        Self::new(path, std::io::BufReader::with_capacity(1 << 16, f))
    }
}

impl<R: BufRead> CsvReader<R> {
    /// Reads the header from `reader`; `path` is used in errors.
    pub fn new(path: &Path, reader: R) -> Result<Self, ValidateError> {
        let mut r = CsvReader {
            path: path.to_path_buf(),
            header: Vec::new(),
            index: HashMap::new(),
            reader,
            line: String::new(),
            line_no: 0,
            fields: Vec::new(),
        };
        if !r.next_line()? {
            return Err(ValidateError::Invalid {
                path: path.display().to_string(),
                message: "empty file: no header line".into(),
            });
        }
        r.header = r
            .fields
            .iter()
            .map(|&(a, b)| r.line[a..b].to_string())
            .collect();
        r.index = r
            .header
            .iter()
            .enumerate()
            .map(|(i, h)| (h.clone(), i))
            .collect();
        Ok(r)
    }

    /// Reads the next non-blank line into `self.line` and splits it; false at the end.
    fn next_line(&mut self) -> Result<bool, ValidateError> {
        loop {
            self.line.clear();
            let n = self
                .reader
                .read_line(&mut self.line)
                .map_err(|source| ValidateError::Io {
                    path: format!("{}:{}", self.path.display(), self.line_no + 1),
                    error: source,
                })?;
            if n == 0 {
                return Ok(false);
            }
            self.line_no += 1;
            if self.line.trim().is_empty() {
                continue;
            }
            self.fields.clear();
            let base = self.line.as_ptr() as usize;
            for f in self.line.trim_end_matches(['\n', '\r']).split(',') {
                let f = f.trim();
                let start = f.as_ptr() as usize - base;
                self.fields.push((start, start + f.len()));
            }
            return Ok(true);
        }
    }

    /// The next body row, `None` at the end of the file. Errors: a row with a different number
    /// of fields than the header (a truncated file), or a read error, naming the line.
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>, ValidateError> {
        if !self.next_line()? {
            return Ok(None);
        }
        if self.fields.len() != self.header.len() {
            return Err(ValidateError::FieldCount {
                path: self.path.display().to_string(),
                line: self.line_no,
                expected: self.header.len(),
                found: self.fields.len(),
            });
        }
        Ok(Some(Row {
            path: &self.path,
            header: &self.header,
            line: &self.line,
            line_no: self.line_no,
            fields: &self.fields,
        }))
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

    /// The indices of columns `names`, in order (see [`CsvReader::column`]).
    pub fn columns<const N: usize>(&self, names: [&str; N]) -> Result<[usize; N], ValidateError> {
        let mut out = [0; N];
        for (o, n) in out.iter_mut().zip(names) {
            *o = self.column(n)?;
        }
        Ok(out)
    }

    /// True when the file has column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.index.contains_key(name)
    }
}

impl<'a> Row<'a> {
    /// Field `col` as text.
    pub fn text(&self, col: usize) -> &'a str {
        let (a, b) = self.fields[col];
        &self.line[a..b]
    }

    fn bad(&self, col: usize) -> ValidateError {
        ValidateError::BadValue {
            path: self.path.display().to_string(),
            line: self.line_no,
            column: self.header[col].clone(),
            value: self.text(col).to_string(),
        }
    }

    /// Field `col` as a number (`NaN`, `nan`, `inf` accepted), or an error naming the file,
    /// line and column.
    pub fn number(&self, col: usize) -> Result<f64, ValidateError> {
        self.text(col).parse::<f64>().map_err(|_| self.bad(col))
    }

    /// Field `col` as a non-negative integer.
    pub fn index(&self, col: usize) -> Result<usize, ValidateError> {
        self.text(col).parse::<usize>().map_err(|_| self.bad(col))
    }

    /// Field `col` as a frame number, at most [`crate::limits::MAX_FRAMES`] − 1 (a larger one
    /// would size the series read from it without bound).
    pub fn frame(&self, col: usize) -> Result<usize, ValidateError> {
        let k = self.index(col)?;
        if k >= crate::limits::MAX_FRAMES {
            return Err(ValidateError::Invalid {
                path: format!("{}:{}", self.path.display(), self.line_no),
                message: format!(
                    "column {}: frame {k} is beyond the largest frame number the tool reads, {}",
                    self.header[col],
                    crate::limits::MAX_FRAMES - 1
                ),
            });
        }
        Ok(k)
    }

    /// The row's 1-based line number.
    pub fn line(&self) -> usize {
        self.line_no
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reader(text: &str) -> CsvReader<&[u8]> {
        CsvReader::new(Path::new("d.csv"), text.as_bytes()).unwrap()
    }

    #[test]
    fn strict_rows_and_errors_name_the_line() {
        let mut r = reader("a,b\n1,NaN\n\n2,3.5\n");
        let row = r.next_row().unwrap().unwrap();
        assert_eq!((row.text(0), row.line()), ("1", 2));
        assert!(row.number(1).unwrap().is_nan());
        let row = r.next_row().unwrap().unwrap();
        assert_eq!(
            (row.text(0), row.line(), row.number(1).unwrap()),
            ("2", 4, 3.5)
        );
        assert_eq!(row.index(0).unwrap(), 2);
        assert!(r.next_row().unwrap().is_none());
        assert!(r.next_row().unwrap().is_none(), "stays at the end");

        let mut r = reader("a,b\n1,2\n3");
        assert!(r.next_row().unwrap().is_some());
        let e = r.next_row().unwrap_err().to_string();
        assert!(e.contains("d.csv:3") && e.contains("expected 2"), "{e}");

        let mut r = reader("a,b\n1,x\n");
        let e = r
            .next_row()
            .unwrap()
            .unwrap()
            .number(1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.csv:2") && e.contains("column b"), "{e}");
        let mut r = reader("a,b\n-1,2\n");
        let e = r
            .next_row()
            .unwrap()
            .unwrap()
            .index(0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.csv:2") && e.contains("column a"), "{e}");
        let e = reader("a,b\n").column("c").unwrap_err().to_string();
        assert!(e.contains("no column c"), "{e}");
        assert_eq!(reader("a,b,c\n").columns(["c", "a"]).unwrap(), [2, 0]);
        let e = CsvReader::new(Path::new("d.csv"), "\n\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("no header"), "{e}");

        // Fields are trimmed, CRLF line ends and empty fields are kept as empty text.
        let mut r = reader("\na , b,c\r\n 1 ,,x y \r\n");
        assert_eq!(r.header, ["a", "b", "c"]);
        assert!(r.has("b") && !r.has("d"));
        let row = r.next_row().unwrap().unwrap();
        assert_eq!((row.text(0), row.text(1), row.text(2)), ("1", "", "x y"));
        assert_eq!((row.number(0).unwrap(), row.line()), (1.0, 3));
    }

    #[test]
    fn a_missing_file_and_invalid_text_are_named() {
        let e = CsvReader::open(Path::new("/nonexistent/d.csv")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/d.csv"), "{e}");
        let bytes: &[u8] = b"a\n1\n\xff\n";
        let mut r = CsvReader::new(Path::new("d.csv"), bytes).unwrap();
        assert!(r.next_row().unwrap().is_some());
        let e = r.next_row().unwrap_err().to_string();
        assert!(e.contains("d.csv:3"), "{e}");
    }
}
