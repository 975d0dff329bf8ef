//! The UAV camera's hover drift: a smooth 6-DoF trajectory around a hover point.
//!
//! Translation and attitude jitter are each, per axis, a sum of sinusoids with random phases and
//! stratified log-uniform random frequencies in a band, the amplitudes following a power law in
//! frequency and normalised so that the axis has the requested RMS (`σ² = Σ A_k² / 2`). The result
//! is band-limited, infinitely differentiable and evaluable at any time in closed form; every
//! frequency and phase is a pure function of `(seed, "uav-drift", axis, component)`, so the
//! trajectory does not depend on evaluation order. An axis never leaves `±Σ A_k`
//! ([`HoverDrift::max_excursion`]).
//!
//! The defaults reproduce Figure 10 of the article (plan view, MID 15): the camera ~55 m above the
//! platen drifts less than 0.2 m horizontally and 0.1 m vertically over a test. Attitude jitter is
//! the residual of a 3-axis stabilised gimbal, 0.03° RMS per axis by default.
//!
//! The nominal camera looks straight down (nadir) with a yaw ψ: its x axis (image right) is world
//! `(cos ψ, sin ψ, 0)`, its z axis (forward) is world `-Z`, so its y axis (image down) is
//! `(sin ψ, -cos ψ, 0)` (with ψ = 0, world +Y is image up). The jitter is a small rotation in the
//! camera frame: `camera_from_world.R = R(ω(t)) R_nominal`, `ω` the jitter rotation vector.

use nalgebra::Rotation3;

use crate::geometry::{Matrix3, Point3, Pose, Vector3};
use crate::random;

/// Errors of the drift model: bad parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DriftError {
    /// A parameter out of its range.
    #[error("drift parameter {what} = {value} is invalid: {requirement}")]
    BadParameter {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
}

/// Parameters of the hover drift.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftParams {
    /// The hover point: the nominal camera centre, world, m (default (0, 0, 55): 55 m above the
    /// platen, 35 m above the roof, as in the article §2).
    pub hover_point: Point3,
    /// Yaw ψ of the nominal nadir camera, rad: the angle of the image x axis from world X
    /// (default 0).
    pub yaw: f64,
    /// RMS of each horizontal translation axis, m (default 0.025).
    pub horizontal_rms: f64,
    /// RMS of the vertical translation, m (default 0.012).
    pub vertical_rms: f64,
    /// Frequency band of the translation, Hz (default 0.01 to 0.25: the slow position-hold
    /// wander of a hovering multirotor).
    pub translation_band: [f64; 2],
    /// RMS of the attitude jitter per camera axis, rad (default 0.03°).
    pub attitude_rms: f64,
    /// Frequency band of the attitude jitter, Hz (default 0.2 to 3).
    pub attitude_band: [f64; 2],
    /// Amplitude spectrum exponent: `A_k ∝ f_k^(-exponent)` (default 0.5).
    pub spectral_exponent: f64,
    /// Sinusoids per axis (default 24).
    pub components: usize,
}

impl Default for DriftParams {
    fn default() -> DriftParams {
        DriftParams {
            hover_point: Point3::new(0.0, 0.0, 55.0),
            yaw: 0.0,
            horizontal_rms: 0.025,
            vertical_rms: 0.012,
            translation_band: [0.01, 0.25],
            attitude_rms: 0.03f64.to_radians(),
            attitude_band: [0.2, 3.0],
            spectral_exponent: 0.5,
            components: 24,
        }
    }
}

/// One sinusoid `A sin(ω t + φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sinusoid {
    amplitude: f64,
    omega: f64,
    phase: f64,
}

/// The drift trajectory: evaluable at any time.
#[derive(Debug, Clone)]
pub struct HoverDrift {
    /// The parameters.
    pub params: DriftParams,
    /// Translation axes X, Y, Z then attitude axes (camera x, y, z).
    axes: [Vec<Sinusoid>; 6],
    nominal: Matrix3,
}

fn axis_components(seed: u64, axis: u64, n: usize, rms: f64, band: [f64; 2], exponent: f64) -> Vec<Sinusoid> {
    let key = random::key(seed, "uav-drift", &[axis]);
    let ratio = band[1] / band[0];
    let mut comps: Vec<Sinusoid> = (0..n)
        .map(|k| {
            // Stratified: one frequency per equal slice of log-frequency.
            let u = random::uniform(key, 2 * k as u64);
            let f = band[0] * ratio.powf((k as f64 + u) / n as f64);
            Sinusoid {
                amplitude: f.powf(-exponent),
                omega: std::f64::consts::TAU * f,
                phase: std::f64::consts::TAU * random::uniform(key, 2 * k as u64 + 1),
            }
        })
        .collect();
    let power: f64 = comps.iter().map(|c| c.amplitude * c.amplitude / 2.0).sum();
    let norm = if power > 0.0 { rms / power.sqrt() } else { 0.0 };
    for c in &mut comps {
        c.amplitude *= norm;
    }
    comps
}

fn eval(comps: &[Sinusoid], t: f64) -> [f64; 3] {
    let mut out = [0.0; 3];
    for c in comps {
        let (s, co) = (c.omega * t + c.phase).sin_cos();
        out[0] += c.amplitude * s;
        out[1] += c.amplitude * c.omega * co;
        out[2] -= c.amplitude * c.omega * c.omega * s;
    }
    out
}

/// The nominal nadir `camera_from_world` rotation for yaw ψ (rows: camera axes in world).
pub fn nadir_rotation(yaw: f64) -> Matrix3 {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, s, 0.0, s, -c, 0.0, 0.0, 0.0, -1.0)
}

impl HoverDrift {
    /// The trajectory for a seed.
    pub fn new(params: DriftParams, seed: u64) -> Result<HoverDrift, DriftError> {
        let bad = |what, value, requirement| Err(DriftError::BadParameter {
            what,
            value,
            requirement,
        });
        for (what, v) in [
            ("horizontal_rms", params.horizontal_rms),
            ("vertical_rms", params.vertical_rms),
            ("attitude_rms", params.attitude_rms),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(what, v, "finite and non-negative");
            }
        }
        for (what, b) in [
            ("translation_band", params.translation_band),
            ("attitude_band", params.attitude_band),
        ] {
            if !(b[0].is_finite() && b[1].is_finite() && b[0] > 0.0 && b[1] >= b[0]) {
                return bad(what, b[0], "0 < low <= high, finite");
            }
        }
        if !params.spectral_exponent.is_finite() {
            return bad("spectral_exponent", params.spectral_exponent, "finite");
        }
        if !params.yaw.is_finite() {
            return bad("yaw", params.yaw, "finite");
        }
        if !(params.hover_point.coords.iter().all(|v| v.is_finite())) {
            return bad("hover_point", params.hover_point.z, "finite");
        }
        if params.components == 0 {
            return bad("components", 0.0, "at least 1");
        }
        let n = params.components;
        let e = params.spectral_exponent;
        let axes = std::array::from_fn(|axis| {
            let (rms, band) = match axis {
                0 | 1 => (params.horizontal_rms, params.translation_band),
                2 => (params.vertical_rms, params.translation_band),
                _ => (params.attitude_rms, params.attitude_band),
            };
            axis_components(seed, axis as u64, n, rms, band, e)
        });
        let nominal = nadir_rotation(params.yaw);
        Ok(HoverDrift {
            params,
            axes,
            nominal,
        })
    }

    /// Translation from the hover point at time `t`: `[offset, velocity, acceleration]`, world.
    pub fn translation(&self, t: f64) -> [Vector3; 3] {
        let x = eval(&self.axes[0], t);
        let y = eval(&self.axes[1], t);
        let z = eval(&self.axes[2], t);
        std::array::from_fn(|k| Vector3::new(x[k], y[k], z[k]))
    }

    /// The jitter rotation vector (camera frame, rad) at time `t`.
    pub fn jitter(&self, t: f64) -> Vector3 {
        Vector3::new(
            eval(&self.axes[3], t)[0],
            eval(&self.axes[4], t)[0],
            eval(&self.axes[5], t)[0],
        )
    }

    /// The camera centre at time `t`, world.
    pub fn centre(&self, t: f64) -> Point3 {
        self.params.hover_point + self.translation(t)[0]
    }

    /// The nominal (drift-free) pose: nadir with the yaw, at the hover point.
    pub fn nominal_pose(&self) -> Pose {
        let r = Rotation3::from_matrix_unchecked(self.nominal);
        Pose::new(r, -(r * self.params.hover_point.coords))
    }

    /// The camera pose `camera_from_world` at time `t`.
    pub fn camera_from_world(&self, t: f64) -> Pose {
        let r = Rotation3::new(self.jitter(t)) * Rotation3::from_matrix_unchecked(self.nominal);
        Pose::new(r, -(r * self.centre(t).coords))
    }

    /// The largest possible offset on each axis (`Σ A_k`): X, Y, Z (m), then attitude (rad).
    pub fn max_excursion(&self) -> [f64; 6] {
        self.axes
            .each_ref()
            .map(|c| c.iter().map(|s| s.amplitude.abs()).sum())
    }
}
