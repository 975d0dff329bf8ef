//! The exact truth of a simulated test: where every target, the camera and the table are at any
//! instant, and what the roof accelerometers read.
//!
//! [`Truth::from_scene`] wires a checked [`Scene`] into the motion models: the ground-motion
//! records (or the stochastic generator) through the input processing to the platen's motion,
//! the building model's response, the UAV's hover drift and the accelerometers.
//!
//! **Time.** Scene time `t = 0` is the exposure start of frame 0. Shaking (the first sample of the
//! record) begins at `t = pre_event_s`, so the reference frames show the structure at rest. The
//! motion models run on their own time base, which starts `record_start_s` (the input padding)
//! before the record; [`Truth::motion_time`] converts. Frame `k`, row `r` (pixel-centre row) is
//! exposed during `[t_k + r·readout/H, t_k + r·readout/H + exposure]` with `t_k = start + k/f`;
//! truth for a target in a frame is taken at the middle of the exposure of the row its centre is
//! imaged on (found by two fixed-point iterations of the projection).

use std::path::Path;

use serde::Serialize;

use super::accelerometer::{self, AccelerationSource, AccelerometerRecord, SensorParams};
use super::building::{
    Building, BuildingParams, BuildingResponse, Damping, NewmarkOptions, RECOMMENDED_STEP,
};
use super::drift::{DriftParams, HoverDrift};
use super::input::{self, InputOptions};
use super::records::G as STANDARD_GRAVITY;
use super::records::{self, Format};
use super::synthetic::{self, StochasticOptions};
use crate::geometry::{Point2, Point3, Pose, Vector3};
use crate::random;
use crate::scene::spec::{Axis, DampingModel, RecordFormat};
use crate::scene::{MotionSource, Mount, Scene};
use crate::validate::{CsvWriter, Provenance};

/// Why the truth of a scene could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    /// A ground-motion record could not be read.
    #[error(transparent)]
    Record(#[from] records::RecordError),
    /// A record has fewer channels than the scene asks for.
    #[error("{path}: the scene asks for channel {channel}, the file has {available}")]
    NoSuchChannel {
        /// The record file.
        path: String,
        /// The channel asked for (0-based).
        channel: usize,
        /// Channels in the file.
        available: usize,
    },
    /// The input processing failed.
    #[error("ground motion of {scene}: {error}")]
    Input {
        /// The scene file.
        scene: String,
        /// The cause (in the message, so not also a `source`).
        error: input::InputError,
    },
    /// The building model could not be built or integrated.
    #[error("building model of {scene}: {error}")]
    Building {
        /// The scene file.
        scene: String,
        /// The cause (in the message, so not also a `source`).
        error: super::building::BuildingError,
    },
    /// The drift parameters are invalid.
    #[error("UAV drift of {scene}: {error}")]
    Drift {
        /// The scene file.
        scene: String,
        /// The cause (in the message, so not also a `source`).
        error: super::drift::DriftError,
    },
    /// The accelerometer parameters are invalid.
    #[error("accelerometers of {scene}: {error}")]
    Accelerometer {
        /// The scene file.
        scene: String,
        /// The cause (in the message, so not also a `source`).
        error: accelerometer::AccelerometerError,
    },
}

fn record_format(f: RecordFormat) -> Option<Format> {
    match f {
        RecordFormat::Auto => None,
        RecordFormat::At2 => Some(Format::PeerAt2),
        RecordFormat::V2 => Some(Format::CsmipV2),
        RecordFormat::Cosmos => Some(Format::CosmosV2),
        RecordFormat::Knet => Some(Format::Knet),
        RecordFormat::Renadic => Some(Format::RenadicV1),
        RecordFormat::Csv => Some(Format::Csv),
    }
}

/// The model parameters a scene's `[building]` section stands for.
pub fn building_params(scene: &Scene) -> BuildingParams {
    let b = &scene.building;
    let storeys = b.storeys as usize;
    BuildingParams {
        storeys,
        plan_x: b.plan_m[0],
        plan_y: b.plan_m[1],
        height: b.height_m,
        floor_masses: vec![b.floor_mass_kg; storeys],
        stiffness_profile: vec![1.0; storeys],
        eccentricity: b.eccentricity_m,
        target_periods: [b.periods_s.x, b.periods_s.y, b.periods_s.torsion],
        damping: match b.damping_model {
            DampingModel::Rayleigh => Damping::Rayleigh {
                ratio: b.damping_ratio,
                modes: (1, 3),
            },
            DampingModel::Modal => Damping::Modal {
                ratio: b.damping_ratio,
            },
        },
        centre_of_mass: b.centre_m,
        rocking_fraction: b.rocking_fraction,
        uplift_lever: b.uplift_lever_m,
        ..BuildingParams::default()
    }
}

/// The drift parameters a scene's `[uav]` section stands for.
pub fn drift_params(scene: &Scene) -> DriftParams {
    let d = &scene.uav.drift;
    DriftParams {
        hover_point: scene.uav.hover_point,
        yaw: scene.uav.yaw_rad,
        horizontal_rms: d.horizontal_rms_m,
        vertical_rms: d.vertical_rms_m,
        translation_band: d.band_hz,
        attitude_rms: d.attitude_rms_deg.to_radians(),
        attitude_band: d.attitude_band_hz,
        spectral_exponent: d.spectral_exponent,
        components: d.components,
    }
}

/// The table acceleration of one synthetic axis: the stochastic simulation with the scene's
/// parameters, seeded from the scene seed and the axis' stream; X and Y take the first horizontal
/// component, Z the vertical.
fn synthetic_component(
    scene: &Scene,
    spec: &crate::scene::spec::SyntheticSpec,
    axis: usize,
) -> records::Component {
    let stream = spec
        .seed_stream
        .clone()
        .unwrap_or_else(|| format!("ground-motion-{}", ["x", "y", "z"][axis]));
    let options = StochasticOptions {
        magnitude: spec.magnitude,
        distance_km: spec.distance_km,
        stress_drop_bar: spec.stress_drop_bar,
        kappa0_s: spec.kappa_s,
        seed: random::key(scene.seed, &stream, &[]),
        ..StochasticOptions::default()
    };
    let mut m = synthetic::simulate(&options);
    let pick = if axis == 2 { 2 } else { 0 };
    m.components.swap_remove(pick)
}

/// The roof seen on the scene's time base (for the accelerometers).
struct SceneTimeRoof<'a> {
    response: &'a BuildingResponse,
    offset: f64,
}

impl AccelerationSource for SceneTimeRoof<'_> {
    fn acceleration(&self, rest: &Point3, t: f64) -> Vector3 {
        self.response.acceleration(rest, t + self.offset)
    }
    fn rotation(&self, rest: &Point3, t: f64) -> nalgebra::Rotation3<f64> {
        self.response.rotation(rest, t + self.offset)
    }
    fn acceleration_and_rotation(
        &self,
        rest: &Point3,
        t: f64,
    ) -> (Vector3, nalgebra::Rotation3<f64>) {
        self.response
            .acceleration_and_rotation(rest, t + self.offset)
    }
}

/// Everything that moves in a simulated test, evaluable at any instant.
pub struct Truth {
    /// The scene it was computed for.
    pub scene: Scene,
    /// The platen's motion (motion time base).
    pub table: input::TableMotion,
    /// The tuned building model.
    pub building: Building,
    /// Its response to the table motion (motion time base).
    pub response: BuildingResponse,
    /// The UAV camera's trajectory (scene time base).
    pub drift: HoverDrift,
    /// The roof accelerometers' readings (scene time base, from t = 0 to the end of the
    /// recording, [`record_span_s`]).
    pub accelerometers: AccelerometerRecord,
    /// Motion time minus scene time, s.
    pub time_offset_s: f64,
}

/// The truth of one target in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TargetTruth {
    /// The instant the target's centre was exposed (middle of its row's exposure), scene time, s.
    pub time_s: f64,
    /// The centre in the world at that instant.
    pub centre_in_world: Point3,
    /// Its displacement from the reference state (rest), world, m.
    pub displacement: Vector3,
    /// Its image, distorted pixels (OpenCV convention), with the exact camera at that instant.
    pub pixel: Point2,
}

impl Truth {
    /// Computes the truth of a scene.
    pub fn from_scene(scene: &Scene) -> Result<Truth, TruthError> {
        let name = scene.file.display().to_string();
        // Ground motion, per table axis.
        let mut comps: [Option<records::Component>; 3] = [None, None, None];
        let mut target_peak_g = [None; 3];
        for (axis, c) in scene.ground_motion.components.iter().enumerate() {
            let Some(c) = c else { continue };
            comps[axis] = Some(match &c.source {
                MotionSource::Record {
                    path,
                    format,
                    channel,
                } => {
                    let rec = match record_format(*format) {
                        Some(f) => records::read_record_as(path, f)?,
                        None => records::read_record(path)?,
                    };
                    let available = rec.components.len();
                    rec.components.into_iter().nth(*channel).ok_or_else(|| {
                        TruthError::NoSuchChannel {
                            path: path.display().to_string(),
                            channel: *channel,
                            available,
                        }
                    })?
                }
                MotionSource::Synthetic(spec) => synthetic_component(scene, spec, axis),
            });
            target_peak_g[axis] = c.pia.map(|a| a / STANDARD_GRAVITY);
        }
        let options = InputOptions {
            dt_s: RECOMMENDED_STEP,
            // The pre-event padding must cover the reference frames before shaking.
            pad_s: InputOptions::default().pad_s.max(scene.pre_event_s + 1.0),
            target_peak_g,
            stroke_limit_m: scene.ground_motion.stroke_limit_m,
            ..InputOptions::default()
        };
        let table = input::table_motion(
            [comps[0].as_ref(), comps[1].as_ref(), comps[2].as_ref()],
            &options,
        )
        .map_err(|source| TruthError::Input {
            scene: name.clone(),
            error: source,
        })?;
        let kinematics = super::building::TableMotion::new(
            table.dt_s,
            table.disp.clone(),
            table.vel.clone(),
            table.acc.clone(),
        )
        .map_err(|source| TruthError::Building {
            scene: name.clone(),
            error: source,
        })?;
        let building =
            Building::new(building_params(scene)).map_err(|source| TruthError::Building {
                scene: name.clone(),
                error: source,
            })?;
        let response = building
            .simulate(&kinematics, &NewmarkOptions::default())
            .map_err(|source| TruthError::Building {
                scene: name.clone(),
                error: source,
            })?;
        let drift = HoverDrift::new(
            drift_params(scene),
            random::key(scene.seed, &scene.uav.drift.seed_stream, &[]),
        )
        .map_err(|source| TruthError::Drift {
            scene: name.clone(),
            error: source,
        })?;
        let time_offset_s = table.record_start_s - scene.pre_event_s;
        // Accelerometers: one shared rate; per-channel noise, bias, gain and clip from the scene.
        let rate = scene
            .accelerometers
            .first()
            .map(|a| a.sample_rate_hz)
            .unwrap_or(256.0);
        let sensors: Vec<accelerometer::Accelerometer> = scene
            .accelerometers
            .iter()
            .map(|a| accelerometer::Accelerometer {
                channel: a.channel.clone(),
                position: a.position_in_world,
                axis: {
                    let mut v = Vector3::zeros();
                    v[a.axis.index()] = 1.0;
                    v
                },
                bias: Some(a.bias),
                gain_error: Some(a.gain_error),
            })
            .collect();
        let mut accelerometers = AccelerometerRecord {
            sample_rate: rate,
            start_time: 0.0,
            channels: Vec::new(),
        };
        let samples = (record_span_s(scene) * rate).floor() as usize + 1;
        let source = SceneTimeRoof {
            response: &response,
            offset: time_offset_s,
        };
        // Sensors differ in noise density and clip level: record each with its own parameters,
        // keyed by its index in the scene so that every channel has its own noise stream.
        for (i, (sensor, a)) in sensors.iter().zip(&scene.accelerometers).enumerate() {
            let params = SensorParams {
                sample_rate: rate,
                start_time: 0.0,
                noise_density_ug: a.noise_density / (1e-6 * STANDARD_GRAVITY),
                bias_sd: 0.0,
                gain_error_sd: 0.0,
                range: a.clip,
                gravity: true,
            };
            let seed = random::key(scene.seed, "accelerometers", &[i as u64]);
            let mut rec = accelerometer::record(
                std::slice::from_ref(sensor),
                &source,
                &params,
                samples,
                seed,
            )
            .map_err(|source| TruthError::Accelerometer {
                scene: name.clone(),
                error: source,
            })?;
            accelerometers.channels.append(&mut rec.channels);
        }
        Ok(Truth {
            scene: scene.clone(),
            table,
            building,
            response,
            drift,
            accelerometers,
            time_offset_s,
        })
    }

    /// Motion time (the table's and building's time base) of scene time `t`.
    pub fn motion_time(&self, t: f64) -> f64 {
        t + self.time_offset_s
    }

    /// Exposure start of frame `k`, scene time, s.
    pub fn frame_start(&self, k: usize) -> f64 {
        let c = &self.scene.camera;
        c.start_time_s + k as f64 / c.frame_rate_hz
    }

    /// The rolling-shutter readout in effect, s: `camera.rolling_shutter_readout_s`, or 0 when
    /// the scene turns the rolling shutter off (`render.rolling_shutter = false`), as the
    /// renderer does.
    pub fn readout_s(&self) -> f64 {
        if self.scene.render.rolling_shutter {
            self.scene.camera.rolling_shutter_readout_s
        } else {
            0.0
        }
    }

    /// The middle of the exposure of pixel row `row` (pixel-centre coordinate) of frame `k`.
    pub fn row_time(&self, k: usize, row: f64) -> f64 {
        let c = &self.scene.camera;
        let h = f64::from(c.camera.height);
        self.frame_start(k) + row.clamp(0.0, h - 1.0) * self.readout_s() / h + 0.5 * c.exposure_s
    }

    /// The camera pose at scene time `t`.
    pub fn camera_from_world(&self, t: f64) -> Pose {
        self.drift.camera_from_world(t)
    }

    /// The roof's rigid motion at scene time `t`: maps a roof point's rest position to its
    /// position at `t` (includes the table's motion).
    pub fn world_from_roof_rest(&self, t: f64) -> Pose {
        self.response.roof_pose(self.motion_time(t))
    }

    /// Where a point of target `index` (rest position, world) is at scene time `t`.
    pub fn target_point(&self, index: usize, rest: &Point3, t: f64) -> Point3 {
        match self.scene.targets[index].mount {
            Mount::Roof => self.world_from_roof_rest(t).transform_point(rest),
            Mount::Ground | Mount::Tower => *rest,
        }
    }

    /// The truth of target `index` in frame `k`, at the instant its centre was exposed.
    pub fn target_in_frame(&self, index: usize, k: usize) -> TargetTruth {
        let target = &self.scene.targets[index];
        let cam = &self.scene.camera.camera;
        let rest = target.centre_in_world;
        let mut row = f64::from(cam.height) / 2.0;
        let mut t = self.row_time(k, row);
        for _ in 0..2 {
            let p = self.target_point(index, &rest, t);
            if let Ok(px) = cam.project_world(&self.camera_from_world(t), &p) {
                row = px.y;
            }
            t = self.row_time(k, row);
        }
        let centre = self.target_point(index, &rest, t);
        let pixel = cam
            .project_world(&self.camera_from_world(t), &centre)
            .unwrap_or(Point2::new(f64::NAN, f64::NAN));
        TargetTruth {
            time_s: t,
            centre_in_world: centre,
            displacement: centre - rest,
            pixel,
        }
    }

    /// Peak absolute (total, table included) roof acceleration (world X, Y) at the plan centre
    /// over the test, sampled at 256 Hz as the article's MEMS sensors, in g: Table 2's first
    /// columns.
    pub fn peak_roof_acceleration_g(&self) -> [f64; 2] {
        let c = self.roof_centre();
        let n = (record_span_s(&self.scene) * 256.0) as usize;
        let mut peak = [0.0f64; 2];
        for i in 0..=n {
            let a = self
                .response
                .acceleration(&c, i as f64 / 256.0 + self.time_offset_s);
            peak[0] = peak[0].max(a.x.abs());
            peak[1] = peak[1].max(a.y.abs());
        }
        peak.map(|a| a / STANDARD_GRAVITY)
    }

    /// The roof's plan centre at rest, world.
    fn roof_centre(&self) -> Point3 {
        Point3::new(
            self.scene.building.centre_m[0],
            self.scene.building.centre_m[1],
            self.scene.building.roof_z(),
        )
    }

    /// Peak absolute roof displacement (world X, Y) at the plan centre over the test, m.
    pub fn peak_roof_displacement(&self) -> [f64; 2] {
        let c = self.roof_centre();
        let n = (record_span_s(&self.scene) * 256.0) as usize;
        let mut peak = [0.0f64; 2];
        for i in 0..=n {
            let t = i as f64 / 256.0;
            let d = self.world_from_roof_rest(t).transform_point(&c) - c;
            peak[0] = peak[0].max(d.x.abs());
            peak[1] = peak[1].max(d.y.abs());
        }
        peak
    }
}

/// The span of the test the accelerometers record, s of scene time from 0: up to the end of the
/// recording, `camera.start_time_s + duration_s`. A clip that starts late in the test
/// (`camera.start_time_s > 0`) is recorded from the test's start, as the instrumentation records
/// the whole test, so that the §5.1.1 integration has the run-up it needs and covers every frame.
pub fn record_span_s(scene: &Scene) -> f64 {
    scene.camera.start_time_s.max(0.0) + scene.duration_s
}

/// Where `simulate --truth-only` writes, inside the output folder.
pub const TRUTH_DIR: &str = "truth";

/// Writes the truth of every frame and the accelerometer records as CSV (through the one
/// quoting [`CsvWriter`]), with a JSON summary and `provenance.json` ([`truth_provenance`]),
/// into `dir` (which must exist). `progress` is called once per frame written.
pub fn write_truth(
    truth: &Truth,
    dir: &Path,
    frames: std::ops::Range<usize>,
    mut progress: impl FnMut(),
) -> std::io::Result<()> {
    let scene = &truth.scene;
    let mut targets = CsvWriter::create(&dir.join("targets.csv"))?;
    targets.header(&[
        "frame", "time_s", "target", "mount", "x_m", "y_m", "z_m", "dx_m", "dy_m", "dz_m", "u_px",
        "v_px",
    ])?;
    let mut camera = CsvWriter::create(&dir.join("camera.csv"))?;
    camera.header(&[
        "frame",
        "time_s",
        "rx",
        "ry",
        "rz",
        "tx_m",
        "ty_m",
        "tz_m",
        "centre_x_m",
        "centre_y_m",
        "centre_z_m",
    ])?;
    let mut table = CsvWriter::create(&dir.join("table.csv"))?;
    table.header(&["frame", "time_s", "x_m", "y_m", "z_m"])?;
    let h = f64::from(scene.camera.camera.height);
    for k in frames.clone() {
        for (i, t) in scene.targets.iter().enumerate() {
            let tt = truth.target_in_frame(i, k);
            let (c, d) = (tt.centre_in_world, tt.displacement);
            targets.row(&[
                format_args!("{k}"),
                format_args!("{:.6}", tt.time_s),
                format_args!("{}", t.id),
                format_args!("{}", t.mount.name()),
                format_args!("{:.6}", c.x),
                format_args!("{:.6}", c.y),
                format_args!("{:.6}", c.z),
                format_args!("{:.9}", d.x),
                format_args!("{:.9}", d.y),
                format_args!("{:.9}", d.z),
                format_args!("{:.6}", tt.pixel.x),
                format_args!("{:.6}", tt.pixel.y),
            ])?;
        }
        let tc = truth.row_time(k, (h - 1.0) / 2.0);
        let pose = truth.camera_from_world(tc);
        let r = pose.axis_angle();
        let c = pose.centre();
        let tr = pose.translation;
        camera.row(&[
            format_args!("{k}"),
            format_args!("{tc:.6}"),
            format_args!("{:.12}", r.x),
            format_args!("{:.12}", r.y),
            format_args!("{:.12}", r.z),
            format_args!("{:.6}", tr.x),
            format_args!("{:.6}", tr.y),
            format_args!("{:.6}", tr.z),
            format_args!("{:.6}", c.x),
            format_args!("{:.6}", c.y),
            format_args!("{:.6}", c.z),
        ])?;
        let s = truth.table.at(truth.motion_time(tc));
        table.row(&[
            format_args!("{k}"),
            format_args!("{tc:.6}"),
            format_args!("{:.9}", s.disp[0]),
            format_args!("{:.9}", s.disp[1]),
            format_args!("{:.9}", s.disp[2]),
        ])?;
        progress();
    }
    targets.flush()?;
    camera.flush()?;
    table.flush()?;
    // Accelerometers at their own rate.
    let acc = &truth.accelerometers;
    let mut f = CsvWriter::create(&dir.join("accelerometers.csv"))?;
    f.field("time_s")?;
    for c in &acc.channels {
        f.field(format_args!("{}_m_s2", c.channel))?;
    }
    f.end()?;
    let n = acc.channels.first().map(|c| c.samples.len()).unwrap_or(0);
    for i in 0..n {
        f.field(format_args!(
            "{:.6}",
            acc.start_time + i as f64 / acc.sample_rate
        ))?;
        for c in &acc.channels {
            f.field(format_args!("{:.9}", c.samples[i]))?;
        }
        f.end()?;
    }
    f.flush()?;
    #[derive(Serialize)]
    struct Channel<'a> {
        channel: &'a str,
        axis: &'a str,
        position_m: [f64; 3],
        region: u32,
        bias_m_s2: f64,
        gain: f64,
        clipped_samples: usize,
    }
    /// One target as the validator needs it (per-pattern statistics, Figure 16).
    #[derive(Serialize)]
    struct TargetInfo<'a> {
        id: &'a str,
        /// The preset name (`1`, `3_R`, ...) or `None` for an inline pattern.
        #[serde(rename = "type")]
        preset: Option<&'static str>,
        /// `Type 3_R`, `checkerboard 2x2 black/white`, ...
        label: String,
        /// `checkerboard` or `rings`.
        pattern: &'static str,
        mount: &'static str,
        region: Option<u32>,
        /// Checkerboards: the tile side D, m.
        tile_m: Option<f64>,
        /// Checkerboards: true when the dark tiles are black (luminance below 0.1) and the light
        /// ones white (above 0.5): the article's "black-and-white" boards of Figure 16.
        black_and_white: bool,
        /// Rings: the outer circle's diameter, m.
        ring_outer_diameter_m: Option<f64>,
        /// Outer size of the whole target, m.
        outer_size_m: [f64; 2],
        /// The pattern's feature size (a checkerboard's tile side, a ring target's narrowest
        /// band), m, and in pixels as the nominal camera sees it (the feature over the ground
        /// sampling distance at the target; `None` outside the nominal view): the axis of a
        /// target-design study.
        feature_m: f64,
        feature_px: Option<f64>,
        position_m: [f64; 3],
    }
    #[derive(Serialize)]
    struct ComparisonInfo<'a> {
        region: u32,
        x: &'a str,
        y: &'a str,
    }
    #[derive(Serialize)]
    struct Summary<'a> {
        tool: &'a str,
        version: &'a str,
        scene: String,
        name: &'a str,
        description: &'a str,
        seed: u64,
        duration_s: f64,
        start_time_s: f64,
        frames: [usize; 2],
        frame_rate_hz: f64,
        exposure_s: f64,
        rolling_shutter_readout_s: f64,
        pre_event_s: f64,
        accelerometer_rate_hz: f64,
        peak_stroke_m: [f64; 3],
        table_highpass_hz: [f64; 3],
        peak_input_acceleration_g: [f64; 3],
        peak_roof_displacement_m: [f64; 2],
        peak_roof_acceleration_g: [f64; 2],
        drift_max_excursion: [f64; 6],
        periods_s: Vec<f64>,
        channels: Vec<Channel<'a>>,
        targets: Vec<TargetInfo<'a>>,
        comparison: Vec<ComparisonInfo<'a>>,
    }
    use crate::scene::Pattern;
    let targets_info = scene
        .targets
        .iter()
        .map(|t| {
            let (pattern, tile_m, bw, ring) = match &t.pattern {
                Pattern::Checkerboard(c) => (
                    "checkerboard",
                    Some(c.tile_m),
                    c.dark.luminance() < 0.1 && c.light.luminance() > 0.5,
                    None,
                ),
                Pattern::Rings(r) => (
                    "rings",
                    None,
                    false,
                    r.edges.first().map(|e| 2.0 * e.radius_m),
                ),
            };
            TargetInfo {
                id: &t.id,
                preset: t.preset.map(|p| p.name()),
                label: t.type_label(),
                pattern,
                mount: t.mount.name(),
                region: t.region,
                tile_m,
                black_and_white: bw,
                ring_outer_diameter_m: ring,
                outer_size_m: t.pattern.outer_size_m(),
                feature_m: t.pattern.feature_size_m(),
                feature_px: scene
                    .target_view(t)
                    .map(|v| t.pattern.feature_size_m() / v.gsd_m_per_px)
                    .filter(|px| px.is_finite()),
                position_m: [
                    t.centre_in_world.x,
                    t.centre_in_world.y,
                    t.centre_in_world.z,
                ],
            }
        })
        .collect();
    let summary = Summary {
        tool: "shaketrack",
        version: crate::VERSION,
        scene: scene.file.display().to_string(),
        name: &scene.name,
        description: &scene.ground_motion.description,
        seed: scene.seed,
        duration_s: scene.duration_s,
        start_time_s: scene.camera.start_time_s,
        frames: [frames.start, frames.end],
        frame_rate_hz: scene.camera.frame_rate_hz,
        exposure_s: scene.camera.exposure_s,
        rolling_shutter_readout_s: truth.readout_s(),
        pre_event_s: scene.pre_event_s,
        accelerometer_rate_hz: acc.sample_rate,
        peak_stroke_m: truth.table.peak_stroke_m,
        table_highpass_hz: truth.table.highpass_hz,
        peak_input_acceleration_g: truth.table.peak_acc_m_s2.map(|a| a / STANDARD_GRAVITY),
        peak_roof_displacement_m: truth.peak_roof_displacement(),
        peak_roof_acceleration_g: truth.peak_roof_acceleration_g(),
        drift_max_excursion: truth.drift.max_excursion(),
        periods_s: truth
            .building
            .modes
            .periods
            .iter()
            .take(6)
            .copied()
            .collect(),
        channels: acc
            .channels
            .iter()
            .zip(&scene.accelerometers)
            .map(|(c, a)| Channel {
                channel: &c.channel,
                axis: match a.axis {
                    Axis::X => "x",
                    Axis::Y => "y",
                    Axis::Z => "z",
                },
                position_m: [
                    a.position_in_world.x,
                    a.position_in_world.y,
                    a.position_in_world.z,
                ],
                region: a.region,
                bias_m_s2: c.bias,
                gain: c.gain,
                clipped_samples: c.clipped,
            })
            .collect(),
        targets: targets_info,
        comparison: scene
            .ground_motion
            .comparison
            .iter()
            .map(|c| ComparisonInfo {
                region: c.region,
                x: &c.x,
                y: &c.y,
            })
            .collect(),
    };
    std::fs::write(
        dir.join("truth.json"),
        serde_json::to_string_pretty(&summary).expect("serialisable") + "\n",
    )?;
    truth_provenance(scene, frames).write(dir)
}

/// What a truth of `scene` over `frames` belongs to (its `provenance.json`): the scene's digest
/// and seed, the frame rate, the frames and the target ids, stationary and moving.
pub fn truth_provenance(scene: &Scene, frames: std::ops::Range<usize>) -> Provenance {
    let ids = |roof: bool| {
        scene
            .targets
            .iter()
            .filter(|t| (t.mount == Mount::Roof) == roof)
            .map(|t| t.id.clone())
            .collect()
    };
    Provenance {
        tool: "shaketrack".into(),
        version: crate::VERSION.into(),
        kind: "truth".into(),
        scene_digest: Some(scene.digest.clone()),
        seed: Some(scene.seed),
        frame_rate_hz: scene.camera.frame_rate_hz,
        frames: [frames.start, frames.end],
        stationary: ids(false),
        moving: ids(true),
    }
}
