//! Checkerboards drawn by exact area integration (each pixel is the exact mean of the ideal
//! pattern over its square; code independent of the crate's renderer), for
//! `tests/checkerboard_synthetic.rs` and the example `checkerboard_symmetry_bias`.

use shaketrack::imgproc::ImageF32;

/// Light tiles.
pub const WHITE: f64 = 231.0 / 255.0;
/// Dark tiles.
pub const BLACK: f64 = 56.0 / 255.0;
/// Around the board.
pub const BACKGROUND: f64 = 160.0 / 255.0;

/// Length of `[a0, a1] ∩ [b0, b1]`.
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// A `tiles × tiles` axis-aligned board of `tile`-pixel squares centred at `c`; tile (i, j) is
/// dark when i + j is even. Pixel (x, y) covers [x − ½, x + ½] × [y − ½, y + ½].
pub fn render(w: usize, h: usize, c: (f64, f64), tile: f64, tiles: usize) -> ImageF32 {
    let half = tile * tiles as f64 / 2.0;
    let (bx, by) = (c.0 - half, c.1 - half);
    ImageF32::from_fn(w, h, |x, y| {
        let (px0, px1, py0, py1) = (
            x as f64 - 0.5,
            x as f64 + 0.5,
            y as f64 - 0.5,
            y as f64 + 0.5,
        );
        let mut v = 0.0;
        let mut covered = 0.0;
        for j in 0..tiles {
            let oy = overlap(py0, py1, by + j as f64 * tile, by + (j + 1) as f64 * tile);
            if oy == 0.0 {
                continue;
            }
            for i in 0..tiles {
                let ox = overlap(px0, px1, bx + i as f64 * tile, bx + (i + 1) as f64 * tile);
                let a = ox * oy;
                covered += a;
                v += a * if (i + j) % 2 == 0 { BLACK } else { WHITE };
            }
        }
        (v + (1.0 - covered) * BACKGROUND) as f32
    })
}
