//! The report of a scored folder (what `shaketrack validate` writes, `shaketrack report`
//! re-renders): figures from `metrics.json` and the series CSVs, and one self-contained HTML page;
//! and the cross-test report over several scored folders (Figures 13-16 across tests).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::html::{Figure, Report, Section, Table};
use super::plot::{Labels, Mark, Panel, PlotError, Series, box_plot, xy_panels, xy_plot};
use crate::pipeline::StagedDir;
use crate::validate::validation::SERIES_FILES;
use crate::validate::{
    BoxStats, CsvReader, TestSummary, TileBin, TilePoint, ValidateError, Validation,
    normalise_by_mce_per_seed, tile_bins,
};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Reading the scored folder failed.
    #[error(transparent)]
    Validate(#[from] ValidateError),
    /// A plot failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// Writing failed.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.display().to_string(),
        error: source,
    }
}

/// The page file inside a scored folder.
pub const REPORT_FILE: &str = "report.html";
/// The figures folder inside a scored folder.
pub const FIGURES_DIR: &str = "figures";

fn mm(v: f64) -> String {
    if v.is_finite() {
        format!("{:.2}", v * 1000.0)
    } else {
        "-".into()
    }
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "-".into()
    }
}

/// Room for `rows` samples per column (the frames scored), but no more than the file could
/// hold, so that a wrong count in `metrics.json` cannot ask for more memory than the file.
fn capacity(path: &Path, rows: usize) -> usize {
    let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    rows.min((bytes / 16) as usize)
}

/// Columns `names` of a CSV file, read row by row; `rows` is the number of rows expected.
fn columns(path: &Path, names: &[&str], rows: usize) -> Result<Vec<Vec<f64>>, ValidateError> {
    let mut t = CsvReader::open(path)?;
    let idx: Vec<usize> = names
        .iter()
        .map(|n| t.column(n))
        .collect::<Result<_, _>>()?;
    let mut out = vec![Vec::with_capacity(capacity(path, rows)); names.len()];
    while let Some(row) = t.next_row()? {
        for (o, &c) in out.iter_mut().zip(&idx) {
            o.push(row.number(c)?);
        }
    }
    Ok(out)
}

/// Columns of the rows that share one key.
type Group = (String, Vec<Vec<f64>>);

/// Columns `names` of a series file, grouped by its `key` column (target or region) in order
/// of first appearance, read row by row. `keep(key)` is asked once per key, on its first row:
/// the rows of the groups it turns down are not kept. With `first_only`, reading stops at the
/// first row of a second key (the series files are written group after group). `rows` is the
/// number of rows expected per group.
fn grouped(
    path: &Path,
    key: &str,
    names: &[&str],
    rows: usize,
    first_only: bool,
    mut keep: impl FnMut(&str) -> bool,
) -> Result<Vec<Group>, ValidateError> {
    let mut t = CsvReader::open(path)?;
    let k = t.column(key)?;
    let idx: Vec<usize> = names
        .iter()
        .map(|n| t.column(n))
        .collect::<Result<_, _>>()?;
    let rows = capacity(path, rows);
    let mut groups: Vec<Group> = Vec::new();
    // Each key seen: its group's index, if kept.
    let mut slot: BTreeMap<String, Option<usize>> = BTreeMap::new();
    while let Some(row) = t.next_row()? {
        let id = row.text(k);
        let g = match slot.get(id) {
            Some(&g) => g,
            None => {
                if first_only && !slot.is_empty() {
                    break;
                }
                let g = keep(id).then(|| {
                    groups.push((id.to_string(), vec![Vec::with_capacity(rows); names.len()]));
                    groups.len() - 1
                });
                slot.insert(id.to_string(), g);
                g
            }
        };
        if let Some(g) = g {
            for (col, &c) in groups[g].1.iter_mut().zip(&idx) {
                col.push(row.number(c)?);
            }
        }
    }
    Ok(groups)
}

fn line(label: &str, x: &[f64], y: &[f64], scale: f64) -> Series {
    Series {
        label: label.into(),
        x: x.to_vec(),
        y: y.iter().map(|v| v * scale).collect(),
        mark: Mark::Line,
    }
}

fn fig(dir: &Path, stem: &str, caption: &str) -> Result<Figure, ReportError> {
    let p = dir.join(format!("{stem}.png"));
    Figure::from_file(&p, caption).map_err(|e| ReportError::Io {
        path: p.display().to_string(),
        error: e,
    })
}

fn boxes_mm(groups: &[(String, Option<BoxStats>)]) -> Vec<(String, BoxStats)> {
    groups
        .iter()
        .filter_map(|(g, b)| {
            b.map(|b| {
                (
                    g.clone(),
                    BoxStats {
                        whisker_low: b.whisker_low * 1e3,
                        q1: b.q1 * 1e3,
                        median: b.median * 1e3,
                        q3: b.q3 * 1e3,
                        whisker_high: b.whisker_high * 1e3,
                        mean: b.mean * 1e3,
                        ..b
                    },
                )
            })
        })
        .collect()
}

fn tile_figures(
    figdir: &Path,
    points: &[TilePoint],
    bins: &[TileBin],
    stem: &str,
) -> Result<Vec<Figure>, ReportError> {
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let scatter: Vec<Series> = ["X", "Y"]
        .iter()
        .map(|d| {
            let p: Vec<&TilePoint> = points.iter().filter(|p| p.direction == *d).collect();
            Series {
                label: format!("{d} direction"),
                x: p.iter().map(|p| p.ratio * 100.0).collect(),
                y: p.iter().map(|p| p.normalised_rmse * 100.0).collect(),
                mark: Mark::Points,
            }
        })
        .collect();
    xy_plot(
        &figdir.join(format!("{stem}_points")),
        &Labels {
            title: "Figure 16: normalised RMSE against normalised tile size (black-and-white checkerboards)".into(),
            x: "D / peak displacement [%]".into(),
            y: "RMSE / peak displacement [%]".into(),
        },
        &scatter,
    )?;
    let groups: Vec<(String, BoxStats)> = bins
        .iter()
        .map(|b| {
            let s = b.stats;
            (
                format!("{} {:.0}-{:.0}%", b.direction, b.lo * 100.0, b.hi * 100.0),
                BoxStats {
                    whisker_low: s.whisker_low * 100.0,
                    q1: s.q1 * 100.0,
                    median: s.median * 100.0,
                    q3: s.q3 * 100.0,
                    whisker_high: s.whisker_high * 100.0,
                    mean: s.mean * 100.0,
                    ..s
                },
            )
        })
        .collect();
    box_plot(
        &figdir.join(format!("{stem}_bins")),
        &Labels {
            title: "Figure 16: normalised RMSE per 10 % bin of D / peak displacement".into(),
            x: "direction and bin of D / peak displacement".into(),
            y: "RMSE / peak displacement [%]".into(),
        },
        &groups,
    )?;
    Ok(vec![
        fig(
            figdir,
            &format!("{stem}_points"),
            "Figure 16 (points): each black-and-white checkerboard target and direction.",
        )?,
        fig(
            figdir,
            &format!("{stem}_bins"),
            "Figure 16 (boxes): the points binned by D / peak displacement in 10 % bins.",
        )?,
    ])
}

fn bins_table(bins: &[TileBin]) -> Table {
    Table {
        caption: "Figure 16 bins: normalised RMSE (RMSE / peak displacement)".into(),
        header: ["direction", "D / peak bin", "n", "median [%]", "mean [%]"]
            .map(String::from)
            .to_vec(),
        rows: bins
            .iter()
            .map(|b| {
                vec![
                    b.direction.clone(),
                    format!("{:.0}-{:.0} %", b.lo * 100.0, b.hi * 100.0),
                    b.stats.n.to_string(),
                    num(b.stats.median * 100.0, 2),
                    num(b.stats.mean * 100.0, 2),
                ]
            })
            .collect(),
    }
}

/// Renders the figures and `report.html` of a scored folder from its `metrics.json` and series
/// CSVs. The figures folder is replaced whole and the page renamed into place, so an error
/// leaves the previous report as it was. Returns the page's path.
pub fn render_validation(dir: &Path) -> Result<PathBuf, ReportError> {
    let v = Validation::read(dir)?;
    for f in SERIES_FILES {
        if !dir.join(f).exists() {
            return Err(ValidateError::Io {
                path: dir.join(f).display().to_string(),
                error: std::io::Error::new(std::io::ErrorKind::NotFound, "missing series file"),
            }
            .into());
        }
    }
    let staged = StagedDir::new_kind(&dir.join(FIGURES_DIR), "figures").map_err(io(dir))?;
    let figdir = staged.path().to_path_buf();
    // Of each target, only what the figures draw: the band-passed vision series of at most
    // `PER_REGION` targets of each region, and every series of the first target.
    const PER_REGION: usize = 6;
    let region_of = |id: &str| v.targets.iter().find(|t| t.target == id).map(|t| t.region);
    let mut drawn: BTreeMap<u32, usize> = BTreeMap::new();
    let series_csv = dir.join("series.csv");
    // Rows per target, region and camera: one per frame scored.
    let n = (v.frames[1] + 1).saturating_sub(v.frames[0]);
    let targets = grouped(
        &series_csv,
        "target",
        &["time_s", "vision_bp_x_m", "vision_bp_y_m"],
        n,
        false,
        |id| {
            let n = drawn.entry(region_of(id).unwrap_or(0)).or_default();
            *n += 1;
            *n <= PER_REGION
        },
    )?;
    let first_target = grouped(
        &series_csv,
        "target",
        &[
            "time_s",
            "vision_x_m",
            "vision_y_m",
            "vision_bp_x_m",
            "vision_bp_y_m",
            "exact_x_m",
            "exact_y_m",
            "accel_x_m",
            "accel_y_m",
        ],
        n,
        true,
        |_| true,
    )?;
    let regions = grouped(
        &dir.join("regions.csv"),
        "region",
        &[
            "time_s",
            "accel_x_m",
            "accel_y_m",
            "accel_causal_x_m",
            "accel_causal_y_m",
            "exact_x_m",
            "exact_y_m",
        ],
        n,
        false,
        |_| true,
    )?;
    let camera = columns(
        &dir.join("camera.csv"),
        &[
            "time_s",
            "est_x_m",
            "est_y_m",
            "est_z_m",
            "truth_x_m",
            "truth_y_m",
            "truth_z_m",
        ],
        n,
    )?;
    let pattern_of = |id: &str| {
        v.targets
            .iter()
            .find(|t| t.target == id)
            .map(|t| t.pattern.clone())
            .unwrap_or_default()
    };
    let mut report = Report {
        title: format!("shaketrack validation: {}", v.test),
        provenance: vec![
            format!(
                "{} {}, seed {}, scene {}",
                v.tool, v.version, v.seed, v.scene
            ),
            format!(
                "track {} (method {}), truth {}",
                v.track_dir,
                v.track_method.as_deref().unwrap_or("-"),
                v.truth_dir
            ),
            format!(
                "frames {}-{} at {:.3} fps, reference frame {}, time offset {} s",
                v.frames[0], v.frames[1], v.frame_rate_hz, v.reference_frame, v.time_offset_s
            ),
        ],
        sections: Vec::new(),
    };
    // Whether the track and the truth were shown to belong together (see validate::provenance).
    let pv = &v.provenance;
    if !pv.mismatches.is_empty() {
        report.provenance.push(format!(
            "scored with --allow-mismatch: the track and the truth differ in {}",
            pv.mismatches.join("; ")
        ));
    }
    for w in &pv.warnings {
        report.provenance.push(format!("not checked: {w}"));
    }

    // Summary.
    let s = &v.summary;
    report.sections.push(Section {
        heading: "Summary".into(),
        paragraphs: vec![
            "Two truths. Exact: the simulator's displacement of each target at the instant its \
             centre was exposed, minus the same at the reference frame; compared with the vision \
             series as measured. Accelerometer-derived: per roof region the Table 5 channels \
             through the article's §5.1.1 pipeline (baseline of the first 100 samples, 1 s taper, \
             20 s zero padding, 4th-order Butterworth 0.1-50 Hz, RK4 to velocity, the same again \
             to displacement, baseline, filter, truncation), sampled at the frame times; the \
             vision series gets the same band-pass (on the 256 Hz grid, since 50 Hz is above the \
             video's Nyquist frequency) before it is compared (§5.2)."
                .into(),
            format!(
                "Filter phase: {} (the article does not say; the section 'Time base and filter \
                 phase' shows what the other choice does).",
                v.filter.phase
            ),
        ],
        tables: vec![Table {
            caption: "Test".into(),
            header: [
                "test",
                "event",
                "% MCE_R",
                "PIA X [g]",
                "PIA Y [g]",
                "avg RMSE X (accel) [mm]",
                "avg RMSE Y (accel) [mm]",
                "avg RMSE X (exact) [mm]",
                "avg RMSE Y (exact) [mm]",
            ]
            .map(String::from)
            .to_vec(),
            rows: vec![vec![
                s.test.clone(),
                s.event.clone(),
                s.mce_r_percent.map(|p| num(p, 1)).unwrap_or("-".into()),
                num(s.pia_g[0], 2),
                num(s.pia_g[1], 2),
                mm(s.avg_rmse_accel_m[0]),
                mm(s.avg_rmse_accel_m[1]),
                mm(s.avg_rmse_exact_m[0]),
                mm(s.avg_rmse_exact_m[1]),
            ]],
        }],
        figures: Vec::new(),
    });

    // Time series per region (Figures 12 and 17).
    let mut ts = Section {
        heading: "Displacement time series per region (Figures 12, 17)".into(),
        paragraphs: vec![
            "Each region: the accelerometer-derived truth of its Table 5 channels, the exact \
             truth (mean of the region's targets), and every target's band-passed vision series."
                .into(),
        ],
        ..Default::default()
    };
    for (r, rc) in &regions {
        let members: Vec<&Group> = targets
            .iter()
            .filter(|(id, _)| region_of(id).is_some_and(|g| g.to_string() == *r))
            .collect();
        let panels: Vec<Panel> = (0..2)
            .map(|d| {
                let mut series = vec![
                    line("accelerometer truth", &rc[0], &rc[1 + d], 1e3),
                    line("exact truth (region mean)", &rc[0], &rc[5 + d], 1e3),
                ];
                for (id, c) in &members {
                    series.push(line(
                        &format!("{id} ({})", pattern_of(id)),
                        &c[0],
                        &c[1 + d],
                        1e3,
                    ));
                }
                Panel {
                    labels: Labels {
                        title: format!("{} direction", ["X", "Y"][d]),
                        x: "time [s]".into(),
                        y: "displacement [mm]".into(),
                    },
                    series,
                }
            })
            .collect();
        let stem = format!("region{r}_series");
        xy_panels(
            &figdir.join(&stem),
            &format!("Region {r}: vision against both truths"),
            &panels,
        )?;
        ts.figures.push(fig(
            &figdir,
            &stem,
            &format!("Region {r}: roof displacement, vision (band-passed) against both truths."),
        )?);
    }
    // One target against both truths, and its errors (Figure 12's close-up).
    if let Some((id, c)) = first_target.first() {
        let err = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| (x - y) * 1e3).collect()
        };
        let panels = vec![
            Panel {
                labels: Labels {
                    title: format!("{id} X"),
                    x: "time [s]".into(),
                    y: "displacement [mm]".into(),
                },
                series: vec![
                    line("accelerometer truth", &c[0], &c[7], 1e3),
                    line("exact truth", &c[0], &c[5], 1e3),
                    line("vision (band-passed)", &c[0], &c[3], 1e3),
                ],
            },
            Panel {
                labels: Labels {
                    title: format!("{id} errors"),
                    x: "time [s]".into(),
                    y: "error [mm]".into(),
                },
                series: vec![
                    line("X: vision - exact", &c[0], &err(&c[1], &c[5]), 1.0),
                    line(
                        "X: vision (bp) - accel truth",
                        &c[0],
                        &err(&c[3], &c[7]),
                        1.0,
                    ),
                    line("Y: vision - exact", &c[0], &err(&c[2], &c[6]), 1.0),
                    line(
                        "Y: vision (bp) - accel truth",
                        &c[0],
                        &err(&c[4], &c[8]),
                        1.0,
                    ),
                ],
            },
        ];
        xy_panels(
            &figdir.join("target_errors"),
            &format!("Target {id} ({})", pattern_of(id)),
            &panels,
        )?;
        ts.figures.push(fig(
            &figdir,
            "target_errors",
            &format!("Target {id}: X against both truths, and the error series."),
        )?);
    }
    report.sections.push(ts);

    // Per pattern (Figures 13 and 15).
    let groups_accel: Vec<(String, Option<BoxStats>)> = v
        .patterns
        .iter()
        .map(|p| (p.pattern.clone(), p.box_accel))
        .collect();
    let groups_exact: Vec<(String, Option<BoxStats>)> = v
        .patterns
        .iter()
        .map(|p| (p.pattern.clone(), p.box_exact))
        .collect();
    box_plot(
        &figdir.join("patterns_accel"),
        &Labels {
            title: "Figure 15: RMSE by pattern, against the accelerometer truth".into(),
            x: "pattern".into(),
            y: "RMSE [mm]".into(),
        },
        &boxes_mm(&groups_accel),
    )?;
    box_plot(
        &figdir.join("patterns_exact"),
        &Labels {
            title: "RMSE by pattern, against the exact truth".into(),
            x: "pattern".into(),
            y: "RMSE [mm]".into(),
        },
        &boxes_mm(&groups_exact),
    )?;
    report.sections.push(Section {
        heading: "Per pattern (Figures 13, 15)".into(),
        paragraphs: vec![
            "Each box holds one RMSE per target and direction (X and Y together, as Figure 15)."
                .into(),
        ],
        tables: vec![Table {
            caption: "Mean RMSE per pattern (Figure 13) and medians (Figure 15)".into(),
            header: [
                "pattern",
                "targets",
                "X accel [mm]",
                "Y accel [mm]",
                "X exact [mm]",
                "Y exact [mm]",
                "median accel [mm]",
                "median exact [mm]",
            ]
            .map(String::from)
            .to_vec(),
            rows: v
                .patterns
                .iter()
                .map(|p| {
                    vec![
                        p.pattern.clone(),
                        p.targets.to_string(),
                        mm(p.mean_accel_m[0]),
                        mm(p.mean_accel_m[1]),
                        mm(p.mean_exact_m[0]),
                        mm(p.mean_exact_m[1]),
                        mm(p.box_accel.map(|b| b.median).unwrap_or(f64::NAN)),
                        mm(p.box_exact.map(|b| b.median).unwrap_or(f64::NAN)),
                    ]
                })
                .collect(),
        }],
        figures: vec![
            fig(
                &figdir,
                "patterns_accel",
                "RMSE against the accelerometer-derived truth per pattern (Figure 15).",
            )?,
            fig(
                &figdir,
                "patterns_exact",
                "RMSE against the exact truth per pattern.",
            )?,
        ],
    });

    // Figure 16.
    let mut f16 = Section {
        heading: "Tile size against peak displacement (Figure 16)".into(),
        paragraphs: vec![
            "Black-and-white checkerboards only: RMSE and tile side D both divided by the peak of \
             the accelerometer truth in that direction, in 10 % bins of D / peak. One test fills \
             few bins; the cross-test report (`shaketrack report DIR DIR ...`) pools tests."
                .into(),
        ],
        tables: vec![bins_table(&v.tile_bins)],
        figures: Vec::new(),
    };
    f16.figures = tile_figures(&figdir, &v.tile_points, &v.tile_bins, "tile_size")?;
    report.sections.push(f16);

    // Time base and filter phase.
    let mut phase = Section {
        heading: "Time base and filter phase".into(),
        paragraphs: vec![
            "Vision lag: offset of the region's mean band-passed vision series behind the \
             accelerometer truth by cross-correlation at the frame rate with a parabolic \
             sub-sample peak (a rolling shutter and the exposure put the true instant a few \
             milliseconds after the frame's time stamp). Zero-phase / causal: the two §5.1.1 \
             pipelines against the region's exact motion (offset and RMSE), and the mean vision \
             RMSE when both the truth and the vision series are filtered that way."
                .into(),
        ],
        ..Default::default()
    };
    phase.tables.push(Table {
        caption: "Per region and direction".into(),
        header: [
            "region",
            "dir",
            "channel",
            "targets",
            "vision lag [ms]",
            "expected [ms]",
            "corr",
            "zero-phase lag [ms]",
            "causal lag [ms]",
            "zero-phase truth RMSE [mm]",
            "causal truth RMSE [mm]",
            "vision RMSE zero-phase [mm]",
            "vision RMSE causal [mm]",
        ]
        .map(String::from)
        .to_vec(),
        rows: v
            .regions
            .iter()
            .map(|r| {
                vec![
                    r.region.to_string(),
                    r.direction.clone(),
                    r.channel.clone(),
                    r.targets.to_string(),
                    num(r.vision_lag_s * 1e3, 2),
                    num(r.expected_lag_s * 1e3, 2),
                    num(r.vision_correlation, 4),
                    num(r.zero_phase_lag_s * 1e3, 2),
                    num(r.causal_lag_s * 1e3, 2),
                    mm(r.zero_phase_truth_rmse_m),
                    mm(r.causal_truth_rmse_m),
                    mm(r.zero_phase_vision_rmse_m),
                    mm(r.causal_vision_rmse_m),
                ]
            })
            .collect(),
    });
    if let Some((r, rc)) = regions.first() {
        // The whole record and a 3 s window around the exact motion's X peak.
        let peak_i = (0..rc[5].len())
            .filter(|&i| rc[5][i].is_finite())
            .max_by(|&a, &b| rc[5][a].abs().total_cmp(&rc[5][b].abs()))
            .unwrap_or(0);
        let tp = rc[0].get(peak_i).copied().unwrap_or(0.0);
        let window: Vec<usize> = (0..rc[0].len())
            .filter(|&i| (rc[0][i] - tp).abs() <= 1.5)
            .collect();
        let cut = |v: &[f64]| -> Vec<f64> { window.iter().map(|&i| v[i]).collect() };
        let panel = |title: &str, idx: &dyn Fn(&[f64]) -> Vec<f64>| Panel {
            labels: Labels {
                title: title.into(),
                x: "time [s]".into(),
                y: "X displacement [mm]".into(),
            },
            series: vec![
                line("exact (region mean)", &idx(&rc[0]), &idx(&rc[5]), 1e3),
                line("accelerometer, zero-phase", &idx(&rc[0]), &idx(&rc[1]), 1e3),
                line("accelerometer, causal", &idx(&rc[0]), &idx(&rc[3]), 1e3),
            ],
        };
        xy_panels(
            &figdir.join("filter_phase"),
            &format!("Region {r}: zero-phase and causal §5.1.1 against the exact motion"),
            &[
                panel("whole record", &|v: &[f64]| v.to_vec()),
                panel("3 s around the peak", &cut),
            ],
        )?;
        phase.figures.push(fig(
            &figdir,
            "filter_phase",
            "The effect of the filter's phase on the accelerometer-derived truth.",
        )?);
    }
    report.sections.push(phase);

    // Camera (Figure 10).
    let mut cam = Section {
        heading: "Camera trajectory (Figure 10)".into(),
        ..Default::default()
    };
    if let Some(c) = &v.camera {
        cam.tables.push(Table {
            caption: "Estimated camera centre against the truth".into(),
            header: [
                "frames",
                "RMSE X [mm]",
                "RMSE Y [mm]",
                "RMSE Z [mm]",
                "true excursion X [m]",
                "Y [m]",
                "Z [m]",
            ]
            .map(String::from)
            .to_vec(),
            rows: vec![vec![
                c.frames.to_string(),
                mm(c.centre_rmse_m[0]),
                mm(c.centre_rmse_m[1]),
                mm(c.centre_rmse_m[2]),
                num(c.truth_excursion_m[0], 3),
                num(c.truth_excursion_m[1], 3),
                num(c.truth_excursion_m[2], 3),
            ]],
        });
    }
    let panels: Vec<Panel> = (0..3)
        .map(|a| Panel {
            labels: Labels {
                title: format!("camera centre {}", ["X", "Y", "Z"][a]),
                x: "time [s]".into(),
                y: format!("{} [m]", ["X", "Y", "Z"][a]),
            },
            series: vec![
                line("truth", &camera[0], &camera[4 + a], 1.0),
                line("estimated (PnP + LM)", &camera[0], &camera[1 + a], 1.0),
            ],
        })
        .collect();
    xy_panels(&figdir.join("camera"), "Camera translation", &panels)?;
    cam.figures.push(fig(
        &figdir,
        "camera",
        "The UAV camera's centre in the world: estimated from the stationary targets and true.",
    )?);
    report.sections.push(cam);

    // Per target.
    report.sections.push(Section {
        heading: "Per target".into(),
        tables: vec![Table {
            caption: "RMSE and Eq. (10) peak error per target and direction".into(),
            header: [
                "target",
                "pattern",
                "region",
                "dir",
                "valid",
                "missing",
                "RMSE exact [mm]",
                "peak err exact [%]",
                "RMSE accel [mm]",
                "peak err accel [%]",
                "accel truth gap [mm]",
                "peak [mm]",
            ]
            .map(String::from)
            .to_vec(),
            rows: v
                .targets
                .iter()
                .map(|t| {
                    vec![
                        t.target.clone(),
                        t.pattern.clone(),
                        t.region.to_string(),
                        t.direction.clone(),
                        t.accel.valid.to_string(),
                        t.accel.missing.to_string(),
                        mm(t.exact.value),
                        num(t.exact_peak.map(|p| p.percent).unwrap_or(f64::NAN), 2),
                        mm(t.accel.value),
                        num(t.accel_peak.map(|p| p.percent).unwrap_or(f64::NAN), 2),
                        mm(t.truth_gap.value),
                        mm(t.peak_truth_m),
                    ]
                })
                .collect(),
        }],
        ..Default::default()
    });

    staged.commit().map_err(io(dir))?;
    let page = dir.join(REPORT_FILE);
    report.write(&page).map_err(io(&page))?;
    Ok(page)
}

/// The cross-test report over several scored folders, written into `out` (atomically): Figure 13
/// (average RMSE per pattern and test), Figure 14 (Eq. 11-12), Figure 15 (RMSE by pattern, all
/// tests pooled) and Figure 16 (all tests' points, re-binned). Returns the page's path.
pub fn render_comparison(dirs: &[PathBuf], out: &Path) -> Result<PathBuf, ReportError> {
    let tests: Vec<Validation> = dirs
        .iter()
        .map(|d| Validation::read(d))
        .collect::<Result<_, _>>()?;
    let staged = StagedDir::new_kind(out, "report").map_err(io(out))?;
    let figdir = staged.path().join(FIGURES_DIR);
    std::fs::create_dir_all(&figdir).map_err(io(&figdir))?;
    let mut report = Report {
        title: format!("shaketrack: {} tests compared", tests.len()),
        provenance: tests
            .iter()
            .zip(dirs)
            .map(|(t, d)| {
                format!(
                    "{}: {} {}, seed {}, {}",
                    t.test,
                    t.tool,
                    t.version,
                    t.seed,
                    d.display()
                )
            })
            .collect(),
        sections: Vec::new(),
    };

    // Figure 13: per test, the patterns' mean RMSE (table) and the test average.
    let mut patterns: Vec<String> = Vec::new();
    for t in &tests {
        for p in &t.patterns {
            if !patterns.contains(&p.pattern) {
                patterns.push(p.pattern.clone());
            }
        }
    }
    let mut header = vec!["test".to_string(), "dir".to_string()];
    header.extend(patterns.iter().map(|p| format!("{p} [mm]")));
    header.push("average [mm]".into());
    let mut rows = Vec::new();
    for t in &tests {
        for d in 0..2 {
            let mut r = vec![t.test.clone(), ["X", "Y"][d].to_string()];
            for p in &patterns {
                r.push(mm(t
                    .patterns
                    .iter()
                    .find(|q| &q.pattern == p)
                    .map(|q| q.mean_accel_m[d])
                    .unwrap_or(f64::NAN)));
            }
            r.push(mm(t.summary.avg_rmse_accel_m[d]));
            rows.push(r);
        }
    }
    report.sections.push(Section {
        heading: "Average RMSE per pattern and test (Figure 13)".into(),
        tables: vec![Table {
            caption: "Mean RMSE against the accelerometer truth".into(),
            header,
            rows,
        }],
        ..Default::default()
    });

    // Figure 14.
    let seeded: Vec<(u64, TestSummary)> =
        tests.iter().map(|t| (t.seed, t.summary.clone())).collect();
    let norm = normalise_by_mce_per_seed(&seeded);
    let mut f14 = Section {
        heading: "RMSE against input intensity (Figure 14, Eq. 11-12)".into(),
        paragraphs: vec![
            "Each test's PIA and average RMSE per direction divided by those of the 100 % MCE_R \
             test of the same event (and seed); events without a 100 % test are left out."
                .into(),
        ],
        tables: vec![Table {
            caption: "Normalised PIA and RMSE".into(),
            header: [
                "test",
                "event",
                "dir",
                "% MCE_R",
                "PIA / PIA_MCE",
                "RMSE / RMSE_MCE (accel)",
                "RMSE / RMSE_MCE (exact)",
            ]
            .map(String::from)
            .to_vec(),
            rows: norm
                .iter()
                .map(|n| {
                    vec![
                        n.test.clone(),
                        n.event.clone(),
                        n.direction.clone(),
                        num(n.mce_r_percent, 1),
                        num(n.normalised_pia, 3),
                        num(n.normalised_rmse, 3),
                        num(n.normalised_rmse_exact, 3),
                    ]
                })
                .collect(),
        }],
        figures: Vec::new(),
    };
    if !norm.is_empty() {
        let mut series: Vec<Series> = Vec::new();
        let lo = norm
            .iter()
            .map(|n| n.normalised_pia.min(n.normalised_rmse))
            .fold(1.0f64, f64::min)
            .min(0.5);
        let hi = norm
            .iter()
            .map(|n| n.normalised_pia.max(n.normalised_rmse))
            .fold(1.0f64, f64::max)
            .max(1.2);
        series.push(Series {
            label: "proportional (y = x)".into(),
            x: vec![lo, hi],
            y: vec![lo, hi],
            mark: Mark::Line,
        });
        let mut keys: Vec<(String, String)> = norm
            .iter()
            .map(|n| (n.event.clone(), n.direction.clone()))
            .collect();
        keys.dedup();
        keys.sort();
        keys.dedup();
        for (e, d) in keys {
            let p: Vec<_> = norm
                .iter()
                .filter(|n| n.event == e && n.direction == d)
                .collect();
            series.push(Series {
                label: format!("{e} {d}"),
                x: p.iter().map(|n| n.normalised_pia).collect(),
                y: p.iter().map(|n| n.normalised_rmse).collect(),
                mark: Mark::Points,
            });
        }
        xy_plot(
            &figdir.join("figure14"),
            &Labels {
                title: "Figure 14: normalised average RMSE against normalised PIA".into(),
                x: "PIA / PIA at 100 % MCE_R".into(),
                y: "RMSE / RMSE at 100 % MCE_R".into(),
            },
            &series,
        )?;
        f14.figures.push(fig(
            &figdir,
            "figure14",
            "Figure 14 over the scored tests.",
        )?);
    }
    report.sections.push(f14);

    // Figure 15 pooled: every test's per-target RMSEs per pattern.
    let mut pooled: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for t in &tests {
        for s in &t.targets {
            pooled
                .entry(s.pattern.clone())
                .or_default()
                .push(s.accel.value);
        }
    }
    let groups: Vec<(String, Option<BoxStats>)> = patterns
        .iter()
        .map(|p| {
            (
                p.clone(),
                crate::validate::box_stats(pooled.get(p).map(|v| v.as_slice()).unwrap_or(&[])),
            )
        })
        .collect();
    box_plot(
        &figdir.join("figure15"),
        &Labels {
            title: "Figure 15: RMSE by pattern, all tests".into(),
            x: "pattern".into(),
            y: "RMSE [mm]".into(),
        },
        &boxes_mm(&groups),
    )?;
    report.sections.push(Section {
        heading: "RMSE by pattern, all tests (Figure 15)".into(),
        tables: vec![Table {
            caption: "Pooled statistics".into(),
            header: ["pattern", "n", "median [mm]", "mean [mm]", "max [mm]"]
                .map(String::from)
                .to_vec(),
            rows: groups
                .iter()
                .map(|(p, b)| {
                    let max = pooled
                        .get(p)
                        .map(|v| crate::validate::peak_abs(v))
                        .unwrap_or(f64::NAN);
                    vec![
                        p.clone(),
                        b.map(|b| b.n.to_string()).unwrap_or("0".into()),
                        mm(b.map(|b| b.median).unwrap_or(f64::NAN)),
                        mm(b.map(|b| b.mean).unwrap_or(f64::NAN)),
                        mm(max),
                    ]
                })
                .collect(),
        }],
        figures: vec![fig(
            &figdir,
            "figure15",
            "Figure 15 over the scored tests.",
        )?],
        ..Default::default()
    });

    // Figure 16 pooled.
    let points: Vec<TilePoint> = tests
        .iter()
        .flat_map(|t| t.tile_points.iter().cloned())
        .collect();
    let bins = tile_bins(&points, 0.1);
    let mut f16 = Section {
        heading: "Tile size against peak displacement, all tests (Figure 16)".into(),
        tables: vec![bins_table(&bins)],
        ..Default::default()
    };
    f16.figures = tile_figures(&figdir, &points, &bins, "figure16")?;
    report.sections.push(f16);

    let page = staged.path().join(REPORT_FILE);
    report.write(&page).map_err(io(&page))?;
    let out = staged.commit().map_err(io(out))?;
    Ok(out.join(REPORT_FILE))
}
