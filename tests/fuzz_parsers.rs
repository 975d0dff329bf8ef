//! Every parser on thousands of random and mutated inputs: it returns `Ok` or `Err`, never panics
//! and never allocates absurdly (an allocation over [`MAX_ALLOCATION`] aborts the test process).
//!
//! Inputs start from valid files (the committed scenes, files the tool wrote, kept small under
//! `tests/fixtures/readback/`) and are mutated: numbers replaced by NaN, infinities, 1e308, -1, 0
//! or huge integers; lines dropped or repeated; the text truncated; bytes flipped. The runner's
//! seed is fixed in its configuration, so every run tries the same inputs.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::time::Instant;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// The largest single allocation a parser may make on these small inputs.
const MAX_ALLOCATION: usize = 1 << 30;

struct Bounded;

unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > MAX_ALLOCATION {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Bounded = Bounded;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(p: &str) -> Vec<u8> {
    std::fs::read(root().join(p)).unwrap()
}

/// What replaces a number.
const HOSTILE_NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "-1",
    "0",
    "-0",
    "1e-320",
    "4294967296",
    "99999999999999999999",
    "18446744073709551616",
    "3.4e38",
];

/// One edit of a file.
#[derive(Debug, Clone)]
enum Mutation {
    /// The `n`-th number (modulo their count) becomes `HOSTILE_NUMBERS[k]`.
    Number(usize, usize),
    /// The `n`-th line is dropped.
    DropLine(usize),
    /// The `n`-th line is repeated.
    RepeatLine(usize),
    /// The file ends at this fraction of its length.
    Truncate(f64),
    /// Bit `b` of byte `n` is flipped.
    FlipBit(usize, u8),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (any::<usize>(), 0..HOSTILE_NUMBERS.len()).prop_map(|(n, k)| Mutation::Number(n, k)),
        2 => any::<usize>().prop_map(Mutation::DropLine),
        1 => any::<usize>().prop_map(Mutation::RepeatLine),
        1 => (0.0..1.0f64).prop_map(Mutation::Truncate),
        2 => (any::<usize>(), 0..8u8).prop_map(|(n, b)| Mutation::FlipBit(n, b)),
    ]
}

/// Start and end of every number-like token of `text`.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts = c.is_ascii_digit()
            || ((c == b'-' || c == b'.') && text.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
        let after_word = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && !after_word {
            let mut j = i + 1;
            while j < text.len()
                && (text[j].is_ascii_digit()
                    || matches!(text[j], b'.' | b'e' | b'E' | b'+')
                    || (text[j] == b'-' && matches!(text[j - 1], b'e' | b'E')))
            {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply(mut bytes: Vec<u8>, edits: &[Mutation]) -> Vec<u8> {
    for m in edits {
        match *m {
            Mutation::Number(n, k) => {
                let nums = numbers(&bytes);
                if !nums.is_empty() {
                    let (a, b) = nums[n % nums.len()];
                    bytes.splice(a..b, HOSTILE_NUMBERS[k].bytes());
                }
            }
            Mutation::DropLine(n) | Mutation::RepeatLine(n) => {
                let mut lines: Vec<Vec<u8>> =
                    bytes.split(|&c| c == b'\n').map(|l| l.to_vec()).collect();
                let i = n % lines.len();
                if matches!(m, Mutation::DropLine(_)) && lines.len() > 1 {
                    lines.remove(i);
                } else if matches!(m, Mutation::RepeatLine(_)) {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
                bytes = lines.join(&b'\n');
            }
            Mutation::Truncate(f) => {
                let n = (bytes.len() as f64 * f) as usize;
                bytes.truncate(n);
            }
            Mutation::FlipBit(n, b) => {
                if !bytes.is_empty() {
                    let i = n % bytes.len();
                    bytes[i] ^= 1 << b;
                }
            }
        }
    }
    bytes
}

/// A seed file and up to four mutations of it, or (one case in eight) random bytes.
fn input(seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>, Option<Vec<u8>>)> {
    prop_oneof![
        7 => (0..seeds, prop::collection::vec(mutation(), 0..5)).prop_map(|(s, m)| (s, m, None)),
        1 => (0..seeds, prop::collection::vec(any::<u8>(), 0..512))
            .prop_map(|(s, b)| (s, vec![], Some(b))),
    ]
}

/// Runs `parse(seed index, input)` on `cases` inputs made from `seeds` with a fixed seed;
/// reports the time taken.
fn fuzz(name: &str, cases: u32, seeds: &[Vec<u8>], parse: impl Fn(usize, &[u8])) {
    let config = Config {
        cases,
        failure_persistence: None,
        rng_algorithm: RngAlgorithm::ChaCha,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[28; 32]));
    let start = Instant::now();
    runner
        .run(&input(seeds.len()), |(s, edits, random)| {
            let bytes = random.unwrap_or_else(|| apply(seeds[s].clone(), &edits));
            parse(s, &bytes);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    eprintln!(
        "{name}: {cases} inputs in {:.2} s",
        start.elapsed().as_secs_f64()
    );
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn scene_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("cd-phase2")).unwrap();
    let layout = read("scenes/cd-phase2/layout.toml");
    let mut seeds: Vec<Vec<u8>> = vec![read("scenes/default.toml")];
    for f in std::fs::read_dir(root().join("scenes/cd-phase2")).unwrap() {
        let p = f.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name != "layout.toml" {
            // The MID scenes extend `layout.toml` beside them; seen from the temporary folder's
            // root they extend `cd-phase2/layout.toml`.
            let t = text(&std::fs::read(&p).unwrap()).replace(
                "extends = \"layout.toml\"",
                "extends = \"cd-phase2/layout.toml\"",
            );
            seeds.push(t.into_bytes());
        }
    }
    let n_scenes = seeds.len();
    seeds.push(layout.clone());
    let main = d.join("scene.toml");
    fuzz("scene TOML", 3000, &seeds, |s, bytes| {
        // The last seed is the layout: mutate it under the unchanged default scene.
        if s == n_scenes {
            std::fs::write(d.join("cd-phase2/layout.toml"), bytes).unwrap();
            std::fs::write(&main, &seeds[0]).unwrap();
        } else {
            std::fs::write(d.join("cd-phase2/layout.toml"), &layout).unwrap();
            std::fs::write(&main, bytes).unwrap();
        }
        let _ = shaketrack::scene::Scene::load(&main);
    });
    assert!(n_scenes > 2);
}

fn survey_seed() -> Vec<u8> {
    // The documented example of the survey module and a survey the simulator wrote (shortened).
    let doc: String = include_str!("../src/survey/file.rs")
        .lines()
        .skip_while(|l| !l.starts_with("//! ```toml"))
        .skip(1)
        .take_while(|l| !l.starts_with("//! ```"))
        .map(|l| {
            l.strip_prefix("//! ")
                .or(l.strip_prefix("//!"))
                .unwrap_or(l)
        })
        .collect::<Vec<_>>()
        .join("\n");
    doc.into_bytes()
}

#[test]
fn survey_files() {
    let seeds = vec![
        survey_seed(),
        read("tests/hostile/survey-range-beyond-frames.toml"),
    ];
    let path = Path::new("fuzz/survey.toml");
    fuzz("survey TOML", 10000, &seeds, |_, bytes| {
        let _ = shaketrack::survey::Survey::parse(&text(bytes), path);
    });
}

const METASHAPE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<calibration>
  <projection>frame</projection>
  <width>3840</width>
  <height>2160</height>
  <resolution width="3840" height="2160"/>
  <f>3740.5</f>
  <cx>4.5</cx>
  <cy>-2.0</cy>
  <b1>0.3</b1>
  <b2>-0.1</b2>
  <k1>-0.01</k1>
  <k2>0.002</k2>
  <k3>0.0001</k3>
  <k4>0.00001</k4>
  <p1>0.0002</p1>
  <p2>-0.0001</p2>
</calibration>
"#;

#[test]
fn metashape_xml() {
    let seeds = vec![METASHAPE.as_bytes().to_vec()];
    fuzz("Metashape XML", 10000, &seeds, |_, bytes| {
        if let Ok(c) = shaketrack::survey::metashape::parse_metashape_calibration(&text(bytes), "f")
        {
            let _ = c.to_camera("f");
        }
    });
}

#[test]
fn record_files() {
    use shaketrack::motion::records::{Format, parse_record};
    let kobe = text(&read(
        "scenes/records/05_kobe1995_nishi-akashi/RSN1111_KOBE_NIS000.csv",
    ));
    let csv: String = kobe.lines().take(300).collect::<Vec<_>>().join("\n") + "\n";
    let mut at2 = String::from(
        "PEER NGA STRONG MOTION DATABASE RECORD\nFuzz, 1999, Nowhere, 000\n\
         ACCELERATION TIME SERIES IN UNITS OF G\nNPTS=   60, DT= .0100 SEC\n",
    );
    for k in 0..12 {
        for j in 0..5 {
            at2 += &format!("  {:.7E}", 0.001 * ((k * 5 + j) as f64).sin());
        }
        at2 += "\n";
    }
    let seeds = vec![csv.into_bytes(), at2.into_bytes()];
    let formats = [
        None,
        Some(Format::PeerAt2),
        Some(Format::CsmipV2),
        Some(Format::CosmosV2),
        Some(Format::Knet),
        Some(Format::RenadicV1),
        Some(Format::Csv),
    ];
    let k = std::cell::Cell::new(0);
    let path = PathBuf::from("fuzz/record");
    fuzz("records (every format)", 10000, &seeds, |_, bytes| {
        k.set(k.get() + 1);
        let _ = parse_record(&text(bytes), &path, formats[k.get() % formats.len()]);
    });
}

/// Copies the read-back fixtures, writes `bytes` over `file` in the copy and reads the folder.
fn read_back(which: &str, files: &[&str], cases: u32) {
    let dir = tempfile::tempdir().unwrap();
    let src = root().join("tests/fixtures/readback").join(which);
    let seeds: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(src.join(f)).unwrap())
        .collect();
    fuzz(
        &format!("{which} folder CSVs"),
        cases,
        &seeds,
        |s, bytes| {
            // The input replaces the file its seed came from.
            for f in files {
                std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
            }
            std::fs::write(dir.path().join(files[s]), bytes).unwrap();
            if which == "track" {
                let _ = shaketrack::validate::TrackOutput::read(dir.path());
            } else {
                let _ = shaketrack::validate::TruthFolder::read(dir.path());
            }
        },
    );
}

#[test]
fn track_output_csvs() {
    read_back(
        "track",
        &["displacements.csv", "camera.csv", "summary.json"],
        3000,
    );
}

#[test]
fn truth_csvs() {
    read_back(
        "truth",
        &[
            "targets.csv",
            "camera.csv",
            "accelerometers.csv",
            "truth.json",
        ],
        2000,
    );
}

#[test]
fn png_and_jpeg_frames() {
    let img = image::RgbImage::from_fn(24, 16, |x, y| {
        image::Rgb([(x * 10) as u8, (y * 15) as u8, 90])
    });
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mut jpeg = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut jpeg),
        image::ImageFormat::Jpeg,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let seeds = vec![png, jpeg];
    fuzz("PNG and JPEG frames", 5000, &seeds, |s, bytes| {
        let p = dir
            .path()
            .join(if s == 1 { "frame.jpg" } else { "frame.png" });
        std::fs::write(&p, bytes).unwrap();
        let _ = shaketrack::pipeline::load_gray(&p, 0);
    });
}
