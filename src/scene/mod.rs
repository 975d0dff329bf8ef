//! Scenes: the TOML scene files, the target catalogue, and the checked [`Scene`] they build.
//!
//! Loading is two steps, as pbrt does it:
//!
//! 1. **Parse** ([`spec`]): the file, and the chain of files it `extends`, are read into one
//!    spanned TOML tree (a key in the scene overrides the same key of its base; tables merge
//!    key by key, everything else, arrays included, is replaced) and deserialised with serde into
//!    a [`spec::SceneSpec`]. Unknown keys and wrong types are errors naming the file, line,
//!    column and dotted key.
//! 2. **Build** ([`Scene::build`]): presets are resolved, the camera is made, and the scene is
//!    checked: unique ids, roof targets inside the roof plan and a region, tower targets on a
//!    tower top, sensors in a region, every target fully inside the nominal camera's frame with
//!    its region of interest, not hidden by the building, and no ROI reaching another target.
//!    Errors name the file, line and target.
//!
//! Conventions (the README's): world X = the table's long axis = east, Y = north, Z up, origin at
//! the centre of the platen top; metres, seconds, radians inside (degrees and g only in files,
//! with the unit in the key name).

mod build;
mod digest;
pub mod spec;
pub mod targets;
mod view;

use std::ops::Range;
use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};
use toml::{Spanned, map::Map};

pub use build::{
    Accelerometer, CameraSettings, Comparison, GroundMotion, MotionComponent, MotionSource, Region,
    Scene, Target, Tower, Uav,
};
pub use spec::{
    Axis, BuildingParams, Codec, DampingModel, DriftParams, FramesFormat, OutputParams, Periods,
    RecordFormat, RenderParams, SurveyParams, SyntheticSpec, VignettingModel,
};
pub use targets::{
    Checkerboard, Coverage, Mount, Pattern, PatternError, Preset, Reflectance, RingEdge, Rings,
};
pub use view::{Footprint, MountGsd, TargetView, ViewSummary};

/// A place in a scene file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file.
    pub file: PathBuf,
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1 (characters).
    pub column: usize,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
    }
}

/// Why a scene could not be loaded or built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A file could not be read.
    #[error("{}: cannot read: {error}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// Not valid TOML, an unknown key, a missing key or a wrong type.
    #[error("{location}: {}{message}", key_prefix(key))]
    Parse {
        /// Where.
        location: Location,
        /// Dotted path of the key (`targets[3].type`; empty for the whole file).
        key: String,
        /// What the parser said.
        message: String,
    },
    /// The files chain `extends` in a loop or too deeply.
    #[error("{location}: `extends`: {message}")]
    Extends {
        /// The `extends` key.
        location: Location,
        /// What is wrong.
        message: String,
    },
    /// A value that parses but does not make a valid scene.
    #[error("{location}: {subject}: {message}")]
    Invalid {
        /// Where.
        location: Location,
        /// What it is about: a dotted key or `target R12`.
        subject: String,
        /// What is wrong.
        message: String,
    },
}

/// "`key`: " before a parse error's message, or nothing for the whole file.
fn key_prefix(key: &str) -> String {
    if key.is_empty() {
        String::new()
    } else {
        format!("`{key}`: ")
    }
}

impl SceneError {
    /// Where the error is.
    pub fn location(&self) -> Option<&Location> {
        match self {
            SceneError::Io { .. } => None,
            SceneError::Parse { location, .. }
            | SceneError::Extends { location, .. }
            | SceneError::Invalid { location, .. } => Some(location),
        }
    }
}

/// The files a scene was read from, laid end to end in one span space so that any span of the
/// merged tree says which file and line it came from.
#[derive(Debug, Clone, Default)]
pub struct Sources {
    files: Vec<SourceFile>,
}

#[derive(Debug, Clone)]
struct SourceFile {
    path: PathBuf,
    text: String,
    offset: usize,
}

impl Sources {
    fn add(&mut self, path: PathBuf, text: String) -> usize {
        let offset = self
            .files
            .last()
            .map(|f| f.offset + f.text.len() + 1)
            .unwrap_or(0);
        self.files.push(SourceFile { path, text, offset });
        offset
    }

    /// The file and line of a span's start.
    pub fn locate(&self, span: &Range<usize>) -> Location {
        let file = self
            .files
            .iter()
            .rev()
            .find(|f| span.start >= f.offset)
            .or(self.files.first());
        match file {
            None => Location {
                file: PathBuf::new(),
                line: 0,
                column: 0,
            },
            Some(f) => {
                let local = (span.start - f.offset.min(span.start)).min(f.text.len());
                let before = &f.text[..floor_char_boundary(&f.text, local)];
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                Location {
                    file: f.path.clone(),
                    line,
                    column,
                }
            }
        }
    }

    /// The file a span belongs to (the scene file itself when unknown).
    pub fn file_of(&self, span: &Range<usize>) -> PathBuf {
        self.locate(span).file
    }

    /// An empty span at the start of the scene file itself.
    pub fn main_start(&self) -> Range<usize> {
        let o = self.files.last().map_or(0, |f| f.offset);
        o..o
    }

    /// The scene file itself (the last one read: the chain is read base first).
    pub fn main_file(&self) -> PathBuf {
        self.files
            .last()
            .map(|f| f.path.clone())
            .unwrap_or_default()
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

const MAX_EXTENDS_DEPTH: usize = 8;

/// Reads a scene file and the chain of files it extends, base first (so the scene comes last
/// and [`Sources::main_file`] is the scene).
fn read_chain(path: &Path) -> Result<Sources, SceneError> {
    let mut chain: Vec<(PathBuf, String)> = Vec::new();
    let mut current = path.to_path_buf();
    let mut via: Option<Location> = None;
    loop {
        let text = std::fs::read_to_string(&current).map_err(|source| match &via {
            Some(loc) => SceneError::Extends {
                location: loc.clone(),
                message: format!("cannot read {}: {source}", current.display()),
            },
            None => SceneError::Io {
                file: current.clone(),
                error: source,
            },
        })?;
        let canonical = std::fs::canonicalize(&current).unwrap_or(current.clone());
        if chain
            .iter()
            .any(|(p, _)| std::fs::canonicalize(p).unwrap_or(p.clone()) == canonical)
        {
            return Err(SceneError::Extends {
                location: via.clone().expect("a repeat needs a referrer"),
                message: format!("{} is already in the chain (a loop)", current.display()),
            });
        }
        let mut probe = Sources::default();
        probe.add(current.clone(), text.clone());
        let next = {
            let table = parse_file(&probe.files[0].text, 0, &probe)?;
            table.get_ref().get("extends").map(|v| {
                let span = v.span();
                (v.get_ref().as_str().map(str::to_owned), probe.locate(&span))
            })
        };
        chain.push((current.clone(), text));
        match next {
            None => break,
            Some((None, loc)) => {
                return Err(SceneError::Parse {
                    location: loc,
                    key: "extends".into(),
                    message: "must be a string (a path relative to this file)".into(),
                });
            }
            Some((Some(rel), loc)) => {
                if chain.len() >= MAX_EXTENDS_DEPTH {
                    return Err(SceneError::Extends {
                        location: loc,
                        message: format!("more than {MAX_EXTENDS_DEPTH} files in the chain"),
                    });
                }
                let base_dir = current.parent().map(Path::to_path_buf).unwrap_or_default();
                current = base_dir.join(rel);
                via = Some(loc);
            }
        }
    }
    let mut sources = Sources::default();
    for (file, text) in chain.into_iter().rev() {
        sources.add(file, text);
    }
    Ok(sources)
}

/// The merged tree of all files, spans in the common span space of `sources`.
fn merged_tree(sources: &Sources) -> Result<Spanned<DeTable<'_>>, SceneError> {
    let mut merged: Option<Spanned<DeTable<'_>>> = None;
    for f in &sources.files {
        let mut table = parse_file(&f.text, f.offset, sources)?;
        table.get_mut().remove("extends");
        merged = Some(match merged {
            None => table,
            Some(base) => {
                let span = table.span();
                Spanned::new(span, merge_tables(base.into_inner(), table.into_inner()))
            }
        });
    }
    Ok(merged.unwrap_or_else(|| Spanned::new(0..0, Map::new())))
}

/// Parses one file and shifts every span by `offset`; errors are located through `sources`.
fn parse_file<'a>(
    text: &'a str,
    offset: usize,
    sources: &Sources,
) -> Result<Spanned<DeTable<'a>>, SceneError> {
    let table = DeTable::parse(text).map_err(|e| {
        let span = shift(e.span().unwrap_or(0..0), offset);
        SceneError::Parse {
            location: sources.locate(&span),
            key: String::new(),
            message: e.message().trim().to_owned(),
        }
    })?;
    let span = shift(table.span(), offset);
    Ok(Spanned::new(span, shift_table(table.into_inner(), offset)))
}

fn shift(span: Range<usize>, offset: usize) -> Range<usize> {
    span.start + offset..span.end + offset
}

fn shift_table(table: DeTable<'_>, offset: usize) -> DeTable<'_> {
    if offset == 0 {
        return table;
    }
    let mut out = Map::new();
    for (k, v) in table {
        let ks = shift(k.span(), offset);
        out.insert(Spanned::new(ks, k.into_inner()), shift_value(v, offset));
    }
    out
}

fn shift_value(v: Spanned<DeValue<'_>>, offset: usize) -> Spanned<DeValue<'_>> {
    let span = shift(v.span(), offset);
    let value = match v.into_inner() {
        DeValue::Array(a) => {
            DeValue::Array(a.into_iter().map(|x| shift_value(x, offset)).collect())
        }
        DeValue::Table(t) => DeValue::Table(shift_table(t, offset)),
        other => other,
    };
    Spanned::new(span, value)
}

/// Key-by-key merge: `over` wins; tables merge recursively.
fn merge_tables<'a>(mut base: DeTable<'a>, over: DeTable<'a>) -> DeTable<'a> {
    for (k, v) in over {
        let merged = match (base.remove(k.get_ref().as_ref()), v) {
            (Some(b), v) if b.get_ref().is_table() && v.get_ref().is_table() => {
                let span = v.span();
                let (DeValue::Table(bt), DeValue::Table(vt)) = (b.into_inner(), v.into_inner())
                else {
                    unreachable!("both are tables")
                };
                Spanned::new(span, DeValue::Table(merge_tables(bt, vt)))
            }
            (_, v) => v,
        };
        base.insert(k, merged);
    }
    base
}

/// The dotted path of the deepest key whose key or value contains `span` (`targets[3].type`).
/// Table values are searched whatever their own span (a `[table]` header's span does not cover
/// its keys).
fn key_at(table: &DeTable<'_>, span: &Range<usize>) -> String {
    fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
        outer.start <= inner.start && inner.start < outer.end.max(outer.start + 1)
    }
    fn in_value(value: &DeValue<'_>, span: &Range<usize>) -> Option<String> {
        match value {
            DeValue::Table(t) => in_table(t, span),
            DeValue::Array(a) => a.iter().enumerate().find_map(|(i, v)| {
                let inner = in_value(v.get_ref(), span);
                match inner {
                    Some(p) if p.is_empty() => Some(format!("[{i}]")),
                    Some(p) => Some(format!("[{i}].{p}")),
                    None if contains(&v.span(), span) => Some(format!("[{i}]")),
                    None => None,
                }
            }),
            _ => None,
        }
    }
    fn in_table(t: &DeTable<'_>, span: &Range<usize>) -> Option<String> {
        for (k, v) in t.iter() {
            let name: &str = k.get_ref();
            if contains(&k.span(), span) {
                return Some(name.to_owned());
            }
            if let Some(inner) = in_value(v.get_ref(), span) {
                return Some(if inner.starts_with('[') {
                    format!("{name}{inner}")
                } else {
                    format!("{name}.{inner}")
                });
            }
            if contains(&v.span(), span) {
                return Some(name.to_owned());
            }
        }
        None
    }
    in_table(table, span).unwrap_or_default()
}

/// Reads and deserialises a scene file (and the files it extends) into its spec, with the
/// sources for locating spans.
pub fn load_spec(path: impl AsRef<Path>) -> Result<(spec::SceneSpec, Sources), SceneError> {
    let sources = read_chain(path.as_ref())?;
    let spec = deserialize_spec(&sources)?;
    Ok((spec, sources))
}

fn deserialize_spec(sources: &Sources) -> Result<spec::SceneSpec, SceneError> {
    let tree = merged_tree(sources)?;
    let table_copy = tree.get_ref().clone();
    let root_span = tree.span();
    let de = toml::de::Deserializer::from(tree);
    let spec: spec::SceneSpec = serde::Deserialize::deserialize(de).map_err(|e| {
        let span = e.span().unwrap_or(root_span.clone());
        let mut key = key_at(&table_copy, &span);
        let message = e.message().trim().to_owned();
        // serde names a missing field in the message but spans the whole table.
        if let Some(field) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.split('`').next())
        {
            if !key.is_empty() {
                key.push('.');
            }
            key.push_str(field);
        }
        SceneError::Parse {
            location: sources.locate(&span),
            key,
            message,
        }
    })?;
    Ok(spec)
}

impl Scene {
    /// Loads, parses and builds a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let (spec, sources) = load_spec(path)?;
        let mut scene = Scene::build(spec, &sources, path)?;
        scene.digest = digest::scene_digest(&sources, &scene)?;
        Ok(scene)
    }
}

// Identifiers.

/// The most characters an id may have.
pub const MAX_ID_CHARS: usize = 64;

/// Checks an identifier (a target id in a scene or a survey, an accelerometer channel): 1 to
/// [`MAX_ID_CHARS`] characters from `A-Z a-z 0-9 _ . -`. Ids go into CSV files, file names and
/// reports, so they are kept to characters that never need quoting or escaping. The error says
/// what is wrong with `id`; the caller adds the file, line and key.
pub fn check_id(id: &str) -> Result<(), String> {
    let rule = "an id is 1 to 64 characters from A-Z, a-z, 0-9, `_`, `.` and `-`";
    if id.is_empty() {
        return Err(format!("the id is empty: {rule}"));
    }
    if let Some(c) = id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-')))
    {
        return Err(format!("id {id:?} holds {c:?}: {rule}"));
    }
    if id.len() > MAX_ID_CHARS {
        return Err(format!(
            "id {:?}... is {} characters long: {rule}",
            &id[..16],
            id.len()
        ));
    }
    Ok(())
}
