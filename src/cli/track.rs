//! `shaketrack track --frames DIR | --video FILE --survey FILE --out DIR`.

use std::path::Path;

use anyhow::Context;
use shaketrack::pipeline::output::check_out;
use shaketrack::pipeline::{AnalysisOptions, FrameSource, ImageFolder, TrackOptions, Video, track};
use shaketrack::reconstruct::PlaneMode;
use shaketrack::survey::Survey;
use shaketrack::track::Method;

use super::progress_bar;

/// Options of `track`.
pub struct TrackArgs<'a> {
    /// An image folder.
    pub frames: Option<&'a Path>,
    /// A video file.
    pub video: Option<&'a Path>,
    /// The survey file.
    pub survey: &'a Path,
    /// The output folder.
    pub out: &'a Path,
    /// Article or refined.
    pub method: Method,
    /// Fixed plane or rigid roof.
    pub plane: PlaneMode,
    /// Frames `start..end` of the source (start defaults to the survey's reference frame).
    pub range: Option<std::ops::Range<usize>>,
    /// Go on without a target not found in the reference frame.
    pub allow_missing: bool,
    /// Replace an earlier shaketrack output at `out`.
    pub force: bool,
    /// Accept gaps in a frame folder's numbering.
    pub allow_gaps: bool,
}

fn run_on<S: FrameSource>(source: S, survey: &Survey, a: &TrackArgs) -> anyhow::Result<()> {
    let total = source.len_hint().unwrap_or(0);
    let pb = progress_bar(total, "track");
    let options = TrackOptions {
        analysis: AnalysisOptions {
            allow_missing: a.allow_missing,
            ..AnalysisOptions::new(a.method, a.plane)
        },
        survey_path: a.survey.to_path_buf(),
        roi_size_px: 51,
    };
    let (dir, summary) = track(source, survey, &options, a.out, |_, warnings| {
        for w in warnings {
            pb.println(format!("warning: {w}"));
        }
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    println!(
        "{} frames ({}..{}), {} stationary and {} moving targets, method {:?}, plane {:?}",
        summary.frames_analysed,
        summary.frames[0],
        summary.frames[1],
        summary.stationary.len(),
        summary.moving.len(),
        summary.method,
        summary.plane
    );
    println!(
        "frames without pose: {}; targets lost: {}; median pose reprojection RMS {:.3} px; {} warnings",
        summary.no_pose_frames,
        summary.lost.len(),
        summary.median_reprojection_rms_px,
        summary.warnings
    );
    println!("written to {}", dir.display());
    Ok(())
}

/// Runs `track`.
pub fn run(a: &TrackArgs) -> anyhow::Result<()> {
    let inputs: Vec<&Path> = [a.frames, a.video, Some(a.survey)]
        .into_iter()
        .flatten()
        .collect();
    check_out(a.out, &inputs, a.force)?;
    let survey = Survey::read(a.survey)?;
    let range = a
        .range
        .clone()
        .map(|r| r.start..r.end)
        .or(Some(survey.reference_frame..usize::MAX));
    match (a.frames, a.video) {
        (Some(dir), None) => {
            let src = ImageFolder::open_with(dir, range, a.allow_gaps)
                .with_context(|| format!("opening the frames in {}", dir.display()))?;
            if !src.gaps().is_empty() {
                eprintln!(
                    "warning: {}: {} frame(s) missing ({}): each frame is timed by its number",
                    dir.display(),
                    src.gaps().iter().map(|g| g.len()).sum::<usize>(),
                    shaketrack::pipeline::source::gaps_text(src.gaps())
                );
            }
            run_on(src, &survey, a)
        }
        (None, Some(file)) => {
            let src = Video::open(file, range)
                .with_context(|| format!("opening the video {}", file.display()))?;
            run_on(src, &survey, a)
        }
        _ => anyhow::bail!("give exactly one of --frames DIR and --video FILE"),
    }
}
