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

fn axis_components(
    seed: u64,
    axis: u64,
    n: usize,
    rms: f64,
    band: [f64; 2],
    exponent: f64,
) -> Vec<Sinusoid> {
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

fn eval_value(comps: &[Sinusoid], t: f64) -> f64 {
    comps
        .iter()
        .map(|c| c.amplitude * (c.omega * t + c.phase).sin())
        .sum()
}

/// The nominal nadir `camera_from_world` rotation for yaw ψ (rows: camera axes in world).
pub fn nadir_rotation(yaw: f64) -> Matrix3 {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, s, 0.0, s, -c, 0.0, 0.0, 0.0, -1.0)
}

impl HoverDrift {
    /// The trajectory for a seed.
    pub fn new(params: DriftParams, seed: u64) -> Result<HoverDrift, DriftError> {
        let bad = |what, value, requirement| {
            Err(DriftError::BadParameter {
                what,
                value,
                requirement,
            })
        };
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
            eval_value(&self.axes[3], t),
            eval_value(&self.axes[4], t),
            eval_value(&self.axes[5], t),
        )
    }

    /// The camera centre at time `t`, world.
    pub fn centre(&self, t: f64) -> Point3 {
        self.params.hover_point
            + Vector3::new(
                eval_value(&self.axes[0], t),
                eval_value(&self.axes[1], t),
                eval_value(&self.axes[2], t),
            )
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

#[cfg(test)]
mod tests {
    use super::*;

    const FPS: f64 = 59.94;

    fn extents(d: &HoverDrift, duration: f64) -> [f64; 3] {
        // 15 Hz is dense for a drift band-limited to 0.25 Hz.
        let rate = 15.0;
        let n = (duration * rate) as usize;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for k in 0..=n {
            let c = d.centre(k as f64 / rate);
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        std::array::from_fn(|a| hi[a] - lo[a])
    }

    #[test]
    fn a_60_s_hover_stays_within_figure_10_extents_over_seeds() {
        let mut worst = [0.0f64; 3];
        let mut mean = [0.0f64; 3];
        let seeds = 200;
        for seed in 0..seeds {
            let d = HoverDrift::new(DriftParams::default(), seed).unwrap();
            let e = extents(&d, 60.0);
            for a in 0..3 {
                worst[a] = worst[a].max(e[a]);
                mean[a] += e[a] / seeds as f64;
            }
            // The camera is never farther than the hard bound.
            let m = d.max_excursion();
            for k in 0..600 {
                let off = d.translation(k as f64 * 0.1)[0];
                for a in 0..3 {
                    assert!(off[a].abs() <= m[a] + 1e-15);
                }
            }
        }
        eprintln!("60 s extents over {seeds} seeds: mean {mean:?} m, worst {worst:?} m");
        assert!(worst[0] < 0.2 && worst[1] < 0.2, "horizontal {worst:?}");
        assert!(worst[2] < 0.1, "vertical {worst:?}");
        // Not trivially still: the drift is of the order of Figure 10's.
        assert!(
            mean[0] > 0.05 && mean[1] > 0.05 && mean[2] > 0.025,
            "{mean:?}"
        );
    }

    #[test]
    fn attitude_jitter_has_the_requested_rms() {
        let params = DriftParams::default();
        let sigma = params.attitude_rms;
        let d = HoverDrift::new(params, 3).unwrap();
        let nominal = d.nominal_pose();
        let n = 100_000;
        let dt = 0.01; // 1000 s
        let mut s2 = [0.0f64; 3];
        let mut angle2 = 0.0;
        for k in 0..n {
            let t = k as f64 * dt;
            let j = d.jitter(t);
            for a in 0..3 {
                s2[a] += j[a] * j[a] / n as f64;
            }
            let pose = d.camera_from_world(t);
            angle2 += pose.rotation_angle_to(&nominal).powi(2) / n as f64;
        }
        for (a, v) in s2.iter().enumerate() {
            let rms = v.sqrt();
            assert!(
                (rms / sigma - 1.0).abs() < 0.05,
                "axis {a}: {} deg",
                rms.to_degrees()
            );
        }
        // Total angle: three independent axes.
        assert!((angle2.sqrt() / (sigma * 3f64.sqrt()) - 1.0).abs() < 0.05);
    }

    #[test]
    fn trajectory_is_smooth_and_derivatives_match() {
        let d = HoverDrift::new(DriftParams::default(), 11).unwrap();
        let h = 1e-4;
        for k in 0..100 {
            let t = 0.37 * k as f64;
            let [x, v, a] = d.translation(t);
            let xp = d.translation(t + h)[0];
            let xm = d.translation(t - h)[0];
            assert!(((xp - xm) / (2.0 * h) - v).norm() < 1e-8);
            assert!(((xp - 2.0 * x + xm) / (h * h) - a).norm() < 1e-5);
            // Band-limited: speed and acceleration bounded by the band's top frequency.
            let w = std::f64::consts::TAU * 0.25;
            let m = d.max_excursion();
            assert!(v.norm() <= w * (m[0] + m[1] + m[2]));
            // Between two frames the attitude turns by at most the bound on the jitter rate.
            let rate_bound: f64 = (3..6)
                .map(|a| {
                    d.axes[a]
                        .iter()
                        .map(|c| c.amplitude.abs() * c.omega)
                        .sum::<f64>()
                        .powi(2)
                })
                .sum::<f64>()
                .sqrt();
            let turn = d
                .camera_from_world(t)
                .rotation_angle_to(&d.camera_from_world(t + 1.0 / FPS));
            assert!(turn <= 1.001 * rate_bound / FPS, "{turn}");
        }
    }

    #[test]
    fn deterministic_and_seed_dependent() {
        let a = HoverDrift::new(DriftParams::default(), 5).unwrap();
        let b = HoverDrift::new(DriftParams::default(), 5).unwrap();
        let c = HoverDrift::new(DriftParams::default(), 6).unwrap();
        for k in 0..50 {
            let t = k as f64 * 1.3;
            let (pa, pb, pc) = (
                a.camera_from_world(t),
                b.camera_from_world(t),
                c.camera_from_world(t),
            );
            assert_eq!(pa.translation.as_slice(), pb.translation.as_slice());
            assert_eq!(
                pa.rotation.matrix().as_slice(),
                pb.rotation.matrix().as_slice()
            );
            assert_ne!(pa.translation.as_slice(), pc.translation.as_slice());
        }
    }

    #[test]
    fn nominal_camera_looks_down_with_its_yaw() {
        let still = DriftParams {
            horizontal_rms: 0.0,
            vertical_rms: 0.0,
            attitude_rms: 0.0,
            yaw: 0.0,
            ..DriftParams::default()
        };
        let d = HoverDrift::new(still.clone(), 0).unwrap();
        let pose = d.camera_from_world(12.3);
        assert_eq!(pose, d.nominal_pose());
        // The point below the camera is on the optical axis, 55 m ahead.
        let below = pose.transform_point(&Point3::new(0.0, 0.0, 0.0));
        assert!((below - Point3::new(0.0, 0.0, 55.0)).norm() < 1e-12);
        // World +X is image right, world +Y image up (negative camera y).
        let px = pose.transform_point(&Point3::new(1.0, 0.0, 0.0)) - below;
        let py = pose.transform_point(&Point3::new(0.0, 1.0, 0.0)) - below;
        assert!((px - Vector3::x()).norm() < 1e-12);
        assert!((py + Vector3::y()).norm() < 1e-12);
        // OpenCV axes: the rows (camera axes in world) are right-handed, x × y = z.
        let m = pose.rotation.matrix();
        let (x, y, z) = (
            m.row(0).transpose(),
            m.row(1).transpose(),
            m.row(2).transpose(),
        );
        assert!((x.cross(&y) - z).norm() < 1e-15);
        assert!((z + Vector3::z()).norm() < 1e-15);
        // Yaw 90°: world +Y is image right.
        let d = HoverDrift::new(
            DriftParams {
                yaw: 90f64.to_radians(),
                ..still
            },
            0,
        )
        .unwrap();
        let pose = d.camera_from_world(0.0);
        let r = pose.transform_vector(&Vector3::y());
        assert!((r - Vector3::x()).norm() < 1e-12);
        assert!((pose.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let p = DriftParams {
            translation_band: [0.5, 0.1],
            ..DriftParams::default()
        };
        assert!(matches!(
            HoverDrift::new(p, 0),
            Err(DriftError::BadParameter {
                what: "translation_band",
                ..
            })
        ));
        let p = DriftParams {
            horizontal_rms: -1.0,
            ..DriftParams::default()
        };
        assert!(HoverDrift::new(p, 0).is_err());
    }
}
