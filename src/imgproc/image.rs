//! The analysis' image type: row-major single-channel `f32`.

/// A row-major single-channel `f32` image. Pixel `(x, y)` is column `x`, row `y`; its centre has
/// coordinates `(x, y)` (OpenCV's convention) and it covers `[x - 0.5, x + 0.5] × [y - 0.5, y + 0.5]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageF32 {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl ImageF32 {
    /// A `width × height` image filled with `value`.
    pub fn new(width: usize, height: usize, value: f32) -> ImageF32 {
        ImageF32 {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// An image from row-major data; `None` when the length is not `width × height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<ImageF32> {
        (data.len() == width * height).then_some(ImageF32 {
            width,
            height,
            data,
        })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(
        width: usize,
        height: usize,
        mut f: impl FnMut(usize, usize) -> f32,
    ) -> ImageF32 {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        ImageF32 {
            width,
            height,
            data,
        }
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// The row-major pixel data.
    #[inline]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The row-major pixel data, mutable.
    #[inline]
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Row `y` as a slice.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Pixel `(x, y)`; panics outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Sets pixel `(x, y)`; panics outside the image.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: f32) {
        self.data[y * self.width + x] = v;
    }

    /// Pixel `(x, y)` with coordinates clamped into the image (OpenCV's `BORDER_REPLICATE`).
    #[inline]
    pub fn get_clamped(&self, x: isize, y: isize) -> f32 {
        let xc = x.clamp(0, self.width as isize - 1) as usize;
        let yc = y.clamp(0, self.height as isize - 1) as usize;
        self.data[yc * self.width + xc]
    }

    /// Bilinear interpolation at `(x, y)` in pixel-centre coordinates, borders replicated.
    #[inline]
    pub fn sample_bilinear(&self, x: f32, y: f32) -> f32 {
        let x0 = x.floor();
        let y0 = y.floor();
        let ax = x - x0;
        let ay = y - y0;
        let (xi, yi) = (x0 as isize, y0 as isize);
        let p00 = self.get_clamped(xi, yi);
        let p10 = self.get_clamped(xi + 1, yi);
        let p01 = self.get_clamped(xi, yi + 1);
        let p11 = self.get_clamped(xi + 1, yi + 1);
        (1.0 - ay) * ((1.0 - ax) * p00 + ax * p10) + ay * ((1.0 - ax) * p01 + ax * p11)
    }

    /// A copy of the `w × h` window whose top-left pixel is `(x0, y0)`; pixels outside the image
    /// replicate the border.
    pub fn crop(&self, x0: isize, y0: isize, w: usize, h: usize) -> ImageF32 {
        let mut data = Vec::with_capacity(w * h);
        if self.width == 0 || self.height == 0 {
            data.resize(w * h, 0.0);
            return ImageF32 {
                width: w,
                height: h,
                data,
            };
        }
        let (iw, ih) = (self.width as isize, self.height as isize);
        if x0 >= 0 && x0 + w as isize <= iw {
            // Columns inside: whole rows are copied (rows outside are clamped).
            let xs = x0 as usize;
            for y in 0..h as isize {
                let yy = (y0 + y).clamp(0, ih - 1) as usize;
                let base = yy * self.width + xs;
                data.extend_from_slice(&self.data[base..base + w]);
            }
        } else {
            let xs: Vec<usize> = (0..w as isize)
                .map(|x| (x0 + x).clamp(0, iw - 1) as usize)
                .collect();
            for y in 0..h as isize {
                let row = self.row((y0 + y).clamp(0, ih - 1) as usize);
                data.extend(xs.iter().map(|&x| row[x]));
            }
        }
        ImageF32 {
            width: w,
            height: h,
            data,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_replicates_borders_like_clamped_reads() {
        let img = ImageF32::from_fn(7, 5, |x, y| (x + 10 * y) as f32);
        for &(x0, y0, w, h) in &[(1, 1, 4, 3), (-3, -2, 12, 9), (5, 3, 4, 4), (0, -4, 7, 2)] {
            let c = img.crop(x0, y0, w, h);
            for y in 0..h {
                for x in 0..w {
                    let want = img.get_clamped(x0 + x as isize, y0 + y as isize);
                    assert_eq!(c.get(x, y), want, "({x0}, {y0}) {x} {y}");
                }
            }
        }
    }

    #[test]
    fn bilinear_uses_pixel_centres() {
        let img = ImageF32::from_fn(4, 3, |x, y| (x + 10 * y) as f32);
        // At a pixel centre, the pixel's own value.
        assert_eq!(img.sample_bilinear(2.0, 1.0), 12.0);
        // Half-way between two centres, their mean; a linear ramp is reproduced exactly.
        assert!((img.sample_bilinear(1.5, 0.25) - (1.5 + 2.5)).abs() < 1e-6);
        // Outside, the border is replicated.
        assert_eq!(img.sample_bilinear(-3.0, -3.0), 0.0);
        assert_eq!(img.sample_bilinear(10.0, 1.0), 13.0);
    }
}
