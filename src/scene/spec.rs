//! The scene file schema: what a TOML scene file may say, parsed with serde (unknown keys are
//! errors). Every field is documented in `scenes/README.md`; the defaults are the article's.
//!
//! Sections whose values are used as they are (drift, building, render, survey, output) are
//! the plain parameter structs the simulator reads, deserialised directly; sections that the
//! build step turns into other types (camera, targets, accelerometers, ground motion) have a
//! spec type here with [`Spanned`] values so that errors can name their line.

use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::targets::{Mount, Pattern, Reflectance};
use crate::geometry::{Distortion, PhysicalCamera};

/// The whole file: a scene, or a layout that scenes extend.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Path of a base file (relative to this one) whose keys this file overrides or adds to.
    /// Resolved before deserialisation; kept here so the key is known.
    #[serde(default)]
    pub extends: Option<Spanned<String>>,
    /// Scene name (default: the file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Seed of every random stream (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Length of the simulated recording, seconds (default 60).
    #[serde(default = "default_duration")]
    pub duration_s: Spanned<f64>,
    /// Reference frames before the shaking starts, seconds (article: 5-10 s; default 8).
    #[serde(default = "default_pre_event")]
    pub pre_event_s: Spanned<f64>,
    /// The video camera.
    #[serde(default)]
    pub camera: Option<Spanned<CameraSpec>>,
    /// The hovering UAV.
    #[serde(default)]
    pub uav: UavSpec,
    /// The building specimen.
    #[serde(default)]
    pub building: Option<Spanned<BuildingParams>>,
    /// Safety towers.
    #[serde(default)]
    pub towers: Vec<Spanned<TowerSpec>>,
    /// Reference targets.
    #[serde(default)]
    pub targets: Vec<Spanned<TargetSpec>>,
    /// Roof regions.
    #[serde(default)]
    pub regions: Vec<Spanned<RegionSpec>>,
    /// Roof accelerometers.
    #[serde(default)]
    pub accelerometers: Vec<Spanned<AccelerometerSpec>>,
    /// Ground motion.
    #[serde(default)]
    pub ground_motion: Option<Spanned<GroundMotionSpec>>,
    /// Renderer settings.
    #[serde(default)]
    pub render: Option<Spanned<RenderParams>>,
    /// Perturbations of the survey file handed to the analysis.
    #[serde(default)]
    pub survey: Option<Spanned<SurveyParams>>,
    /// What to write.
    #[serde(default)]
    pub output: Option<Spanned<OutputParams>>,
}

fn default_duration() -> Spanned<f64> {
    Spanned::new(0..0, 60.0)
}

fn default_pre_event() -> Spanned<f64> {
    Spanned::new(0..0, 8.0)
}

/// Pixel intrinsics, when the camera is given as a calibration instead of a data sheet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsSpec {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels (OpenCV: pixel centres at integers).
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Skew, pixels (default 0).
    #[serde(default)]
    pub skew: f64,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
}

/// `[camera]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Data-sheet description (default: DJI Zenmuse P1, 35 mm lens, 3840 x 2160).
    #[serde(default)]
    pub physical: Option<Spanned<PhysicalCamera>>,
    /// Pixel intrinsics instead of `physical`.
    #[serde(default)]
    pub intrinsics: Option<Spanned<IntrinsicsSpec>>,
    /// OpenCV distortion coefficients `k1 k2 p1 p2 k3 [k4 k5 k6]` (default none).
    #[serde(default)]
    pub distortion: Distortion,
    /// Frame rate, Hz (default 59.94).
    #[serde(default = "default_frame_rate")]
    pub frame_rate_hz: f64,
    /// Exposure time per frame, seconds (default 1/1000).
    #[serde(default = "default_exposure")]
    pub exposure_s: f64,
    /// Rolling-shutter readout time, top row to bottom row, seconds (default 0.010; 0 = global).
    #[serde(default = "default_readout")]
    pub rolling_shutter_readout_s: f64,
    /// Time of the start of frame 0's exposure on the scene clock, seconds (default 0).
    #[serde(default)]
    pub start_time_s: f64,
}

fn default_frame_rate() -> f64 {
    59.94
}

fn default_exposure() -> f64 {
    1.0 / 1000.0
}

fn default_readout() -> f64 {
    0.010
}

/// `[uav]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavSpec {
    /// Hover point of the camera centre in the world, metres (default (0, 0, 55): 55 m above
    /// the platen centre, 34.27 m above the roof).
    #[serde(default)]
    pub hover_point_m: Option<Spanned<[f64; 3]>>,
    /// Yaw of the camera about world Z, degrees, counter-clockwise seen from above; 0 puts image
    /// x along world X (east) and image up along world Y (north) (default 0).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Gimbal tilt away from nadir about the image x axis, degrees (default 0: nadir).
    #[serde(default)]
    pub pitch_deg: f64,
    /// Gimbal roll about the image y axis, degrees (default 0).
    #[serde(default)]
    pub roll_deg: f64,
    /// Hover drift and attitude jitter.
    #[serde(default)]
    pub drift: DriftParams,
}

/// `[uav.drift]`: how the hovering UAV wanders (the article: under 0.2 m horizontally and 0.1 m
/// vertically over a test, Figure 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriftParams {
    /// RMS of each horizontal position component about the hover point, metres (default 0.025:
    /// over 200 seeds of 60 s the worst excursion stays under the article's 0.2 m).
    pub horizontal_rms_m: f64,
    /// RMS of the vertical position about the hover point, metres (default 0.012; worst
    /// excursion under 0.1 m).
    pub vertical_rms_m: f64,
    /// Frequency band of the position wander, Hz (default [0.01, 0.25]: the slow position hold
    /// of a hovering multirotor).
    pub band_hz: [f64; 2],
    /// RMS of the gimbal attitude jitter about each camera axis, degrees (0.01-0.05; default 0.03).
    pub attitude_rms_deg: f64,
    /// Frequency band of the attitude jitter, Hz (default [0.2, 3]).
    pub attitude_band_hz: [f64; 2],
    /// Amplitude spectrum exponent of both: amplitude ∝ f^(−exponent) (default 0.5).
    pub spectral_exponent: f64,
    /// Random-phase sinusoids per axis (default 24).
    pub components: usize,
    /// Name of the random stream (default "uav-drift").
    pub seed_stream: String,
}

impl Default for DriftParams {
    fn default() -> DriftParams {
        DriftParams {
            horizontal_rms_m: 0.025,
            vertical_rms_m: 0.012,
            band_hz: [0.01, 0.25],
            attitude_rms_deg: 0.03,
            attitude_band_hz: [0.2, 3.0],
            spectral_exponent: 0.5,
            components: 24,
            seed_stream: "uav-drift".into(),
        }
    }
}

/// How damping enters the building model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DampingModel {
    /// Rayleigh damping `C = a M + b K`, fitted to the ratio at the first two periods.
    Rayleigh,
    /// The same ratio in every mode.
    Modal,
}

/// The three fundamental periods the article measured from the FRF (§2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Periods {
    /// First X-flexural period, seconds (1.14).
    pub x: f64,
    /// First Y-flexural period, seconds (0.95).
    pub y: f64,
    /// First torsional period, seconds (0.71).
    pub torsion: f64,
}

/// `[building]`: the 6-storey mass-timber specimen of NHERI Converging Design Phase II.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildingParams {
    /// Height of the roof above the platen top, metres (20.73).
    pub height_m: f64,
    /// Plan dimensions along world X and Y, metres (10.52 x 10.46).
    pub plan_m: [f64; 2],
    /// Centre of the plan in the world, metres (default (0, 0): centred on the platen).
    pub centre_m: [f64; 2],
    /// Number of storeys (6).
    pub storeys: u32,
    /// Height Z0 of the roof plane the moving targets lie on, metres (default: `height_m`).
    pub roof_z_m: Option<f64>,
    /// Fundamental periods, seconds.
    pub periods_s: Periods,
    /// Damping ratio of every mode used (default 0.03).
    pub damping_ratio: f64,
    /// Damping model (default rayleigh).
    pub damping_model: DampingModel,
    /// Mass of each floor, kg (default 60 t, about 0.55 t/m² of the 110 m² plan: mass-timber
    /// floor panels, glulam frame, rocking walls and non-structural mass; the article gives none).
    pub floor_mass_kg: f64,
    /// Centre of stiffness minus centre of mass in plan, metres (x, y; default (0.26, 0.21),
    /// about 2.5 % and 2 % of the plan), which couples translation and torsion.
    pub eccentricity_m: [f64; 2],
    /// Fraction of the roof drift that is rigid rocking about the base (default 0.25): roof tilts
    /// `φ_y = f u_x / H`, `φ_x = −f u_y / H`, so the roof plane is not exactly horizontal. 0 turns
    /// tilt and uplift off.
    pub rocking_fraction: f64,
    /// Roof uplift per radian of rocking, metres (default 1.5, half a rocking-wall panel: about
    /// 3 mm of uplift for a 17 cm roof drift).
    pub uplift_lever_m: f64,
}

impl Default for BuildingParams {
    fn default() -> BuildingParams {
        BuildingParams {
            height_m: 20.73,
            plan_m: [10.52, 10.46],
            centre_m: [0.0, 0.0],
            storeys: 6,
            roof_z_m: None,
            periods_s: Periods {
                x: 1.14,
                y: 0.95,
                torsion: 0.71,
            },
            damping_ratio: 0.03,
            damping_model: DampingModel::Rayleigh,
            floor_mass_kg: 60.0e3,
            eccentricity_m: [0.26, 0.21],
            rocking_fraction: 0.25,
            uplift_lever_m: 1.5,
        }
    }
}

impl BuildingParams {
    /// The roof plane height Z0.
    pub fn roof_z(&self) -> f64 {
        self.roof_z_m.unwrap_or(self.height_m)
    }
}

/// `[[towers]]`: a safety tower whose top carries a stationary target.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TowerSpec {
    /// Identifier, referred to by tower targets.
    pub id: Spanned<String>,
    /// Centre of the tower in plan, metres.
    pub position_m: [f64; 2],
    /// Height of the tower top above the platen-top datum, metres.
    pub height_m: f64,
    /// Size of the top platform along its local x and y, metres (default 1.2 x 1.2).
    #[serde(default = "default_tower_top")]
    pub top_size_m: [f64; 2],
    /// Rotation of the tower about world Z, degrees (default 0).
    #[serde(default)]
    pub yaw_deg: f64,
}

fn default_tower_top() -> [f64; 2] {
    [1.2, 1.2]
}

/// `[[targets]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Unique identifier.
    pub id: Spanned<String>,
    /// A preset name of Table 4 (`A`, `B`, `C`, `1`, `2`, `3`, `3_R`, `3_M`, `3_S`, `4`).
    #[serde(default, rename = "type")]
    pub kind: Option<Spanned<String>>,
    /// An inline parametric pattern instead of `type`.
    #[serde(default)]
    pub pattern: Option<Spanned<Pattern>>,
    /// Where it is fixed: ground, tower or roof.
    pub mount: Spanned<Mount>,
    /// For tower targets: the tower's id (default: the tower whose top contains the position).
    #[serde(default)]
    pub tower: Option<Spanned<String>>,
    /// Centre in plan (world X, Y in the reference state), metres; Z comes from the mount.
    pub position_m: Spanned<[f64; 2]>,
    /// For ground targets: the ground height at the target, metres (default 0, the platen top).
    #[serde(default)]
    pub ground_z_m: Option<Spanned<f64>>,
    /// Rotation of the target's local frame about world Z, degrees (default 0).
    #[serde(default)]
    pub yaw_deg: f64,
    /// For roof targets: the roof region (default: the region containing the position).
    #[serde(default)]
    pub region: Option<Spanned<u32>>,
}

/// `[[regions]]`: a rectangle of the roof plan (world X, Y in the reference state).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    /// Region number (the article's 1-5).
    pub id: Spanned<u32>,
    /// Extent along world X, metres: [min, max].
    pub x_m: [f64; 2],
    /// Extent along world Y, metres: [min, max].
    pub y_m: [f64; 2],
    /// What the region is (free text, e.g. "north-east corner").
    #[serde(default)]
    pub description: String,
}

/// A measurement axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// World X (the table's long axis, east).
    X,
    /// World Y (north).
    Y,
    /// World Z (up).
    Z,
}

impl Axis {
    /// Index 0, 1, 2.
    pub fn index(&self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// `x`, `y` or `z`.
    pub fn name(&self) -> &'static str {
        ["x", "y", "z"][self.index()]
    }
}

/// `[[accelerometers]]`: a uniaxial MEMS accelerometer on the roof.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelerometerSpec {
    /// Channel name (Table 5: C048, C050, 121, 122, S433, 702, S436, C047, 127, 123, 124).
    pub channel: Spanned<String>,
    /// Position in the roof plan (world X, Y in the reference state), metres.
    pub position_m: Spanned<[f64; 2]>,
    /// Sensing axis.
    pub axis: Axis,
    /// Roof region (default: the region containing the position).
    #[serde(default)]
    pub region: Option<Spanned<u32>>,
    /// Noise density, µg/√Hz (default 25).
    #[serde(default = "default_noise_density")]
    pub noise_density_ug_per_rthz: f64,
    /// Constant bias, g (default 0.002).
    #[serde(default = "default_bias")]
    pub bias_g: f64,
    /// Relative gain error (default 0.005: reads 0.5 % high).
    #[serde(default = "default_gain_error")]
    pub gain_error: f64,
    /// Clip level, g (default 4).
    #[serde(default = "default_clip")]
    pub clip_g: f64,
    /// Sampling rate, Hz (default 256, as every channel of the test).
    #[serde(default = "default_sample_rate")]
    pub sample_rate_hz: f64,
}

fn default_noise_density() -> f64 {
    25.0
}

fn default_bias() -> f64 {
    0.002
}

fn default_gain_error() -> f64 {
    0.005
}

fn default_clip() -> f64 {
    4.0
}

fn default_sample_rate() -> f64 {
    256.0
}

/// File formats of strong-motion records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RecordFormat {
    /// Guess from the extension and the header.
    #[default]
    Auto,
    /// PEER AT2 (1999 and NGA-West2).
    At2,
    /// CGS/CSMIP V2.
    V2,
    /// COSMOS V2 / V2c.
    Cosmos,
    /// K-NET / KiK-net ASCII.
    Knet,
    /// RENADIC V1 (Chile).
    Renadic,
    /// Two-column CSV `time_s,acc_g`.
    Csv,
}

/// A component taken from a record file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Path of the record, relative to the scene file that names it.
    pub path: String,
    /// File format (default auto).
    #[serde(default)]
    pub format: RecordFormat,
    /// Channel within a multi-channel file, 0-based in file order (default 0).
    #[serde(default)]
    pub channel: usize,
}

/// A component generated by Boore's (2003) stochastic point-source method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticSpec {
    /// Moment magnitude.
    pub magnitude: f64,
    /// Hypocentral distance, km.
    pub distance_km: f64,
    /// Brune stress drop, bar (default 100: with the README's other parameters it gives the
    /// 0.36 g median PGA of M6.7 at 12.8 km; 70 bar gives 0.26 g).
    #[serde(default = "default_stress_drop")]
    pub stress_drop_bar: f64,
    /// High-frequency decay κ0, seconds (default 0.04).
    #[serde(default = "default_kappa")]
    pub kappa_s: f64,
    /// Name of the random stream (default `ground-motion-<axis>`).
    #[serde(default)]
    pub seed_stream: Option<String>,
}

fn default_stress_drop() -> f64 {
    100.0
}

fn default_kappa() -> f64 {
    0.04
}

/// One axis of the table input: a record or a synthetic motion.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComponentSpec {
    /// From a record file.
    #[serde(default)]
    pub record: Option<RecordSpec>,
    /// Generated.
    #[serde(default)]
    pub synthetic: Option<SyntheticSpec>,
}

/// A value per table axis (the key that holds it gives the unit); an axis left out has none.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerAxis {
    /// Along X.
    #[serde(default)]
    pub x: Option<f64>,
    /// Along Y.
    #[serde(default)]
    pub y: Option<f64>,
    /// Along Z.
    #[serde(default)]
    pub z: Option<f64>,
}

/// One row of Table 5 for a test: which sensors are the truth for a region.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparisonSpec {
    /// Region number.
    pub region: Spanned<u32>,
    /// Channel compared with the X displacement.
    pub x: Spanned<String>,
    /// Channel compared with the Y displacement.
    pub y: Spanned<String>,
}

/// `[ground_motion]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundMotionSpec {
    /// Free-text description (event, station, test).
    #[serde(default)]
    pub description: String,
    /// Table input along X.
    #[serde(default)]
    pub x: Option<Spanned<ComponentSpec>>,
    /// Table input along Y.
    #[serde(default)]
    pub y: Option<Spanned<ComponentSpec>>,
    /// Table input along Z.
    #[serde(default)]
    pub z: Option<Spanned<ComponentSpec>>,
    /// Target peak input acceleration per axis, g (Table 1); each driven axis is scaled to it.
    #[serde(default)]
    pub pia_g: Option<Spanned<PerAxis>>,
    /// The table's stroke per axis, m: an axis whose scaled input would move the platen further
    /// is high-passed harder until it fits (`motion::input`, step 6). Unset axes are unlimited.
    #[serde(default)]
    pub stroke_limit_m: Option<Spanned<PerAxis>>,
    /// The comparison plan of Table 5 for this test.
    #[serde(default)]
    pub comparison: Vec<Spanned<ComparisonSpec>>,
}

/// Compression of the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Codec {
    /// None: frames as rendered (PNG frames exact; an MP4 is lossless RGB).
    None,
    /// Baseline JPEG's pixel path per frame at `jpeg_quality` (PNG frames carry it; an MP4 stores
    /// those pixels losslessly).
    Jpeg,
    /// What the UAV records: an MP4 is real H.264 at `h264_crf` (4:2:0); PNG frames and the
    /// renderer's lazy frames, which cannot run a video encoder per tile, carry the JPEG
    /// stand-in at `jpeg_quality` instead.
    H264,
}

/// Lens vignetting model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VignettingModel {
    /// No fall-off.
    None,
    /// Natural vignetting cos⁴θ of the off-axis angle.
    Cos4,
    /// `1 + a1 r² + a2 r⁴`, `r` = distance from the principal point over the half-diagonal
    /// (a residual after in-camera correction).
    Polynomial,
}

/// `[render]`: the renderer's switches and parameters, one for one with
/// [`crate::render::RenderOptions`] and the scene light and albedos of
/// [`crate::render::RenderScene`]; the defaults are the renderer's. Frame rate, exposure, start
/// time and readout come from `[camera]`, the seed from the top level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderParams {
    /// Side of the lazily rendered tiles, pixels, a multiple of 16 (default 16: a window renders
    /// its missing tiles as one region, so small tiles cost no extra margins).
    pub tile_size_px: u32,
    /// Integrate motion during the exposure (default true).
    pub motion_blur: bool,
    /// Most time samples across one exposure (default 4).
    pub temporal_samples: u32,
    /// Fewer time samples when the image moves less than this per sample during a frame's
    /// exposure, pixels (default 0.02).
    pub time_sample_step_px: f64,
    /// Expose rows at their own time, `camera.rolling_shutter_readout_s` apart from top to
    /// bottom (default true); false exposes every row at the frame's start, in the truth too.
    pub rolling_shutter: bool,
    /// Sub-pixel samples per side for pixels that straddle a surface silhouette (default 4).
    pub silhouette_subsamples: u32,
    /// Procedural textures (concrete, timber panels, tower decks) instead of each surface's mean
    /// albedo (default true).
    pub background_textures: bool,
    /// Vignetting model (default polynomial).
    pub vignetting: VignettingModel,
    /// Coefficient of r² of the polynomial vignetting (default -0.12: 12 % in the corners).
    pub vignetting_a1: f64,
    /// Coefficient of r⁴ of the polynomial vignetting (default 0).
    pub vignetting_a2: f64,
    /// Apply the optics' Gaussian PSF (default true).
    pub psf: bool,
    /// Aperture f-number for the diffraction term (default 5.6).
    pub f_number: f64,
    /// Wavelength of the diffraction term, metres (default 550e-9).
    pub wavelength_m: f64,
    /// Pixel pitch of the recorded frame, metres (default 35.9 mm / 3840, the P1's 4K video).
    pub pixel_pitch_m: f64,
    /// Residual defocus, aberrations and down-scaling blur, Gaussian σ in pixels (default 0.5;
    /// combined with diffraction σ = 0.42 λ N / pitch in quadrature).
    pub defocus_sigma_px: f64,
    /// Sub-pixels per pixel axis on which the PSF acts before pixel integration, 1-8
    /// (default 3; only with `psf`).
    pub spatial_samples: u32,
    /// Electrons at the saturation of a recorded pixel (default 20000).
    pub full_well_e: f64,
    /// Linear scene value that fills the well: 1.0 saturates a sun-lit albedo-1 surface, so a
    /// white (0.8) target reaches 80 % (default 1.0).
    pub exposure_scale: f64,
    /// Photon shot noise (default true).
    pub shot_noise: bool,
    /// Below this mean count shot noise is drawn from Poisson, above from its Gaussian
    /// approximation, electrons (default 64).
    pub poisson_below_e: f64,
    /// Read noise on (default true).
    pub read_noise: bool,
    /// Read noise, electrons RMS (default 3).
    pub read_noise_e: f64,
    /// Digital gain on the normalised signal before clipping (default 1).
    pub gain: f64,
    /// RGGB Bayer mosaic and bilinear demosaic at the recorded resolution (default false: the
    /// P1's 4K video is down-sampled from the 45 MP sensor, so its mosaic is below a 4K pixel).
    pub bayer: bool,
    /// sRGB transfer before 8-bit quantisation (default true; false: linear 8-bit).
    pub srgb: bool,
    /// Compression of the frames (default h264).
    pub codec: Codec,
    /// JPEG quality 1-100, also of the H.264 stand-in (default 95).
    pub jpeg_quality: u8,
    /// JPEG chroma subsampled 2 x 2 (4:2:0, as the P1's H.264) (default true).
    pub jpeg_chroma_420: bool,
    /// H.264 constant rate factor 0-51 of an MP4 (default 18).
    pub h264_crf: u8,
    /// Sun elevation above the horizon, degrees (default 50).
    pub sun_elevation_deg: f64,
    /// Sun azimuth, degrees clockwise from north (default 225: south-west).
    pub sun_azimuth_deg: f64,
    /// The building, the tower decks and the target pads cast the sun's shadows (default
    /// true).
    pub cast_shadows: bool,
    /// The sun's angular diameter, degrees: the width of the shadows' penumbra (default 0.533,
    /// the real sun's; 0: a point sun, hard shadows, as Mitsuba's directional emitter).
    pub sun_angular_diameter_deg: f64,
    /// Share of a horizontal surface's irradiance that is diffuse sky light (default 0.15).
    pub sky_fraction: f64,
    /// Relative change of the sky irradiance per metre along world X and Y (default
    /// [0.002, -0.001]).
    pub sky_gradient_per_m: [f64; 2],
    /// A moving soft-edged cloud shadow (default false).
    pub cloud_shadows: bool,
    /// Cloud shadow centre at t = 0, world X, Y, metres (default [-40, -10]).
    pub cloud_centre_m: [f64; 2],
    /// Cloud drift velocity, world X, Y, m/s (default [4, 1]).
    pub cloud_velocity_m_s: [f64; 2],
    /// Cloud shadow radius, metres (default 15).
    pub cloud_radius_m: f64,
    /// Width of the penumbra, metres (default 6).
    pub cloud_softness_m: f64,
    /// Fraction of the direct sun the cloud blocks, 0-1 (default 0.6).
    pub cloud_depth: f64,
    /// Mean albedo of the ground (concrete) around the table (default 0.20).
    pub ground_albedo: Reflectance,
    /// Mean albedo of the timber roof (default [0.42, 0.33, 0.22]).
    pub roof_albedo: Reflectance,
    /// Mean albedo of the tower tops (default 0.30).
    pub tower_albedo: Reflectance,
}

impl Default for RenderParams {
    fn default() -> RenderParams {
        RenderParams {
            tile_size_px: 16,
            motion_blur: true,
            temporal_samples: 4,
            time_sample_step_px: 0.02,
            rolling_shutter: true,
            silhouette_subsamples: 4,
            background_textures: true,
            vignetting: VignettingModel::Polynomial,
            vignetting_a1: -0.12,
            vignetting_a2: 0.0,
            psf: true,
            f_number: 5.6,
            wavelength_m: 550e-9,
            pixel_pitch_m: 35.9e-3 / 3840.0,
            defocus_sigma_px: 0.5,
            spatial_samples: 3,
            full_well_e: 20_000.0,
            exposure_scale: 1.0,
            shot_noise: true,
            poisson_below_e: 64.0,
            read_noise: true,
            read_noise_e: 3.0,
            gain: 1.0,
            bayer: false,
            srgb: true,
            codec: Codec::H264,
            jpeg_quality: 95,
            jpeg_chroma_420: true,
            h264_crf: 18,
            sun_elevation_deg: 50.0,
            sun_azimuth_deg: 225.0,
            cast_shadows: true,
            sun_angular_diameter_deg: 2.0 * crate::render::SUN_ANGULAR_RADIUS_DEG,
            sky_fraction: 0.15,
            sky_gradient_per_m: [0.002, -0.001],
            cloud_shadows: false,
            cloud_centre_m: [-40.0, -10.0],
            cloud_velocity_m_s: [4.0, 1.0],
            cloud_radius_m: 15.0,
            cloud_softness_m: 6.0,
            cloud_depth: 0.6,
            ground_albedo: Reflectance::grey(0.20),
            roof_albedo: Reflectance([0.42, 0.33, 0.22]),
            tower_albedo: Reflectance::grey(0.30),
        }
    }
}

/// `[survey]`: how the survey file handed to the analysis differs from the truth, as a real
/// user's would (calibration from self-calibration, target coordinates from a point cloud).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurveyParams {
    /// Apply the perturbations (false: hand over the exact values; default true).
    pub perturb: bool,
    /// Standard deviation of the relative focal-length error (fx and fy together) (default 0.0005).
    pub fx_rel_sigma: f64,
    /// Standard deviation of the principal point error in x, pixels (default 1.0).
    pub cx_sigma_px: f64,
    /// Standard deviation of the principal point error in y, pixels (default 1.0).
    pub cy_sigma_px: f64,
    /// Standard deviation of the k1 error (default 0.001).
    pub k1_sigma: f64,
    /// Standard deviation of each surveyed coordinate of a stationary target, metres
    /// (default 0.003: half the 6 mm point-cloud spacing).
    pub target_sigma_m: f64,
    /// Side of the initial region of interest around each target, pixels (default 51).
    pub roi_size_px: u32,
    /// Standard deviation of the hand-placed ROI centre, pixels per axis (default 3).
    pub roi_sigma_px: f64,
    /// Name of the random stream (default "survey").
    pub seed_stream: String,
}

impl Default for SurveyParams {
    fn default() -> SurveyParams {
        SurveyParams {
            perturb: true,
            fx_rel_sigma: 0.0005,
            cx_sigma_px: 1.0,
            cy_sigma_px: 1.0,
            k1_sigma: 0.001,
            target_sigma_m: 0.003,
            roi_size_px: 51,
            roi_sigma_px: 3.0,
            seed_stream: "survey".into(),
        }
    }
}

/// How frames are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FramesFormat {
    /// One 8-bit sRGB PNG per frame.
    Png,
    /// One H.264 MP4 (needs ffmpeg).
    Mp4,
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// Output folder, relative to the working directory (default `out/<scene name>`).
    pub directory: Option<String>,
    /// Frames format (default png).
    pub frames: FramesFormat,
    /// Write the frames (default true).
    pub write_frames: bool,
    /// Write the exact truth: target and camera trajectories (default true).
    pub write_truth: bool,
    /// Write the accelerometer records (default true).
    pub write_accelerometers: bool,
    /// Write the survey file a real user would have (default true).
    pub write_survey: bool,
    /// Write every n-th frame only (default 1).
    pub frame_stride: u32,
}

impl OutputParams {
    /// The output folder: `directory`, or `out/<scene name>` with the name made file-safe.
    pub fn directory_for(&self, scene_name: &str) -> std::path::PathBuf {
        match &self.directory {
            Some(d) => d.into(),
            None => {
                let safe: String = scene_name
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                std::path::Path::new("out").join(safe)
            }
        }
    }
}

impl Default for OutputParams {
    fn default() -> OutputParams {
        OutputParams {
            directory: None,
            frames: FramesFormat::Png,
            write_frames: true,
            write_truth: true,
            write_accelerometers: true,
            write_survey: true,
            frame_stride: 1,
        }
    }
}
