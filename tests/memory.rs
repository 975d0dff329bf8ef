//! Memory against the test's duration, counted by a global allocator that records the peak of
//! live heap bytes:
//!
//! - scoring and the report (`validate`, `render_validation`) of a 40 s and a 160 s test built
//!   from the simulator's truth: what they grow by per frame is bounded by the series the §5.1.1
//!   pipeline must hold whole (about 3 KB per frame; reading the CSVs whole cost 18 KB);
//! - the error budget, fed frame by frame: it does not grow at all.
//!
//! The tests take a lock, so that one's allocations never count in another's peak.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use shaketrack::motion::truth::{Truth, write_truth};
use shaketrack::pipeline::budget::{ErrorBudget, FramePixels};
use shaketrack::pose::PoseOptions;
use shaketrack::report::render_validation;
use shaketrack::scene::Scene;
use shaketrack::survey::survey_from_scene;
use shaketrack::validate::{TrackOutput, TruthFolder, ValidateOptions, validate};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // Counted as the old block and the new one both live (a moving realloc).
            grew(new_size);
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

static SERIAL: Mutex<()> = Mutex::new(());

/// Starts a measurement: the peak is reset to what is live now, which is returned.
fn start() -> usize {
    let now = LIVE.load(Ordering::Relaxed);
    PEAK.store(now, Ordering::Relaxed);
    now
}

/// The default scene, `duration_s` long.
fn scene(dir: &Path, duration_s: f64) -> Scene {
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml");
    let text = std::fs::read_to_string(base).unwrap();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cd-phase2/layout.toml");
    let text = text
        .replace(
            "extends = \"cd-phase2/layout.toml\"",
            &format!("extends = \"{layout}\""),
        )
        .replace(
            "duration_s = 40.0",
            &format!("duration_s = {duration_s:.1}"),
        );
    assert!(text.contains(layout) && text.contains(&format!("duration_s = {duration_s:.1}")));
    let path = dir.join(format!("d{duration_s}.toml"));
    std::fs::write(&path, text).unwrap();
    Scene::load(&path).unwrap()
}

/// A truth folder and a track folder (the truth's roof targets, with a small offset) of the
/// default scene at `duration_s`; returns (track, truth, frames).
fn folders(dir: &Path, duration_s: f64) -> (std::path::PathBuf, std::path::PathBuf, usize) {
    let scene = scene(dir, duration_s);
    let truth = Truth::from_scene(&scene).unwrap();
    let frames = scene.frame_count();
    let tdir = dir.join(format!("sim{duration_s}"));
    std::fs::create_dir_all(&tdir).unwrap();
    write_truth(&truth, &tdir, 0..frames, || {}).unwrap();
    let track = dir.join(format!("track{duration_s}"));
    std::fs::create_dir_all(&track).unwrap();
    let fps = scene.camera.frame_rate_hz;
    let targets = std::fs::read_to_string(tdir.join("targets.csv")).unwrap();
    let mut out =
        std::io::BufWriter::new(std::fs::File::create(track.join("displacements.csv")).unwrap());
    writeln!(out, "frame,time_s,target,x_m,y_m,status").unwrap();
    for l in targets.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[3] != "roof" {
            continue;
        }
        let k: usize = f[0].parse().unwrap();
        let (dx, dy): (f64, f64) = (f[7].parse().unwrap(), f[8].parse().unwrap());
        let t = k as f64 / fps;
        writeln!(
            out,
            "{k},{t:.6},{},{:.9},{:.9},tracked",
            f[2],
            dx + 1e-3,
            dy
        )
        .unwrap();
    }
    drop(out);
    let cam = std::fs::read_to_string(tdir.join("camera.csv")).unwrap();
    let mut out = std::io::BufWriter::new(std::fs::File::create(track.join("camera.csv")).unwrap());
    writeln!(
        out,
        "frame,time_s,rx,ry,rz,tx_m,ty_m,tz_m,reprojection_rms_px,inliers,status"
    )
    .unwrap();
    for l in cam.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        writeln!(out, "{},0.5,10,ok", f[..8].join(",")).unwrap();
    }
    drop(out);
    std::fs::write(
        track.join("summary.json"),
        format!(
            r#"{{"tool":"shaketrack","method":"test","frames":[0,{frames}],"reference_frame":0}}"#
        ),
    )
    .unwrap();
    (track, tdir, frames)
}

/// Peak heap bytes over what was live before, of scoring `track` against `truth` (reading both
/// folders and writing the scores) and of drawing the report from the written files, as
/// `shaketrack validate` does.
fn end_stage_peaks(track: &Path, truth: &Path, out: &Path) -> [usize; 2] {
    let base = start();
    {
        let t = TrackOutput::read(track).unwrap();
        let f = TruthFolder::read(truth).unwrap();
        let (v, series) = validate(&t, &f, &ValidateOptions::default(), |_, _| {}).unwrap();
        std::fs::create_dir_all(out).unwrap();
        v.write(&series, out).unwrap();
    }
    let scoring = PEAK.load(Ordering::Relaxed) - base;
    let base = start();
    render_validation(out).unwrap();
    [scoring, PEAK.load(Ordering::Relaxed) - base]
}

#[test]
fn scoring_grows_by_the_series_it_must_hold_and_no_more() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (k40, t40, n40) = folders(dir.path(), 40.0);
    let (k160, t160, n160) = folders(dir.path(), 160.0);
    let p40 = end_stage_peaks(&k40, &t40, &dir.path().join("v40"));
    let p160 = end_stage_peaks(&k160, &t160, &dir.path().join("v160"));
    assert!(dir.path().join("v160/report.html").exists());
    let per_frame = |i: usize| (p160[i] as f64 - p40[i] as f64) / (n160 - n40) as f64;
    for (i, stage) in ["scoring", "report"].into_iter().enumerate() {
        println!(
            "{stage}: peak {:.1} MB for {n40} frames, {:.1} MB for {n160}: {:.0} bytes per frame",
            p40[i] as f64 / 1e6,
            p160[i] as f64 / 1e6,
            per_frame(i)
        );
    }
    // Scoring holds the 28 moving targets' truth (time and displacement, 32 bytes each), the
    // track (x, y, status: 17 bytes), the exact and band-passed series (32 bytes): 2.3 KB per
    // frame; the regions, the accelerometer channels at 256 Hz, the camera and the vectors that
    // grow while the track is read add about 1 KB (3.5 KB measured). Reading the CSV files
    // whole cost 18 KB per frame.
    assert!(
        per_frame(0) < 5000.0,
        "scoring: {:.0} bytes per frame",
        per_frame(0)
    );
    // The report keeps the three series of each of the 28 targets it draws, its regions' seven
    // and the camera's seven: 1.1 KB per frame; a figure's series, copied to be drawn, add
    // about 0.5 KB (1.7 KB measured; the code that read the files whole: 14 KB).
    assert!(
        per_frame(1) < 2500.0,
        "report: {:.0} bytes per frame",
        per_frame(1)
    );
}

#[test]
fn the_error_budget_keeps_no_frame() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let s = Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/default.toml")).unwrap();
    let truth = Truth::from_scene(&s).unwrap();
    let survey = survey_from_scene(&s, &truth);
    let index = |id: &str| s.targets.iter().position(|t| t.id == id).unwrap();
    let pixels = |k: usize| FramePixels {
        frame: k,
        stationary: survey
            .stationary
            .iter()
            .map(|t| truth.target_in_frame(index(&t.id), k).pixel)
            .collect(),
        moving: survey
            .moving
            .iter()
            .map(|t| truth.target_in_frame(index(&t.id), k).pixel)
            .collect(),
    };
    let options = PoseOptions::default();
    let mut budget = ErrorBudget::new(&truth, &survey, &options).unwrap();
    for k in 0..50 {
        budget.add(&pixels(k));
    }
    let base = start();
    for k in 50..400 {
        budget.add(&pixels(k));
    }
    let grown = LIVE.load(Ordering::Relaxed) as i64 - base as i64;
    let peak = PEAK.load(Ordering::Relaxed) - base;
    assert!(grown <= 0, "{grown} bytes more after 350 more frames");
    // What one frame's pose estimates and positions need, released after it.
    assert!(peak < 256 * 1024, "{peak} bytes over the start");
    let rows = budget.finish().unwrap();
    assert_eq!(rows[0].samples, 400 * survey.moving.len());
}
