//! The refined checkerboard detector's symmetry fit on an even board drawn by exact area
//! integration (a 4 x 4 board of 6 px tiles centred at (60.2, 59.7)), against the symmetry
//! smoothing and the symmetry disk's radius: the centre's error, the fitted tile and each interior
//! corner's offset from the board's centre. On this sharp board the default centre comes from the
//! lattice lines; the corners are the symmetry fit's, and every corner carries the same
//! phase-dependent offset. A diagnostic: it prints, and asserts nothing.
//!
//! ```sh
//! cargo run --release --example checkerboard_symmetry_bias
//! ```

#[path = "../tests/checker_support/mod.rs"]
mod common;

use common::synthetic::render;
use shaketrack::geometry::Point2;
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{CheckerboardOptions, detect_refined};

fn main() {
    let c = (60.2, 59.7);
    let f = render(120, 120, c, 6.0, 4);
    for sigma in [0.0, 1.0, 2.0] {
        for rt in [0.5, 0.8, 1.5] {
            let o = CheckerboardOptions {
                method: Method::Refined,
                symmetry_sigma: sigma,
                symmetry_radius_tiles: rt,
                ..Default::default()
            };
            let d = match detect_refined(&f, Point2::new(61.0, 58.0), 9, &o) {
                Ok(d) => d,
                Err(e) => {
                    println!("sigma {sigma} rt {rt}: not detected: {e}");
                    continue;
                }
            };
            let e = d.centre - Point2::new(c.0, c.1);
            let ec: Vec<String> = d
                .corners
                .iter()
                .map(|p| format!("({:+.4},{:+.4})", p.x - c.0, p.y - c.1))
                .collect();
            println!(
                "sigma {sigma} rt {rt}: centre err ({:+.5}, {:+.5}) tile {:.3} {:?}",
                e.x, e.y, d.tile_px, ec
            );
        }
    }
}
