//! The sensor: relative irradiance to electrons, shot and read noise, gain, optional RGGB Bayer
//! mosaic with bilinear demosaic, the sRGB transfer and 8-bit quantisation.
//!
//! Every random number is keyed by (seed, "sensor-noise", frame, row, column, channel), so a
//! pixel's value does not depend on which tile, thread or order computed it.

use std::sync::OnceLock;

use super::options::Sensor;
use crate::random;

/// The sRGB transfer (IEC 61966-2-1) of a linear value in [0, 1].
#[inline]
pub fn srgb_encode(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The inverse sRGB transfer.
#[inline]
pub fn srgb_decode(s: f64) -> f64 {
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

/// The linear value at which `floor(255 · sRGB(v) + ½)` steps from `k - 1` to `k`, k = 1..=255.
fn srgb_thresholds() -> &'static [f32; 256] {
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0.0f32; 256];
        t[0] = f32::NEG_INFINITY;
        for (k, v) in t.iter_mut().enumerate().skip(1) {
            *v = srgb_decode((k as f64 - 0.5) / 255.0) as f32;
        }
        t
    })
}

/// `floor(255 · sRGB(clip(v, 0, 1)) + ½)`, by binary search over exact thresholds (or linear
/// `floor(255 v + ½)` when `srgb` is false).
#[inline]
pub fn quantize(v: f32, srgb: bool) -> u8 {
    if !srgb {
        return (v.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8;
    }
    let t = srgb_thresholds();
    // Largest k with t[k] <= v.
    let mut lo = 0usize;
    let mut hi = 256usize;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if t[mid] <= v {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo as u8
}

/// The Bayer RGGB channel of absolute pixel `(x, y)`: 0 = R, 1 = G, 2 = B.
#[inline]
pub fn bayer_channel(x: i64, y: i64) -> usize {
    match (y.rem_euclid(2), x.rem_euclid(2)) {
        (0, 0) => 0,
        (1, 1) => 2,
        _ => 1,
    }
}

/// A Poisson draw of mean `mean` from one uniform (inversion; for small means).
fn poisson_inverse(mean: f64, u: f64) -> f64 {
    let mut p = (-mean).exp();
    let mut cdf = p;
    let mut k = 0.0;
    while u > cdf && k < 10_000.0 {
        k += 1.0;
        p *= mean / k;
        cdf += p;
    }
    k
}

/// The sensor's normalised output (before clipping to [0, 1] it is gain x electrons / full well)
/// for one channel value `v` (relative irradiance) at absolute pixel `(x, y)`.
#[inline]
pub fn expose(sensor: &Sensor, frame_key: u64, x: i64, y: i64, channel: usize, v: f32) -> f32 {
    let mean = f64::from(v.max(0.0)) * sensor.exposure_scale * sensor.full_well_e;
    let mut e = mean;
    if sensor.shot_noise || sensor.read_noise {
        let k = random::subkey(random::subkey(frame_key, y as u64), x as u64);
        let c = channel as u64;
        if sensor.shot_noise {
            e = if mean < sensor.poisson_below_e {
                poisson_inverse(mean, random::uniform(k, 16 + c))
            } else {
                mean + mean.sqrt() * random::normal(k, c)
            };
        }
        if sensor.read_noise {
            e += sensor.read_noise_e * random::normal(k, 4 + c);
        }
    }
    let e = e.min(sensor.full_well_e);
    (sensor.gain * e / sensor.full_well_e).clamp(0.0, 1.0) as f32
}

/// The key of frame `frame`'s sensor noise.
pub fn frame_noise_key(seed: u64, frame: u64) -> u64 {
    random::key(seed, "sensor-noise", &[frame])
}

/// Applies the sensor to a region of relative irradiance `irr` (`w x h`, top-left absolute pixel
/// `(x0, y0)`), returning normalised linear RGB. With a Bayer mosaic the region must carry a
/// one-pixel margin: the output is then `(w - 2) x (h - 2)` for pixels `(x0 + 1, y0 + 1)...`.
pub fn apply_sensor(
    sensor: &Sensor,
    frame_key: u64,
    irr: &[[f32; 3]],
    x0: i64,
    y0: i64,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    if !sensor.bayer {
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                let v = irr[y * w + x];
                out.push(std::array::from_fn(|c| {
                    expose(sensor, frame_key, ax, ay, c, v[c])
                }));
            }
        }
        return out;
    }
    let mut raw = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (ax, ay) = (x0 + x as i64, y0 + y as i64);
            let c = bayer_channel(ax, ay);
            raw[y * w + x] = expose(sensor, frame_key, ax, ay, c, irr[y * w + x][c]);
        }
    }
    demosaic_bilinear(&raw, x0, y0, w, h)
}

/// Bilinear demosaic of an RGGB mosaic (`w x h`, top-left absolute `(x0, y0)`), interior only:
/// returns the `(w - 2) x (h - 2)` pixels inside the one-pixel border.
pub fn demosaic_bilinear(raw: &[f32], x0: i64, y0: i64, w: usize, h: usize) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity((w - 2) * (h - 2));
    let at = |x: usize, y: usize| raw[y * w + x];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = bayer_channel(x0 + x as i64, y0 + y as i64);
            let cross = 0.25 * (at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1));
            let diag =
                0.25 * (at(x - 1, y - 1) + at(x + 1, y - 1) + at(x - 1, y + 1) + at(x + 1, y + 1));
            let horiz = 0.5 * (at(x - 1, y) + at(x + 1, y));
            let vert = 0.5 * (at(x, y - 1) + at(x, y + 1));
            let v = at(x, y);
            let px = match c {
                0 => [v, cross, diag],
                2 => [diag, cross, v],
                _ => {
                    // Green: on a red row the horizontal neighbours are red.
                    if (y0 + y as i64).rem_euclid(2) == 0 {
                        [horiz, v, vert]
                    } else {
                        [vert, v, horiz]
                    }
                }
            };
            out.push(px);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantize_matches_the_formula() {
        for i in 0..=20000 {
            let v = i as f32 / 20000.0 * 1.02 - 0.01;
            let direct = (255.0 * srgb_encode(f64::from(v).clamp(0.0, 1.0)) + 0.5).floor() as u8;
            let q = quantize(v, true);
            // Equal except within float rounding of a threshold.
            if q != direct {
                let t = srgb_decode((f64::from(q.max(direct)) - 0.5) / 255.0);
                assert!((f64::from(v) - t).abs() < 1e-6, "v {v}: {q} vs {direct}");
            }
        }
        assert_eq!(quantize(0.8, true), 231);
        assert_eq!(quantize(2.0, true), 255);
        assert_eq!(quantize(-1.0, true), 0);
    }

    #[test]
    fn noise_statistics() {
        let s = Sensor {
            read_noise_e: 5.0,
            ..Sensor::default()
        };
        let key = frame_noise_key(3, 7);
        let v = 0.25f32;
        let mean_e = 0.25 * s.full_well_e;
        let n = 40_000;
        let (mut m, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let o = f64::from(expose(&s, key, i, 11, 1, v)) * s.full_well_e;
            m += o;
            m2 += o * o;
        }
        let mean = m / n as f64;
        let var = m2 / n as f64 - mean * mean;
        let expect_var = mean_e + 25.0;
        assert!((mean - mean_e).abs() < 3.0, "mean {mean}");
        assert!(
            (var / expect_var - 1.0).abs() < 0.05,
            "var {var} vs {expect_var}"
        );
        // Poisson regime: mean 3 electrons, variance 3.
        let s2 = Sensor {
            read_noise: false,
            full_well_e: 1000.0,
            ..Sensor::default()
        };
        let (mut m, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let o = f64::from(expose(&s2, key, i, 12, 0, 0.003)) * 1000.0;
            m += o;
            m2 += o * o;
        }
        let mean = m / n as f64;
        let var = m2 / n as f64 - mean * mean;
        assert!(
            (mean - 3.0).abs() < 0.05 && (var - 3.0).abs() < 0.15,
            "{mean} {var}"
        );
    }

    #[test]
    fn demosaic_reproduces_linear_ramps() {
        // A mosaic of smooth per-channel ramps is reconstructed exactly by bilinear demosaic.
        let (w, h) = (10usize, 8usize);
        let f = |x: i64, y: i64, c: usize| 0.1 + 0.01 * x as f32 + 0.02 * y as f32 + 0.1 * c as f32;
        let (x0, y0) = (5i64, -3i64);
        let raw: Vec<f32> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| {
                    let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                    f(ax, ay, bayer_channel(ax, ay))
                })
            })
            .collect();
        let out = demosaic_bilinear(&raw, x0, y0, w, h);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let (ax, ay) = (x0 + x as i64, y0 + y as i64);
                let p = out[(y - 1) * (w - 2) + (x - 1)];
                for (c, v) in p.iter().enumerate() {
                    assert!((v - f(ax, ay, c)).abs() < 1e-5);
                }
            }
        }
    }
}
