//! The geometric core: exact pixel footprints on the scene's surfaces, shaded with analytic
//! coverage, averaged over the exposure, blurred by the PSF before pixel integration.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use glam::{DMat3, DVec2, DVec3};

use super::RenderError;
use super::options::{RenderOptions, Vignetting};
use super::pattern::Coverage;
use super::scene::{LightTerms, Mount, RenderScene, SceneMotion, SurfaceTexture, WaveBank};
use super::shadow::{Occluder, ShadowOutline, SunDisc};
use crate::geometry::{Point2, Pose};
use crate::geometry::{clip_half_plane, polygon_area};

/// Index of the ground among the plane surfaces.
const GROUND: usize = 0;
/// Index of the roof among the plane surfaces.
const ROOF: usize = 1;
/// "No surface": the ray sees the sky.
const SKY: u16 = u16::MAX;

/// A horizontal rectangle (or the unbounded ground) in its rest frame.
#[derive(Debug, Clone)]
struct PlaneSurface {
    z: f64,
    centre: DVec2,
    half: DVec2,
    cos: f64,
    sin: f64,
    bounded: bool,
    moving: bool,
    texture: SurfaceTexture,
    /// Targets on this surface, binned on a square grid.
    grid: TargetGrid,
    /// Panel tones of panels `-TONES..TONES` (the texture's `panel_tone`, precomputed).
    tones: Vec<f64>,
    /// The texture's waves laid out for the hot loop.
    waves: WaveBank,
}

/// Panels on either side of the origin whose tones are precomputed.
const TONES: i64 = 64;

impl PlaneSurface {
    /// The texture's `panel_tone(index)`, from the table where it holds it.
    #[inline]
    fn tone(&self, tex: &SurfaceTexture, index: i64) -> f64 {
        match usize::try_from(index + TONES) {
            Ok(i) if i < self.tones.len() => self.tones[i],
            _ => tex.panel_tone(index),
        }
    }
}

/// A target prepared for the hot loop.
#[derive(Clone)]
struct PreparedTarget {
    centre: DVec2,
    cos: f64,
    sin: f64,
    radius: f64,
    pattern: Arc<dyn super::pattern::TargetPattern>,
}

/// Targets binned by cell so a footprint only meets the few near it.
#[derive(Debug, Clone, Default)]
struct TargetGrid {
    origin: DVec2,
    /// The reciprocal of the cell size (a power of two, so that multiplying by it is exactly
    /// dividing by the cell size).
    inv_cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl TargetGrid {
    fn build(targets: &[(u32, DVec2, f64)], reach: f64) -> TargetGrid {
        if targets.is_empty() {
            return TargetGrid::default();
        }
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for (_, c, r) in targets {
            lo = lo.min(*c - DVec2::splat(r + reach));
            hi = hi.max(*c + DVec2::splat(r + reach));
        }
        let cell: f64 = 0.5;
        let nx = (((hi.x - lo.x) / cell).ceil() as usize).max(1);
        let ny = (((hi.y - lo.y) / cell).ceil() as usize).max(1);
        let mut cells = vec![Vec::new(); nx * ny];
        for (i, c, r) in targets {
            let a = ((*c - DVec2::splat(r + reach) - lo) / cell).floor();
            let b = ((*c + DVec2::splat(r + reach) - lo) / cell).floor();
            for y in (a.y.max(0.0) as usize)..=(b.y as usize).min(ny - 1) {
                for x in (a.x.max(0.0) as usize)..=(b.x as usize).min(nx - 1) {
                    cells[y * nx + x].push(*i);
                }
            }
        }
        TargetGrid {
            origin: lo,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            cells,
        }
    }

    #[inline]
    fn lookup(&self, p: DVec2) -> &[u32] {
        if self.cells.is_empty() {
            return &[];
        }
        let q = (p - self.origin) * self.inv_cell;
        if q.x < 0.0 || q.y < 0.0 {
            return &[];
        }
        let (x, y) = (q.x as usize, q.y as usize);
        if x >= self.nx || y >= self.ny {
            return &[];
        }
        &self.cells[y * self.nx + x]
    }
}

/// The cast shadows at one instant: every occluder, each with the plane whose top it is, and
/// per receiver plane the outlines that can shade it, in a box of world X, Y outside which none
/// does (an empty box when none can).
#[derive(Debug, Clone)]
struct InstantShadows {
    occluders: Vec<(usize, Occluder)>,
    planes: Vec<PlaneShadows>,
}

#[derive(Debug, Clone)]
struct PlaneShadows {
    lo: DVec2,
    hi: DVec2,
    /// Shared with the renderer's [`FixedOutlines`] where neither plane moves.
    outlines: Vec<Arc<ShadowOutline>>,
}

/// A shadow outline with its box (as [`Occluder::shadow_box`] gives it).
type BoxedOutline = (DVec2, DVec2, Arc<ShadowOutline>);

/// The outlines that no instant changes: a fixed occluder's shadow on a fixed plane, indexed
/// by receiver plane and occluder plane (`None`: it casts no outline there). Each instant
/// shares them instead of holding copies (most of an instant's outlines are these).
type FixedOutlines = Vec<Vec<Option<BoxedOutline>>>;

/// Camera and roof state at one instant.
#[derive(Debug, Clone)]
struct Instant {
    t: f64,
    /// world_from_camera rotation and camera centre.
    r_wc: DMat3,
    centre: DVec3,
    /// roof_from_world.
    r_rw: DMat3,
    /// world_from_roof.
    r_wr: DMat3,
    t_wr: DVec3,
    /// The camera centre in the roof's rest frame.
    ro: DVec3,
    /// The light's terms on a fixed (horizontal) surface and on the moving roof.
    light_fixed: LightTerms,
    light_moving: LightTerms,
    /// The cast shadows, when the light casts them.
    shadows: Option<Arc<InstantShadows>>,
}

/// Where the world-frame ray `inst.centre + s d` meets plane `p` (in its rest frame): `(s, X, Y)`.
/// The one formula every path of the renderer uses, so that they agree to the bit.
#[inline(always)]
fn plane_point(p: &PlaneSurface, inst: &Instant, d: DVec3) -> (f64, DVec2) {
    let (po, pd) = if p.moving {
        (inst.ro, inst.r_rw * d)
    } else {
        (inst.centre, d)
    };
    let s = (p.z - po.z) / pd.z;
    (s, DVec2::new(po.x + s * pd.x, po.y + s * pd.y))
}

/// What a pixel's swept footprint meets (see [`Renderer::sweep_class`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sweep {
    /// No target: the background in closed form.
    Background,
    /// Wholly inside one colour of one target (linear RGB reflectance).
    OneColour([f64; 3]),
    /// Possibly a target edge: instant by instant.
    Edge,
}

/// `occluder`'s shadow outline on receivers at height `z`, with its box; `None` when it cannot
/// shade that height.
fn boxed_outline(occluder: &Occluder, sun: &SunDisc, z: f64) -> Option<BoxedOutline> {
    let (lo, hi) = occluder.shadow_box(sun, z)?;
    Some((lo, hi, Arc::new(ShadowOutline::new(occluder, sun, z)?)))
}

/// The vertex mean of a quad.
#[inline]
fn c_of(q: &[DVec2; 4]) -> DVec2 {
    (q[0] + q[1] + q[2] + q[3]) * 0.25
}

/// Whether the convex quadrilateral `q` (local frame of a rectangle `[-half, half]`) lies
/// outside the rectangle by more than `eps` (separating axes).
fn quad_outside_rect(q: &[DVec2; 4], half: DVec2, eps: f64) -> bool {
    if q.iter().all(|v| v.x > half.x + eps)
        || q.iter().all(|v| v.x < -half.x - eps)
        || q.iter().all(|v| v.y > half.y + eps)
        || q.iter().all(|v| v.y < -half.y - eps)
    {
        return true;
    }
    let rect = [
        DVec2::new(-half.x, -half.y),
        DVec2::new(half.x, -half.y),
        DVec2::new(half.x, half.y),
        DVec2::new(-half.x, half.y),
    ];
    for i in 0..4 {
        let a = q[i];
        let e = q[(i + 1) % 4] - a;
        let nrm = DVec2::new(e.y, -e.x);
        let len = nrm.length();
        if len == 0.0 {
            continue;
        }
        // The side the quad is on (its other vertices), then the rectangle on the far side.
        let inner = nrm.dot(q[(i + 2) % 4] - a) + nrm.dot(q[(i + 3) % 4] - a);
        let sign = if inner >= 0.0 { 1.0 } else { -1.0 };
        if rect.iter().all(|r| sign * nrm.dot(*r - a) < -eps * len) {
            return true;
        }
    }
    false
}

fn mat3(p: &Pose) -> (DMat3, DVec3) {
    let m = p.rotation.matrix();
    let r = DMat3::from_cols(
        DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    );
    let t = DVec3::new(p.translation.x, p.translation.y, p.translation.z);
    (r, t)
}

/// Per-corner intersections: the nearest surface and the point on every plane.
#[derive(Clone, Copy)]
struct CornerHit {
    surface: u16,
    /// Rest-frame X, Y on each plane surface (up to `MAX_PLANES`).
    on_plane: [DVec2; MAX_PLANES],
}

/// A block of [`Renderer::corner_normals`]' cache: block column, block row and sub-pixel
/// factor `s`. Block `(bx, by, s)` holds the sub-pixel corners `(I, J)` (at pixel coordinates
/// `(I / s − ½, J / s − ½)`) with `bx · B ≤ I < (bx + 1) · B` and the same in `J`, where
/// `B = CORNER_BLOCK_PX · s`.
type BlockKey = (i64, i64, u32);

/// Side of a corner block, pixels.
const CORNER_BLOCK_PX: i64 = 32;

/// Undistorted corner blocks, each with the last frame that used it. The corners are a
/// function of the pixel position alone (the lens), so any region's grid is assembled from the
/// blocks it overlaps, whatever its origin and size.
#[derive(Default)]
struct CornerCache {
    blocks: HashMap<BlockKey, (Arc<Vec<DVec2>>, u64)>,
    /// The newest frame seen.
    newest: u64,
    /// The newest frame at the last eviction pass.
    swept: u64,
}

/// Corner blocks unused for this many frames are dropped: the lazy frames of a test read the
/// same pixels frame after frame, and the camera's drift moves that set slowly, so the cache
/// holds about a second of video's working set whatever the duration.
const CORNER_CACHE_FRAMES: u64 = 64;

impl CornerCache {
    fn get(&mut self, key: &BlockKey, frame: u64) -> Option<Arc<Vec<DVec2>>> {
        let e = self.blocks.get_mut(key)?;
        e.1 = e.1.max(frame);
        Some(e.0.clone())
    }

    fn insert(&mut self, key: BlockKey, v: Arc<Vec<DVec2>>, frame: u64) {
        self.newest = self.newest.max(frame);
        if self.newest >= self.swept + CORNER_CACHE_FRAMES {
            let keep = self.newest.saturating_sub(CORNER_CACHE_FRAMES);
            self.blocks.retain(|_, e| e.1 >= keep);
            self.swept = self.newest;
        }
        self.blocks.insert(key, (v, frame));
    }
}

/// The box `(lo, hi)` of each row of `nw` corner normals. A row holding an undefined normal
/// (NaN: a ray the lens model cannot undistort) gets an undefined box, so that no row box
/// containing it is proven to see one plane ([`Renderer::box_surface`] refuses it).
///
/// Two interleaved pairs of bounds per row, each kept in registers: min and max are exact, so
/// the box does not depend on the order of the corners (a running bound over a pixel row's
/// whole band, spilled to the stack, had cost 9 % of `run`).
fn corner_row_boxes(normals: &[DVec2], nw: usize) -> Vec<(DVec2, DVec2)> {
    normals
        .chunks_exact(nw)
        .map(|row| {
            let inf = DVec2::splat(f64::INFINITY);
            let (mut lo, mut hi) = ([inf; 2], [-inf; 2]);
            let mut nan = false;
            let mut pairs = row.chunks_exact(2);
            for p in &mut pairs {
                for (j, n) in p.iter().enumerate() {
                    lo[j] = lo[j].min(*n);
                    hi[j] = hi[j].max(*n);
                    nan |= n.is_nan();
                }
            }
            for n in pairs.remainder() {
                lo[0] = lo[0].min(*n);
                hi[0] = hi[0].max(*n);
                nan |= n.is_nan();
            }
            if nan {
                (DVec2::NAN, DVec2::NAN)
            } else {
                (lo[0].min(lo[1]), hi[0].max(hi[1]))
            }
        })
        .collect()
}

/// `x.floor() as i64` without libm's `floor` call (the x86-64 baseline has no `roundsd`):
/// truncation, one less below zero when it truncated (exact for |x| < 2^63).
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t - i64::from(x < t as f64)
}

/// Ground, roof and up to four tower tops.
const MAX_PLANES: usize = 6;

/// The renderer: a scene, its motion and the options, prepared for fast repeated evaluation.
pub struct Renderer {
    pub(crate) scene: RenderScene,
    pub(crate) options: RenderOptions,
    pub(crate) motion: Arc<dyn SceneMotion>,
    planes: Vec<PlaneSurface>,
    targets: Vec<PreparedTarget>,
    /// Exact undistorted normalised corner coordinates per region (only with lens distortion).
    corner_cache: Mutex<CornerCache>,
    /// Camera and roof states by time (the bits of `t`): the rows of neighbouring tiles share
    /// their instants, and each costs the drift's and the building's sums of sinusoids.
    instant_cache: Mutex<HashMap<u64, Instant>>,
    /// What has been rendered, for [`Renderer::rendered`].
    pub(crate) counters: RenderCounters,
    /// The sun's disc, when the light casts shadows.
    sun: Option<SunDisc>,
    /// The shadows' outlines that do not change with time (empty without a sun).
    fixed_outlines: FixedOutlines,
}

/// Running totals of what a renderer has rendered (every [`super::Frame`] of it together).
#[derive(Debug, Default)]
pub(crate) struct RenderCounters {
    pub(crate) tiles: std::sync::atomic::AtomicU64,
    pub(crate) tile_instants: std::sync::atomic::AtomicU64,
    pub(crate) pixels_read: std::sync::atomic::AtomicU64,
}

/// What a renderer has rendered so far ([`Renderer::rendered`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RenderCount {
    /// Tiles rendered (each once per frame: a frame caches its tiles).
    pub tiles: u64,
    /// The sum over those tiles of the instants their frame's exposure averages (the shading
    /// work scales with it).
    pub tile_instants: u64,
    /// Distinct pixels read from the frames that have been dropped (each frame counts the
    /// union of its reads once, when it is dropped).
    pub pixels_read: u64,
}

/// Instants held before [`Renderer::instant`]'s cache is emptied. The requests for one instant
/// come close together (the tiles of a row, and its motion-blur samples), so a small cache
/// serves them: with 2¹¹ entries `run` takes the CPU time it took with 2¹⁵ and peaks at 87 MB
/// instead of 164 (an instant holds its cast-shadow outlines, some 3 KB); without a cache it
/// takes 5 % more (BENCHMARKS.md, "Memory against duration").
const INSTANT_CACHE: usize = 1 << 11;

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("options", &self.options)
            .field("targets", &self.targets.len())
            .finish()
    }
}

impl Renderer {
    /// Prepares a scene for rendering. Fails on options or geometry the renderer cannot honour.
    pub fn new(
        scene: RenderScene,
        motion: Arc<dyn SceneMotion>,
        options: RenderOptions,
    ) -> Result<Renderer, RenderError> {
        let bad = |reason: String| Err(RenderError::InvalidOptions { reason });
        if options.tile_size == 0 || options.tile_size % 16 != 0 {
            return bad(format!(
                "tile_size {} is not a positive multiple of 16",
                options.tile_size
            ));
        }
        if options.time_samples == 0 || options.silhouette_subsamples == 0 {
            return bad("time_samples and silhouette_subsamples must be at least 1".into());
        }
        if options.psf.supersampling == 0 || options.psf.supersampling > 8 {
            return bad("psf.supersampling must be 1..=8".into());
        }
        let positive = |v: f64| v.partial_cmp(&0.0) == Some(std::cmp::Ordering::Greater);
        if !positive(options.frame_rate_hz)
            || options.exposure_time_s.is_nan()
            || options.exposure_time_s < 0.0
        {
            return bad("frame rate must be positive and exposure non-negative".into());
        }
        if scene.towers.len() + 2 > MAX_PLANES {
            return bad(format!("at most {} towers", MAX_PLANES - 2));
        }
        let mut planes = vec![PlaneSurface {
            z: scene.ground.z_m,
            centre: DVec2::ZERO,
            half: DVec2::splat(f64::INFINITY),
            cos: 1.0,
            sin: 0.0,
            bounded: false,
            moving: false,
            texture: scene.ground.texture.clone(),
            grid: TargetGrid::default(),
            tones: Vec::new(),
            waves: WaveBank::default(),
        }];
        let roof = scene.roof.clone().unwrap_or(super::scene::Roof {
            z_m: 0.0,
            centre: [0.0, 0.0],
            size_m: [0.0, 0.0],
            yaw: 0.0,
            texture: SurfaceTexture::flat([0.0; 3]),
        });
        planes.push(PlaneSurface {
            z: roof.z_m,
            centre: DVec2::from(roof.centre),
            half: DVec2::from(roof.size_m) * 0.5,
            cos: roof.yaw.cos(),
            sin: roof.yaw.sin(),
            bounded: true,
            moving: true,
            texture: roof.texture.clone(),
            grid: TargetGrid::default(),
            tones: Vec::new(),
            waves: WaveBank::default(),
        });
        for t in &scene.towers {
            planes.push(PlaneSurface {
                z: t.z_m,
                centre: DVec2::from(t.centre),
                half: DVec2::from(t.size_m) * 0.5,
                cos: t.yaw.cos(),
                sin: t.yaw.sin(),
                bounded: true,
                moving: false,
                texture: t.texture.clone(),
                grid: TargetGrid::default(),
                tones: Vec::new(),
                waves: WaveBank::default(),
            });
        }
        let mut per_plane: Vec<Vec<(u32, DVec2, f64)>> = vec![Vec::new(); planes.len()];
        let mut targets = Vec::new();
        for (i, t) in scene.targets.iter().enumerate() {
            let p = match t.mount {
                Mount::Ground => GROUND,
                Mount::Roof => {
                    if scene.roof.is_none() {
                        return bad(format!("target {} is on the roof but there is none", t.id));
                    }
                    ROOF
                }
                Mount::Tower(k) => {
                    if k >= scene.towers.len() {
                        return bad(format!("target {} is on tower {k}, which is missing", t.id));
                    }
                    2 + k
                }
            };
            let radius = t.pattern.half_extent_m() * std::f64::consts::SQRT_2;
            let c = DVec2::from(t.centre);
            per_plane[p].push((i as u32, c, radius));
            targets.push(PreparedTarget {
                centre: c,
                cos: t.yaw.cos(),
                sin: t.yaw.sin(),
                radius,
                pattern: t.pattern.clone(),
            });
        }
        for p in planes.iter_mut() {
            p.waves = WaveBank::new(&p.texture.waves);
            if p.texture.seams.is_some() {
                p.tones = (-TONES..TONES).map(|k| p.texture.panel_tone(k)).collect();
            }
        }
        for (p, list) in planes.iter_mut().zip(&per_plane) {
            // Footprints are at most a few centimetres across at the article's ranges.
            p.grid = TargetGrid::build(list, 0.25);
        }
        let light = &scene.light;
        let r = light.sun_angular_radius_rad;
        if light.cast_shadows && !(r.is_finite() && (0.0..=0.05).contains(&r)) {
            return bad(format!(
                "the sun's angular radius {r} rad is outside 0-0.05 (the shadows' small-angle model)"
            ));
        }
        let sun = if light.cast_shadows {
            SunDisc::new(DVec3::from(light.to_sun), r)
        } else {
            None
        };
        let mut renderer = Renderer {
            scene,
            options,
            motion,
            planes,
            targets,
            corner_cache: Mutex::new(CornerCache::default()),
            instant_cache: Mutex::new(HashMap::new()),
            counters: RenderCounters::default(),
            sun,
            fixed_outlines: Vec::new(),
        };
        if let Some(sun) = &renderer.sun {
            renderer.fixed_outlines = renderer.fixed_outlines(sun);
        }
        Ok(renderer)
    }

    /// The scene.
    pub fn scene(&self) -> &RenderScene {
        &self.scene
    }

    /// What the frames of this renderer have rendered and read so far. The counts depend only
    /// on which pixels were read, not on the threads or the order.
    pub fn rendered(&self) -> RenderCount {
        use std::sync::atomic::Ordering::Relaxed;
        RenderCount {
            tiles: self.counters.tiles.load(Relaxed),
            tile_instants: self.counters.tile_instants.load(Relaxed),
            pixels_read: self.counters.pixels_read.load(Relaxed),
        }
    }

    /// The options.
    pub fn options(&self) -> &RenderOptions {
        &self.options
    }

    /// The motion.
    pub fn motion(&self) -> &dyn SceneMotion {
        self.motion.as_ref()
    }

    fn instant(&self, t: f64) -> Instant {
        let key = t.to_bits();
        if let Some(i) = self.instant_cache.lock().expect("cache lock").get(&key) {
            return i.clone();
        }
        let i = self.instant_uncached(t);
        let mut cache = self.instant_cache.lock().expect("cache lock");
        if cache.len() >= INSTANT_CACHE {
            cache.clear();
        }
        cache.insert(key, i.clone());
        i
    }

    fn instant_uncached(&self, t: f64) -> Instant {
        let cam = self.motion.camera_from_world(t);
        let (r_cw, t_cw) = mat3(&cam);
        let r_wc = r_cw.transpose();
        let centre = -(r_wc * t_cw);
        let wr = self.motion.world_from_roof(t);
        let (r_wr, t_wr) = mat3(&wr);
        let r_rw = r_wr.transpose();
        let t_rw = -(r_rw * t_wr);
        let ro = r_rw * centre + t_rw;
        let light = &self.scene.light;
        let mut inst = Instant {
            t,
            r_wc,
            centre,
            r_rw,
            r_wr,
            t_wr,
            ro,
            light_fixed: light.terms(DVec3::Z, t),
            light_moving: light.terms(r_wr * DVec3::Z, t),
            shadows: None,
        };
        if let Some(sun) = &self.sun {
            inst.shadows = Some(Arc::new(self.cast_shadows(&inst, sun)));
        }
        inst
    }

    /// The instant's cast shadows: the building (the roof at the instant, on vertical walls
    /// down to the ground), the tower decks (plates) and the pads (solids), and their outlines
    /// on every plane.
    fn cast_shadows(&self, inst: &Instant, sun: &SunDisc) -> InstantShadows {
        let occluders: Vec<(usize, Occluder)> = (1..self.planes.len())
            .filter_map(|k| self.occluder(k, Some(inst)).map(|o| (k, o)))
            .collect();
        let planes = self
            .planes
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let z = if p.moving {
                    (inst.r_wr * DVec3::new(p.centre.x, p.centre.y, p.z) + inst.t_wr).z
                } else {
                    p.z
                };
                let mut ps = PlaneShadows {
                    lo: DVec2::splat(f64::INFINITY),
                    hi: DVec2::splat(f64::NEG_INFINITY),
                    outlines: Vec::new(),
                };
                for (j, o) in &occluders {
                    if *j == k {
                        continue;
                    }
                    let found = if p.moving || self.planes[*j].moving {
                        boxed_outline(o, sun, z)
                    } else {
                        self.fixed_outlines[k][*j].clone()
                    };
                    if let Some((a, b, outline)) = found {
                        ps.lo = ps.lo.min(a);
                        ps.hi = ps.hi.max(b);
                        ps.outlines.push(outline);
                    }
                }
                ps
            })
            .collect();
        InstantShadows { occluders, planes }
    }

    /// The occluder whose top is plane `k` (not the ground), at `inst` (needed only for the
    /// moving roof); `None` for a plane without area.
    fn occluder(&self, k: usize, inst: Option<&Instant>) -> Option<Occluder> {
        let p = &self.planes[k];
        if !(p.half.x > 0.0 && p.half.y > 0.0 && p.half.is_finite()) {
            return None;
        }
        let ground = self.planes[GROUND].z;
        let local = [
            DVec2::new(-p.half.x, -p.half.y),
            DVec2::new(p.half.x, -p.half.y),
            DVec2::new(p.half.x, p.half.y),
            DVec2::new(-p.half.x, p.half.y),
        ];
        let rest = local
            .map(|v| p.centre + DVec2::new(p.cos * v.x - p.sin * v.y, p.sin * v.x + p.cos * v.y));
        let (top, z_top, z_base) = if p.moving {
            let inst = inst.expect("the moving roof's occluder needs its instant");
            let w = rest.map(|v| inst.r_wr * DVec3::new(v.x, v.y, p.z) + inst.t_wr);
            let z = 0.25 * (w[0].z + w[1].z + w[2].z + w[3].z);
            (w.map(|v| DVec2::new(v.x, v.y)), z, ground)
        } else {
            let solid = self.scene.towers[k - 2].solid && p.z > ground;
            (rest, p.z, if solid { ground } else { p.z })
        };
        Some(Occluder { top, z_top, z_base })
    }

    /// [`FixedOutlines`]: every fixed occluder's outline on every fixed plane.
    fn fixed_outlines(&self, sun: &SunDisc) -> FixedOutlines {
        self.planes
            .iter()
            .enumerate()
            .map(|(k, p)| {
                (0..self.planes.len())
                    .map(|j| {
                        if j == GROUND || j == k || p.moving || self.planes[j].moving {
                            return None;
                        }
                        boxed_outline(&self.occluder(j, None)?, sun, p.z)
                    })
                    .collect()
            })
            .collect()
    }

    /// The share of the sun's disc (0-1) that world point `p` sees past the cast shadows at
    /// `inst`, on plane `k` with footprint `q` (the plane's rest frame), or on a mesh (`None`).
    #[inline]
    fn sun_visible(&self, on: Option<(usize, &[DVec2; 4])>, p: DVec3, inst: &Instant) -> f64 {
        let (Some(sun), Some(sh)) = (&self.sun, &inst.shadows) else {
            return 1.0;
        };
        let hidden: f64 = match on {
            Some((k, q)) => {
                let ps = &sh.planes[k];
                if !(p.x >= ps.lo.x && p.x <= ps.hi.x && p.y >= ps.lo.y && p.y <= ps.hi.y) {
                    return 1.0;
                }
                let pl = &self.planes[k];
                let qw = if pl.moving {
                    q.map(|v| {
                        let w = inst.r_wr * DVec3::new(v.x, v.y, pl.z) + inst.t_wr;
                        DVec2::new(w.x, w.y)
                    })
                } else {
                    *q
                };
                ps.outlines.iter().map(|o| o.hidden(sun, p, &qw)).sum()
            }
            None => sh
                .occluders
                .iter()
                .map(|(_, o)| o.hidden_share(sun, p))
                .sum(),
        };
        (1.0 - hidden).max(0.0)
    }

    /// The instants averaged for pixel row `row` of frame `frame` with `n` samples.
    pub fn row_times(&self, frame: u64, row: i64, n: u32) -> Vec<f64> {
        let o = &self.options;
        let t0 = o.row_start_time(frame, row as f64, self.scene.camera.height);
        if !o.motion_blur || n <= 1 {
            return vec![t0 + 0.5 * o.exposure_time_s];
        }
        (0..n)
            .map(|j| t0 + (f64::from(j) + 0.5) / f64::from(n) * o.exposure_time_s)
            .collect()
    }

    /// How many instants frame `frame` needs: enough that no target (nor the image corners on the
    /// ground) moves more than `time_sample_step_px` between instants, capped by `time_samples`.
    /// A function of the frame only, so every tile of a frame uses the same count.
    pub fn time_samples_for_frame(&self, frame: u64) -> u32 {
        let o = &self.options;
        if !o.motion_blur || o.time_samples <= 1 || o.exposure_time_s == 0.0 {
            return 1;
        }
        let cam = &self.scene.camera;
        let h = cam.height;
        let mut pts: Vec<(DVec3, bool)> = self
            .scene
            .targets
            .iter()
            .map(|t| {
                let z = match t.mount {
                    Mount::Ground => self.scene.ground.z_m,
                    Mount::Roof => self.planes[ROOF].z,
                    Mount::Tower(k) => self.planes[2 + k].z,
                };
                (
                    DVec3::new(t.centre[0], t.centre[1], z),
                    t.mount == Mount::Roof,
                )
            })
            .collect();
        // The ground seen at the image corners and centre (camera motion).
        let t_mid = o.row_start_time(frame, f64::from(h) / 2.0, h);
        let inst = self.instant(t_mid);
        for (u, v) in [
            (0.0, 0.0),
            (f64::from(cam.width), 0.0),
            (0.0, f64::from(h)),
            (f64::from(cam.width), f64::from(h)),
            (f64::from(cam.width) / 2.0, f64::from(h) / 2.0),
        ] {
            if let Ok(ray) = cam.unproject(Point2::new(u, v)) {
                let d = inst.r_wc * DVec3::new(ray.x, ray.y, ray.z);
                if d.z < 0.0 {
                    let s = (self.scene.ground.z_m - inst.centre.z) / d.z;
                    pts.push((inst.centre + s * d, false));
                }
            }
        }
        let mut worst: f64 = 0.0;
        for (p, on_roof) in pts {
            let project = |t: f64| -> Option<DVec2> {
                let i = self.instant(t);
                let w = if on_roof { i.r_wr * p + i.t_wr } else { p };
                let c = i.r_wc.transpose() * (w - i.centre);
                if c.z <= 0.0 {
                    return None;
                }
                Some(DVec2::new(cam.fx * c.x / c.z, cam.fy * c.y / c.z))
            };
            let t0 = o.row_start_time(frame, f64::from(h) / 2.0, h);
            if let (Some(a), Some(b)) = (project(t0), project(t0 + o.exposure_time_s)) {
                worst = worst.max((b - a).length());
            }
        }
        let n = (worst / o.time_sample_step_px.max(1e-9)).ceil() as u32;
        n.clamp(1, o.time_samples)
    }

    /// Normalised undistorted coordinates of the corner grid of a region at sub-pixel factor `s`:
    /// `(w s + 1) x (h s + 1)` corners, corner `(i, j)` at pixel `(x0 - ½ + i/s, y0 - ½ + j/s)`.
    /// Cached per region (with lens distortion) for the frames that follow `frame`.
    fn corner_normals(
        &self,
        frame: u64,
        x0: i64,
        y0: i64,
        w: usize,
        h: usize,
        s: u32,
    ) -> Arc<Vec<DVec2>> {
        let cam = &self.scene.camera;
        let nw = w * s as usize + 1;
        let nh = h * s as usize + 1;
        let si = i64::from(s);
        let sf = f64::from(s);
        // Corner (I, J) in absolute sub-pixel corner indices, so that its value does not depend
        // on the region that asks for it.
        let corner = |ci: i64, cj: i64| {
            let p = Point2::new(ci as f64 / sf - 0.5, cj as f64 / sf - 0.5);
            let n = cam.pixel_to_normalized(p);
            let u = if cam.distortion.is_none() {
                n
            } else {
                cam.distortion
                    .undistort(n)
                    .unwrap_or(Point2::new(f64::NAN, f64::NAN))
            };
            DVec2::new(u.x, u.y)
        };
        let (i0, j0) = (x0 * si, y0 * si);
        if cam.distortion.is_none() {
            // A pinhole: `pixel_to_normalized` of every corner, its row and column parts
            // computed once (the same operations in the same order, so the same bits, as
            // `corner`), leaving one subtraction and one division per corner, which vectorise.
            let col: Vec<f64> = (0..nw as i64)
                .map(|i| ((i0 + i) as f64 / sf - 0.5) - cam.cx)
                .collect();
            let mut v = Vec::with_capacity(nw * nh);
            for j in 0..nh as i64 {
                let y = (((j0 + j) as f64 / sf - 0.5) - cam.cy) / cam.fy;
                let sy = cam.skew * y;
                v.extend(col.iter().map(|&a| DVec2::new((a - sy) / cam.fx, y)));
            }
            debug_assert!(v.iter().zip(0..).all(|(n, k)| {
                let c = corner(i0 + (k % nw) as i64, j0 + (k / nw) as i64);
                n.x.to_bits() == c.x.to_bits() && n.y.to_bits() == c.y.to_bits()
            }));
            return Arc::new(v);
        }
        let b = CORNER_BLOCK_PX * si;
        let (i1, j1) = (i0 + nw as i64 - 1, j0 + nh as i64 - 1);
        let (bx0, bx1) = (i0.div_euclid(b), i1.div_euclid(b));
        let (by0, by1) = (j0.div_euclid(b), j1.div_euclid(b));
        let keys: Vec<BlockKey> = (by0..=by1)
            .flat_map(|by| (bx0..=bx1).map(move |bx| (bx, by, s)))
            .collect();
        let mut blocks: Vec<Option<Arc<Vec<DVec2>>>> = {
            let mut c = self.corner_cache.lock().expect("cache lock");
            keys.iter().map(|k| c.get(k, frame)).collect()
        };
        let mut fresh = Vec::new();
        for (k, slot) in keys.iter().zip(blocks.iter_mut()) {
            if slot.is_none() {
                let (bx, by, _) = *k;
                let mut v = Vec::with_capacity((b * b) as usize);
                for j in 0..b {
                    for i in 0..b {
                        v.push(corner(bx * b + i, by * b + j));
                    }
                }
                let v = Arc::new(v);
                fresh.push((*k, v.clone()));
                *slot = Some(v);
            }
        }
        if !fresh.is_empty() {
            let mut c = self.corner_cache.lock().expect("cache lock");
            for (k, v) in fresh {
                c.insert(k, v, frame);
            }
        }
        let ncols = (bx1 - bx0 + 1) as usize;
        let mut v = Vec::with_capacity(nw * nh);
        for cj in j0..=j1 {
            let by = cj.div_euclid(b);
            let row = (cj - by * b) as usize * b as usize;
            for bx in bx0..=bx1 {
                let block = blocks[(by - by0) as usize * ncols + (bx - bx0) as usize]
                    .as_ref()
                    .expect("every block is filled");
                let lo = i0.max(bx * b);
                let hi = i1.min(bx * b + b - 1);
                let (a, z) = ((lo - bx * b) as usize, (hi - bx * b) as usize);
                v.extend_from_slice(&block[row + a..=row + z]);
            }
        }
        Arc::new(v)
    }

    /// Where the ray with camera-frame direction `(n.x, n.y, 1)` meets every plane, and which
    /// surface it sees first.
    #[inline]
    fn hit(&self, inst: &Instant, n: DVec2) -> CornerHit {
        let d = inst.r_wc * DVec3::new(n.x, n.y, 1.0);
        let o = inst.centre;
        let mut best_t = f64::INFINITY;
        let mut surface = SKY;
        let mut on_plane = [DVec2::ZERO; MAX_PLANES];
        for (k, p) in self.planes.iter().enumerate() {
            let (s, q) = plane_point(p, inst, d);
            on_plane[k] = q;
            if s.is_nan() || s <= 0.0 || s >= best_t {
                continue;
            }
            if p.bounded {
                let r = q - p.centre;
                let lx = p.cos * r.x + p.sin * r.y;
                let ly = -p.sin * r.x + p.cos * r.y;
                if lx.abs() > p.half.x || ly.abs() > p.half.y {
                    continue;
                }
            }
            best_t = s;
            surface = k as u16;
        }
        for (m, mesh) in self.scene.meshes.iter().enumerate() {
            if let Some(h) = mesh.intersect(o, d)
                && h.t < best_t
            {
                best_t = h.t;
                surface = (self.planes.len() + m) as u16;
            }
        }
        CornerHit { surface, on_plane }
    }

    /// Whether the footprint quad `q` on plane `k` may meet a target edge: some target whose
    /// bounding circle it meets neither misses it (exact coverage) nor holds it inside one of
    /// its colours ([`super::pattern::TargetPattern::single_colour`]). Otherwise the pixel is one footprint.
    fn needs_subpixels(&self, k: usize, q: &[DVec2; 4]) -> bool {
        let p = &self.planes[k];
        let c = (q[0] + q[1] + q[2] + q[3]) * 0.25;
        let ids = p.grid.lookup(c);
        if ids.is_empty() {
            return false;
        }
        let reach = q.iter().map(|v| (*v - c).length()).fold(0.0, f64::max);
        // Bounding circles first, then the exact coverage (a footprint it misses is background).
        ids.iter().any(|&i| {
            let t = &self.targets[i as usize];
            if (c - t.centre).length() > t.radius + reach {
                return false;
            }
            let local: [Point2; 4] = std::array::from_fn(|j| {
                let r = q[j] - t.centre;
                Point2::new(t.cos * r.x + t.sin * r.y, -t.sin * r.x + t.cos * r.y)
            });
            if t.pattern.single_colour(&local).is_some() {
                return false;
            }
            let cov = t.pattern.coverage(&local);
            !(cov.uncovered == 1.0 && cov.covered_rgb == [0.0; 3])
        })
    }

    /// Linear RGB of the footprint quad `q` (pixel corners TL, TR, BR, BL) on plane `k`.
    fn shade_quad(&self, k: usize, q: &[DVec2; 4], inst: &Instant) -> [f64; 3] {
        let p = &self.planes[k];
        let c = (q[0] + q[1] + q[2] + q[3]) * 0.25;
        let mut acc = [0.0f64; 3];
        let mut covered = 0.0f64;
        let ids = p.grid.lookup(c);
        if !ids.is_empty() {
            let reach = (q[0] - c)
                .length()
                .max((q[1] - c).length())
                .max((q[2] - c).length())
                .max((q[3] - c).length());
            for &i in ids {
                let t = &self.targets[i as usize];
                if (c - t.centre).length() > t.radius + reach {
                    continue;
                }
                let local: [Point2; 4] = std::array::from_fn(|j| {
                    let r = q[j] - t.centre;
                    Point2::new(t.cos * r.x + t.sin * r.y, -t.sin * r.x + t.cos * r.y)
                });
                let cov: Coverage = t.pattern.coverage(&local);
                for (a, v) in acc.iter_mut().zip(cov.covered_rgb) {
                    *a += v;
                }
                covered += 1.0 - cov.uncovered;
            }
        }
        let unc = (1.0 - covered).max(0.0);
        // Wholly on targets: the background (finite) would be weighted by zero.
        let bg = if unc > 0.0 {
            self.texture_box(p, q, c)
        } else {
            [0.0; 3]
        };
        let e = self.light_at(k, c, q, inst);
        [
            e * (acc[0] + unc * bg[0]),
            e * (acc[1] + unc * bg[1]),
            e * (acc[2] + unc * bg[2]),
        ]
    }

    /// The box filter of a surface's albedo over a footprint (rest frame X, Y).
    fn texture_box(&self, p: &PlaneSurface, q: &[DVec2; 4], c: DVec2) -> [f64; 3] {
        let tex = &p.texture;
        if !self.options.background_texture || (tex.waves.is_empty() && tex.seams.is_none()) {
            return tex.base_rgb;
        }
        let to_local = |v: DVec2| DVec2::new(p.cos * v.x + p.sin * v.y, -p.sin * v.x + p.cos * v.y);
        let lc = to_local(c - p.centre);
        let a = to_local(((q[1] - q[0]) + (q[2] - q[3])) * 0.5);
        let b = to_local(((q[3] - q[0]) + (q[2] - q[1])) * 0.5);
        let m = 1.0 + p.waves.modulation_box(lc, a, b);
        let tone = match tex.seams {
            None => 1.0,
            Some(s) => {
                let lq: [DVec2; 4] = std::array::from_fn(|j| to_local(q[j] - p.centre));
                let xmin = lq.iter().map(|v| v.x).fold(f64::INFINITY, f64::min);
                let xmax = lq.iter().map(|v| v.x).fold(f64::NEG_INFINITY, f64::max);
                let g = 0.5 * s.width_m;
                let k_lo = floor_i64((xmin - s.origin_x_m + g) / s.spacing_m);
                let k_hi = floor_i64((xmax - s.origin_x_m - g) / s.spacing_m);
                let k_c = floor_i64((lc.x - s.origin_x_m) / s.spacing_m);
                // Any seam band within [xmin, xmax]?
                let first_seam = -floor_i64(-((xmin - s.origin_x_m - g) / s.spacing_m));
                let seam_x = s.origin_x_m + first_seam as f64 * s.spacing_m;
                if seam_x - g > xmax && k_lo == k_hi {
                    p.tone(tex, k_c)
                } else {
                    // Partition [xmin, xmax] into panel and seam intervals and clip exactly.
                    let poly: Vec<Point2> = lq.iter().map(|v| Point2::new(v.x, v.y)).collect();
                    let total = polygon_area(&poly).max(1e-300);
                    let mut sum = 0.0;
                    let k0 = floor_i64((xmin - s.origin_x_m) / s.spacing_m) - 1;
                    let k1 = floor_i64((xmax - s.origin_x_m) / s.spacing_m) + 1;
                    for kk in k0..=k1 {
                        let x_seam = s.origin_x_m + kk as f64 * s.spacing_m;
                        // Seam band [x_seam - g, x_seam + g], then panel kk up to the next band.
                        let bands = [
                            (x_seam - g, x_seam + g, s.darkening),
                            (x_seam + g, x_seam + s.spacing_m - g, p.tone(tex, kk)),
                        ];
                        for (xa, xb, val) in bands {
                            if xb < xmin || xa > xmax {
                                continue;
                            }
                            let piece = clip_half_plane(&poly, [-1.0, 0.0], -xa);
                            let piece = clip_half_plane(&piece, [1.0, 0.0], xb);
                            sum += val * polygon_area(&piece);
                        }
                    }
                    sum / total
                }
            }
        };
        let f = m * tone;
        [
            tex.base_rgb[0] * f,
            tex.base_rgb[1] * f,
            tex.base_rgb[2] * f,
        ]
    }

    /// If every ray through the normalised box `[lo, hi]` provably sees plane `k` first (inside
    /// its rectangle, in front of every other plane whose rectangle it meets, no meshes), `k`.
    /// Conservative: `None` whenever it cannot prove it. A corner inside the box then hits `k`
    /// in [`Renderer::hit`] with the same `plane_point`, so the shortcut changes no value.
    fn box_surface(&self, inst: &Instant, lo: DVec2, hi: DVec2) -> Option<usize> {
        if !(self.scene.meshes.is_empty() && lo.is_finite() && hi.is_finite()) {
            return None;
        }
        const EPS: f64 = 1e-7;
        let ns = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
        let ds = ns.map(|n| inst.r_wc * DVec3::new(n.x, n.y, 1.0));
        let mut depth = [[0.0f64; 4]; MAX_PLANES];
        let mut full = [false; MAX_PLANES];
        for (j, p) in self.planes.iter().enumerate() {
            if p.bounded && (p.half.x <= 0.0 || p.half.y <= 0.0) {
                continue;
            }
            let mut q = [DVec2::ZERO; 4];
            for c in 0..4 {
                let (s, pt) = plane_point(p, inst, ds[c]);
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                depth[j][c] = s;
                q[c] = pt;
            }
            if !p.bounded {
                full[j] = true;
                continue;
            }
            let l = q.map(|v| {
                let r = v - p.centre;
                DVec2::new(p.cos * r.x + p.sin * r.y, -p.sin * r.x + p.cos * r.y)
            });
            if l.iter()
                .all(|v| v.x.abs() < p.half.x - EPS && v.y.abs() < p.half.y - EPS)
            {
                full[j] = true;
            } else if !quad_outside_rect(&l, p.half, EPS) {
                return None;
            }
        }
        let n = self.planes.len();
        let k = (0..n)
            .filter(|&j| full[j])
            .min_by(|&a, &b| depth[a][0].total_cmp(&depth[b][0]))?;
        for j in (0..n).filter(|&j| j != k && full[j]) {
            // The sign of s_j - s_k is that of a linear form over the box: check its corners.
            if !(0..4).all(|c| depth[j][c] > depth[k][c] * (1.0 + 1e-9)) {
                return None;
            }
        }
        Some(k)
    }

    /// The pixel-level corner points of corner row `crow` (sub-pixel grid row index) on plane
    /// `k`, or the full hits when no plane is proven: fills `pts`/`hits` for `i = 0..=w`.
    #[allow(clippy::too_many_arguments)]
    fn corner_row(
        &self,
        inst: &Instant,
        uni: Option<usize>,
        normals: &[DVec2],
        start: usize,
        step: usize,
        count: usize,
        pts: &mut [DVec2],
        hits: &mut [CornerHit],
    ) {
        match uni {
            Some(k) => {
                let p = &self.planes[k];
                for (i, q) in pts.iter_mut().take(count).enumerate() {
                    let n = normals[start + i * step];
                    *q = plane_point(p, inst, inst.r_wc * DVec3::new(n.x, n.y, 1.0)).1;
                }
            }
            None => {
                for (i, h) in hits.iter_mut().take(count).enumerate() {
                    *h = self.hit(inst, normals[start + i * step]);
                }
            }
        }
    }

    /// The quad of corners `(i, i + 1)` of two corner rows on one plane, if all four see it.
    #[inline]
    fn row_quad(
        &self,
        uni: Option<usize>,
        i: usize,
        pt: &[DVec2],
        pb: &[DVec2],
        ht: &[CornerHit],
        hb: &[CornerHit],
    ) -> Option<(usize, [DVec2; 4])> {
        match uni {
            Some(k) => Some((k, [pt[i], pt[i + 1], pb[i + 1], pb[i]])),
            None => {
                let c = [&ht[i], &ht[i + 1], &hb[i + 1], &hb[i]];
                let sfc = c[0].surface;
                if !(c.iter().all(|h| h.surface == sfc) && (sfc as usize) < self.planes.len()) {
                    return None;
                }
                let k = sfc as usize;
                Some((
                    k,
                    [
                        c[0].on_plane[k],
                        c[1].on_plane[k],
                        c[2].on_plane[k],
                        c[3].on_plane[k],
                    ],
                ))
            }
        }
    }

    /// What the region swept by a pixel's quads `q0` (first instant) and `q1` (last) on plane
    /// `k` meets: no target ([`Sweep::Background`]), the inside of one colour of one target
    /// ([`Sweep::OneColour`]), or possibly an edge ([`Sweep::Edge`]).
    fn sweep_class(&self, k: usize, q0: &[DVec2; 4], q1: &[DVec2; 4]) -> Sweep {
        let p = &self.planes[k];
        let c = (q0[0] + q0[1] + q0[2] + q0[3] + q1[0] + q1[1] + q1[2] + q1[3]) * 0.125;
        let reach = q0
            .iter()
            .chain(q1.iter())
            .map(|v| (*v - c).length())
            .fold(0.0, f64::max);
        // The grid's cells hold targets within 0.25 m of them.
        if reach > 0.2 {
            return Sweep::Edge;
        }
        let ids = p.grid.lookup(c);
        // A target whose bounding circle is met may still miss the swept box: ask its exact
        // coverage of the box around the eight corners (widened by a tenth of the sweep).
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for v in q0.iter().chain(q1.iter()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        let pad = DVec2::splat(0.1 * (c_of(q1) - c_of(q0)).length() + 1e-9);
        let (lo, hi) = (lo - pad, hi + pad);
        let corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
        let mut class = Sweep::Background;
        for &i in ids {
            let t = &self.targets[i as usize];
            if (c - t.centre).length() > t.radius + reach {
                continue;
            }
            let local: [Point2; 4] = std::array::from_fn(|j| {
                let r = corners[j] - t.centre;
                Point2::new(t.cos * r.x + t.sin * r.y, -t.sin * r.x + t.cos * r.y)
            });
            if let Some(rgb) = t.pattern.single_colour(&local) {
                if class != Sweep::Background {
                    return Sweep::Edge;
                }
                class = Sweep::OneColour(rgb);
                continue;
            }
            let cov = t.pattern.coverage(&local);
            if !(cov.uncovered == 1.0 && cov.covered_rgb == [0.0; 3]) {
                return Sweep::Edge;
            }
        }
        class
    }

    /// The irradiance at the centre `c` (rest frame) of a footprint `q` on plane `k` at `inst`,
    /// with the share of the sun its cast shadows leave ([`Renderer::sun_visible`]; the
    /// footprint is used only by a point sun's hard shadow edges).
    #[inline]
    fn light_at(&self, k: usize, c: DVec2, q: &[DVec2; 4], inst: &Instant) -> f64 {
        let p = &self.planes[k];
        let (world, terms) = if p.moving {
            (
                inst.r_wr * DVec3::new(c.x, c.y, p.z) + inst.t_wr,
                &inst.light_moving,
            )
        } else {
            (DVec3::new(c.x, c.y, p.z), &inst.light_fixed)
        };
        let vis = self.sun_visible(Some((k, q)), world, inst);
        self.scene.light.irradiance_shaded(terms, world, vis)
    }

    /// Linear RGB of a footprint that stays inside one target colour `rgb` through the exposure
    /// (quads `q0` at the first instant, `q1` at the last): the colour lit at the middle instant
    /// `mid` at the middle centre, as [`Renderer::shade_sweep`] lights the background.
    fn shade_sweep_colour(
        &self,
        k: usize,
        q0: &[DVec2; 4],
        q1: &[DVec2; 4],
        rgb: [f64; 3],
        mid: &Instant,
    ) -> [f64; 3] {
        let c = (c_of(q0) + c_of(q1)) * 0.5;
        let qm: [DVec2; 4] = std::array::from_fn(|j| (q0[j] + q1[j]) * 0.5);
        let e = self.light_at(k, c, &qm, mid);
        [e * rgb[0], e * rgb[1], e * rgb[2]]
    }

    /// Linear RGB of a background-only footprint averaged over `n` equally spaced instants of
    /// the exposure, in closed form: the footprint moves linearly from `q0` (first instant) to
    /// `q1` (last) during the 2 ms exposure, so each texture wave's average over the instants
    /// is a Dirichlet kernel (`sinc(nδ/2) / sinc(δ/2)` of its phase step δ); lit at the middle
    /// instant `mid`. `None` when a panel seam may fall in the swept footprint (the caller then
    /// integrates instant by instant).
    fn shade_sweep(
        &self,
        k: usize,
        q0: &[DVec2; 4],
        q1: &[DVec2; 4],
        n: u32,
        mid: &Instant,
    ) -> Option<[f64; 3]> {
        let p = &self.planes[k];
        let c0 = (q0[0] + q0[1] + q0[2] + q0[3]) * 0.25;
        let c1 = (q1[0] + q1[1] + q1[2] + q1[3]) * 0.25;
        let c = (c0 + c1) * 0.5;
        let tex = &p.texture;
        let bg =
            if !self.options.background_texture || (tex.waves.is_empty() && tex.seams.is_none()) {
                tex.base_rgb
            } else {
                let to_local =
                    |v: DVec2| DVec2::new(p.cos * v.x + p.sin * v.y, -p.sin * v.x + p.cos * v.y);
                let lc = to_local(c - p.centre);
                let axes = |q: &[DVec2; 4]| {
                    (
                        ((q[1] - q[0]) + (q[2] - q[3])) * 0.5,
                        ((q[3] - q[0]) + (q[2] - q[1])) * 0.5,
                    )
                };
                let (a0, b0) = axes(q0);
                let (a1, b1) = axes(q1);
                let a = to_local((a0 + a1) * 0.5);
                let b = to_local((b0 + b1) * 0.5);
                let step = to_local(c1 - c0) / f64::from(n.max(2) - 1);
                let m = 1.0 + p.waves.modulation_sweep(lc, a, b, step, n);
                let tone = match tex.seams {
                    None => 1.0,
                    Some(s) => {
                        let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
                        for v in q0.iter().chain(q1.iter()) {
                            let x = to_local(*v - p.centre).x;
                            xmin = xmin.min(x);
                            xmax = xmax.max(x);
                        }
                        let g = 0.5 * s.width_m;
                        let k_lo = floor_i64((xmin - s.origin_x_m + g) / s.spacing_m);
                        let k_hi = floor_i64((xmax - s.origin_x_m - g) / s.spacing_m);
                        let first_seam = -floor_i64(-((xmin - s.origin_x_m - g) / s.spacing_m));
                        let seam_x = s.origin_x_m + first_seam as f64 * s.spacing_m;
                        if !(seam_x - g > xmax && k_lo == k_hi) {
                            return None;
                        }
                        let k_c = floor_i64((lc.x - s.origin_x_m) / s.spacing_m);
                        p.tone(tex, k_c)
                    }
                };
                let f = m * tone;
                [
                    tex.base_rgb[0] * f,
                    tex.base_rgb[1] * f,
                    tex.base_rgb[2] * f,
                ]
            };
        let qm: [DVec2; 4] = std::array::from_fn(|j| (q0[j] + q1[j]) * 0.5);
        let e = self.light_at(k, c, &qm, mid);
        Some([e * bg[0], e * bg[1], e * bg[2]])
    }

    /// Linear RGB of the scene box-filtered over the `w s x h s` sub-pixel footprints of a region,
    /// averaged over `n_time` instants per row (row-wise rolling shutter). Sub-pixel `(i, j)`
    /// covers pixel coordinates `[x0 - ½ + i/s, x0 - ½ + (i+1)/s] x [...]`.
    ///
    /// Per row, cheapest first: pixels whose footprint stays on one plane and off every target
    /// through the exposure are integrated once in closed form over the instants and spread over
    /// their sub-pixels; then, per instant, pixels off the targets are integrated once at pixel
    /// level and spread; only the rest (target edges, silhouettes) use the sub-pixel footprints.
    /// A row whose corner box provably sees one plane skips the other planes' intersections.
    /// Every choice is made per pixel from its own footprints, so a pixel's value does not
    /// depend on the region it was rendered in.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn radiance_region(
        &self,
        frame: u64,
        x0: i64,
        y0: i64,
        w: usize,
        h: usize,
        s: u32,
        n_time: u32,
    ) -> Vec<[f32; 3]> {
        let su = s as usize;
        let fw = w * su;
        let nw = fw + 1;
        let normals = self.corner_normals(frame, x0, y0, w, h, s);
        let normals: &[DVec2] = &normals;
        let mut out = vec![[0.0f32; 3]; fw * h * su];
        let blank = CornerHit {
            surface: SKY,
            on_plane: [DVec2::ZERO; MAX_PLANES],
        };
        let mut top = vec![blank; nw];
        let mut bot = vec![blank; nw];
        let mut pt = vec![DVec2::ZERO; nw];
        let mut pb = vec![DVec2::ZERO; nw];
        // Pixel-level corners at the first and last instants (sweep pass).
        let mut s_pt = [vec![DVec2::ZERO; w + 1], vec![DVec2::ZERO; w + 1]];
        let mut s_pb = [vec![DVec2::ZERO; w + 1], vec![DVec2::ZERO; w + 1]];
        let mut s_ht = [vec![blank; w + 1], vec![blank; w + 1]];
        let mut s_hb = [vec![blank; w + 1], vec![blank; w + 1]];
        let sub = self.options.silhouette_subsamples.max(1) as usize;
        let mut done = vec![false; w];
        let mut coarse = vec![false; w];
        let mut spans: Vec<(usize, usize)> = Vec::new();
        let spread = |out: &mut [[f32; 3]], py: usize, px: usize, wt: f64, v: [f64; 3]| {
            let add = [(wt * v[0]) as f32, (wt * v[1]) as f32, (wt * v[2]) as f32];
            for fy in 0..su {
                let row = py * su + fy;
                for o in &mut out[row * fw + px * su..row * fw + (px + 1) * su] {
                    o[0] += add[0];
                    o[1] += add[1];
                    o[2] += add[2];
                }
            }
        };
        let row_boxes = corner_row_boxes(normals, nw);
        for py in 0..h {
            let times = self.row_times(frame, y0 + py as i64, n_time);
            let wt = 1.0 / times.len() as f64;
            // The box of this row's corner normals (all sub-pixel corners): the union of its
            // corner rows' boxes.
            let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for &(a, b) in &row_boxes[py * su..=(py + 1) * su] {
                lo = lo.min(a);
                hi = hi.max(b);
                if a.is_nan() {
                    (lo, hi) = (DVec2::NAN, DVec2::NAN);
                    break;
                }
            }
            let (ct, cb) = (py * su * nw, (py + 1) * su * nw);
            done.fill(false);
            if times.len() > 1 {
                let ends = [times[0], times[times.len() - 1]];
                let mut s_uni = [None; 2];
                for (e, &t) in ends.iter().enumerate() {
                    let inst = self.instant(t);
                    s_uni[e] = self.box_surface(&inst, lo, hi);
                    self.corner_row(
                        &inst,
                        s_uni[e],
                        normals,
                        ct,
                        su,
                        w + 1,
                        &mut s_pt[e],
                        &mut s_ht[e],
                    );
                    self.corner_row(
                        &inst,
                        s_uni[e],
                        normals,
                        cb,
                        su,
                        w + 1,
                        &mut s_pb[e],
                        &mut s_hb[e],
                    );
                }
                let mid = self.instant(0.5 * (ends[0] + ends[1]));
                for (px, d) in done.iter_mut().enumerate() {
                    let qa = self.row_quad(s_uni[0], px, &s_pt[0], &s_pb[0], &s_ht[0], &s_hb[0]);
                    let qb = self.row_quad(s_uni[1], px, &s_pt[1], &s_pb[1], &s_ht[1], &s_hb[1]);
                    let (Some((ka, q0)), Some((kb, q1))) = (qa, qb) else {
                        continue;
                    };
                    if ka != kb {
                        continue;
                    }
                    let v = match self.sweep_class(ka, &q0, &q1) {
                        Sweep::Edge => continue,
                        Sweep::OneColour(rgb) => self.shade_sweep_colour(ka, &q0, &q1, rgb, &mid),
                        Sweep::Background => {
                            match self.shade_sweep(ka, &q0, &q1, times.len() as u32, &mid) {
                                Some(v) => v,
                                None => continue,
                            }
                        }
                    };
                    spread(&mut out, py, px, 1.0, v);
                    *d = true;
                }
                if done.iter().all(|&d| d) {
                    continue;
                }
            }
            for &t in &times {
                let inst = self.instant(t);
                let uni = self.box_surface(&inst, lo, hi);
                coarse.copy_from_slice(&done);
                // Pixel-level pass: one footprint per pixel for pixels off every target.
                self.corner_row(&inst, uni, normals, ct, su, w + 1, &mut pt, &mut top);
                self.corner_row(&inst, uni, normals, cb, su, w + 1, &mut pb, &mut bot);
                for (px, cd) in coarse.iter_mut().enumerate() {
                    if *cd {
                        continue;
                    }
                    let Some((k, q)) = self.row_quad(uni, px, &pt, &pb, &top, &bot) else {
                        continue;
                    };
                    if su > 1 && self.needs_subpixels(k, &q) {
                        continue;
                    }
                    let v = self.shade_quad(k, &q, &inst);
                    spread(&mut out, py, px, wt, v);
                    *cd = true;
                }
                if coarse.iter().all(|&d| d) {
                    continue;
                }
                // Sub-pixel footprints for the rest.
                // Only the sub-pixel corners of the pixels left: runs of them share corners.
                spans.clear();
                let mut px = 0;
                while px < w {
                    if coarse[px] {
                        px += 1;
                        continue;
                    }
                    let a = px;
                    while px < w && !coarse[px] {
                        px += 1;
                    }
                    spans.push((a * su, px * su + 1 - a * su));
                }
                for &(a, n) in &spans {
                    self.corner_row(
                        &inst,
                        uni,
                        normals,
                        ct + a,
                        1,
                        n,
                        &mut pt[a..],
                        &mut top[a..],
                    );
                }
                for fy in 0..su {
                    let row = py * su + fy;
                    for &(a, n) in &spans {
                        self.corner_row(
                            &inst,
                            uni,
                            normals,
                            (row + 1) * nw + a,
                            1,
                            n,
                            &mut pb[a..],
                            &mut bot[a..],
                        );
                    }
                    for fx in 0..fw {
                        if coarse[fx / su] {
                            continue;
                        }
                        let v = match self.row_quad(uni, fx, &pt, &pb, &top, &bot) {
                            Some((k, q)) => self.shade_quad(k, &q, &inst),
                            None => {
                                let n = [
                                    normals[row * nw + fx],
                                    normals[row * nw + fx + 1],
                                    normals[(row + 1) * nw + fx + 1],
                                    normals[(row + 1) * nw + fx],
                                ];
                                self.shade_mixed(&n, sub, &inst)
                            }
                        };
                        let o = &mut out[row * fw + fx];
                        o[0] += (wt * v[0]) as f32;
                        o[1] += (wt * v[1]) as f32;
                        o[2] += (wt * v[2]) as f32;
                    }
                    std::mem::swap(&mut top, &mut bot);
                    std::mem::swap(&mut pt, &mut pb);
                }
            }
        }
        out
    }

    /// A footprint that straddles a silhouette: split into `sub x sub` parts, each integrated
    /// exactly on the surface its centre sees (meshes: point-shaded at the centre).
    fn shade_mixed(&self, n: &[DVec2; 4], sub: usize, inst: &Instant) -> [f64; 3] {
        let bil = |u: f64, v: f64| {
            (n[0] * (1.0 - u) + n[1] * u) * (1.0 - v) + (n[3] * (1.0 - u) + n[2] * u) * v
        };
        let mut acc = [0.0f64; 3];
        let inv = 1.0 / sub as f64;
        for j in 0..sub {
            for i in 0..sub {
                let (u0, v0) = (i as f64 * inv, j as f64 * inv);
                let centre = bil(u0 + 0.5 * inv, v0 + 0.5 * inv);
                let hc = self.hit(inst, centre);
                let v = match hc.surface {
                    SKY => [0.0; 3],
                    k if (k as usize) < self.planes.len() => {
                        let k = k as usize;
                        let q = [
                            self.hit(inst, bil(u0, v0)).on_plane[k],
                            self.hit(inst, bil(u0 + inv, v0)).on_plane[k],
                            self.hit(inst, bil(u0 + inv, v0 + inv)).on_plane[k],
                            self.hit(inst, bil(u0, v0 + inv)).on_plane[k],
                        ];
                        self.shade_quad(k, &q, inst)
                    }
                    m => {
                        let mesh = &self.scene.meshes[m as usize - self.planes.len()];
                        let d = inst.r_wc * DVec3::new(centre.x, centre.y, 1.0);
                        match mesh.intersect(inst.centre, d) {
                            Some(h) => {
                                let p = inst.centre + h.t * d;
                                let light = &self.scene.light;
                                let vis = self.sun_visible(None, p, inst);
                                let e =
                                    light.irradiance_shaded(&light.terms(h.normal, inst.t), p, vis);
                                [
                                    e * mesh.albedo_rgb[0],
                                    e * mesh.albedo_rgb[1],
                                    e * mesh.albedo_rgb[2],
                                ]
                            }
                            None => [0.0; 3],
                        }
                    }
                };
                for (a, x) in acc.iter_mut().zip(v) {
                    *a += x;
                }
            }
        }
        let k = inv * inv;
        [acc[0] * k, acc[1] * k, acc[2] * k]
    }

    /// The relative illumination of the lens at pixel `(x, y)`.
    pub fn vignetting(&self, x: f64, y: f64) -> f64 {
        let cam = &self.scene.camera;
        match self.options.vignetting {
            Vignetting::None => 1.0,
            Vignetting::CosFourth => {
                let nx = (x - cam.cx) / cam.fx;
                let ny = (y - cam.cy) / cam.fy;
                let c2 = 1.0 / (1.0 + nx * nx + ny * ny);
                c2 * c2
            }
            Vignetting::Polynomial { a1, a2 } => {
                let hw = 0.5 * f64::from(cam.width);
                let hh = 0.5 * f64::from(cam.height);
                let r2 = ((x - cam.cx).powi(2) + (y - cam.cy).powi(2)) / (hw * hw + hh * hh);
                1.0 + a1 * r2 + a2 * r2 * r2
            }
        }
    }

    /// The PSF kernel on the sub-pixel grid (symmetric, normalised) and its radius in sub-pixels.
    fn psf_kernel(&self) -> Vec<f32> {
        let sigma = self.options.psf.sigma_px();
        if sigma <= 0.0 {
            return vec![1.0];
        }
        let s = f64::from(self.options.psf.supersampling);
        let sf = sigma * s;
        let r = (3.5 * sf).ceil() as usize;
        crate::imgproc::gaussian_kernel(sf, r)
    }

    /// The margin in whole pixels that the PSF needs around a region.
    pub(crate) fn psf_margin_px(&self) -> usize {
        let k = self.psf_kernel();
        let s = self.options.psf.supersampling as usize;
        (k.len() / 2).div_ceil(s)
    }

    /// Linear RGB irradiance on the sensor (scene radiance box-filtered, averaged over the
    /// exposure, blurred by the PSF, times vignetting) for the `w x h` pixels at `(x0, y0)` of
    /// frame `frame`, using `n_time` instants. Values are relative: a sun-lit albedo-1 surface
    /// is 1.
    pub fn sensor_irradiance(
        &self,
        frame: u64,
        n_time: u32,
        x0: i64,
        y0: i64,
        w: usize,
        h: usize,
    ) -> Vec<[f32; 3]> {
        let s = if self.options.psf.enabled {
            self.options.psf.supersampling
        } else {
            1
        };
        let su = s as usize;
        let m = if self.options.psf.enabled {
            self.psf_margin_px()
        } else {
            0
        };
        let (rw, rh) = (w + 2 * m, h + 2 * m);
        let fine = self.radiance_region(frame, x0 - m as i64, y0 - m as i64, rw, rh, s, n_time);
        let mut out = if self.options.psf.enabled {
            psf_pixels(&fine, rw, rh, su, m, w, h, &self.psf_kernel())
        } else {
            fine
        };
        for y in 0..h {
            for x in 0..w {
                let vg = self.vignetting((x0 + x as i64) as f64, (y0 + y as i64) as f64) as f32;
                let o = &mut out[y * w + x];
                *o = [o[0] * vg, o[1] * vg, o[2] * vg];
            }
        }
        out
    }
}

/// The PSF-blurred pixel integrals of a region rendered on `s x s` sub-pixels with a margin of
/// `m` pixels: `out = box_s(g * fine)`, the sub-pixel radiance blurred by the sub-pixel kernel
/// `g` and averaged over each pixel's sub-pixels, for the inner `w x h` pixels.
///
/// Computed without blurring the sub-pixel image: the radiance splits into its pixel means
/// (blurred at pixel level by the kernel `K[d] = Σ_i' H[d][i']`, separable, `2m + 1` taps) plus
/// the zero-mean detail of the pixels whose sub-pixels differ (target edges, silhouettes),
/// each of which adds its sub-pixels' detail through the weights
/// `H[d][i'] = (1/s) Σ_i g[d s + i - i']` (the share of sub-pixel column `i'` of a pixel in the
/// pixel `d` columns away). Equal to the direct computation up to rounding; most pixels of a
/// frame are spread uniformly over their sub-pixels, so the detail pass is sparse.
#[allow(clippy::too_many_arguments)]
fn psf_pixels(
    fine: &[[f32; 3]],
    rw: usize,
    rh: usize,
    s: usize,
    m: usize,
    w: usize,
    h: usize,
    g: &[f32],
) -> Vec<[f32; 3]> {
    let r = (g.len() / 2) as i64;
    let taps = 2 * m + 1;
    // H[d + m][i'] for d in -m..=m.
    let hw: Vec<Vec<f32>> = (0..taps)
        .map(|di| {
            let d = di as i64 - m as i64;
            (0..s)
                .map(|ip| {
                    let mut acc = 0.0f64;
                    for i in 0..s {
                        let u = d * s as i64 + i as i64 - ip as i64;
                        if u.abs() <= r {
                            acc += f64::from(g[(u + r) as usize]);
                        }
                    }
                    (acc / s as f64) as f32
                })
                .collect()
        })
        .collect();
    let k: Vec<f32> = hw.iter().map(|row| row.iter().sum()).collect();
    let fw = rw * s;
    let inv = 1.0 / (s * s) as f32;
    // Pixel means, and which pixels carry sub-pixel detail.
    let mut mean = vec![[0.0f32; 3]; rw * rh];
    let mut detailed = Vec::new();
    for py in 0..rh {
        for px in 0..rw {
            let first = fine[py * s * fw + px * s];
            let mut a = [0.0f32; 3];
            let mut uniform = true;
            for j in 0..s {
                for v in &fine[(py * s + j) * fw + px * s..(py * s + j) * fw + (px + 1) * s] {
                    a[0] += v[0];
                    a[1] += v[1];
                    a[2] += v[2];
                    uniform &= *v == first;
                }
            }
            if uniform {
                mean[py * rw + px] = first;
            } else {
                mean[py * rw + px] = [a[0] * inv, a[1] * inv, a[2] * inv];
                detailed.push((px, py));
            }
        }
    }
    // Pixel-level separable blur of the means: rows first (all region rows, inner columns).
    let mut tmp = vec![[0.0f32; 3]; rh * w];
    for py in 0..rh {
        let src = &mean[py * rw..(py + 1) * rw];
        let dst = &mut tmp[py * w..(py + 1) * w];
        for (t, &kv) in k.iter().enumerate() {
            for (x, d) in dst.iter_mut().enumerate() {
                let v = src[x + t];
                d[0] += kv * v[0];
                d[1] += kv * v[1];
                d[2] += kv * v[2];
            }
        }
    }
    let mut out = vec![[0.0f32; 3]; w * h];
    for y in 0..h {
        let dst = &mut out[y * w..(y + 1) * w];
        for (t, &kv) in k.iter().enumerate() {
            let src = &tmp[(y + t) * w..(y + t + 1) * w];
            for (d, v) in dst.iter_mut().zip(src) {
                d[0] += kv * v[0];
                d[1] += kv * v[1];
                d[2] += kv * v[2];
            }
        }
    }
    // The detail of pixels whose sub-pixels differ, spread by the sub-pixel weights.
    let (mi, wi, hi) = (m as i64, w as i64, h as i64);
    for &(px, py) in &detailed {
        let mu = mean[py * rw + px];
        for j in 0..s {
            for i in 0..s {
                let v = fine[(py * s + j) * fw + px * s + i];
                let d = [v[0] - mu[0], v[1] - mu[1], v[2] - mu[2]];
                if d == [0.0; 3] {
                    continue;
                }
                for (dy, hy) in hw.iter().enumerate() {
                    // Output row of this region row at offset dy - m.
                    let y = py as i64 - mi + dy as i64 - mi;
                    if y < 0 || y >= hi {
                        continue;
                    }
                    let wy = hy[j];
                    for (dx, hx) in hw.iter().enumerate() {
                        let x = px as i64 - mi + dx as i64 - mi;
                        if x < 0 || x >= wi {
                            continue;
                        }
                        let wt = wy * hx[i];
                        let o = &mut out[y as usize * w + x as usize];
                        o[0] += wt * d[0];
                        o[1] += wt * d[1];
                        o[2] += wt * d[2];
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The union of the corner rows' boxes is the box of the band's corners, whatever their
    /// order; an undefined normal makes every box holding its row undefined.
    #[test]
    fn corner_row_boxes_bound_the_band() {
        let r = |i: u64, k: u64| crate::random::uniform(crate::random::key(3, "row-box", &[i]), k);
        for (nw, rows) in [(109usize, 10usize), (7, 4), (1, 3), (2, 2)] {
            let mut normals: Vec<DVec2> = (0..nw * rows)
                .map(|i| DVec2::new(r(i as u64, 0) - 0.5, r(i as u64, 1) - 0.5))
                .collect();
            // The last row's extremes at its first and last corners (the remainder of an odd row).
            normals[nw * (rows - 1)] = DVec2::new(0.7, -0.8);
            normals[nw * rows - 1] = DVec2::new(-0.9, 0.6);
            let boxes = corner_row_boxes(&normals, nw);
            assert_eq!(boxes.len(), rows);
            for (row, &(lo, hi)) in boxes.iter().enumerate() {
                let band = &normals[row * nw..(row + 1) * nw];
                let want_lo = band.iter().fold(DVec2::INFINITY, |a, n| a.min(*n));
                let want_hi = band.iter().rev().fold(-DVec2::INFINITY, |a, n| a.max(*n));
                assert_eq!((lo, hi), (want_lo, want_hi), "nw {nw} row {row}");
                assert!(band.iter().all(|n| n.cmpge(lo).all() && n.cmple(hi).all()));
                assert!(band.iter().any(|n| n.x == lo.x) && band.iter().any(|n| n.y == hi.y));
            }
            // An undefined normal anywhere in a row, first, last or in between.
            for at in [0, nw / 2, nw - 1] {
                normals[nw + at] = DVec2::new(f64::NAN, 0.0);
                let boxes = corner_row_boxes(&normals, nw);
                assert!(
                    boxes[1].0.is_nan() && boxes[1].1.is_nan(),
                    "nw {nw} at {at}"
                );
                assert!((0..rows).all(|k| k == 1 || !(boxes[k].0.is_nan() || boxes[k].1.is_nan())));
                normals[nw + at] = DVec2::ZERO;
            }
        }
    }

    #[test]
    fn corner_cache_holds_the_recent_blocks_only() {
        let mut c = CornerCache::default();
        let grid = Arc::new(vec![DVec2::ZERO; 4]);
        // One block read every frame, and a new one each frame (a drifting window).
        let steady = (0, 0, 3);
        for f in 0..1000u64 {
            if c.get(&steady, f).is_none() {
                assert_eq!(f, 0, "the steady block was dropped at frame {f}");
                c.insert(steady, grid.clone(), f);
            }
            c.insert((f as i64 + 1, 0, 3), grid.clone(), f);
            assert!(
                c.blocks.len() <= 2 * CORNER_CACHE_FRAMES as usize + 1,
                "{} blocks at frame {f}",
                c.blocks.len()
            );
        }
        // A block read within the window survives; one unread for twice as long is gone
        // (stale blocks are swept every `CORNER_CACHE_FRAMES` frames).
        assert!(c.get(&(991, 0, 3), 999).is_some());
        let old = 999 - 2 * CORNER_CACHE_FRAMES as i64;
        assert!(c.get(&(old + 1, 0, 3), 999).is_none());
    }

    /// A roof that sways in X and tilts about Y with time.
    struct Swaying;

    impl SceneMotion for Swaying {
        fn camera_from_world(&self, _t: f64) -> Pose {
            Pose::identity()
        }
        fn world_from_roof(&self, t: f64) -> Pose {
            Pose::from_axis_angle(
                crate::geometry::Vector3::new(0.0, 0.01 * t.sin(), 0.0),
                crate::geometry::Vector3::new(0.3 * t.sin(), 0.0, 0.02 * t),
            )
        }
    }

    /// An instant's shadows, which share the outlines that no instant changes, equal every
    /// outline computed afresh at that instant, in the same order; the shared ones are shared.
    #[test]
    fn instants_share_the_fixed_outlines_and_equal_fresh_ones() {
        let mut scene = crate::render::RenderScene::cd_phase2_empty(1);
        // A solid pad on the ground beside the plates of the towers.
        let mut pad = scene.towers[0].clone();
        (pad.z_m, pad.centre, pad.size_m, pad.solid) = (0.3, [6.0, -14.0], [1.0, 1.0], true);
        scene.towers.push(pad);
        let r = Renderer::new(scene, Arc::new(Swaying), RenderOptions::default()).unwrap();
        let sun = r.sun.expect("the default light casts shadows");
        let mut shared = 0;
        let mut first: Option<Arc<InstantShadows>> = None;
        for t in [0.0, 0.7, 2.3] {
            let inst = r.instant_uncached(t);
            let sh = inst.shadows.clone().expect("shadows");
            for (k, p) in r.planes.iter().enumerate() {
                let z = if p.moving {
                    (inst.r_wr * DVec3::new(p.centre.x, p.centre.y, p.z) + inst.t_wr).z
                } else {
                    p.z
                };
                let fresh: Vec<BoxedOutline> = (1..r.planes.len())
                    .filter(|&j| j != k)
                    .filter_map(|j| boxed_outline(&r.occluder(j, Some(&inst))?, &sun, z))
                    .collect();
                let ps = &sh.planes[k];
                assert_eq!(ps.outlines.len(), fresh.len(), "plane {k} at {t}");
                for (o, (_, _, f)) in ps.outlines.iter().zip(&fresh) {
                    assert_eq!(format!("{o:?}"), format!("{f:?}"), "plane {k} at {t}");
                }
                let lo = fresh.iter().fold(DVec2::INFINITY, |m, (a, _, _)| m.min(*a));
                let hi = fresh
                    .iter()
                    .fold(DVec2::NEG_INFINITY, |m, (_, b, _)| m.max(*b));
                assert_eq!((ps.lo, ps.hi), (lo, hi), "plane {k} at {t}");
                if let Some(f) = &first {
                    for (a, b) in ps.outlines.iter().zip(&f.planes[k].outlines) {
                        if Arc::ptr_eq(a, b) {
                            shared += 1;
                        }
                    }
                }
            }
            first.get_or_insert(sh);
        }
        // The towers' decks on the ground and on the pad, and the pad on the ground, at two
        // later instants.
        assert!(shared >= 6, "{shared} shared outlines");
        // The moving roof's own outlines are not shared: they move.
        let (a, b) = (r.instant_uncached(0.0), r.instant_uncached(1.0));
        let (a, b) = (a.shadows.unwrap(), b.shadows.unwrap());
        assert!(!a.planes[GROUND].outlines.is_empty());
        assert!(
            a.planes[GROUND]
                .outlines
                .iter()
                .zip(&b.planes[GROUND].outlines)
                .any(|(x, y)| !Arc::ptr_eq(x, y) && format!("{x:?}") != format!("{y:?}"))
        );
    }

    /// A region's corner grid assembled from cached blocks equals the grid computed corner by
    /// corner, for regions at any origin (negative ones included) and across block edges.
    #[test]
    fn corner_grids_from_blocks_equal_direct_grids() {
        let mut scene = crate::render::RenderScene::cd_phase2_empty(1);
        scene.camera.distortion = crate::geometry::Distortion {
            k1: -0.08,
            k2: 0.05,
            p1: 1e-4,
            ..Default::default()
        };
        let motion = crate::render::StaticMotion {
            camera_from_world: crate::geometry::Pose::identity(),
            world_from_roof: crate::geometry::Pose::identity(),
        };
        let r = Renderer::new(scene, Arc::new(motion), RenderOptions::default()).unwrap();
        let cam = &r.scene.camera;
        for (x0, y0, w, h, s) in [
            (-2i64, -2i64, 36usize, 36usize, 3u32),
            (30, 62, 100, 7, 3),
            (1000, 500, 5, 70, 1),
            (3838, 2150, 6, 14, 3),
        ] {
            // Twice: the second time every block comes from the cache.
            for pass in 0..2 {
                let got = r.corner_normals(pass, x0, y0, w, h, s);
                let (nw, nh) = (w * s as usize + 1, h * s as usize + 1);
                assert_eq!(got.len(), nw * nh);
                for j in 0..nh {
                    for i in 0..nw {
                        let ci = x0 * i64::from(s) + i as i64;
                        let cj = y0 * i64::from(s) + j as i64;
                        let p = Point2::new(
                            ci as f64 / f64::from(s) - 0.5,
                            cj as f64 / f64::from(s) - 0.5,
                        );
                        let u = cam
                            .distortion
                            .undistort(cam.pixel_to_normalized(p))
                            .unwrap();
                        assert_eq!(got[j * nw + i], DVec2::new(u.x, u.y), "({i}, {j})");
                    }
                }
            }
        }
    }

    /// The pixel-level PSF equals the direct computation: blur the sub-pixel image with the
    /// separable kernel, then average each pixel's sub-pixels.
    #[test]
    fn pixel_level_psf_equals_blurring_the_sub_pixels() {
        let s = 3usize;
        for (sigma, seed) in [(0.45f64, 1u64), (0.8, 2), (0.0, 3)] {
            let g = if sigma > 0.0 {
                let sf = sigma * s as f64;
                crate::imgproc::gaussian_kernel(sf, (3.5 * sf).ceil() as usize)
            } else {
                vec![1.0]
            };
            let r = g.len() / 2;
            let m = r.div_ceil(s);
            let (w, h) = (7usize, 5usize);
            let (rw, rh) = (w + 2 * m, h + 2 * m);
            let fw = rw * s;
            // Half the pixels uniform over their sub-pixels, half with sub-pixel detail.
            let mut fine = vec![[0.0f32; 3]; fw * rh * s];
            for py in 0..rh {
                for px in 0..rw {
                    let k = crate::random::key(seed, "psf-test", &[px as u64, py as u64]);
                    let base = crate::random::uniform(k, 0) as f32;
                    let detailed = crate::random::uniform(k, 1) < 0.5;
                    for j in 0..s {
                        for i in 0..s {
                            let d = if detailed {
                                crate::random::uniform(k, 2 + (j * s + i) as u64) as f32
                            } else {
                                0.0
                            };
                            fine[(py * s + j) * fw + px * s + i] = [base + d, 0.5 * base, d];
                        }
                    }
                }
            }
            let got = psf_pixels(&fine, rw, rh, s, m, w, h, &g);
            for y in 0..h {
                for x in 0..w {
                    let mut want = [0.0f64; 3];
                    for j in 0..s {
                        for i in 0..s {
                            let (fy, fx) = ((y + m) * s + j, (x + m) * s + i);
                            for (v, gv) in g.iter().enumerate() {
                                for (u, gu) in g.iter().enumerate() {
                                    let p = fine[(fy + v - r) * fw + fx + u - r];
                                    let wgt = f64::from(*gv) * f64::from(*gu) / (s * s) as f64;
                                    for c in 0..3 {
                                        want[c] += wgt * f64::from(p[c]);
                                    }
                                }
                            }
                        }
                    }
                    for c in 0..3 {
                        let d = (f64::from(got[y * w + x][c]) - want[c]).abs();
                        assert!(d < 2e-6, "sigma {sigma} pixel ({x}, {y}) channel {c}: {d}");
                    }
                }
            }
        }
    }
}
