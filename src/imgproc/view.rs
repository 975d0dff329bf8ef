//! Windowed access to frames, so trackers read only the pixels near their targets (the simulator
//! renders only the tiles that are asked for).

use super::ImageF32;

/// A frame the trackers read through windows.
pub trait FrameView {
    /// Frame width in pixels.
    fn width(&self) -> usize;
    /// Frame height in pixels.
    fn height(&self) -> usize;
    /// The `w × h` window whose top-left pixel is `(x0, y0)`, as gray `f32`; pixels outside the
    /// frame replicate the border (`BORDER_REPLICATE`).
    fn crop(&self, x0: isize, y0: isize, w: usize, h: usize) -> ImageF32;
}

impl FrameView for ImageF32 {
    fn width(&self) -> usize {
        ImageF32::width(self)
    }
    fn height(&self) -> usize {
        ImageF32::height(self)
    }
    fn crop(&self, x0: isize, y0: isize, w: usize, h: usize) -> ImageF32 {
        ImageF32::crop(self, x0, y0, w, h)
    }
}
