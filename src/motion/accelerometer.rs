//! Uniaxial accelerometers: the roof MEMS sensors that the article uses as ground truth (§2, §5.1).
//!
//! A sensor at a point with a sensing axis reads the specific force along its axis,
//! `r = clip((1 + e) · n(t) · (a(t) + g ẑ) + b + w)`: `a` the absolute acceleration of the point,
//! `n(t)` the sensing axis turned with the structure (so a tilted roof leaks gravity into a
//! horizontal channel, as real sensors do), `g ẑ` gravity's reaction (optional), `e` a gain error
//! and `b` a bias drawn once per channel, `w` white Gaussian noise of one-sided density `N`
//! (µg/√Hz), i.e. a per-sample standard deviation `N · √(f_s / 2)`, and `clip` the full-scale
//! range. Samples are at `t_k = start + k / f_s` (256 Hz by default), a time base independent of the
//! video's. Every random number is a pure function of `(seed, stream, channel index, sample)`.

use nalgebra::Rotation3;

use crate::geometry::{Point3, Vector3};
use crate::motion::building::{BuildingResponse, STANDARD_GRAVITY};
use crate::random;

/// Errors of the accelerometer model: bad parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AccelerometerError {
    /// A parameter out of its range.
    #[error("accelerometer parameter {what} = {value} is invalid: {requirement}")]
    BadParameter {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A sensor's axis is not a finite non-zero vector.
    #[error("sensor {channel}: axis {axis:?} is not a finite non-zero vector")]
    BadAxis {
        /// Channel name.
        channel: String,
        /// The axis given.
        axis: [f64; 3],
    },
}

/// One uniaxial sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Accelerometer {
    /// Channel name (e.g. "C048").
    pub channel: String,
    /// Position at rest, world, m.
    pub position: Point3,
    /// Sensing axis at rest, world (normalised on use).
    pub axis: Vector3,
}

/// Sampling and error model shared by the sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorParams {
    /// Sample rate, Hz (256, as all analog channels of the test).
    pub sample_rate: f64,
    /// Time of sample 0, s (0).
    pub start_time: f64,
    /// One-sided noise density, µg/√Hz (default 25, a good MEMS sensor; 0 turns noise off).
    pub noise_density_ug: f64,
    /// Standard deviation of the per-channel bias, m/s² (default 0.005 ≈ 0.5 mg; 0 = none).
    pub bias_sd: f64,
    /// Standard deviation of the per-channel gain error, fraction (default 0.005; 0 = none).
    pub gain_error_sd: f64,
    /// Full-scale range: readings are clipped to ±range, m/s² (default 4 g).
    pub range: f64,
    /// Whether the sensor feels gravity (specific force) rather than kinematic acceleration
    /// (default true).
    pub gravity: bool,
}

impl Default for SensorParams {
    fn default() -> SensorParams {
        SensorParams {
            sample_rate: 256.0,
            start_time: 0.0,
            noise_density_ug: 25.0,
            bias_sd: 0.005,
            gain_error_sd: 0.005,
            range: 4.0 * STANDARD_GRAVITY,
            gravity: true,
        }
    }
}

/// Where the true motion comes from: the absolute acceleration at a point and how the structure
/// there is turned.
pub trait AccelerationSource {
    /// The absolute acceleration (world, m/s²) of the material point whose rest position is `rest`,
    /// at time `t`.
    fn acceleration(&self, rest: &Point3, t: f64) -> Vector3;
    /// The rotation of the structure at `rest` at time `t` (world, relative to rest); identity by
    /// default.
    fn rotation(&self, _rest: &Point3, _t: f64) -> Rotation3<f64> {
        Rotation3::identity()
    }
}

impl<F: Fn(&Point3, f64) -> Vector3> AccelerationSource for F {
    fn acceleration(&self, rest: &Point3, t: f64) -> Vector3 {
        self(rest, t)
    }
}

/// A building response is a source for roof sensors (the roof is rigid: points off the roof are
/// moved with the roof too).
impl AccelerationSource for BuildingResponse {
    fn acceleration(&self, rest: &Point3, t: f64) -> Vector3 {
        self.roof_point(t, rest).acceleration
    }
    fn rotation(&self, _rest: &Point3, t: f64) -> Rotation3<f64> {
        self.roof_rotation_at(t)
    }
}

/// One channel's readings.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelRecord {
    /// Channel name.
    pub channel: String,
    /// Readings, m/s².
    pub samples: Vec<f64>,
    /// The bias drawn for this channel, m/s².
    pub bias: f64,
    /// The gain drawn for this channel (1 + gain error).
    pub gain: f64,
    /// How many samples were clipped.
    pub clipped: usize,
}

/// The readings of all sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelerometerRecord {
    /// Sample rate, Hz.
    pub sample_rate: f64,
    /// Time of sample 0, s.
    pub start_time: f64,
    /// One record per sensor, in the order given.
    pub channels: Vec<ChannelRecord>,
}

impl AccelerometerRecord {
    /// Time of sample `k`, s.
    pub fn time(&self, k: usize) -> f64 {
        self.start_time + k as f64 / self.sample_rate
    }
}

/// The per-sample noise standard deviation for a one-sided density (µg/√Hz) at a rate (Hz), m/s².
pub fn noise_sd(noise_density_ug: f64, sample_rate: f64) -> f64 {
    noise_density_ug * 1e-6 * STANDARD_GRAVITY * (sample_rate / 2.0).sqrt()
}

/// Samples `samples` readings of every sensor.
pub fn record<S: AccelerationSource + ?Sized>(
    sensors: &[Accelerometer],
    source: &S,
    params: &SensorParams,
    samples: usize,
    seed: u64,
) -> Result<AccelerometerRecord, AccelerometerError> {
    let bad = |what, value, requirement| {
        Err(AccelerometerError::BadParameter {
            what,
            value,
            requirement,
        })
    };
    if !(params.sample_rate.is_finite() && params.sample_rate > 0.0) {
        return bad("sample_rate", params.sample_rate, "finite and positive");
    }
    if !params.start_time.is_finite() {
        return bad("start_time", params.start_time, "finite");
    }
    for (what, v) in [
        ("noise_density_ug", params.noise_density_ug),
        ("bias_sd", params.bias_sd),
        ("gain_error_sd", params.gain_error_sd),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return bad(what, v, "finite and non-negative");
        }
    }
    if !(params.range > 0.0) {
        return bad("range", params.range, "positive (may be infinite)");
    }
    let sd = noise_sd(params.noise_density_ug, params.sample_rate);
    let gravity = if params.gravity {
        Vector3::new(0.0, 0.0, STANDARD_GRAVITY)
    } else {
        Vector3::zeros()
    };
    let mut channels = Vec::with_capacity(sensors.len());
    for (index, sensor) in sensors.iter().enumerate() {
        let norm = sensor.axis.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(AccelerometerError::BadAxis {
                channel: sensor.channel.clone(),
                axis: [sensor.axis.x, sensor.axis.y, sensor.axis.z],
            });
        }
        let axis = sensor.axis / norm;
        let errors = random::key(seed, "accelerometer-errors", &[index as u64]);
        let bias = params.bias_sd * random::normal(errors, 0);
        let gain = 1.0 + params.gain_error_sd * random::normal(errors, 1);
        let noise = random::key(seed, "accelerometer-noise", &[index as u64]);
        let mut clipped = 0;
        let readings = (0..samples)
            .map(|k| {
                let t = params.start_time + k as f64 / params.sample_rate;
                let a = source.acceleration(&sensor.position, t);
                let n = source.rotation(&sensor.position, t) * axis;
                let mut r = gain * n.dot(&(a + gravity)) + bias;
                if sd > 0.0 {
                    r += sd * random::normal(noise, k as u64);
                }
                if r.abs() > params.range {
                    clipped += 1;
                    r = r.clamp(-params.range, params.range);
                }
                r
            })
            .collect();
        channels.push(ChannelRecord {
            channel: sensor.channel.clone(),
            samples: readings,
            bias,
            gain,
            clipped,
        });
    }
    Ok(AccelerometerRecord {
        sample_rate: params.sample_rate,
        start_time: params.start_time,
        channels,
    })
}
