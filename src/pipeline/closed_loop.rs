//! `run`: the closed loop. A scene is simulated (exact truth), its frames are rendered lazily
//! (only the tiles the trackers read), and the analysis runs on them exactly as on real footage,
//! handed nothing but the frames and the survey a real user would have; then the result is
//! scored against the truth and the error budget is drawn up. The budget takes each frame's
//! tracked centres as they come, and scoring reads the written series back row by row, so the
//! run's memory does not grow with the test's length beyond the series the §5.1.1 pipeline holds
//! whole (BENCHMARKS.md, "Flat in duration").
//!
//! The output folder holds `truth/` (as `simulate --truth-only`), `survey.toml` (what the
//! analysis was given), one `track-<method>/` folder per method (as `track`), and
//! `budget-<method>.csv` / `budget.json` (the error budget, [`super::budget`]) and one
//! `validation-<method>/` folder per method (as `validate`: metrics against the exact and the
//! accelerometer-derived truth, series, figures, `report.html`, and `junit.xml`, the verdict of
//! [`RunOptions::gates`] as JUnit XML, [`crate::validate::gate`]), and `render.json` (what the
//! lazy renderer rendered, [`RenderSummary`]). Everything is written atomically and is a pure function
//! of the scene and its seed.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use super::analysis::AnalysisOptions;
use super::budget::{BudgetError, BudgetRow, ErrorBudget, FramePixels};
use super::output::StagedDir;
use super::source::Rendered;
use super::track::{TrackError, TrackOptions, TrackOutput, track_many};
use crate::motion::truth::{TRUTH_DIR, Truth, TruthError, write_truth};
use crate::reconstruct::PlaneMode;
use crate::render::{RenderCount, RenderError, Renderer, render_options, scene_renderer};
use crate::report::render_validation;
use crate::scene::Scene;
use crate::survey::survey_from_scene;
use crate::track::Method;
use crate::validate::{
    GateError, GateReport, JUNIT_FILE, Thresholds, TrackOutput as ValidatedTrack, TruthFolder,
    ValidateOptions, Validation, validate, write_junit,
};

/// Options of [`run_scene`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The methods to run (each on the same rendered frames).
    pub methods: Vec<Method>,
    /// The roof model of each `displacements.csv`.
    pub plane: PlaneMode,
    /// Only the first N frames.
    pub max_frames: Option<usize>,
    /// A target not found in the reference frame is lost from it on instead of failing the run
    /// ([`AnalysisOptions::allow_missing`]).
    pub allow_missing: bool,
    /// The CI gate of each method's scores, written as `validation-<method>/junit.xml` (none:
    /// every case passes and reports its value). A per-method threshold must name a method
    /// that is run.
    pub gates: Thresholds,
}

impl Default for RunOptions {
    fn default() -> RunOptions {
        RunOptions {
            methods: vec![Method::Article, Method::Refined],
            plane: PlaneMode::Fixed,
            max_frames: None,
            allow_missing: false,
            gates: Thresholds::default(),
        }
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scene builds but its frames could not be analysed ([`check_analysable`]).
    #[error("{scene}: the scene cannot be analysed: {message}")]
    NotAnalysable {
        /// The scene file.
        scene: String,
        /// Why.
        message: String,
    },
    /// The truth could not be computed.
    #[error(transparent)]
    Truth(#[from] TruthError),
    /// The renderer could not be set up.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The analysis failed.
    #[error(transparent)]
    Track(#[from] TrackError),
    /// The error budget failed.
    #[error(transparent)]
    Budget(#[from] BudgetError),
    /// Scoring failed.
    #[error(transparent)]
    Validate(#[from] crate::validate::ValidateError),
    /// A gate names a method that is not run, or its report could not be written.
    #[error(transparent)]
    Gate(#[from] GateError),
    /// The report could not be drawn.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    /// A file could not be written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.display().to_string(),
        error: source,
    }
}

/// What a run produced.
#[derive(Clone)]
pub struct RunOutput {
    /// The output folder.
    pub dir: PathBuf,
    /// The simulated truth (kept for scoring).
    pub truth: Arc<Truth>,
    /// Per method, the analysis output (folders relative to `dir` after the commit).
    pub tracks: Vec<TrackOutput>,
    /// Per method, the error budget.
    pub budgets: Vec<(Method, Vec<BudgetRow>)>,
    /// Per method, the scores against both truths (`validation-<method>/`).
    pub validations: Vec<Validation>,
    /// Per method, the verdict of [`RunOptions::gates`] (`validation-<method>/junit.xml`).
    pub gates: Vec<GateReport>,
    /// Frames analysed.
    pub frames: usize,
    /// What the lazy renderer rendered for the analysis (`render.json`).
    pub render: RenderSummary,
}

/// The file of [`RenderSummary`] in a run folder.
pub const RENDER_FILE: &str = "render.json";

/// What the lazy renderer rendered in a run: the tiles the trackers' reads pulled in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RenderSummary {
    /// Frames rendered (from the reference frame on).
    pub frames: usize,
    /// Tile side, px.
    pub tile_size: usize,
    /// Tiles in a whole frame.
    pub tiles_per_frame: usize,
    /// Tiles and tile-instants rendered in all.
    pub rendered: RenderCount,
    /// Mean tiles rendered per frame.
    pub mean_tiles_per_frame: f64,
    /// That as a share of the frame.
    pub frame_share: f64,
    /// Mean instants per rendered tile (1 when nothing moves within an exposure).
    pub mean_instants_per_tile: f64,
    /// Mean distinct pixels the trackers read per frame.
    pub mean_pixels_read_per_frame: f64,
    /// The pixels read as a share of the pixels of the tiles rendered (the rest were rendered
    /// because they share a tile with a pixel that was read).
    pub read_share_of_tiles: f64,
}

impl RenderSummary {
    /// The summary of what `renderer` rendered over `frames` frames.
    pub fn new(renderer: &Renderer, frames: usize) -> RenderSummary {
        let tile = renderer.options().tile_size as usize;
        let cam = &renderer.scene().camera;
        let grid = (cam.width as usize).div_ceil(tile) * (cam.height as usize).div_ceil(tile);
        let rendered = renderer.rendered();
        let mean = rendered.tiles as f64 / frames.max(1) as f64;
        RenderSummary {
            frames,
            tile_size: tile,
            tiles_per_frame: grid,
            rendered,
            mean_tiles_per_frame: mean,
            frame_share: mean / grid as f64,
            mean_instants_per_tile: rendered.tile_instants as f64 / rendered.tiles.max(1) as f64,
            mean_pixels_read_per_frame: rendered.pixels_read as f64 / frames.max(1) as f64,
            read_share_of_tiles: rendered.pixels_read as f64
                / (rendered.tiles.max(1) * (tile * tile) as u64) as f64,
        }
    }
}

#[derive(Serialize)]
struct RenderJson {
    tool: &'static str,
    version: &'static str,
    scene: String,
    seed: u64,
    #[serde(flatten)]
    render: RenderSummary,
}

/// The folder name of a method's analysis inside a run folder.
pub fn track_dir_name(method: Method) -> String {
    format!("track-{}", method_name(method))
}

/// The folder name of a method's scores against both truths inside a run folder (what
/// `shaketrack validate` writes for that method's track).
pub fn validation_dir_name(method: Method) -> String {
    format!("validation-{}", method_name(method))
}

/// `article` or `refined`.
pub fn method_name(method: Method) -> &'static str {
    match method {
        Method::Article => "article",
        Method::Refined => "refined",
    }
}

/// Checks that the analysis can run on a scene's frames, beyond what building the scene checks
/// (every target inside the nominal camera's frame with its ROI, not hidden): enough stationary
/// targets for a camera pose, and a moving target to measure. `run` calls it before anything
/// is simulated, and `scene check` calls it, so both refuse with the same message.
pub fn check_analysable(scene: &Scene) -> Result<(), RunError> {
    let required = crate::pose::REQUIRED_TARGETS;
    let stationary = scene
        .targets
        .iter()
        .filter(|t| t.mount.is_stationary())
        .count();
    let moving = scene.targets.len() - stationary;
    let message = if stationary < required {
        format!(
            "it has {stationary} stationary targets (ground and towers); a camera pose needs at \
             least {required}"
        )
    } else if moving == 0 {
        "it has no moving (roof) targets: nothing to measure".to_string()
    } else {
        return Ok(());
    };
    Err(RunError::NotAnalysable {
        scene: scene.file.display().to_string(),
        message,
    })
}

/// Simulates, renders, analyses and budgets `scene` into `out` (atomically).
/// `progress(frame, warnings)` is called once per analysed frame.
pub fn run_scene(
    scene: &Scene,
    out: &Path,
    options: &RunOptions,
    progress: impl FnMut(usize, &[String]),
) -> Result<RunOutput, RunError> {
    check_analysable(scene)?;
    let methods: Vec<&str> = options.methods.iter().map(|&m| method_name(m)).collect();
    options.gates.check_methods(&methods)?;
    let staged = StagedDir::new_kind(out, "run").map_err(io(out))?;
    let truth = Arc::new(Truth::from_scene(scene)?);
    let frames = scene
        .frame_count()
        .min(options.max_frames.unwrap_or(usize::MAX));
    let truth_dir = staged.path().join(TRUTH_DIR);
    std::fs::create_dir_all(&truth_dir).map_err(io(&truth_dir))?;
    write_truth(&truth, &truth_dir, 0..frames, || {}).map_err(io(&truth_dir))?;
    let survey = survey_from_scene(scene, &truth);
    let survey_path = staged.path().join("survey.toml");
    survey.write(&survey_path).map_err(|e| RunError::Io {
        path: survey_path.display().to_string(),
        error: std::io::Error::other(e.to_string()),
    })?;
    let renderer = Arc::new(scene_renderer(scene, truth.clone(), render_options(scene))?);
    let jobs: Vec<(TrackOptions, PathBuf)> = options
        .methods
        .iter()
        .map(|&m| {
            (
                TrackOptions {
                    analysis: AnalysisOptions {
                        allow_missing: options.allow_missing,
                        ..AnalysisOptions::new(m, options.plane)
                    },
                    survey_path: PathBuf::from("survey.toml"),
                    roi_size_px: scene.survey.roi_size_px as usize,
                },
                staged.path().join(track_dir_name(m)),
            )
        })
        .collect();
    let source = Rendered::new(renderer.clone(), survey.reference_frame..frames);
    // The error budget of each job, fed frame by frame as it is tracked.
    let mut budget_of: Vec<ErrorBudget> = jobs
        .iter()
        .map(|(o, _)| ErrorBudget::new(&truth, &survey, &o.analysis.pose))
        .collect::<Result<_, _>>()?;
    let mut tracks = track_many(
        source,
        &survey,
        &jobs,
        |j, r| budget_of[j].add(&FramePixels::of(r)),
        progress,
    )?;
    let render = RenderSummary::new(&renderer, frames.saturating_sub(survey.reference_frame));
    // The renderer's caches are not needed from here on (the end stage's memory reuses theirs).
    drop(renderer);
    let p = staged.path().join(RENDER_FILE);
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&RenderJson {
            tool: "shaketrack",
            version: crate::VERSION,
            scene: scene.file.display().to_string(),
            seed: scene.seed,
            render,
        })
        .expect("serialisable")
            + "\n",
    )
    .map_err(io(&p))?;
    // The budget, per method.
    let mut budgets = Vec::new();
    for (b, (o, _)) in budget_of.into_iter().zip(&jobs) {
        let rows = b.finish()?;
        let name = format!("budget-{}.csv", method_name(o.analysis.method));
        let p = staged.path().join(&name);
        let write = || -> std::io::Result<()> {
            let mut f = crate::validate::CsvWriter::create(&p)?;
            f.header(&["variant", "target", "rmse_x_m", "rmse_y_m"])?;
            for r in &rows {
                f.row(&[
                    format_args!("{}", r.variant),
                    format_args!("all"),
                    format_args!("{:.9}", r.rmse_x_m),
                    format_args!("{:.9}", r.rmse_y_m),
                ])?;
                for (id, x, y) in &r.per_target {
                    f.row(&[
                        format_args!("{}", r.variant),
                        format_args!("{id}"),
                        format_args!("{x:.9}"),
                        format_args!("{y:.9}"),
                    ])?;
                }
            }
            f.flush()
        };
        write().map_err(io(&p))?;
        budgets.push((o.analysis.method, rows));
    }
    #[derive(Serialize)]
    struct BudgetJson<'a> {
        tool: &'static str,
        version: &'static str,
        scene: String,
        seed: u64,
        frames: usize,
        budgets: Vec<(&'static str, &'a [BudgetRow])>,
    }
    let p = staged.path().join("budget.json");
    let j = BudgetJson {
        tool: "shaketrack",
        version: crate::VERSION,
        scene: scene.file.display().to_string(),
        seed: scene.seed,
        frames,
        budgets: budgets
            .iter()
            .map(|(m, r)| (method_name(*m), r.as_slice()))
            .collect(),
    };
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&j).expect("serialisable") + "\n",
    )
    .map_err(io(&p))?;
    // Scores against both truths and the report, per method.
    let truth_folder = TruthFolder::read(&truth_dir)?;
    let mut validations = Vec::new();
    let mut gates = Vec::new();
    for t in &tracks {
        let track = ValidatedTrack::read(&t.dir)?;
        let (mut v, series) = validate(
            &track,
            &truth_folder,
            &ValidateOptions::default(),
            |_, _| {},
        )?;
        // Folders relative to the validation folder: the same run gives the same bytes
        // wherever it is written.
        v.track_dir = format!("../{}", track_dir_name(t.summary.method));
        v.truth_dir = format!("../{TRUTH_DIR}");
        let dir = staged.path().join(validation_dir_name(t.summary.method));
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        v.write(&series, &dir)?;
        // The report reads the series back from the files.
        drop(series);
        drop(track);
        render_validation(&dir)?;
        let gate = options.gates.check(method_name(t.summary.method), &v);
        write_junit(&dir.join(JUNIT_FILE), std::slice::from_ref(&gate))?;
        gates.push(gate);
        validations.push(v);
    }
    write_run_report(staged.path(), scene, frames, &budgets, &validations)?;
    let staging = staged.path().to_path_buf();
    let dir = staged.commit().map_err(io(out))?;
    for t in &mut tracks {
        if let Ok(rel) = t.dir.strip_prefix(&staging) {
            t.dir = dir.join(rel);
        }
    }
    Ok(RunOutput {
        dir,
        truth,
        tracks,
        budgets,
        validations,
        gates,
        frames,
        render,
    })
}

/// The run's own page (`report.html`): the results of both methods side by side, the error
/// budget, the detection overlays; each method's full report is in `validation-<method>/`.
fn write_run_report(
    dir: &Path,
    scene: &Scene,
    frames: usize,
    budgets: &[(Method, Vec<BudgetRow>)],
    validations: &[Validation],
) -> Result<(), RunError> {
    use crate::report::{Figure, Report, Section, Table};
    let mm = |v: f64| format!("{:.3}", v * 1e3);
    let mut results = Table {
        caption: "Mean RMSE of the pattern groups, mm (against the exact truth and against the \
                  accelerometer-derived truth of §5.1.1)"
            .into(),
        header: [
            "method",
            "exact X",
            "exact Y",
            "accelerometer X",
            "accelerometer Y",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    let mut patterns = Table {
        caption: "Per pattern type: mean RMSE against the exact truth, mm".into(),
        header: [
            "method",
            "pattern",
            "X",
            "Y",
            "accelerometer X",
            "accelerometer Y",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    for ((m, _), v) in budgets.iter().zip(validations) {
        let s = &v.summary;
        results.rows.push(vec![
            method_name(*m).into(),
            mm(s.avg_rmse_exact_m[0]),
            mm(s.avg_rmse_exact_m[1]),
            mm(s.avg_rmse_accel_m[0]),
            mm(s.avg_rmse_accel_m[1]),
        ]);
        for p in &v.patterns {
            patterns.rows.push(vec![
                method_name(*m).into(),
                p.pattern.clone(),
                mm(p.mean_exact_m[0]),
                mm(p.mean_exact_m[1]),
                mm(p.mean_accel_m[0]),
                mm(p.mean_accel_m[1]),
            ]);
        }
    }
    let mut budget = Table {
        caption: "Error budget: RMS displacement error over all roof targets and frames, mm, \
                  with one stage at a time replaced by its exact answer (see the module docs of \
                  shaketrack::pipeline::budget)"
            .into(),
        header: vec!["variant".into()],
        rows: Vec::new(),
    };
    for (m, _) in budgets {
        budget.header.push(format!("{} X", method_name(*m)));
        budget.header.push(format!("{} Y", method_name(*m)));
    }
    for (i, variant) in super::budget::VARIANTS.iter().enumerate() {
        let mut row = vec![variant.to_string()];
        for (_, rows) in budgets {
            row.push(mm(rows[i].rmse_x_m));
            row.push(mm(rows[i].rmse_y_m));
        }
        budget.rows.push(row);
    }
    let mut overlays = Vec::new();
    for (m, _) in budgets {
        let p = dir.join(track_dir_name(*m)).join("overlay_reference.png");
        overlays.push(
            Figure::from_file(
                &p,
                &format!("{}: detections in the reference frame", method_name(*m)),
            )
            .map_err(io(&p))?,
        );
    }
    let report = Report {
        title: format!("shaketrack run: {}", scene.name),
        provenance: vec![
            format!("shaketrack {}", crate::VERSION),
            format!("scene {} (seed {})", scene.file.display(), scene.seed),
            format!(
                "{frames} frames at {:.2} fps ({:.1} s)",
                scene.camera.frame_rate_hz,
                frames as f64 / scene.camera.frame_rate_hz
            ),
        ],
        sections: vec![
            Section {
                heading: "Results".into(),
                paragraphs: vec![
                    "Each method's full report (time series, box plots, Figures 14 and 16, camera \
                     trajectory) is validation-<method>/report.html."
                        .into(),
                ],
                tables: vec![results, patterns],
                figures: Vec::new(),
            },
            Section {
                heading: "Error budget".into(),
                paragraphs: Vec::new(),
                tables: vec![budget],
                figures: Vec::new(),
            },
            Section {
                heading: "Detections (the article's Figure 7)".into(),
                paragraphs: Vec::new(),
                tables: Vec::new(),
                figures: overlays,
            },
        ],
    };
    let p = dir.join("report.html");
    report.write(&p).map_err(io(&p))
}
