//! Optional triangle meshes (building walls, towers, table) loaded from OBJ files with `tobj`.

use std::path::Path;

use glam::DVec3;

use super::RenderError;

/// A static triangle mesh in world coordinates with one Lambertian albedo.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Name (the OBJ object name or the file name).
    pub name: String,
    /// Triangles as three world points each, metres.
    pub triangles: Vec<[DVec3; 3]>,
    /// Linear RGB albedo.
    pub albedo_rgb: [f64; 3],
    /// Axis-aligned bounds (min, max).
    pub bounds: (DVec3, DVec3),
}

/// A ray hit on a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshHit {
    /// Ray parameter (distance for a unit direction).
    pub t: f64,
    /// Unit normal facing the ray.
    pub normal: DVec3,
}

impl Mesh {
    /// A mesh from triangles.
    pub fn new(name: &str, triangles: Vec<[DVec3; 3]>, albedo_rgb: [f64; 3]) -> Mesh {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for t in &triangles {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        Mesh {
            name: name.to_string(),
            triangles,
            albedo_rgb,
            bounds: (lo, hi),
        }
    }

    /// Loads every object of an OBJ file (triangulated) as one mesh, in world metres.
    pub fn load_obj(path: &Path, albedo_rgb: [f64; 3]) -> Result<Mesh, RenderError> {
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, _) = tobj::load_obj(path, &opts).map_err(|e| RenderError::Mesh {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let mut tris = Vec::new();
        for m in &models {
            let p = &m.mesh.positions;
            for f in m.mesh.indices.chunks_exact(3) {
                let v = |i: u32| {
                    let i = i as usize * 3;
                    DVec3::new(f64::from(p[i]), f64::from(p[i + 1]), f64::from(p[i + 2]))
                };
                tris.push([v(f[0]), v(f[1]), v(f[2])]);
            }
        }
        if tris.is_empty() {
            return Err(RenderError::Mesh {
                path: path.display().to_string(),
                reason: "no triangles".into(),
            });
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Mesh::new(&name, tris, albedo_rgb))
    }

    /// The nearest hit of the ray `o + t d` with `t > 0`, if any (slab test, then Möller-Trumbore).
    pub fn intersect(&self, o: DVec3, d: DVec3) -> Option<MeshHit> {
        let (lo, hi) = self.bounds;
        let inv = d.recip();
        let t0 = (lo - o) * inv;
        let t1 = (hi - o) * inv;
        let tmin = t0.min(t1).max_element();
        let tmax = t0.max(t1).min_element();
        if tmax < tmin.max(0.0) {
            return None;
        }
        let mut best: Option<MeshHit> = None;
        for tri in &self.triangles {
            let e1 = tri[1] - tri[0];
            let e2 = tri[2] - tri[0];
            let p = d.cross(e2);
            let det = e1.dot(p);
            if det.abs() < 1e-14 {
                continue;
            }
            let inv_det = 1.0 / det;
            let s = o - tri[0];
            let u = s.dot(p) * inv_det;
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let q = s.cross(e1);
            let v = d.dot(q) * inv_det;
            if v < 0.0 || u + v > 1.0 {
                continue;
            }
            let t = e2.dot(q) * inv_det;
            if t > 1e-9 && best.is_none_or(|b| t < b.t) {
                let mut n = e1.cross(e2).normalize();
                if n.dot(d) > 0.0 {
                    n = -n;
                }
                best = Some(MeshHit { t, normal: n });
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_load_and_nearest_hit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("wall.obj");
        // Two unit squares (as quads) at x = 1 and x = 2, facing -x.
        std::fs::write(
            &path,
            "v 1 0 0\nv 1 1 0\nv 1 1 1\nv 1 0 1\nv 2 0 0\nv 2 1 0\nv 2 1 1\nv 2 0 1\nf 1 2 3 4\nf 5 6 7 8\n",
        )
        .unwrap();
        let m = Mesh::load_obj(&path, [0.3; 3]).unwrap();
        assert_eq!(m.triangles.len(), 4);
        let hit = m
            .intersect(DVec3::new(0.0, 0.5, 0.5), DVec3::new(1.0, 0.0, 0.0))
            .unwrap();
        assert!((hit.t - 1.0).abs() < 1e-12);
        assert!((hit.normal - DVec3::new(-1.0, 0.0, 0.0)).length() < 1e-12);
        assert!(
            m.intersect(DVec3::new(0.0, 1.5, 0.5), DVec3::new(1.0, 0.0, 0.0))
                .is_none()
        );
        let bad = dir.path().join("missing.obj");
        let err = Mesh::load_obj(&bad, [0.3; 3]).unwrap_err();
        assert!(err.to_string().contains("missing.obj"));
    }
}
