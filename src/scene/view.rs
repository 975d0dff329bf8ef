//! What the nominal camera sees: every target projected, ground sampling per mount, and the
//! frame's footprint on the ground and roof planes. The build step's view checks use it, and
//! `shaketrack scene check` prints it.

use super::build::{Scene, plan_extent, segment_hits_box};
use super::targets::Mount;
use super::{SceneError, Target};
use crate::geometry::{Point2, Point3, Ray, intersect_plane_z};

/// One target as the nominal camera sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetView {
    /// Target id.
    pub id: String,
    /// Type label (`Type 3_R`).
    pub type_label: String,
    /// Mount.
    pub mount: Mount,
    /// Projected centre, pixels (distorted, OpenCV convention).
    pub centre_px: Point2,
    /// Projected outer corners, pixels.
    pub corners_px: [Point2; 4],
    /// Mean projected side length, pixels.
    pub side_px: f64,
    /// Ground sampling distance at the target: side in metres over side in pixels, m/px.
    pub gsd_m_per_px: f64,
    /// Distance of the projected target (its ROI included) from the nearest frame edge, pixels
    /// (negative: outside).
    pub edge_clearance_px: f64,
}

/// GSD range over the targets of one mount.
#[derive(Debug, Clone, PartialEq)]
pub struct MountGsd {
    /// The mount.
    pub mount: Mount,
    /// Number of targets.
    pub count: usize,
    /// Smallest GSD, m/px.
    pub min_m_per_px: f64,
    /// Largest GSD, m/px.
    pub max_m_per_px: f64,
    /// Smallest and largest projected side, pixels.
    pub side_px: [f64; 2],
}

/// The frame's four corner rays intersected with a horizontal plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    /// The plane height Z, metres.
    pub z_m: f64,
    /// World points of the image corners (top-left, top-right, bottom-right, bottom-left).
    pub corners: [Point3; 4],
    /// Extent along world X, metres.
    pub width_x_m: f64,
    /// Extent along world Y, metres.
    pub width_y_m: f64,
}

/// Everything `scene check` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSummary {
    /// Every target, in file order.
    pub targets: Vec<TargetView>,
    /// GSD per mount, ground / tower / roof (mounts without targets left out).
    pub gsd: Vec<MountGsd>,
    /// Footprint on the ground plane Z = 0.
    pub ground_footprint: Option<Footprint>,
    /// Footprint on the roof plane Z = Z0.
    pub roof_footprint: Option<Footprint>,
}

impl Scene {
    /// Projects every target with the nominal camera (no drift) and summarises the view.
    /// Targets that cannot be projected (behind the camera) are left out; [`Scene::build`]
    /// rejects such scenes.
    pub fn view_summary(&self) -> ViewSummary {
        let targets: Vec<TargetView> = self
            .targets
            .iter()
            .filter_map(|t| self.target_view(t))
            .collect();
        let mut gsd = Vec::new();
        for mount in [Mount::Ground, Mount::Tower, Mount::Roof] {
            let of: Vec<&TargetView> = targets.iter().filter(|v| v.mount == mount).collect();
            if of.is_empty() {
                continue;
            }
            let fold = |f: fn(f64, f64) -> f64, init: f64, g: fn(&TargetView) -> f64| {
                of.iter().map(|v| g(v)).fold(init, f)
            };
            gsd.push(MountGsd {
                mount,
                count: of.len(),
                min_m_per_px: fold(f64::min, f64::INFINITY, |v| v.gsd_m_per_px),
                max_m_per_px: fold(f64::max, f64::NEG_INFINITY, |v| v.gsd_m_per_px),
                side_px: [
                    fold(f64::min, f64::INFINITY, |v| v.side_px),
                    fold(f64::max, f64::NEG_INFINITY, |v| v.side_px),
                ],
            });
        }
        ViewSummary {
            targets,
            gsd,
            ground_footprint: self.footprint(0.0),
            roof_footprint: self.footprint(self.building.roof_z()),
        }
    }

    /// How the nominal camera sees one target (`None` when a corner is behind the camera).
    pub fn target_view(&self, t: &Target) -> Option<TargetView> {
        let cam = &self.camera.camera;
        let pose = self.nominal_camera_from_world();
        let corners_world = t.outer_corners_in_world();
        let mut corners_px = [Point2::origin(); 4];
        for (px, w) in corners_px.iter_mut().zip(&corners_world) {
            *px = cam.project_world(&pose, w).ok()?;
        }
        let centre_px = cam.project_world(&pose, &t.centre_in_world).ok()?;
        let [w_m, h_m] = t.pattern.outer_size_m();
        let side = |a: usize, b: usize| (corners_px[a] - corners_px[b]).norm();
        // Corners go (-x,-y), (+x,-y), (+x,+y), (-x,+y): sides 0-1 and 2-3 are along local x.
        let sx = 0.5 * (side(0, 1) + side(2, 3));
        let sy = 0.5 * (side(1, 2) + side(3, 0));
        let side_px = 0.5 * (sx + sy);
        let gsd = 0.5 * (w_m / sx + h_m / sy);
        let half_roi = 0.5 * f64::from(self.survey.roi_size_px);
        let (wd, ht) = (f64::from(cam.width), f64::from(cam.height));
        let mut clearance = f64::INFINITY;
        let pts = corners_px.iter().copied().chain([
            Point2::new(centre_px.x - half_roi, centre_px.y - half_roi),
            Point2::new(centre_px.x + half_roi, centre_px.y + half_roi),
        ]);
        for p in pts {
            clearance = clearance
                .min(p.x + 0.5)
                .min(p.y + 0.5)
                .min(wd - 0.5 - p.x)
                .min(ht - 0.5 - p.y);
        }
        Some(TargetView {
            id: t.id.clone(),
            type_label: t.type_label(),
            mount: t.mount,
            centre_px,
            corners_px,
            side_px,
            gsd_m_per_px: gsd,
            edge_clearance_px: clearance,
        })
    }

    /// Where the frame's corners land on the plane `Z = z_m` (`None` when a corner ray misses).
    pub fn footprint(&self, z_m: f64) -> Option<Footprint> {
        let cam = &self.camera.camera;
        let pose = self.nominal_camera_from_world();
        let (w, h) = (f64::from(cam.width) - 0.5, f64::from(cam.height) - 0.5);
        let px = [
            Point2::new(-0.5, -0.5),
            Point2::new(w, -0.5),
            Point2::new(w, h),
            Point2::new(-0.5, h),
        ];
        let mut corners = [Point3::origin(); 4];
        for (c, p) in corners.iter_mut().zip(px) {
            let ray = Ray::through_pixel(cam, &pose, p).ok()?;
            *c = intersect_plane_z(&ray, z_m)?;
        }
        let xs = corners.iter().map(|c| c.x);
        let ys = corners.iter().map(|c| c.y);
        let span = |it: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            hi - lo
        };
        Some(Footprint {
            z_m,
            corners,
            width_x_m: span(&mut xs.into_iter()),
            width_y_m: span(&mut ys.into_iter()),
        })
    }

    /// The build step's view checks: each target fully inside the frame with its ROI, not
    /// hidden by the building or a tower (a box from the ground to its top), and no ROI
    /// reaching into another target.
    pub(super) fn check_view(&self) -> Result<(), SceneError> {
        let invalid = |t: &Target, message: String| SceneError::Invalid {
            location: t.location.clone(),
            subject: format!("target {}", t.id),
            message,
        };
        let cam = &self.camera.camera;
        let pose = self.nominal_camera_from_world();
        let centre = pose.centre();
        let [x0, x1, y0, y1] = plan_extent(&self.building);
        let lo = [x0, y0, 0.0];
        let hi = [x1, y1, self.building.roof_z()];
        let mut views = Vec::with_capacity(self.targets.len());
        for t in &self.targets {
            let Some(v) = self.target_view(t) else {
                return Err(invalid(t, "is behind the nominal camera".into()));
            };
            if v.edge_clearance_px < 0.0 {
                return Err(invalid(
                    t,
                    format!(
                        "is outside the nominal camera's {}x{} frame (centre at pixel ({:.1}, {:.1}); \
                         the target and its {} px ROI must be inside)",
                        cam.width,
                        cam.height,
                        v.centre_px.x,
                        v.centre_px.y,
                        self.survey.roi_size_px
                    ),
                ));
            }
            if t.mount != Mount::Roof {
                for c in t.outer_corners_in_world() {
                    if segment_hits_box(&centre, &c, lo, hi) {
                        return Err(invalid(
                            t,
                            "is hidden from the nominal camera by the building".into(),
                        ));
                    }
                    // A tower is a box from the ground to its top (a target on the top is
                    // not hidden by its own tower: the segment ends on the box's surface).
                    for w in &self.towers {
                        let (s, co) = w.yaw_rad.sin_cos();
                        let local = |p: &Point3| {
                            let (dx, dy) = (p.x - w.position.x, p.y - w.position.y);
                            Point3::new(co * dx + s * dy, -s * dx + co * dy, p.z)
                        };
                        let (hx, hy) = (0.5 * w.top_size_m[0], 0.5 * w.top_size_m[1]);
                        if segment_hits_box(
                            &local(&centre),
                            &local(&c),
                            [-hx, -hy, 0.0],
                            [hx, hy, w.height_m],
                        ) {
                            return Err(invalid(
                                t,
                                format!("is hidden from the nominal camera by tower {}", w.id),
                            ));
                        }
                    }
                }
            }
            views.push(v);
        }
        let half = 0.5 * f64::from(self.survey.roi_size_px);
        for (i, a) in views.iter().enumerate() {
            for (j, b) in views.iter().enumerate() {
                if i == j {
                    continue;
                }
                let (bx0, bx1, by0, by1) = b.corners_px.iter().fold(
                    (
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                    ),
                    |(a0, a1, b0, b1), p| (a0.min(p.x), a1.max(p.x), b0.min(p.y), b1.max(p.y)),
                );
                let reaches = bx1 >= a.centre_px.x - half
                    && bx0 <= a.centre_px.x + half
                    && by1 >= a.centre_px.y - half
                    && by0 <= a.centre_px.y + half;
                if reaches {
                    return Err(invalid(
                        &self.targets[i],
                        format!(
                            "its {} px ROI reaches target {} (keep targets further apart)",
                            self.survey.roi_size_px, b.id
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}
