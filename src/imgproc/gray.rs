//! 8-bit sRGB colour to `f32` grayscale at the file boundary, and image loading.
//!
//! Gray values are in 8-bit intensity units (0 = black, 255 = white) in both conversions, so
//! thresholds and eigenvalue limits read like OpenCV's on 8-bit images.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::ImageF32;

/// How colour becomes gray. Red-white contrast depends on it: a pure sRGB red (255, 0, 0) is 76 in
/// [`GrayConversion::Rec601Gamma`] and 54 in [`GrayConversion::LinearLuminance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GrayConversion {
    /// MATLAB's `rgb2gray`, used by the article: `0.2989 R' + 0.5870 G' + 0.1140 B'` on the
    /// gamma-encoded 8-bit values (ITU-R BT.601 luma). OpenCV's `cvtColor(RGB2GRAY)` uses
    /// 0.299 / 0.587 / 0.114 on the same encoded values.
    #[default]
    Rec601Gamma,
    /// Linear luminance: each channel decoded with the sRGB transfer function (IEC 61966-2-1),
    /// combined with the Rec. 709 / sRGB weights `0.2126 R + 0.7152 G + 0.0722 B`, scaled by 255.
    /// Pixel area integration (the sensor, a box filter) is linear in this quantity, so edge
    /// profiles are not bent by the gamma curve.
    LinearLuminance,
}

/// The sRGB decoding of an 8-bit value to linear `[0, 1]`.
pub fn srgb_to_linear(v: u8) -> f32 {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        let mut t = [0.0f32; 256];
        for (i, o) in t.iter_mut().enumerate() {
            let c = i as f64 / 255.0;
            let l = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            };
            *o = l as f32;
        }
        t
    })[v as usize]
}

/// One sRGB pixel to gray (8-bit units) with the chosen conversion.
#[inline]
pub fn rgb_to_gray(r: u8, g: u8, b: u8, conversion: GrayConversion) -> f32 {
    match conversion {
        GrayConversion::Rec601Gamma => 0.2989 * r as f32 + 0.5870 * g as f32 + 0.1140 * b as f32,
        GrayConversion::LinearLuminance => {
            255.0
                * (0.2126 * srgb_to_linear(r)
                    + 0.7152 * srgb_to_linear(g)
                    + 0.0722 * srgb_to_linear(b))
        }
    }
}

/// Interleaved 8-bit RGB (`width × height × 3` bytes, row-major) to gray; `None` when the length
/// is wrong.
pub fn gray_from_rgb8(
    width: usize,
    height: usize,
    rgb: &[u8],
    conversion: GrayConversion,
) -> Option<ImageF32> {
    if rgb.len() != width * height * 3 {
        return None;
    }
    let data = rgb
        .chunks_exact(3)
        .map(|p| rgb_to_gray(p[0], p[1], p[2], conversion))
        .collect();
    ImageF32::from_vec(width, height, data)
}

/// Errors from reading images.
#[derive(Debug, thiserror::Error)]
pub enum ImageLoadError {
    /// The file could not be opened or decoded.
    #[error("cannot read image {path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
}

/// Loads a PNG, JPEG or TIFF file and converts it to gray. 8-bit files are converted with
/// `conversion`; 16-bit files are first reduced to 8 bits by the `image` crate.
pub fn load_gray(path: &Path, conversion: GrayConversion) -> Result<ImageF32, ImageLoadError> {
    let img = image::open(path).map_err(|source| ImageLoadError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    let rgb = img.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    Ok(gray_from_rgb8(w, h, rgb.as_raw(), conversion).expect("rgb8 buffer has w*h*3 bytes"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_and_transfer_function() {
        // MATLAB rgb2gray weights on encoded values.
        assert!((rgb_to_gray(255, 0, 0, GrayConversion::Rec601Gamma) - 76.2195).abs() < 1e-3);
        assert!((rgb_to_gray(255, 255, 255, GrayConversion::Rec601Gamma) - 254.9745).abs() < 1e-3);
        // sRGB: 188/255 decodes to 0.5029 (IEC 61966-2-1); red luminance 0.2126.
        assert!((srgb_to_linear(188) - 0.502886).abs() < 1e-5);
        assert!((rgb_to_gray(255, 0, 0, GrayConversion::LinearLuminance) - 54.213).abs() < 1e-3);
        assert_eq!(srgb_to_linear(0), 0.0);
        assert!((srgb_to_linear(255) - 1.0).abs() < 1e-7);
    }

    #[test]
    fn missing_file_names_the_file() {
        let e = load_gray(Path::new("/no/such/frame.png"), GrayConversion::default()).unwrap_err();
        assert!(e.to_string().contains("/no/such/frame.png"));
    }
}
