//! Readers for strong-motion acceleration records.
//!
//! Formats (see `shared/ground_motions/README.md` for the field-by-field description):
//!
//! | [`Format`] | header | data | units |
//! | --- | --- | --- | --- |
//! | `PeerAt2` | 4 lines; line 4 `NPTS= n, DT= x SEC` (NGA-West2) or `n dt` (1999) | free numbers, 5 per line | g |
//! | `CsmipV2` | per channel: text, integer and real headers; `N points of accel data equally spaced at dt sec, in cm/sec2. (8f10.5)` | fixed width from the format | cm/s² |
//! | `CosmosV2` | line 1 gives the text-line count; integer header #3 = units code (4 = cm/s²), real header #62 = dt in ms | fixed width from the format | cm/s² |
//! | `Knet` | 17 labelled lines (K-NET and KiK-net) | integer counts; gal = (counts − mean) · A / B | gal |
//! | `RenadicV1` | per channel, `NO. OF POINTS = n` | (time, acceleration) pairs | g/10 |
//! | `Csv` | `#` comments, then `time_s,acc_g` | one sample per row | g |
//!
//! Line ends may be LF, CR LF or CR CR LF (all trailing CRs are dropped). Numbers that run together
//! (`-0.0130321-0.0131104`) are split by the column width where the format states one (CSMIP,
//! COSMOS); in AT2 files, which do not state a width, a sign that does not follow an exponent letter
//! starts a new number, which splits such runs equally well. Every error names the file and the
//! 1-based line.

use std::path::{Path, PathBuf};

/// Standard gravity, m/s² per g.
pub const G: f64 = 9.80665;

/// A record file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// PEER AT2 (1999 and NGA-West2 headers), one component per file, in g.
    PeerAt2,
    /// CGS/CSMIP Volume 2 (corrected), several channels per file, in cm/s².
    CsmipV2,
    /// COSMOS Volume 2 (corrected), in cm/s².
    CosmosV2,
    /// K-NET / KiK-net ASCII, one channel per file, integer counts with a scale factor.
    Knet,
    /// RENADIC (Chile) Volume 1 (uncorrected), (time, acceleration) pairs in g/10.
    RenadicV1,
    /// Two columns `time_s,acc_g` with `#` comment lines.
    Csv,
}

/// One acceleration channel of a record.
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// Azimuth or channel as the file names it (`360`, `180 Deg`, `Up`, `E-W`, `BNZ`, ...).
    pub name: String,
    /// Sampling interval, s.
    pub dt_s: f64,
    /// Acceleration samples, m/s².
    pub acc_m_s2: Vec<f64>,
    /// Peak absolute acceleration printed in the header, m/s², if the format prints one.
    pub header_peak_m_s2: Option<f64>,
    /// Half a unit in the last printed digit of that peak, m/s² (the header's precision).
    pub header_peak_resolution_m_s2: Option<f64>,
    /// 1-based line of the first data value in the file.
    pub data_line: usize,
}

impl Component {
    /// Largest absolute sample, m/s².
    pub fn peak_m_s2(&self) -> f64 {
        self.acc_m_s2.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
    }
    /// Duration `(n − 1) dt`, s.
    pub fn duration_s(&self) -> f64 {
        self.acc_m_s2.len().saturating_sub(1) as f64 * self.dt_s
    }
}

/// A record read from one or more files.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// The file (the first one for records assembled from several files).
    pub source: PathBuf,
    /// Its format.
    pub format: Format,
    /// Event and station text from the header.
    pub description: String,
    /// Start time of the first sample as printed by the header's clock, `YYYY/MM/DD hh:mm:ss`, where
    /// the format gives it (K-NET: `Record Time` minus 15 s, the trigger delay).
    pub start_time: Option<String>,
    /// The components, in file order.
    pub components: Vec<Component>,
}

impl Record {
    /// The first component whose name equals `name` ignoring case and surrounding blanks (for
    /// mapping e.g. `"90 Deg"` to table X).
    pub fn component_named(&self, name: &str) -> Option<&Component> {
        let want = name.trim();
        self.components
            .iter()
            .find(|c| c.name.trim().eq_ignore_ascii_case(want))
    }
}

/// Errors reading a record; all but `Io` carry the file and the 1-based line.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// No reader recognises the header.
    #[error("{path}:{line}: unknown record header {text:?}")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// The line examined.
        line: usize,
        /// Its text (shortened).
        text: String,
    },
    /// A header field is missing or unreadable.
    #[error("{path}:{line}: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A data value is not a finite number.
    #[error("{path}:{line}: value {value:?} is not a finite number")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The text found.
        value: String,
    },
    /// A number outside its physical range (a sample beyond ±100 g, a point count beyond
    /// [`crate::limits::MAX_SAMPLES`], a value beyond ±1e15).
    #[error("{path}:{line}: {message}")]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// The line.
        line: usize,
        /// The value and the allowed range, in words.
        message: String,
    },
    /// The data end before the announced number of points.
    #[error("{path}:{line}: data end after {found} of {expected} points")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// The last line read.
        line: usize,
        /// Points announced.
        expected: usize,
        /// Points found.
        found: usize,
    },
    /// More data than the announced number of points.
    #[error("{path}:{line}: more data than the {expected} points announced")]
    ExtraData {
        /// The file.
        path: PathBuf,
        /// The line holding the first extra value.
        line: usize,
        /// Points announced.
        expected: usize,
    },
}

/// The largest acceleration a record may hold, m/s² (100 g; the largest ever recorded is under
/// 5 g).
pub const MAX_ACCELERATION_M_S2: f64 = 100.0 * G;

/// The largest magnitude of any number in a record file (times, counts, accelerations) before
/// units are applied.
pub const MAX_RAW_VALUE: f64 = 1.0e15;

/// A record's sampling interval, s.
pub const DT_S: crate::limits::Interval = crate::limits::Interval::closed(1.0e-5, 1.0, "s");

/// Reads a record, detecting its format from the header.
pub fn read_record(path: impl AsRef<Path>) -> Result<Record, RecordError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_record(&text, path, None)
}

/// Reads a record in the given format.
pub fn read_record_as(path: impl AsRef<Path>, format: Format) -> Result<Record, RecordError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_record(&text, path, Some(format))
}

/// Reads several single- or multi-component files (e.g. the three AT2 or K-NET files of one station)
/// into one record whose components are all of theirs, in the order given.
pub fn read_components(paths: &[impl AsRef<Path>]) -> Result<Record, RecordError> {
    let mut out: Option<Record> = None;
    for p in paths {
        let r = read_record(p)?;
        match &mut out {
            None => out = Some(r),
            Some(o) => o.components.extend(r.components),
        }
    }
    out.ok_or_else(|| RecordError::Malformed {
        path: PathBuf::new(),
        line: 0,
        reason: "no files given".into(),
    })
}

fn read_text(path: &Path) -> Result<String, RecordError> {
    let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        error: source,
    })?;
    // Headers are ASCII; tolerate stray Latin-1 bytes in comment lines.
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// Detects the format from the first lines of `text`.
pub fn detect_format(text: &str) -> Option<Format> {
    let lines = split_lines(text);
    let first = lines.first().map(|s| s.trim()).unwrap_or("");
    let upper = first.to_ascii_uppercase();
    if first.starts_with("Origin Time") {
        return Some(Format::Knet);
    }
    if upper.contains("(FORMAT V") && upper.contains("TEXT LINES") {
        return Some(Format::CosmosV2);
    }
    if (upper.starts_with("CORRECTED ACCELEROGRAM")
        || upper.starts_with("UNCORRECTED ACCELEROGRAM"))
        && upper.contains("CHAN")
    {
        return Some(Format::CsmipV2);
    }
    if upper.starts_with("UNCORRECTED ACCELEROGRAM DATA")
        && lines
            .iter()
            .take(14)
            .any(|l| l.to_ascii_uppercase().contains("G/10"))
    {
        return Some(Format::RenadicV1);
    }
    if lines.len() > 3 {
        let l3 = lines[2].to_ascii_uppercase();
        if l3.contains("ACCELERATION") && l3.contains("G") && at2_npts_dt(lines[3]).is_some() {
            return Some(Format::PeerAt2);
        }
    }
    let data = lines
        .iter()
        .map(|l| l.trim())
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    if data.is_some_and(|l| l.replace(' ', "").eq_ignore_ascii_case("time_s,acc_g")) {
        return Some(Format::Csv);
    }
    None
}

/// Parses record text; `source` names the file in errors. With `format` `None` the format is
/// detected from the header.
pub fn parse_record(
    text: &str,
    source: &Path,
    format: Option<Format>,
) -> Result<Record, RecordError> {
    let format = match format.or_else(|| detect_format(text)) {
        Some(f) => f,
        None => {
            let first = split_lines(text).first().copied().unwrap_or("");
            return Err(RecordError::UnknownFormat {
                path: source.to_path_buf(),
                line: 1,
                text: first.chars().take(80).collect(),
            });
        }
    };
    let p = Parser {
        path: source,
        lines: split_lines(text),
    };
    let (description, start_time, components) = match format {
        Format::PeerAt2 => p.at2()?,
        Format::CsmipV2 => p.csmip()?,
        Format::CosmosV2 => p.cosmos()?,
        Format::Knet => p.knet()?,
        Format::RenadicV1 => p.renadic()?,
        Format::Csv => p.csv()?,
    };
    let accel = crate::limits::Interval::closed(
        -MAX_ACCELERATION_M_S2,
        MAX_ACCELERATION_M_S2,
        "m/s² (±100 g)",
    );
    for c in &components {
        if c.acc_m_s2.len() > crate::limits::MAX_SAMPLES {
            return Err(RecordError::OutOfRange {
                path: source.to_path_buf(),
                line: c.data_line,
                message: format!(
                    "channel {:?} has {} samples; at most {} are read",
                    c.name,
                    c.acc_m_s2.len(),
                    crate::limits::MAX_SAMPLES
                ),
            });
        }
        DT_S.check(c.dt_s).map_err(|e| RecordError::OutOfRange {
            path: source.to_path_buf(),
            line: c.data_line,
            message: format!("channel {:?}: the sample interval {e}", c.name),
        })?;
        if let Some((i, e)) = c
            .acc_m_s2
            .iter()
            .enumerate()
            .find_map(|(i, &a)| accel.check(a).err().map(|e| (i, e)))
        {
            return Err(RecordError::OutOfRange {
                path: source.to_path_buf(),
                line: c.data_line,
                message: format!(
                    "channel {:?}, sample {} (the data start at this line): the acceleration {e}",
                    c.name,
                    i + 1
                ),
            });
        }
    }
    Ok(Record {
        source: source.to_path_buf(),
        format,
        description,
        start_time,
        components,
    })
}

fn split_lines(text: &str) -> Vec<&str> {
    let mut v: Vec<&str> = text.split('\n').map(|l| l.trim_end_matches('\r')).collect();
    if v.last().is_some_and(|l| l.is_empty()) {
        v.pop();
    }
    v
}

/// Parses a Fortran-style real (`.02`, `-.83E-03`, `1.0D+00`).
fn fortran_f64(s: &str) -> Option<f64> {
    let s = s.trim();
    if s.is_empty() {
        return None;
    }
    let t: String = s
        .chars()
        .map(|c| if c == 'D' || c == 'd' { 'E' } else { c })
        .collect();
    t.parse::<f64>().ok()
}

/// Splits a line into numbers at whitespace and at signs that do not follow an exponent letter.
fn split_numbers(line: &str) -> Vec<&str> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for i in 0..b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() || c == b',' {
            if let Some(s) = start.take() {
                out.push(&line[s..i]);
            }
            continue;
        }
        if (c == b'-' || c == b'+')
            && let Some(s) = start
            && i > s
            && !matches!(b[i - 1], b'E' | b'e' | b'D' | b'd')
        {
            out.push(&line[s..i]);
            start = Some(i);
            continue;
        }
        if start.is_none() {
            start = Some(i);
        }
    }
    if let Some(s) = start {
        out.push(&line[s..]);
    }
    out
}

/// Fixed-width fields of a line (a short last field or a short line is fine; blank fields skipped).
fn fixed_fields(line: &str, width: usize) -> Vec<&str> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < line.len() {
        let j = (i + width).min(line.len());
        let f = line.get(i..j).unwrap_or("").trim();
        if !f.is_empty() {
            out.push(f);
        }
        i = j;
    }
    out
}

/// `NPTS= n, DT= x SEC` or `n dt ...` on AT2 line 4.
fn at2_npts_dt(line: &str) -> Option<(usize, f64)> {
    let up = line.to_ascii_uppercase();
    let keyed = up
        .find("NPTS")
        .is_some_and(|a| up[a + 4..].trim_start().starts_with('='));
    if let (true, Some(a), Some(b)) = (keyed, up.find("NPTS"), up.find("DT")) {
        let after = |k: usize| {
            let rest = &up[k..];
            let rest = rest.split_once('=').map(|x| x.1).unwrap_or(rest);
            rest.split(|c: char| c == ',' || c.is_whitespace())
                .find(|t| !t.is_empty())
                .map(|t| t.to_string())
        };
        let n = after(a)?.parse::<usize>().ok()?;
        let dt = fortran_f64(&after(b)?)?;
        return Some((n, dt));
    }
    let t: Vec<&str> = line.split_whitespace().collect();
    if t.len() >= 2 {
        let n = t[0].parse::<usize>().ok()?;
        let dt = fortran_f64(t[1])?;
        return Some((n, dt));
    }
    None
}

/// Text after `key` up to the next number, parsed as a number; `(value, decimals)`.
fn number_after(line: &str, key: &str) -> Option<(f64, usize)> {
    let k = line.find(key)? + key.len();
    let rest = line[k..].trim_start_matches(|c: char| c == '=' || c == ':' || c.is_whitespace());
    let tok: String = rest
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'E' | 'e'))
        .collect();
    let v = fortran_f64(&tok)?;
    let decimals = tok
        .split_once('.')
        .map(|x| x.1.chars().take_while(|c| c.is_ascii_digit()).count())
        .unwrap_or(0);
    Some((v, decimals))
}

type Parsed = (String, Option<String>, Vec<Component>);

struct Parser<'a> {
    path: &'a Path,
    lines: Vec<&'a str>,
}

impl Parser<'_> {
    fn malformed(&self, line0: usize, reason: impl Into<String>) -> RecordError {
        RecordError::Malformed {
            path: self.path.to_path_buf(),
            line: line0 + 1,
            reason: reason.into(),
        }
    }

    fn value(&self, line0: usize, tok: &str) -> Result<f64, RecordError> {
        match fortran_f64(tok) {
            Some(v) if v.is_finite() && v.abs() > MAX_RAW_VALUE => Err(RecordError::OutOfRange {
                path: self.path.to_path_buf(),
                line: line0 + 1,
                message: format!(
                    "value {tok:?} is beyond ±{MAX_RAW_VALUE:e}, which no record holds"
                ),
            }),
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(RecordError::BadValue {
                path: self.path.to_path_buf(),
                line: line0 + 1,
                value: tok.to_string(),
            }),
        }
    }

    fn line(&self, i: usize, what: &str) -> Result<&str, RecordError> {
        self.lines.get(i).copied().ok_or_else(|| {
            self.malformed(
                self.lines.len().saturating_sub(1),
                format!("file ends before {what}"),
            )
        })
    }

    /// Reads exactly `n` values from lines starting at `start` with `fields` splitting each line;
    /// stops at a line for which `stop` holds. Returns the values and the index of the first line
    /// after the data.
    fn read_values<F>(
        &self,
        start: usize,
        n: usize,
        fields: F,
        stop: impl Fn(&str) -> bool,
        scale: f64,
    ) -> Result<(Vec<f64>, usize), RecordError>
    where
        F: for<'x> Fn(&'x str) -> Vec<&'x str>,
    {
        if n > crate::limits::MAX_SAMPLES {
            return Err(RecordError::OutOfRange {
                path: self.path.to_path_buf(),
                line: start.max(1),
                message: format!(
                    "the header announces {n} points; at most {} are read",
                    crate::limits::MAX_SAMPLES
                ),
            });
        }
        // Grown as values are read: the header's count is not trusted for the allocation.
        let mut v = Vec::with_capacity(n.min(1 << 16));
        let mut i = start;
        while v.len() < n {
            let Some(&l) = self.lines.get(i) else { break };
            if stop(l) {
                break;
            }
            for tok in fields(l) {
                if v.len() == n {
                    return Err(RecordError::ExtraData {
                        path: self.path.to_path_buf(),
                        line: i + 1,
                        expected: n,
                    });
                }
                v.push(self.value(i, tok)? * scale);
            }
            i += 1;
        }
        if v.len() < n {
            return Err(RecordError::Truncated {
                path: self.path.to_path_buf(),
                line: i.min(self.lines.len()).max(1),
                expected: n,
                found: v.len(),
            });
        }
        Ok((v, i))
    }

    fn at2(&self) -> Result<Parsed, RecordError> {
        let l4 = self.line(3, "the NPTS/DT line")?;
        let (n, dt) = at2_npts_dt(l4).ok_or_else(|| {
            self.malformed(
                3,
                format!(
                    "expected `NPTS= n, DT= x SEC` or `n dt`, found {:?}",
                    l4.trim()
                ),
            )
        })?;
        check_dt(self, 3, dt)?;
        let units = self.line(2, "the units line")?.to_ascii_uppercase();
        if !units.contains("UNITS OF G") {
            return Err(self.malformed(
                2,
                format!(
                    "expected acceleration in units of g, found {:?}",
                    units.trim()
                ),
            ));
        }
        let (acc, end) = self.read_values(4, n, split_numbers, |_| false, G)?;
        // Anything after the data other than blank lines is an error (a wrong NPTS).
        if let Some(k) = (end..self.lines.len()).find(|&k| !self.lines[k].trim().is_empty()) {
            return Err(RecordError::ExtraData {
                path: self.path.to_path_buf(),
                line: k + 1,
                expected: n,
            });
        }
        let desc = self.lines[1].trim().to_string();
        let name = desc
            .rsplit(',')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .next()
            .unwrap_or("")
            .to_string();
        Ok((
            desc,
            None,
            vec![Component {
                name,
                dt_s: dt,
                acc_m_s2: acc,
                header_peak_m_s2: None,
                header_peak_resolution_m_s2: None,
                data_line: 5,
            }],
        ))
    }

    fn csmip(&self) -> Result<Parsed, RecordError> {
        let mut comps = Vec::new();
        let mut i = 0;
        let mut desc = String::new();
        while i < self.lines.len() {
            if self.lines[i].trim().is_empty() {
                i += 1;
                continue;
            }
            let block = i;
            let first = self.lines[i];
            if !first.to_ascii_uppercase().contains("ACCELEROGRAM") {
                return Err(self.malformed(
                    i,
                    format!("expected a channel header, found {:?}", first.trim()),
                ));
            }
            let name = first
                .find("Chan")
                .and_then(|k| first[k..].split_once(':'))
                .map(|(_, r)| r.split("from").next().unwrap_or("").trim().to_string())
                .ok_or_else(|| self.malformed(i, "channel header without `Chan n: azimuth`"))?;
            if desc.is_empty() {
                desc = format!(
                    "{} | {}",
                    self.lines.get(i + 6).unwrap_or(&"").trim(),
                    self.lines.get(i + 4).unwrap_or(&"").trim()
                );
            }
            let mut peak = None;
            let mut j = i;
            let data_hdr = loop {
                let l = self.line(j, "the acceleration data")?;
                if j > block
                    && l.to_ascii_uppercase().contains("ACCELEROGRAM")
                    && l.contains("Chan")
                {
                    return Err(self.malformed(j, "channel without an acceleration data section"));
                }
                if l.starts_with("Peak acceleration") {
                    let (v, d) = number_after(l, "=")
                        .ok_or_else(|| self.malformed(j, "unreadable peak acceleration"))?;
                    if !l.contains("cm/sec/sec") {
                        return Err(self.malformed(j, "peak acceleration not in cm/sec/sec"));
                    }
                    peak = Some((v.abs() * 0.01, 0.5 * 10f64.powi(-(d as i32)) * 0.01));
                }
                if l.contains("points of accel data") {
                    break j;
                }
                j += 1;
            };
            let l = self.lines[data_hdr];
            let n = l
                .split_whitespace()
                .next()
                .and_then(|t| t.parse::<usize>().ok())
                .ok_or_else(|| self.malformed(data_hdr, "unreadable point count"))?;
            let (dt, _) = number_after(l, "spaced at")
                .ok_or_else(|| self.malformed(data_hdr, "unreadable sample interval"))?;
            check_dt(self, data_hdr, dt)?;
            if !l.contains("cm/sec2") {
                return Err(self.malformed(data_hdr, "acceleration not in cm/sec2"));
            }
            let width = fortran_width(l)
                .ok_or_else(|| self.malformed(data_hdr, "no Fortran format like (8f10.5)"))?;
            let stop = |s: &str| s.contains("points of") || s.starts_with("/&");
            let (acc, _) =
                self.read_values(data_hdr + 1, n, |s| fixed_fields(s, width), stop, 0.01)?;
            comps.push(Component {
                name,
                dt_s: dt,
                acc_m_s2: acc,
                header_peak_m_s2: peak.map(|p| p.0),
                header_peak_resolution_m_s2: peak.map(|p| p.1),
                data_line: data_hdr + 2,
            });
            // Skip velocity and displacement to the end-of-channel mark.
            let mut k = data_hdr + 1;
            while k < self.lines.len() && !self.lines[k].starts_with("/&") {
                k += 1;
            }
            if k == self.lines.len() {
                return Err(self.malformed(k - 1, "channel not closed by `/&`"));
            }
            i = k + 1;
        }
        if comps.is_empty() {
            return Err(self.malformed(0, "no channels"));
        }
        Ok((desc, None, comps))
    }

    fn cosmos(&self) -> Result<Parsed, RecordError> {
        let mut comps = Vec::new();
        let mut i = 0;
        let mut desc = String::new();
        while i < self.lines.len() {
            if self.lines[i].trim().is_empty() {
                i += 1;
                continue;
            }
            let l1 = self.lines[i];
            let n_text = number_after(l1, "with")
                .map(|x| x.0 as usize)
                .filter(|&n| n >= 1)
                .ok_or_else(|| self.malformed(i, "line 1 must give `with N text lines`"))?;
            if desc.is_empty() {
                desc = format!(
                    "{} | {}",
                    self.lines.get(i + 1).unwrap_or(&"").trim(),
                    self.lines.get(i + 4).unwrap_or(&"").trim()
                );
            }
            let mut peak = None;
            for k in i..i + n_text {
                let l = self.line(k, "the text header")?;
                if let Some(p) = l.find("Max =") {
                    let (v, d) = number_after(&l[p..], "Max =")
                        .ok_or_else(|| self.malformed(k, "unreadable Max ="))?;
                    if !l[p..].contains("cm/sec2") {
                        return Err(self.malformed(k, "Max not in cm/sec2"));
                    }
                    peak = Some((v.abs() * 0.01, 0.5 * 10f64.powi(-(d as i32)) * 0.01));
                }
            }
            // Integer header.
            let ih = i + n_text;
            let (ints, next) = self.header_block(ih, "Integer-header")?;
            let (reals, next) = self.header_block(next, "Real-header")?;
            let units = *ints
                .get(2)
                .ok_or_else(|| self.malformed(ih, "integer header shorter than 3"))?;
            if units as i64 != 4 {
                return Err(self.malformed(
                    ih + 1,
                    format!("units code {units} (integer header #3): only 04 = cm/s² is supported"),
                ));
            }
            let dt_ms = *reals
                .get(61)
                .ok_or_else(|| self.malformed(next - 1, "real header shorter than 62"))?;
            let dt = dt_ms / 1000.0;
            check_dt(self, next - 1, dt)?;
            // Comments.
            let cl = self.line(next, "the comment count")?;
            let nc = cl
                .split_whitespace()
                .next()
                .and_then(|t| t.parse::<usize>().ok())
                .ok_or_else(|| self.malformed(next, "expected `N Comment line(s) follow`"))?;
            let mut name = String::new();
            for k in next + 1..next + 1 + nc {
                let l = self.line(k, "the comments")?;
                if let Some(p) = l.find("<SCNL>") {
                    let scnl = l[p + 6..].split_whitespace().next().unwrap_or("");
                    name = scnl.split('.').nth(1).unwrap_or(scnl).to_string();
                }
            }
            let dh = next + 1 + nc;
            let l = self.line(dh, "the data header")?;
            if !l.contains("acceleration pts") {
                return Err(self.malformed(
                    dh,
                    format!("expected `N acceleration pts`, found {:?}", l.trim()),
                ));
            }
            let n = l
                .split_whitespace()
                .next()
                .and_then(|t| t.parse::<usize>().ok())
                .ok_or_else(|| self.malformed(dh, "unreadable point count"))?;
            let width = fortran_width(l).ok_or_else(|| self.malformed(dh, "no Fortran format"))?;
            if name.is_empty() {
                name = self.lines[i + 8.min(n_text - 1)].trim().to_string();
            }
            let stop = |s: &str| s.starts_with("End-of-data");
            let (acc, end) = self.read_values(dh + 1, n, |s| fixed_fields(s, width), stop, 0.01)?;
            let end_line = self.line(end, "the End-of-data line")?;
            if !end_line.starts_with("End-of-data") {
                return Err(RecordError::ExtraData {
                    path: self.path.to_path_buf(),
                    line: end + 1,
                    expected: n,
                });
            }
            comps.push(Component {
                name,
                dt_s: dt,
                acc_m_s2: acc,
                header_peak_m_s2: peak.map(|p| p.0),
                header_peak_resolution_m_s2: peak.map(|p| p.1),
                data_line: dh + 2,
            });
            i = end + 1;
        }
        Ok((desc, None, comps))
    }

    /// `N <kind> values follow on M lines, Format= (...)` then the values; returns them and the next
    /// line index.
    fn header_block(&self, i: usize, kind: &str) -> Result<(Vec<f64>, usize), RecordError> {
        let l = self.line(i, kind)?;
        if !l.contains(kind) {
            return Err(
                self.malformed(i, format!("expected the {kind} line, found {:?}", l.trim()))
            );
        }
        let n = l
            .split_whitespace()
            .next()
            .and_then(|t| t.parse::<usize>().ok())
            .ok_or_else(|| self.malformed(i, "unreadable count"))?;
        let width = fortran_width(l).ok_or_else(|| self.malformed(i, "no Fortran format"))?;
        let (v, next) = self.read_values(i + 1, n, |s| fixed_fields(s, width), |_| false, 1.0)?;
        Ok((v, next))
    }

    fn knet(&self) -> Result<Parsed, RecordError> {
        let field = |k: usize, label: &str| -> Result<&str, RecordError> {
            let l = self.line(k, label)?;
            l.strip_prefix(label).map(|s| s.trim()).ok_or_else(|| {
                self.malformed(k, format!("expected `{label}`, found {:?}", l.trim()))
            })
        };
        let station = field(5, "Station Code")?;
        let origin = field(0, "Origin Time")?;
        let rec_time = field(9, "Record Time")?;
        let fs_txt = field(10, "Sampling Freq(Hz)")?;
        let fs = fortran_f64(fs_txt.trim_end_matches("Hz"))
            .filter(|f| *f > 0.0)
            .ok_or_else(|| self.malformed(10, format!("unreadable sampling rate {fs_txt:?}")))?;
        let dir = field(12, "Dir.")?.to_string();
        let sf = field(13, "Scale Factor")?;
        let (a, b) = sf
            .split_once("(gal)/")
            .and_then(|(a, b)| Some((fortran_f64(a)?, fortran_f64(b)?)))
            .filter(|(_, b)| *b != 0.0)
            .ok_or_else(|| self.malformed(13, format!("unreadable scale factor {sf:?}")))?;
        let max_txt = field(14, "Max. Acc. (gal)")?;
        let (maxv, dec) =
            number_after(max_txt, "").ok_or_else(|| self.malformed(14, "unreadable Max. Acc."))?;
        field(16, "Memo.")?;
        let mut counts = Vec::new();
        for k in 17..self.lines.len() {
            for tok in self.lines[k].split_whitespace() {
                let v = self.value(k, tok)?;
                if v.fract() != 0.0 {
                    return Err(RecordError::BadValue {
                        path: self.path.to_path_buf(),
                        line: k + 1,
                        value: tok.to_string(),
                    });
                }
                counts.push(v);
            }
        }
        let dur = field(11, "Duration Time(s)")?;
        let dur = fortran_f64(dur).ok_or_else(|| self.malformed(11, "unreadable duration"))?;
        let expected = (dur * fs).round() as usize;
        // K-NET stores duration x rate samples (some writers add one).
        if counts.len() < expected {
            return Err(RecordError::Truncated {
                path: self.path.to_path_buf(),
                line: self.lines.len(),
                expected,
                found: counts.len(),
            });
        }
        if counts.len() > expected + 1 {
            return Err(RecordError::ExtraData {
                path: self.path.to_path_buf(),
                line: self.lines.len(),
                expected,
            });
        }
        let mean = counts.iter().sum::<f64>() / counts.len() as f64;
        let gal_per_count = a / b;
        let acc = counts
            .iter()
            .map(|c| (c - mean) * gal_per_count * 0.01)
            .collect();
        check_dt(self, 10, 1.0 / fs)?;
        let start = shift_time(rec_time, -15)
            .ok_or_else(|| self.malformed(9, format!("unreadable Record Time {rec_time:?}")))?;
        Ok((
            format!("K-NET/KiK-net {station}, origin {origin}"),
            Some(start),
            vec![Component {
                name: dir,
                dt_s: 1.0 / fs,
                acc_m_s2: acc,
                header_peak_m_s2: Some(maxv.abs() * 0.01),
                header_peak_resolution_m_s2: Some(0.5 * 10f64.powi(-(dec as i32)) * 0.01),
                data_line: 18,
            }],
        ))
    }

    fn renadic(&self) -> Result<Parsed, RecordError> {
        let mut comps = Vec::new();
        let mut desc = String::new();
        let mut i = 0;
        while i < self.lines.len() {
            if self.lines[i].trim().is_empty() {
                i += 1;
                continue;
            }
            let block = i;
            let end = (i..self.lines.len())
                .find(|&k| self.lines[k].starts_with("/&"))
                .ok_or_else(|| {
                    self.malformed(self.lines.len() - 1, "channel not closed by `/&`")
                })?;
            let hdr = |key: &str| {
                (block..end.min(block + 14))
                    .find(|&k| self.lines[k].to_ascii_uppercase().contains(key))
            };
            let kn = hdr("NO. OF POINTS")
                .ok_or_else(|| self.malformed(block, "no `NO. OF POINTS` line"))?;
            let (n, _) = number_after(self.lines[kn], "NO. OF POINTS")
                .ok_or_else(|| self.malformed(kn, "unreadable point count"))?;
            if !(0.0..=crate::limits::MAX_SAMPLES as f64).contains(&n) {
                return Err(RecordError::OutOfRange {
                    path: self.path.to_path_buf(),
                    line: kn + 1,
                    message: format!(
                        "the point count {n} is not in [0, {}]",
                        crate::limits::MAX_SAMPLES
                    ),
                });
            }
            let n = n as usize;
            let ku =
                hdr("G/10").ok_or_else(|| self.malformed(block, "no `UNITS ... G/10` line"))?;
            let (maxg, dec) = number_after(self.lines[ku], "MAX")
                .ok_or_else(|| self.malformed(ku, "unreadable MAX"))?;
            let kc = hdr("CHAN").ok_or_else(|| self.malformed(block, "no `CHAN n: X` line"))?;
            let name = self.lines[kc]
                .split_once(':')
                .map(|x| x.1)
                .unwrap_or("")
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string();
            if desc.is_empty() {
                desc = format!(
                    "{} | {}",
                    self.lines[block + 1].trim(),
                    self.lines[block + 5].trim()
                );
            }
            // The (t, a) pairs are the last 2n numbers before `/&`.
            let mut toks: Vec<(usize, &str)> = Vec::new();
            let mut k = end;
            while toks.len() < 2 * n && k > ku + 1 {
                k -= 1;
                let t: Vec<(usize, &str)> =
                    self.lines[k].split_whitespace().map(|s| (k, s)).collect();
                toks.splice(0..0, t);
            }
            if toks.len() < 2 * n {
                return Err(RecordError::Truncated {
                    path: self.path.to_path_buf(),
                    line: end,
                    expected: n,
                    found: toks.len() / 2,
                });
            }
            let toks = &toks[toks.len() - 2 * n..];
            let mut t = Vec::with_capacity(toks.len() / 2);
            let mut acc = Vec::with_capacity(toks.len() / 2);
            for p in toks.chunks(2) {
                t.push(self.value(p[0].0, p[0].1)?);
                acc.push(self.value(p[1].0, p[1].1)? * 0.1 * G);
            }
            let dt = uniform_step(&t).map_err(|j| {
                self.malformed(
                    toks[2 * j].0,
                    format!(
                        "time {} breaks the uniform step (wrong point count or missing data)",
                        t[j]
                    ),
                )
            })?;
            check_dt(self, toks[0].0, dt)?;
            comps.push(Component {
                name,
                dt_s: dt,
                acc_m_s2: acc,
                header_peak_m_s2: Some(maxg.abs() * G),
                header_peak_resolution_m_s2: Some(0.5 * 10f64.powi(-(dec as i32)) * G),
                data_line: toks[0].0 + 1,
            });
            i = end + 1;
        }
        if comps.is_empty() {
            return Err(self.malformed(0, "no channels"));
        }
        Ok((desc, None, comps))
    }

    fn csv(&self) -> Result<Parsed, RecordError> {
        let mut desc = String::new();
        let mut peak = None;
        let mut header_seen = false;
        let mut t = Vec::new();
        let mut a = Vec::new();
        let mut first_data = 0;
        for (k, l) in self.lines.iter().enumerate() {
            let s = l.trim();
            if s.is_empty() {
                continue;
            }
            if let Some(c) = s.strip_prefix('#') {
                if desc.is_empty() {
                    desc = c.trim().to_string();
                }
                if let Some(p) = c.find("PGA=") {
                    let (v, d) = number_after(&c[p..], "PGA=")
                        .ok_or_else(|| self.malformed(k, "unreadable PGA="))?;
                    peak = Some((v.abs() * G, 0.5 * 10f64.powi(-(d as i32)) * G));
                }
                continue;
            }
            if !header_seen {
                if !s.replace(' ', "").eq_ignore_ascii_case("time_s,acc_g") {
                    return Err(self.malformed(
                        k,
                        format!("expected the header `time_s,acc_g`, found {s:?}"),
                    ));
                }
                header_seen = true;
                continue;
            }
            let f: Vec<&str> = s.split(',').map(|x| x.trim()).collect();
            if f.len() != 2 {
                return Err(self.malformed(k, format!("expected 2 columns, found {}", f.len())));
            }
            if first_data == 0 {
                first_data = k + 1;
            }
            t.push(self.value(k, f[0])?);
            a.push(self.value(k, f[1])? * G);
        }
        let n = t.len();
        if n < 2 {
            return Err(self.malformed(self.lines.len().saturating_sub(1), "fewer than 2 samples"));
        }
        let dt = uniform_step(&t).map_err(|j| {
            self.malformed(
                first_data - 1 + j,
                format!("time {} breaks the uniform step", t[j]),
            )
        })?;
        check_dt(self, first_data - 1, dt)?;
        let name = self
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok((
            desc,
            None,
            vec![Component {
                name,
                dt_s: dt,
                acc_m_s2: a,
                header_peak_m_s2: peak.map(|p| p.0),
                header_peak_resolution_m_s2: peak.map(|p| p.1),
                data_line: first_data,
            }],
        ))
    }
}

/// The step of printed sample times: consecutive differences must agree with the first one to a
/// quarter step, and every time must lie within a quarter step of the uniform grid of the mean step
/// `(t_last − t_0)/(n − 1)`, which is returned. `Err(j)` gives the first offending sample.
fn uniform_step(t: &[f64]) -> Result<f64, usize> {
    let n = t.len();
    if n < 2 {
        return Ok(0.0);
    }
    let d0 = t[1] - t[0];
    for j in 1..n {
        if ((t[j] - t[j - 1]) - d0).abs() > 0.25 * d0.abs() {
            return Err(j);
        }
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    for (j, tj) in t.iter().enumerate() {
        if (tj - t[0] - j as f64 * dt).abs() > 0.25 * dt.abs() {
            return Err(j);
        }
    }
    Ok(dt)
}

fn check_dt(p: &Parser<'_>, line0: usize, dt: f64) -> Result<(), RecordError> {
    DT_S.check(dt)
        .map(|_| ())
        .map_err(|e| p.malformed(line0, format!("the sample interval {e}")))
}

/// The field width of a Fortran format like `(8f10.5)`, `(10I8)`, `(5F15.6)`, `(1E15.6)`.
fn fortran_width(line: &str) -> Option<usize> {
    let open = line.rfind('(')?;
    let close = line[open..].find(')')? + open;
    let f = &line[open + 1..close];
    let letter = f.find(|c: char| c.is_ascii_alphabetic())?;
    let rest = &f[letter + 1..];
    let w: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    w.parse().ok().filter(|&w: &usize| w > 0)
}

/// `YYYY/MM/DD hh:mm:ss` shifted by `delta_s` seconds (proleptic Gregorian calendar).
fn shift_time(s: &str, delta_s: i64) -> Option<String> {
    let (date, time) = s.trim().split_once(' ')?;
    let d: Vec<i64> = date
        .split('/')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let t: Vec<i64> = time
        .trim()
        .split(':')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    if d.len() != 3 || t.len() != 3 {
        return None;
    }
    let days = days_from_civil(d[0], d[1], d[2]);
    let secs = days * 86400 + t[0] * 3600 + t[1] * 60 + t[2] + delta_s;
    let (days, sod) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    let (y, m, dd) = civil_from_days(days);
    Some(format!(
        "{y:04}/{m:02}/{dd:02} {:02}:{:02}:{:02}",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    ))
}

fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146097 + doe - 719468
}

fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_split_at_signs_and_widths() {
        assert_eq!(
            split_numbers("-0.0130321-0.0131104 .02 1.5E-03-2.0e+01"),
            vec!["-0.0130321", "-0.0131104", ".02", "1.5E-03", "-2.0e+01"]
        );
        assert_eq!(
            fixed_fields("-0.0142078-0.0142760  -0.00067", 10),
            vec!["-0.0142078", "-0.0142760", "-0.00067"]
        );
        assert_eq!(fortran_width("... in cm/sec2. (8f10.5)    "), Some(10));
        assert_eq!(fortran_width("Format=(1E15.6)"), Some(15));
        assert_eq!(
            fortran_width(" 100 Integer-header values follow on  10 lines, Format= (10I8)"),
            Some(8)
        );
        assert_eq!(fortran_f64("-.8338791E-03"), Some(-0.0008338791));
        assert_eq!(fortran_f64("1.0D+00"), Some(1.0));
    }

    #[test]
    fn knet_start_time_arithmetic() {
        assert_eq!(
            shift_time("2018/01/24 19:51:36", -15).as_deref(),
            Some("2018/01/24 19:51:21")
        );
        assert_eq!(
            shift_time("2000/03/01 00:00:10", -15).as_deref(),
            Some("2000/02/29 23:59:55")
        );
        assert_eq!(
            shift_time("2011/01/01 00:00:05", -15).as_deref(),
            Some("2010/12/31 23:59:50")
        );
        assert_eq!(shift_time("2011/01/01", -15), None);
    }
}
