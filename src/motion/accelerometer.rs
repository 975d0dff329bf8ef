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
    /// A fixed bias of this channel, m/s², instead of a draw from [`SensorParams::bias_sd`].
    pub bias: Option<f64>,
    /// A fixed relative gain error of this channel, instead of a draw from
    /// [`SensorParams::gain_error_sd`].
    pub gain_error: Option<f64>,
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
    /// Both at once (override where they share work).
    fn acceleration_and_rotation(&self, rest: &Point3, t: f64) -> (Vector3, Rotation3<f64>) {
        (self.acceleration(rest, t), self.rotation(rest, t))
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
    fn acceleration_and_rotation(&self, rest: &Point3, t: f64) -> (Vector3, Rotation3<f64>) {
        let k = self.roof_kinematics(t, true);
        (
            k.point(rest).acceleration,
            Rotation3::from_matrix_unchecked(k.rotation[0]),
        )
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
    if params.range.is_nan() || params.range <= 0.0 {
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
        let bias = sensor
            .bias
            .unwrap_or_else(|| params.bias_sd * random::normal(errors, 0));
        let gain = 1.0
            + sensor
                .gain_error
                .unwrap_or_else(|| params.gain_error_sd * random::normal(errors, 1));
        let noise = random::key(seed, "accelerometer-noise", &[index as u64]);
        let mut clipped = 0;
        let readings = (0..samples)
            .map(|k| {
                let t = params.start_time + k as f64 / params.sample_rate;
                let (a, rotation) = source.acceleration_and_rotation(&sensor.position, t);
                let n = rotation * axis;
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

#[cfg(test)]
mod tests {
    use super::*;
    use rustfft::{FftPlanner, num_complex::Complex};

    fn sensor(name: &str, axis: Vector3) -> Accelerometer {
        Accelerometer {
            channel: name.to_string(),
            position: Point3::new(1.0, 2.0, 20.73),
            axis,
            bias: None,
            gain_error: None,
        }
    }

    fn ideal() -> SensorParams {
        SensorParams {
            noise_density_ug: 0.0,
            bias_sd: 0.0,
            gain_error_sd: 0.0,
            range: f64::INFINITY,
            gravity: false,
            ..SensorParams::default()
        }
    }

    /// One-sided Welch PSD (Hann window, 50 % overlap), units²/Hz.
    fn welch(x: &[f64], fs: f64, seg: usize) -> Vec<f64> {
        let fft = FftPlanner::new().plan_fft_forward(seg);
        let w: Vec<f64> = (0..seg)
            .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / seg as f64).cos())
            .collect();
        let u: f64 = w.iter().map(|v| v * v).sum();
        let mut psd = vec![0.0; seg / 2 + 1];
        let mut count = 0;
        let mut start = 0;
        while start + seg <= x.len() {
            let mut buf: Vec<Complex<f64>> = (0..seg)
                .map(|i| Complex::new(x[start + i] * w[i], 0.0))
                .collect();
            fft.process(&mut buf);
            for (k, p) in psd.iter_mut().enumerate() {
                let one_sided = if k == 0 || k == seg / 2 { 1.0 } else { 2.0 };
                *p += one_sided * buf[k].norm_sqr() / (fs * u);
            }
            count += 1;
            start += seg / 2;
        }
        psd.iter().map(|p| p / count as f64).collect()
    }

    #[test]
    fn noise_has_the_specified_density() {
        let params = SensorParams {
            noise_density_ug: 25.0,
            ..ideal()
        };
        let still = |_: &Point3, _: f64| Vector3::zeros();
        let n = 1 << 16;
        let rec = record(&[sensor("C048", Vector3::x())], &still, &params, n, 42).unwrap();
        let x = &rec.channels[0].samples;
        let psd = welch(x, 256.0, 1024);
        // Bins 1..=511 cover 0.25 Hz to the Nyquist frequency.
        let level: f64 = psd[4..508].iter().sum::<f64>() / 504.0;
        let expected = (25e-6 * STANDARD_GRAVITY).powi(2);
        assert!(
            (level / expected - 1.0).abs() < 0.03,
            "PSD {level:e} vs {expected:e}"
        );
        let sd = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        assert!((sd / noise_sd(25.0, 256.0) - 1.0).abs() < 0.01);
        // 25 µg/√Hz at 256 Hz: 2.77e-3 m/s² per sample.
        assert!((noise_sd(25.0, 256.0) - 25e-6 * 9.80665 * 128f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn readings_clip_at_the_range() {
        let params = SensorParams {
            range: 4.0 * STANDARD_GRAVITY,
            ..ideal()
        };
        // 5 g at 1.93 Hz: |5 sin| > 4 for a fraction 1 - 2 asin(0.8)/π of the time.
        let amp = 5.0 * STANDARD_GRAVITY;
        let shake = move |_: &Point3, t: f64| {
            Vector3::new(amp * (std::f64::consts::TAU * 1.93 * t).sin(), 0.0, 0.0)
        };
        let n = 256 * 10;
        let rec = record(&[sensor("x", Vector3::x())], &shake, &params, n, 0).unwrap();
        let ch = &rec.channels[0];
        let max = ch.samples.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert_eq!(max, params.range);
        let fraction = ch.clipped as f64 / n as f64;
        let expected = 1.0 - 2.0 * 0.8f64.asin() / std::f64::consts::PI;
        assert!(
            (fraction - expected).abs() < 0.02,
            "{fraction} vs {expected}"
        );
        let exact = (0..n)
            .filter(|&k| shake(&Point3::origin(), k as f64 / 256.0).x.abs() > params.range)
            .count();
        assert_eq!(ch.clipped, exact);
        // Unclipped samples are untouched.
        for (k, v) in ch.samples.iter().enumerate() {
            let t = shake(&Point3::origin(), k as f64 / 256.0).x;
            if t.abs() <= params.range {
                assert_eq!(*v, t);
            }
        }
        let counted = ch
            .samples
            .iter()
            .filter(|v| v.abs() == params.range)
            .count();
        assert_eq!(counted, ch.clipped);
    }

    #[test]
    fn bias_and_gain_follow_their_distributions() {
        let params = SensorParams {
            bias_sd: 0.005,
            gain_error_sd: 0.01,
            ..ideal()
        };
        let a = 3.0;
        let constant = move |_: &Point3, _: f64| Vector3::new(0.0, a, 0.0);
        let sensors: Vec<Accelerometer> = (0..4000)
            .map(|i| sensor(&format!("c{i}"), Vector3::y() * 2.0))
            .collect();
        let rec = record(&sensors, &constant, &params, 3, 9).unwrap();
        let (mut sb, mut sb2, mut sg2) = (0.0, 0.0, 0.0);
        for ch in &rec.channels {
            for r in &ch.samples {
                assert!((r - (ch.gain * a + ch.bias)).abs() < 1e-12);
            }
            sb += ch.bias;
            sb2 += ch.bias * ch.bias;
            sg2 += (ch.gain - 1.0).powi(2);
        }
        let n = rec.channels.len() as f64;
        assert!((sb / n).abs() < 4.0 * 0.005 / n.sqrt());
        assert!(((sb2 / n).sqrt() / 0.005 - 1.0).abs() < 0.05);
        assert!(((sg2 / n).sqrt() / 0.01 - 1.0).abs() < 0.05);
    }

    #[test]
    fn time_base_gravity_and_tilt() {
        // Sample k is at k / 256 s, whatever the video rate.
        let ramp = |_: &Point3, t: f64| Vector3::new(t, 0.0, 0.0);
        let p = SensorParams {
            start_time: 0.5,
            ..ideal()
        };
        let rec = record(&[sensor("x", Vector3::x())], &ramp, &p, 512, 0).unwrap();
        for (k, r) in rec.channels[0].samples.iter().enumerate() {
            assert!((r - (0.5 + k as f64 / 256.0)).abs() < 1e-12);
            assert_eq!(rec.time(k), 0.5 + k as f64 / 256.0);
        }
        // A roof tilted by φ about Y leaks -g sin φ into an X sensor; a vertical one reads g cos φ.
        struct Tilted(f64);
        impl AccelerationSource for Tilted {
            fn acceleration(&self, _: &Point3, _: f64) -> Vector3 {
                Vector3::zeros()
            }
            fn rotation(&self, _: &Point3, _: f64) -> Rotation3<f64> {
                Rotation3::from_axis_angle(&Vector3::y_axis(), self.0)
            }
        }
        let phi = 2e-3;
        let p = SensorParams {
            gravity: true,
            ..ideal()
        };
        let s = [sensor("x", Vector3::x()), sensor("z", Vector3::z())];
        let rec = record(&s, &Tilted(phi), &p, 4, 0).unwrap();
        assert!((rec.channels[0].samples[0] + STANDARD_GRAVITY * phi.sin()).abs() < 1e-12);
        assert!((rec.channels[1].samples[0] - STANDARD_GRAVITY * phi.cos()).abs() < 1e-12);
    }

    #[test]
    fn deterministic_per_channel_and_seed() {
        let params = SensorParams::default();
        let still = |_: &Point3, _: f64| Vector3::zeros();
        let a = sensor("a", Vector3::x());
        let b = sensor("b", Vector3::y());
        let r1 = record(&[a.clone(), b.clone()], &still, &params, 100, 1).unwrap();
        let r2 = record(&[a.clone(), b], &still, &params, 100, 1).unwrap();
        let r3 = record(&[a], &still, &params, 100, 2).unwrap();
        assert_eq!(r1, r2);
        assert_ne!(r1.channels[0].samples, r3.channels[0].samples);
        assert_ne!(r1.channels[0].samples, r1.channels[1].samples);
        let bad = sensor("bad", Vector3::zeros());
        assert!(matches!(
            record(&[bad], &still, &params, 1, 0),
            Err(AccelerometerError::BadAxis { .. })
        ));
    }

    #[test]
    fn building_response_drives_roof_sensors() {
        use crate::motion::building::{
            Building, BuildingParams, NewmarkOptions, RECOMMENDED_STEP, TableMotion,
        };
        let b = Building::new(BuildingParams::default()).unwrap();
        let n = (4.0 / RECOMMENDED_STEP) as usize + 1;
        let ax: Vec<f64> = (0..n)
            .map(|i| 2.0 * (7.0 * i as f64 * RECOMMENDED_STEP).sin())
            .collect();
        let table = TableMotion::from_acceleration(RECOMMENDED_STEP, [&ax, &[], &[]]).unwrap();
        let r = b.simulate(&table, &NewmarkOptions::default()).unwrap();
        let s = Accelerometer {
            channel: "C048".into(),
            position: Point3::new(4.0, 4.0, 20.73),
            axis: Vector3::x(),
            bias: None,
            gain_error: None,
        };
        let rec = record(std::slice::from_ref(&s), &r, &ideal(), 1000, 0).unwrap();
        let mut peak = 0.0f64;
        for k in (0..1000).step_by(37) {
            let t = rec.time(k);
            // The sensing axis turns with the roof (twist and rocking).
            let axis = r.roof_rotation_at(t) * Vector3::x();
            let truth = axis.dot(&r.roof_point(t, &s.position).acceleration);
            assert!((rec.channels[0].samples[k] - truth).abs() < 1e-12);
            peak = peak.max(truth.abs());
        }
        assert!(peak > 1.0, "the roof shakes: {peak}");
    }
}
