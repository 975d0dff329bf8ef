//! The CSV files shaketrack writes and reads back: one writer ([`CsvWriter`]) that quotes every
//! field as RFC 4180 asks (only where needed: a field holding a comma, a double quote, a carriage
//! return or a line feed is put in double quotes, its quotes doubled), and a strict, streaming
//! reader ([`CsvReader`]) that accepts such quoting: one header line, every row with the
//! header's number of fields, every error naming the file and line; blank lines and lines
//! starting with `#` (the comment line of `metrics.csv`) are skipped. Both are the `csv` crate's
//! (the reader's input goes through `LineEnds`, so that the lines it names are the file's).
//!
//! The reader holds one record at a time. A validation reads every series of a test, and these
//! files grow with the test's duration (a 10-minute test's `targets.csv` is 180 MB): reading them
//! whole made the end of a run grow by about 19 KB per frame (BENCHMARKS.md, "Memory against
//! duration"). The callers keep only the numbers they need, in compact arrays.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::ValidateError;

/// The one writer of shaketrack's CSV files: fields are written as they come, each quoted as
/// RFC 4180 asks when it holds a comma, a quote or a line break (ids are restricted to
/// characters that never need it, but free text such as a scene name may), lines end in `\n`.
pub struct CsvWriter<W: std::io::Write> {
    inner: csv::Writer<W>,
    buf: String,
}

impl CsvWriter<std::io::BufWriter<std::fs::File>> {
    /// Creates (or truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self::new(std::io::BufWriter::new(std::fs::File::create(
            path,
        )?)))
    }
}

impl<W: std::io::Write> CsvWriter<W> {
    /// Writes CSV into `w` (which may already hold a comment line).
    pub fn new(w: W) -> Self {
        CsvWriter {
            inner: csv::WriterBuilder::new()
                .flexible(false)
                .terminator(csv::Terminator::Any(b'\n'))
                .quote_style(csv::QuoteStyle::Necessary)
                .from_writer(w),
            buf: String::new(),
        }
    }

    /// Appends one field to the current record (ended by [`CsvWriter::end`]).
    pub fn field(&mut self, value: impl std::fmt::Display) -> std::io::Result<()> {
        self.buf.clear();
        write!(self.buf, "{value}").map_err(std::io::Error::other)?;
        self.inner.write_field(&self.buf)?;
        Ok(())
    }

    /// Ends the current record.
    pub fn end(&mut self) -> std::io::Result<()> {
        self.inner.write_record(None::<&[u8]>)?;
        Ok(())
    }

    /// Writes a whole record, e.g. `w.row(&[format_args!("{k}"), format_args!("{t:.6}")])`.
    pub fn row(&mut self, fields: &[std::fmt::Arguments<'_>]) -> std::io::Result<()> {
        for f in fields {
            self.field(f)?;
        }
        self.end()
    }

    /// Writes a header (or any record of plain text fields).
    pub fn header(&mut self, names: &[&str]) -> std::io::Result<()> {
        for n in names {
            self.field(n)?;
        }
        self.end()
    }

    /// Flushes what is buffered to the file.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The bytes of a CSV file as the `csv` reader is given them, so that the line it says a record
/// starts on is the record's own: `\r\n` becomes `\n` (the reader would otherwise count a
/// record's line before the `\n` of the previous one's `\r\n`), and a blank line gets a space
/// (the reader would skip it without counting it; a line of one empty field is then skipped
/// here, counted). A blank line inside a quoted field thus reads as a line with one space:
/// shaketrack writes no such field.
#[derive(Debug)]
struct LineEnds<R> {
    inner: R,
    raw: Vec<u8>,
    out: Vec<u8>,
    pos: usize,
    line_start: bool,
    held_cr: bool,
    eof: bool,
}

impl<R: std::io::Read> LineEnds<R> {
    fn new(inner: R) -> Self {
        LineEnds {
            inner,
            raw: vec![0; 1 << 14],
            out: Vec::with_capacity(1 << 15),
            pos: 0,
            line_start: true,
            held_cr: false,
            eof: false,
        }
    }

    fn feed(&mut self, b: u8) {
        if self.held_cr {
            self.held_cr = false;
            if b != b'\n' {
                self.push(b'\r');
            }
        }
        if b == b'\r' {
            self.held_cr = true;
        } else {
            self.push(b);
        }
    }

    fn push(&mut self, b: u8) {
        let end = b == b'\n' || b == b'\r';
        if self.line_start && end {
            self.out.push(b' ');
        }
        self.out.push(b);
        self.line_start = end;
    }
}

impl<R: std::io::Read> std::io::Read for LineEnds<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        while self.pos == self.out.len() {
            if self.eof {
                return Ok(0);
            }
            self.out.clear();
            self.pos = 0;
            let n = self.inner.read(&mut self.raw)?;
            if n == 0 {
                self.eof = true;
                if self.held_cr {
                    self.held_cr = false;
                    self.push(b'\r');
                }
                continue;
            }
            let raw = std::mem::take(&mut self.raw);
            for &b in &raw[..n] {
                self.feed(b);
            }
            self.raw = raw;
        }
        let k = (self.out.len() - self.pos).min(buf.len());
        buf[..k].copy_from_slice(&self.out[self.pos..self.pos + k]);
        self.pos += k;
        Ok(k)
    }
}

/// A CSV file read row by row.
#[derive(Debug)]
pub struct CsvReader<R> {
    /// The file (for errors).
    pub path: PathBuf,
    /// Column names.
    pub header: Vec<String>,
    index: HashMap<String, usize>,
    reader: csv::Reader<LineEnds<R>>,
    /// The current record and the 1-based line it starts on.
    record: csv::StringRecord,
    line_no: usize,
}

/// One body row of a [`CsvReader`], valid until the next call to [`CsvReader::next_row`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    path: &'a Path,
    header: &'a [String],
    record: &'a csv::StringRecord,
    line_no: usize,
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

impl<R: std::io::Read> CsvReader<R> {
    /// Reads the header from `reader`; `path` is used in errors.
    pub fn new(path: &Path, reader: R) -> Result<Self, ValidateError> {
        let mut r = CsvReader {
            path: path.to_path_buf(),
            header: Vec::new(),
            index: HashMap::new(),
            reader: csv::ReaderBuilder::new()
                .has_headers(false)
                .flexible(true)
                .trim(csv::Trim::All)
                .buffer_capacity(1 << 16)
                .from_reader(LineEnds::new(reader)),
            record: csv::StringRecord::new(),
            line_no: 0,
        };
        if !r.next_record()? {
            return Err(ValidateError::Invalid {
                path: path.display().to_string(),
                message: "empty file: no header line".into(),
            });
        }
        r.header = r.record.iter().map(str::to_string).collect();
        r.index = r
            .header
            .iter()
            .enumerate()
            .map(|(i, h)| (h.clone(), i))
            .collect();
        Ok(r)
    }

    /// Reads the next record that is not a blank line into `self.record`; false at the end.
    fn next_record(&mut self) -> Result<bool, ValidateError> {
        loop {
            let more = self.reader.read_record(&mut self.record).map_err(|e| {
                let line = e.position().map_or(self.line_no + 1, |p| p.line() as usize);
                let at = format!("{}:{line}", self.path.display());
                match e.into_kind() {
                    csv::ErrorKind::Io(error) => ValidateError::Io { path: at, error },
                    kind => ValidateError::Invalid {
                        path: at,
                        message: match kind {
                            csv::ErrorKind::Utf8 { .. } => "not valid UTF-8 text".into(),
                            other => format!("{other:?}"),
                        },
                    },
                }
            })?;
            if !more {
                return Ok(false);
            }
            self.line_no = self
                .record
                .position()
                .map_or(self.line_no + 1, |p| p.line() as usize);
            // A blank line (one empty field, see `LineEnds`) and a `#` comment are skipped.
            if (self.record.len() == 1 && self.record[0].is_empty())
                || self.record.get(0).is_some_and(|f| f.starts_with('#'))
            {
                continue;
            }
            return Ok(true);
        }
    }

    /// The next body row, `None` at the end of the file. Errors: a row with a different number
    /// of fields than the header (a truncated file), or a read error, naming the line.
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>, ValidateError> {
        if !self.next_record()? {
            return Ok(None);
        }
        if self.record.len() != self.header.len() {
            return Err(ValidateError::FieldCount {
                path: self.path.display().to_string(),
                line: self.line_no,
                expected: self.header.len(),
                found: self.record.len(),
            });
        }
        Ok(Some(Row {
            path: &self.path,
            header: &self.header,
            record: &self.record,
            line_no: self.line_no,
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
        self.record.get(col).unwrap_or("")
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

        // Blank lines (also of spaces) and comments are skipped but counted, with CRLF too.
        let mut r = reader("# note, \"x\r\na,b\r\n\r\n  \r\n1,2\r\n\n\n3,4");
        assert_eq!(r.header, ["a", "b"]);
        let row = r.next_row().unwrap().unwrap();
        assert_eq!((row.text(1), row.line()), ("2", 5));
        let row = r.next_row().unwrap().unwrap();
        assert_eq!((row.text(1), row.line()), ("4", 8));
        assert!(r.next_row().unwrap().is_none());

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

    #[test]
    fn fields_that_need_quotes_are_quoted_and_read_back() {
        let mut bytes = Vec::new();
        {
            let mut w = CsvWriter::new(&mut bytes);
            w.header(&["frame", "target", "x_m"]).unwrap();
            let hostile = ["a,b", "say \"hi\"", "two\nlines", "cr\rhere", "plain-1.x_y"];
            for (k, id) in hostile.iter().enumerate() {
                w.row(&[
                    format_args!("{k}"),
                    format_args!("{id}"),
                    format_args!("{:.3}", 0.5),
                ])
                .unwrap();
            }
            w.flush().unwrap();
        }
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(
            text.starts_with("frame,target,x_m\n0,\"a,b\",0.500\n"),
            "{text}"
        );
        assert!(
            text.contains("4,plain-1.x_y,0.500\n"),
            "unquoted when not needed: {text}"
        );
        let mut r = CsvReader::new(Path::new("q.csv"), bytes.as_slice()).unwrap();
        let mut got = Vec::new();
        while let Some(row) = r.next_row().unwrap() {
            got.push((row.index(0).unwrap(), row.text(1).to_string(), row.line()));
        }
        let ids: Vec<&str> = got.iter().map(|g| g.1.as_str()).collect();
        assert_eq!(
            ids,
            ["a,b", "say \"hi\"", "two\nlines", "cr\rhere", "plain-1.x_y"]
        );
        // Lines are those of the file: the record after the two-line field starts on line 6.
        assert_eq!(got.iter().map(|g| g.2).collect::<Vec<_>>(), [2, 3, 4, 6, 7]);
    }
}
