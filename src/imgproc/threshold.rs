//! Otsu's threshold.

use super::ImageF32;

/// Otsu's threshold of an image in `[0, 1]`, on OpenCV's 8-bit histogram: values are scaled by
/// 255, rounded and clamped into 256 bins `0..=255`; the bin `t` that maximises the between-class variance of the split
/// `{v <= t}` / `{v > t}` (OpenCV's `THRESH_OTSU` convention: foreground is `v > t`) is
/// returned as the level `t / 255`, so [`binarize`] at it splits 8-bit data exactly as OpenCV
/// does. A constant image returns its own level.
pub fn otsu_threshold(img: &ImageF32) -> f32 {
    let mut hist = [0u64; 256];
    for &v in img.data() {
        hist[(v * 255.0).round().clamp(0.0, 255.0) as usize] += 1;
    }
    f32::from(otsu_from_histogram(&hist)) / 255.0
}

/// Otsu's threshold of a 256-bin histogram (see [`otsu_threshold`]).
pub fn otsu_from_histogram(hist: &[u64; 256]) -> u8 {
    let total: u64 = hist.iter().sum();
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0.0f64, 0.0f64);
    let (mut best, mut best_t) = (-1.0f64, 0usize);
    for (t, &c) in hist.iter().enumerate() {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = t;
        }
    }
    if best < 0.0 {
        // One level only: every pixel is `<= t`.
        return hist.iter().position(|&c| c > 0).unwrap_or(0) as u8;
    }
    best_t as u8
}

/// The binary image `v > t` (true = foreground).
pub fn binarize(img: &ImageF32, t: f32) -> Vec<bool> {
    img.data().iter().map(|&v| v > t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_levels_split_between_them() {
        // Values 40 and 200 with any proportion: every t in 40..200 has the same between-class
        // variance; the first maximum, 40, is kept (as OpenCV).
        let img = ImageF32::from_fn(10, 10, |x, _| if x < 3 { 40.0 } else { 200.0 } / 255.0);
        let t = otsu_threshold(&img);
        assert_eq!(t, 40.0 / 255.0);
        let b = binarize(&img, t);
        assert_eq!(b.iter().filter(|&&v| v).count(), 70);
    }

    #[test]
    fn three_levels_match_a_hand_computation() {
        // 50 px at 10, 30 px at 100, 20 px at 220. Between-class variance for the split after 10:
        // w0 = .5, m0 = 10, m1 = (3000 + 4400) / 50 = 148 -> .25 * 138^2 = 4761; after 100:
        // w0 = .8, m0 = 43.75, m1 = 220 -> .16 * 176.25^2 = 4970.25. The second wins.
        let mut hist = [0u64; 256];
        hist[10] = 50;
        hist[100] = 30;
        hist[220] = 20;
        assert_eq!(otsu_from_histogram(&hist), 100);
    }
}
