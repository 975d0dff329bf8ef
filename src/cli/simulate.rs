//! `shaketrack simulate SCENE --out DIR [--truth-only] [--max-frames N] [--seed S]`.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use rayon::prelude::*;
use shaketrack::motion::truth::{TRUTH_DIR, Truth, write_truth};
use shaketrack::pipeline::StagedDir;
use shaketrack::pipeline::output::check_out;
use shaketrack::render::output::{Mp4Writer, write_png};
use shaketrack::render::{Frame, scene_renderer, video_codec, written_frame_options};
use shaketrack::scene::{FramesFormat, Scene};
use shaketrack::survey::survey_from_scene;

/// Options of `simulate`.
pub struct SimulateOptions<'a> {
    /// The scene file.
    pub scene: &'a Path,
    /// The output folder.
    pub out: &'a Path,
    /// Write only the truth (no frames).
    pub truth_only: bool,
    /// Only the first N frames.
    pub max_frames: Option<usize>,
    /// Override the scene's seed.
    pub seed: Option<u64>,
    /// Replace an earlier shaketrack output at `out`.
    pub force: bool,
}

/// The survey file's name inside the output folder.
const SURVEY_FILE: &str = "survey.toml";
/// The PNG frames' folder inside the output folder.
const FRAMES_DIR: &str = "frames";
/// The MP4's name inside the output folder.
const VIDEO_FILE: &str = "video.mp4";

/// What the frame writer produced.
struct FramesWritten {
    count: usize,
    seconds: f64,
    bytes: u64,
    place: String,
}

/// Renders scene frames `0, stride, 2 stride, ... < frames` into `dir` (PNG folder or MP4), in
/// parallel batches; each file is a pure function of the scene and its frame index.
fn write_frames(
    scene: &Scene,
    truth: Arc<Truth>,
    dir: &Path,
    frames: usize,
) -> anyhow::Result<FramesWritten> {
    let stride = scene.output.frame_stride.max(1) as usize;
    let indices: Vec<usize> = (0..frames).step_by(stride).collect();
    let renderer = Arc::new(
        scene_renderer(scene, truth, written_frame_options(scene))
            .with_context(|| format!("preparing the renderer for {}", scene.file.display()))?,
    );
    let cam = &scene.camera.camera;
    let mut video = match scene.output.frames {
        FramesFormat::Png => {
            std::fs::create_dir_all(dir.join(FRAMES_DIR))?;
            None
        }
        FramesFormat::Mp4 => Some(Mp4Writer::create(
            &dir.join(VIDEO_FILE),
            cam.width,
            cam.height,
            scene.camera.frame_rate_hz / stride as f64,
            video_codec(scene),
        )?),
    };
    let png = video.is_none();
    let pb = super::progress_bar(indices.len(), "frames");
    let start = Instant::now();
    // Batches of a few frames per thread bound the memory (a 4K RGB frame is 25 MB); inside a
    // frame the tiles render in parallel too.
    let batch = 2 * rayon::current_num_threads().max(1);
    for chunk in indices.chunks(batch) {
        let images: Vec<image::RgbImage> = chunk
            .par_iter()
            .map(|&k| -> anyhow::Result<image::RgbImage> {
                let img = Frame::new(renderer.clone(), k as u64).rgb8();
                if png {
                    // Named by the written frame's number (scene frame k is written frame
                    // k / stride): a reader orders and times the frames by it.
                    let path = dir
                        .join(FRAMES_DIR)
                        .join(format!("frame_{:06}.png", k / stride));
                    write_png(&path, &img).with_context(|| format!("frame {k}"))?;
                    pb.inc(1);
                }
                Ok(img)
            })
            .collect::<anyhow::Result<_>>()?;
        if let Some(v) = video.as_mut() {
            for (img, k) in images.iter().zip(chunk) {
                v.push(img).with_context(|| format!("frame {k}"))?;
                pb.inc(1);
            }
        }
    }
    let place = match video {
        Some(v) => {
            v.finish()?;
            VIDEO_FILE.to_string()
        }
        None => format!("{FRAMES_DIR}/"),
    };
    let seconds = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    Ok(FramesWritten {
        count: indices.len(),
        seconds,
        bytes: folder_bytes(&dir.join(&place))?,
        place,
    })
}

/// Total size of a file or of the files in a folder, bytes.
fn folder_bytes(path: &Path) -> std::io::Result<u64> {
    let meta = std::fs::metadata(path)?;
    if meta.is_file() {
        return Ok(meta.len());
    }
    let mut n = 0;
    for e in std::fs::read_dir(path)? {
        n += e?.metadata()?.len();
    }
    Ok(n)
}

/// Runs `simulate`.
pub fn simulate(o: &SimulateOptions) -> anyhow::Result<()> {
    check_out(o.out, &[o.scene], o.force)?;
    let mut scene = Scene::load(o.scene)?;
    if let Some(seed) = o.seed {
        scene.seed = seed;
    }
    let truth = Arc::new(Truth::from_scene(&scene)?);
    let frames = scene.frame_count().min(o.max_frames.unwrap_or(usize::MAX));
    let staged = StagedDir::new_kind(o.out, "simulate")
        .with_context(|| format!("cannot create the output folder {}", o.out.display()))?;
    let out = &scene.output;
    if o.truth_only || out.write_truth {
        let dir = staged.path().join(TRUTH_DIR);
        std::fs::create_dir_all(&dir)?;
        let pb = super::progress_bar(frames, "truth");
        write_truth(&truth, &dir, 0..frames, || pb.inc(1))
            .with_context(|| format!("writing the truth into {}", o.out.display()))?;
        pb.finish_and_clear();
        if !out.write_accelerometers {
            std::fs::remove_file(dir.join("accelerometers.csv"))?;
        }
    }
    let mut written = None;
    if !o.truth_only {
        if out.write_survey {
            survey_from_scene(&scene, &truth)
                .write(&staged.path().join(SURVEY_FILE))
                .context("writing the survey")?;
        }
        if out.write_frames {
            written = Some(write_frames(&scene, truth.clone(), staged.path(), frames)?);
        }
    }
    let dest = staged.commit()?;
    let stroke = truth.table.peak_stroke_m;
    let peak = truth.peak_roof_displacement();
    let acc = truth.peak_roof_acceleration_g();
    println!(
        "{}: {} frames at {:.2} fps, {} targets, {} accelerometer channels at {} Hz",
        scene.name,
        frames,
        scene.camera.frame_rate_hz,
        scene.targets.len(),
        truth.accelerometers.channels.len(),
        truth.accelerometers.sample_rate
    );
    println!(
        "peak table stroke X {:.3} Y {:.3} Z {:.3} m; peak roof displacement X {:.3} Y {:.3} m; \
         peak roof acceleration X {:.2} Y {:.2} g",
        stroke[0], stroke[1], stroke[2], peak[0], peak[1], acc[0], acc[1]
    );
    if let Some(w) = written {
        let cam = &scene.camera.camera;
        println!(
            "{} frames of {}x{} rendered in {:.1} s ({:.2} s per frame, {} threads); {} holds {:.1} MB ({:.2} MB per frame)",
            w.count,
            cam.width,
            cam.height,
            w.seconds,
            w.seconds / w.count.max(1) as f64,
            rayon::current_num_threads(),
            w.place,
            w.bytes as f64 / 1e6,
            w.bytes as f64 / 1e6 / w.count.max(1) as f64
        );
    }
    println!("written to {}", dest.display());
    Ok(())
}
