//! 8-bit sRGB colour to `f32` grayscale at the file boundary, and image loading.
//!
//! Gray values are in `[0, 1]` (0 = black, 1 = white) in both conversions: the project's one
//! intensity convention (DESIGN.md), shared by the renderer, the trackers and the file readers.
//! Thresholds that OpenCV states in 8-bit units are converted where they are defined.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::ImageF32;

/// How colour becomes gray. Red-white contrast depends on it: a pure sRGB red (255, 0, 0) is
/// 0.299 in [`GrayConversion::Rec601Gamma`] and 0.213 in [`GrayConversion::LinearLuminance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GrayConversion {
    /// MATLAB's `rgb2gray`, used by the article: `0.2989 R' + 0.5870 G' + 0.1140 B'` on the
    /// gamma-encoded 8-bit values (ITU-R BT.601 luma). OpenCV's `cvtColor(RGB2GRAY)` uses
    /// 0.299 / 0.587 / 0.114 on the same encoded values.
    #[default]
    Rec601Gamma,
    /// Linear luminance: each channel decoded with the sRGB transfer function (IEC 61966-2-1),
    /// combined with the Rec. 709 / sRGB weights `0.2126 R + 0.7152 G + 0.0722 B`.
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

/// One sRGB pixel to gray in `[0, 1]` with the chosen conversion.
#[inline]
pub fn rgb_to_gray(r: u8, g: u8, b: u8, conversion: GrayConversion) -> f32 {
    match conversion {
        GrayConversion::Rec601Gamma => {
            (0.2989 * r as f32 + 0.5870 * g as f32 + 0.1140 * b as f32) / 255.0
        }
        GrayConversion::LinearLuminance => {
            0.2126 * srgb_to_linear(r) + 0.7152 * srgb_to_linear(g) + 0.0722 * srgb_to_linear(b)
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
    #[error("cannot read image {path}: {error}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, so not also a `source`).
        error: image::ImageError,
    },
}

/// Loads a PNG, JPEG or TIFF file and converts it to gray in `[0, 1]`. Gray files are scaled
/// (8-bit by 1/255, 16-bit by 1/65535); colour files are converted with `conversion`, 16-bit
/// colour at full precision.
pub fn load_gray(path: &Path, conversion: GrayConversion) -> Result<ImageF32, ImageLoadError> {
    let decode_error = |source| ImageLoadError::Decode {
        path: path.to_path_buf(),
        error: source,
    };
    // The decoder refuses sizes beyond the tool's bounds before allocating (a PNG header may
    // announce 4 billion x 4 billion pixels).
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(crate::limits::MAX_IMAGE_SIDE);
    limits.max_image_height = Some(crate::limits::MAX_IMAGE_SIDE);
    limits.max_alloc = Some(crate::limits::MAX_DECODE_BYTES);
    let mut reader =
        image::ImageReader::open(path).map_err(|e| decode_error(image::ImageError::IoError(e)))?;
    reader.limits(limits);
    let img = reader.decode().map_err(decode_error)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data: Vec<f32> = match img {
        image::DynamicImage::ImageLuma8(g) => g
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 255.0)
            .collect(),
        image::DynamicImage::ImageLuma16(g) => g
            .into_raw()
            .into_iter()
            .map(|v| f32::from(v) / 65535.0)
            .collect(),
        image::DynamicImage::ImageRgb16(_) | image::DynamicImage::ImageRgba16(_) => img
            .to_rgb16()
            .into_raw()
            .chunks_exact(3)
            .map(|p| rgb16_to_gray(p[0], p[1], p[2], conversion))
            .collect(),
        other => {
            return Ok(gray_from_rgb8(w, h, other.to_rgb8().as_raw(), conversion)
                .expect("rgb8 buffer has w*h*3 bytes"));
        }
    };
    Ok(ImageF32::from_vec(w, h, data).expect("one value per pixel"))
}

/// One 16-bit sRGB pixel to gray in `[0, 1]`.
fn rgb16_to_gray(r: u16, g: u16, b: u16, conversion: GrayConversion) -> f32 {
    let [r, g, b] = [r, g, b].map(|v| f64::from(v) / 65535.0);
    let v = match conversion {
        GrayConversion::Rec601Gamma => 0.2989 * r + 0.5870 * g + 0.1140 * b,
        GrayConversion::LinearLuminance => {
            let lin = |c: f64| {
                if c <= 0.04045 {
                    c / 12.92
                } else {
                    ((c + 0.055) / 1.055).powf(2.4)
                }
            };
            0.2126 * lin(r) + 0.7152 * lin(g) + 0.0722 * lin(b)
        }
    };
    v as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_and_transfer_function() {
        // MATLAB rgb2gray weights on encoded values.
        assert!((rgb_to_gray(255, 0, 0, GrayConversion::Rec601Gamma) - 0.2989).abs() < 1e-6);
        assert!((rgb_to_gray(255, 255, 255, GrayConversion::Rec601Gamma) - 0.9999).abs() < 1e-6);
        // sRGB: 188/255 decodes to 0.5029 (IEC 61966-2-1); red luminance 0.2126.
        assert!((srgb_to_linear(188) - 0.502886).abs() < 1e-5);
        assert!((rgb_to_gray(255, 0, 0, GrayConversion::LinearLuminance) - 0.2126).abs() < 1e-6);
        assert_eq!(srgb_to_linear(0), 0.0);
        assert!((srgb_to_linear(255) - 1.0).abs() < 1e-7);
    }

    #[test]
    fn sixteen_bit_and_gray_files_keep_their_scale() {
        let dir = tempfile::tempdir().unwrap();
        let p16 = dir.path().join("c16.png");
        image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(1, 1, vec![65535u16, 0, 0])
            .unwrap()
            .save(&p16)
            .unwrap();
        let g = load_gray(&p16, GrayConversion::Rec601Gamma).unwrap();
        assert!((g.get(0, 0) - 0.2989).abs() < 1e-6);
        let p8 = dir.path().join("g8.png");
        image::GrayImage::from_raw(2, 1, vec![0u8, 51])
            .unwrap()
            .save(&p8)
            .unwrap();
        let g = load_gray(&p8, GrayConversion::Rec601Gamma).unwrap();
        assert_eq!((g.get(0, 0), g.get(1, 0)), (0.0, 0.2));
    }

    #[test]
    fn missing_file_names_the_file() {
        let e = load_gray(Path::new("/no/such/frame.png"), GrayConversion::default()).unwrap_err();
        assert!(e.to_string().contains("/no/such/frame.png"));
    }
}
