//! The Whitted ray tracer: nearest hits from the kernel's spans, shading,
//! and only the secondary rays the scene calls for.

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use crate::aabb::Aabb;
use crate::csg::{MaterialRef, Scratch};
use crate::ray::Ray;
use crate::render::camera::Camera;
use crate::render::scene::{CutFaces, LightKind, Material, Scene};
use crate::render::texture::Mapping;
use crate::span::Hit;
use crate::tol::{HIT_ULPS, SECONDARY_OFFSET_TOLS};

/// Rays whose weight in the final pixel falls below this are not traced:
/// they could change an 8-bit channel by less than half a step.
pub const MIN_WEIGHT: f64 = 1.0 / 512.0;

/// The stages a scene needs, decided once from the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Effects {
    /// Some light casts shadows.
    pub shadows: bool,
    /// Some material reflects (mirrors; refracting surfaces reflect under
    /// total internal reflection and Fresnel weighting).
    pub reflection: bool,
    /// Some material transmits.
    pub refraction: bool,
    /// Some material is textured.
    pub textures: bool,
}

impl Effects {
    /// What `scene` calls for: only the materials its leaves use count.
    #[must_use]
    pub fn of(scene: &Scene) -> Self {
        let mut used: Vec<&Material> = Vec::new();
        let mut seen = vec![false; scene.materials.len()];
        let mut default_used = false;
        for o in &scene.objects {
            for leaf in o.solid.leaves() {
                // Host materials show only when the scene asks for them.
                let host = leaf.host_material.as_ref().filter(|_| scene.cut_faces == CutFaces::Host);
                for r in [Some(leaf.material.as_ref()), host.map(Some)].into_iter().flatten() {
                    match r {
                        Some(r) if !seen[r.id as usize] => {
                            seen[r.id as usize] = true;
                            used.push(&scene.materials[r.id as usize]);
                        }
                        Some(_) => {}
                        None => default_used = true,
                    }
                }
            }
        }
        if default_used {
            used.push(&scene.default_material);
        }
        let bounces = scene.max_depth > 0;
        Self {
            shadows: !scene.objects.is_empty() && scene.lights.iter().any(|l| l.shadows),
            reflection: bounces
                && used.iter().any(|m| m.reflect > 0.0 || (m.transmit > 0.0 && (m.ior != 1.0 || m.fresnel))),
            refraction: bounces && used.iter().any(|m| m.transmit > 0.0),
            textures: used.iter().any(|m| m.texture.is_some()),
        }
    }

    /// The names of the enabled effects.
    #[must_use]
    pub fn names(&self) -> Vec<&'static str> {
        [
            (self.shadows, "shadows"),
            (self.reflection, "reflection"),
            (self.refraction, "refraction"),
            (self.textures, "textures"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }
}

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Primary rays from the camera.
    pub camera: u64,
    /// Shadow rays (any-hit queries towards a light).
    pub shadow: u64,
    /// Mirror reflection rays, including total internal reflection.
    pub reflection: u64,
    /// Refracted rays.
    pub refraction: u64,
}

impl std::ops::AddAssign for RayCounts {
    fn add_assign(&mut self, o: Self) {
        self.camera += o.camera;
        self.shadow += o.shadow;
        self.reflection += o.reflection;
        self.refraction += o.refraction;
    }
}

/// How surfaces are lit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shading {
    /// The scene's lights, shadows, reflection and refraction.
    Whitted,
    /// A light at the eye and no secondary rays: the preview.
    Headlight,
}

/// The nearest surface crossing of a ray.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// The object crossed.
    pub object: usize,
    /// The span end crossed.
    pub hit: Hit,
    /// Whether the ray enters the object there (else it leaves it).
    pub entering: bool,
}

/// What one camera sample saw first, for the depth and normal images.
#[derive(Clone, Copy, Debug)]
pub struct FirstHit {
    /// The distance from the eye.
    pub distance: f64,
    /// The outward unit normal there.
    pub normal: DVec3,
}

/// A tracer bound to a scene.
#[derive(Debug)]
pub struct Tracer<'s> {
    scene: &'s Scene,
    effects: Effects,
    shading: Shading,
    /// The scene tolerance secondary rays start off their surface by.
    offset: f64,
    /// Each object's bounds: its solid's, so that a ray clipped to them is
    /// clipped for [`crate::csg::Solid::first_crossing_clipped`].
    bounds: Vec<Aabb>,
    /// Per light, per object: what a shadow ray tests before classifying
    /// the object, in one array so that the loop over objects reads one
    /// record each.
    blockers: Vec<Vec<Blocker>>,
    /// Per object: it is one primitive (so convex).
    lone: Vec<bool>,
    /// Per object: the tolerances a secondary ray leaving it must clear
    /// (see [`Fusion`]).
    fusion: Vec<Fusion>,
}

/// The model tolerances around an object's surface: its own, and those of
/// the larger-tolerance objects whose bounds meet its bounds (their surfaces
/// may touch or coincide with its own).
#[derive(Clone, Debug)]
enum Fusion {
    /// The object's own tolerance, and the objects with a larger one nearby.
    Near(f64, Vec<u32>),
    /// So many objects are nearby that listing them costs more than it
    /// saves: the largest tolerance of the scene stands for them all.
    Scene(f64),
}

/// The most nearby objects listed per object in [`Fusion::Near`]; beyond
/// that the scene's largest tolerance is used (a larger offset, still far
/// below the model's size).
const MAX_FUSION_NEIGHBOURS: usize = 16;

/// The fusion lists of objects with bounds `bounds` and tolerances `tols`,
/// by a sweep along x (objects far apart in x are never compared).
fn fusion_lists(bounds: &[Aabb], tols: &[f64]) -> Vec<Fusion> {
    let scene = tols.iter().copied().fold(0.0, f64::max);
    let mut near: Vec<Vec<u32>> = vec![Vec::new(); bounds.len()];
    let mut order: Vec<usize> = (0..bounds.len()).filter(|&k| !bounds[k].is_empty()).collect();
    order.sort_by(|&a, &b| bounds[a].min.x.total_cmp(&bounds[b].min.x));
    for (i, &a) in order.iter().enumerate() {
        for &b in &order[i + 1..] {
            if bounds[b].min.x > bounds[a].max.x {
                break;
            }
            if bounds[a].intersection(&bounds[b]).is_empty() || tols[a] == tols[b] {
                continue;
            }
            let (small, large) = if tols[a] < tols[b] { (a, b) } else { (b, a) };
            if near[small].len() <= MAX_FUSION_NEIGHBOURS {
                near[small].push(large as u32);
            }
        }
    }
    near.into_iter()
        .zip(tols)
        .map(
            |(list, &own)| {
                if list.len() > MAX_FUSION_NEIGHBOURS {
                    Fusion::Scene(scene)
                } else {
                    Fusion::Near(own, list)
                }
            },
        )
        .collect()
}

/// What a shadow ray towards one light tests of one object before
/// classifying it: the cone that holds the object as seen from a point
/// light, then its bounds.
#[derive(Clone, Copy, Debug)]
struct Blocker {
    /// The cone's unit axis, from the light towards the object (zero when
    /// there is no cone).
    axis: DVec3,
    /// The cosine of the cone's half-angle less [`CONE_SLACK`]: a shadow
    /// ray whose reversed direction `v` has `v · axis` below it misses the
    /// object. −∞ (nothing is ruled out) for directional lights and objects
    /// around the light.
    min_cos: f64,
    /// The object's bounds.
    bounds: Aabb,
}

/// Slack on the cone test's cosine, far above the rounding of unit vectors
/// (10⁻¹⁶) and far below any angle an object subtends.
const CONE_SLACK: f64 = 1e-9;

impl<'s> Tracer<'s> {
    /// A tracer for `scene`, with the effects it calls for.
    #[must_use]
    pub fn new(scene: &'s Scene, shading: Shading) -> Self {
        let effects = match shading {
            Shading::Whitted => Effects::of(scene),
            Shading::Headlight => Effects { textures: Effects::of(scene).textures, ..Effects::default() },
        };
        let bounds: Vec<Aabb> = scene.objects.iter().map(|o| o.solid.bounds()).collect();
        let blockers = scene
            .lights
            .iter()
            .map(|light| {
                bounds
                    .iter()
                    .map(|b| {
                        let cone = match light.kind {
                            LightKind::Point { position } if !b.is_empty() => {
                                let v = b.center() - position;
                                let (dist, radius) = (v.length(), b.diagonal() / 2.0);
                                (dist > radius).then(|| (v / dist, (1.0 - (radius / dist).powi(2)).sqrt()))
                            }
                            _ => None,
                        };
                        let (axis, min_cos) =
                            cone.map_or((DVec3::ZERO, f64::NEG_INFINITY), |(a, c)| (a, c - CONE_SLACK));
                        Blocker { axis, min_cos, bounds: *b }
                    })
                    .collect()
            })
            .collect();
        let lone = scene
            .objects
            .iter()
            .map(|o| o.solid.primitive_count() == 1 && o.solid.leaves()[0].prim.is_convex())
            .collect();
        let tols: Vec<f64> = scene.objects.iter().map(|o| o.solid.tolerance().linear).collect();
        let fusion = fusion_lists(&bounds, &tols);
        Self { scene, effects, shading, offset: scene.linear_tolerance(), bounds, blockers, lone, fusion }
    }

    /// The effects enabled.
    #[must_use]
    pub fn effects(&self) -> Effects {
        self.effects
    }

    /// The nearest crossing of `ray` with any object's surface at `t > 0`.
    #[must_use]
    pub fn nearest(&self, ray: &Ray, scratch: &mut Scratch) -> Option<SurfaceHit> {
        self.nearest_among(ray, 0..self.scene.objects.len() as u32, scratch)
    }

    /// As [`Tracer::nearest`], among the objects `candidates` only.
    fn nearest_among(
        &self,
        ray: &Ray,
        candidates: impl Iterator<Item = u32>,
        scratch: &mut Scratch,
    ) -> Option<SurfaceHit> {
        let mut best: Option<SurfaceHit> = None;
        let mut best_t = f64::INFINITY;
        for k in candidates {
            let (k, o) = (k as usize, &self.scene.objects[k as usize]);
            // The box test first: most objects are missed, and it is far
            // cheaper than setting up a classification. (Visiting objects
            // in the order of their boxes along the ray was measured: the
            // sort costs more than it saves.)
            let Some(window) = self.bounds[k].clip(ray, 0.0, best_t) else {
                continue;
            };
            let crossing = o.solid.first_crossing_clipped(ray, 0.0, best_t, window, scratch);
            // Faces of two objects within the tolerance of each other are
            // one face: the ray enters the next object there, so an entry
            // beats an exit (glass standing on a floor shows the floor, and
            // its refracted ray never starts inside the floor); otherwise
            // the first object in the file wins, steadily from ray to ray.
            if let Some((hit, entering)) = crossing {
                let wins = match &best {
                    None => true,
                    Some(b) if (hit.t - b.hit.t).abs() <= self.offset => {
                        (entering && !b.entering) || (entering == b.entering && k < b.object)
                    }
                    Some(b) => hit.t < b.hit.t,
                };
                if wins {
                    best = Some(SurfaceHit { object: k, hit, entering });
                    best_t = hit.t + self.offset;
                }
            }
        }
        best
    }

    /// The material reference a crossing shows.
    fn material_ref(&self, object: usize, hit: &Hit) -> Option<&'s MaterialRef> {
        let leaf = &self.scene.objects[object].solid.leaves()[hit.leaf as usize];
        if hit.flip && self.scene.cut_faces == CutFaces::Host && leaf.host_material.is_some() {
            leaf.host_material.as_ref()
        } else {
            leaf.material.as_ref()
        }
    }

    /// The colour seen along a camera ray, and what it hit first.
    pub fn camera_ray(
        &self,
        ray: &Ray,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> (DVec3, Option<FirstHit>) {
        let mut first = None;
        let color =
            self.camera_ray_among(ray, 0..self.scene.objects.len() as u32, Some(&mut first), scratch, counts);
        (color, first)
    }

    /// As [`Tracer::camera_ray`], where only `candidates` can be hit; what
    /// the ray hit first is written to `first` when it is given. (Returned
    /// in a tuple, the colour and the hit went through memory in pieces and
    /// were read back whole, and the failed store forwarding stalled every
    /// pixel.)
    fn camera_ray_among(
        &self,
        ray: &Ray,
        candidates: impl Iterator<Item = u32>,
        first: Option<&mut Option<FirstHit>>,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> DVec3 {
        counts.camera += 1;
        match self.nearest_among(ray, candidates, scratch) {
            None => self.scene.background,
            Some(sh) => {
                let n = self.scene.objects[sh.object].solid.normal(ray, &sh.hit);
                if let Some(f) = first {
                    *f = Some(FirstHit { distance: sh.hit.t, normal: n });
                }
                self.shade(ray, &sh, n, 0, 1.0, scratch, counts)
            }
        }
    }

    /// The colour seen along a secondary ray at recursion `depth`.
    fn trace(
        &self,
        ray: &Ray,
        depth: u32,
        weight: f64,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> DVec3 {
        match self.nearest(ray, scratch) {
            None => self.scene.background,
            Some(sh) => {
                let n = self.scene.objects[sh.object].solid.normal(ray, &sh.hit);
                self.shade(ray, &sh, n, depth, weight, scratch, counts)
            }
        }
    }

    /// How far secondary rays start off the surface of `object` at `p`,
    /// where `ray` crossed it with unit normal `n` (see [`spawn_offset`]).
    fn offset_at(&self, object: usize, ray: &Ray, p: DVec3, n: DVec3) -> f64 {
        // The surfaces fused with the one left are those of the objects
        // around `p`, within each one's own tolerance (a small object
        // beside a large one keeps its own small offset).
        let fused = match &self.fusion[object] {
            Fusion::Scene(tol) => *tol,
            Fusion::Near(own, near) => near
                .iter()
                .filter(|&&k| self.bounds[k as usize].contains(p))
                .map(|&k| self.scene.objects[k as usize].solid.tolerance().linear)
                .fold(*own, f64::max),
        };
        spawn_offset(ray, p, n, fused)
    }

    /// The light reaching `p` along `dir` from light `light`, `dist` away:
    /// an any-hit query that stops at the first opaque blocker; transmitting
    /// blockers pass their `transmit` share (without bending the shadow
    /// ray). The ray starts `offset()` off the surface along its normal
    /// `n` (asked only when some blocker is left to test). `leaving` is an
    /// object the ray leaves from outside and cannot meet again (a lone
    /// convex primitive). Always inlined into shading: called, the point
    /// and normal went through memory in pieces and were read back whole
    /// (a failed store forwarding per light).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn shadow(
        &self,
        (p, n): (DVec3, DVec3),
        offset: &mut impl FnMut() -> f64,
        dir: DVec3,
        dist: f64,
        light: usize,
        leaving: Option<usize>,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> f64 {
        counts.shadow += 1;
        // Seen from a point light, an object fills at most the cone around
        // its bounding sphere: a dot product rules most out.
        let mut blockers = (self.blockers[light].iter().enumerate())
            .filter(|&(k, b)| leaving != Some(k) && !(-dir.dot(b.axis) < b.min_cos))
            .peekable();
        // Most shadow rays are done here, without the ray's three divisions
        // or its offset.
        if blockers.peek().is_none() {
            return 1.0;
        }
        let off = offset();
        self.shadow_through(&Ray::from_unit(spawn(p, n, off), dir), dist - off, blockers, scratch)
    }

    /// The rest of [`Tracer::shadow`], for the blockers its cones leave:
    /// kept out of line, so that the shading around the common case (no
    /// blocker left) compiles to fewer spills.
    #[inline(never)]
    fn shadow_through<'b>(
        &self,
        ray: &Ray,
        dist: f64,
        blockers: impl Iterator<Item = (usize, &'b Blocker)>,
        scratch: &mut Scratch,
    ) -> f64 {
        let mut pass = 1.0;
        for (k, b) in blockers {
            let Some(window) = b.bounds.clip(ray, 0.0, dist) else {
                continue;
            };
            let o = &self.scene.objects[k];
            // The first crossing decides, unless it transmits: then every
            // span along the way passes its share.
            match o.solid.first_crossing_clipped(ray, 0.0, dist, window, scratch) {
                Some((hit, _)) if hit.t < dist => {
                    if self.scene.material(self.material_ref(k, &hit)).transmit <= 0.0 {
                        return 0.0;
                    }
                }
                _ => continue,
            }
            let spans = o.solid.spans_with(ray, 0.0, dist, scratch);
            for s in spans.as_slice() {
                if s.exit.t <= 0.0 || s.enter.t >= dist {
                    continue;
                }
                let hit = if s.enter.t > 0.0 { s.enter } else { s.exit };
                let transmit = self.scene.material(self.material_ref(k, &hit)).transmit;
                if transmit <= 0.0 {
                    scratch.recycle(spans);
                    return 0.0;
                }
                pass *= transmit;
            }
            scratch.recycle(spans);
        }
        pass
    }

    /// The index of refraction at the point `t` along `ray`, outside `object`:
    /// that of another object whose spans contain it, else 1 (air).
    fn medium_outside(&self, ray: &Ray, t: f64, object: usize, scratch: &mut Scratch) -> f64 {
        for (k, o) in self.scene.objects.iter().enumerate() {
            if k == object || !o.solid.bounds().contains(ray.at(t)) {
                continue;
            }
            let spans = o.solid.spans_with(ray, t, t, scratch);
            let inside = spans.as_slice().iter().find(|s| s.enter.t < t && t < s.exit.t).map(|s| s.enter);
            scratch.recycle(spans);
            if let Some(enter) = inside {
                return self.scene.material(self.material_ref(k, &enter)).ior;
            }
        }
        1.0
    }

    /// The colour leaving a surface crossing towards the ray's origin; `n`
    /// is the solid's outward normal there. Always inlined into its two
    /// callers: called, `n` went through memory in pieces and was read back
    /// whole, and the failed store forwarding stalled every shaded point.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn shade(
        &self,
        ray: &Ray,
        sh: &SurfaceHit,
        n: DVec3,
        depth: u32,
        weight: f64,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> DVec3 {
        let scene = self.scene;
        let p = ray.at(sh.hit.t);
        // The normal on the side the ray arrives from.
        let nf = if n.dot(ray.dir) <= 0.0 { n } else { -n };
        let mref = self.material_ref(sh.object, &sh.hit);
        let mat = scene.material(mref);
        let base = match (mat.texture, mref) {
            (Some(tex), Some(r)) if self.effects.textures => {
                let fp = r.frame_from_world.transform_point3(p);
                // Only box mapping looks at the normal (in the frame: by the
                // inverse transpose of the frame's map).
                let fnorm = if mat.mapping == Mapping::Box {
                    r.frame_from_world.matrix3.inverse().transpose() * n
                } else {
                    n
                };
                let uv = mat.mapping.uv(fp, fnorm) * mat.uv_scale + mat.uv_offset;
                scene.textures[tex as usize].color(uv)
            }
            _ => mat.color,
        };
        if self.shading == Shading::Headlight {
            return base * (0.15 + 0.85 * nf.dot(ray.dir).abs());
        }
        // How far secondary rays start off the surface: found once, when
        // the first is spawned.
        let mut known = None;
        let mut offset = || *known.get_or_insert_with(|| self.offset_at(sh.object, ray, p, nf));
        let opacity = 1.0 - mat.transmit;
        let mut color = scene.ambient * base * (mat.ambient * opacity);
        let mirror = reflect(ray.dir, nf);
        // A ray leaving a lone convex primitive from outside cannot meet it again.
        let leaving = (sh.entering && self.lone[sh.object]).then_some(sh.object);
        for (li, light) in scene.lights.iter().enumerate() {
            let (l, dist) = match light.kind {
                LightKind::Point { position } => {
                    let d = position - p;
                    let len = d.length();
                    (d / len, len)
                }
                LightKind::Directional { direction } => (-direction, f64::INFINITY),
            };
            let cos = nf.dot(l);
            if !(cos > 0.0) {
                continue;
            }
            let pass = if self.effects.shadows && light.shadows {
                self.shadow((p, nf), &mut offset, l, dist, li, leaving, scratch, counts)
            } else {
                1.0
            };
            if pass == 0.0 {
                continue;
            }
            let mut c = base * (mat.diffuse * cos * opacity);
            let along = mirror.dot(l);
            if mat.phong > 0.0 && along > 0.0 {
                c += DVec3::splat(mat.phong * pow(along, mat.phong_size));
            }
            color += light.radiance * c * pass;
        }
        if depth >= scene.max_depth
            || !((self.effects.reflection && mat.reflect > 0.0)
                || (self.effects.refraction && mat.transmit > 0.0))
        {
            return color;
        }
        self.secondary(color, ray, sh, nf, p, offset(), mirror, mat, depth, weight, scratch, counts)
    }

    /// `color` with the reflected and refracted light of [`Tracer::shade`]
    /// added, for a material that reflects or transmits (out of line, as
    /// [`Tracer::shadow_through`] is).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn secondary(
        &self,
        mut color: DVec3,
        ray: &Ray,
        sh: &SurfaceHit,
        nf: DVec3,
        p: DVec3,
        off: f64,
        mirror: DVec3,
        mat: &Material,
        depth: u32,
        weight: f64,
        scratch: &mut Scratch,
        counts: &mut RayCounts,
    ) -> DVec3 {
        let outside = spawn(p, nf, off);
        let mut kr = if self.effects.reflection { mat.reflect } else { 0.0 };
        if self.effects.refraction && mat.transmit > 0.0 {
            let other = self.medium_outside(ray, sh.hit.t, sh.object, scratch);
            let (n1, n2) = if sh.entering { (other, mat.ior) } else { (mat.ior, other) };
            match refract(ray.dir, nf, n1 / n2) {
                None => {
                    // Total internal reflection.
                    if self.effects.reflection {
                        kr += mat.transmit;
                    }
                }
                Some(t) => {
                    let cos_i = -ray.dir.dot(nf);
                    let f = if mat.fresnel { schlick(n1, n2, cos_i, -t.dot(nf)) } else { 0.0 };
                    if self.effects.reflection {
                        kr += mat.transmit * f;
                    }
                    let kt = mat.transmit * (1.0 - f);
                    if kt * weight > MIN_WEIGHT {
                        counts.refraction += 1;
                        let r = Ray::from_unit(spawn(p, -nf, off), t);
                        color += self.trace(&r, depth + 1, weight * kt, scratch, counts) * kt;
                    }
                }
            }
        }
        if kr * weight > MIN_WEIGHT {
            counts.reflection += 1;
            let r = Ray::from_unit(outside, mirror);
            color += self.trace(&r, depth + 1, weight * kr, scratch, counts) * kr;
        }
        color
    }
}

/// How far off a surface a secondary ray must start so that it cannot meet
/// the surface it leaves: `p` is the hit point, reached along `ray`, `n` the
/// unit normal there and `fused` the largest model tolerance of the objects
/// around `p`.
///
/// Two things can put a ray back on the surface it leaves, and the offset
/// clears the larger, [`SECONDARY_OFFSET_TOLS`] times over:
/// * **The hit point's own error.** `p = o + t d` is rounded, and `t` comes
///   from solves whose inputs are about as large as `|o|` and `|p|`, so `p`
///   lies off the true surface by up to [`HIT_ULPS`] ulps of `|o| + |p|` per
///   coordinate. Projected on the normal, that box of errors reaches
///   `|n|₁` times as far (as in Wächter and Binder's offset, *Ray Tracing
///   Gems* ch. 6, and pbrt's error bounds). This is what grows when the
///   camera is far away: a hit 10⁸ sizes from the eye is off by ~10⁻⁷ sizes.
/// * **The surfaces the kernel fuses with it.** Surfaces within the model
///   tolerance of each other are one surface (a shared face, a flush cut),
///   so a ray must start beyond all of them, not just the one it hit.
#[must_use]
#[inline]
pub fn spawn_offset(ray: &Ray, p: DVec3, n: DVec3, fused: f64) -> f64 {
    let magnitude = ray.origin.abs().max_element() + p.abs().max_element();
    let error = HIT_ULPS * f64::EPSILON * magnitude * n.abs().element_sum();
    SECONDARY_OFFSET_TOLS * fused.max(error)
}

/// The origin of a secondary ray leaving `p` by `offset` along the unit
/// direction `n`. No ulp-by-ulp nudge is needed after the sum (as there is
/// in Wächter and Binder's integer offset): [`spawn_offset`] is at least
/// `64 ε |p|`, so rounding the sum moves a coordinate by at most 1/64 of
/// the offset.
#[must_use]
#[inline]
pub fn spawn(p: DVec3, n: DVec3, offset: f64) -> DVec3 {
    p + n * offset
}

/// `x^e`, by repeated squaring when `e` is a small whole number (the usual
/// Phong exponent), which is exact to a few ulps and far cheaper than `powf`.
fn pow(x: f64, e: f64) -> f64 {
    if e == e.trunc() && (0.0..=1024.0).contains(&e) { x.powi(e as i32) } else { x.powf(e) }
}

/// The mirror direction of `d` about the unit normal `n`: R = D + 2(−N·D)N.
#[must_use]
pub fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d + n * (2.0 * -n.dot(d))
}

/// The refracted direction of unit `d` through a surface with unit normal
/// `n` facing the incoming side, for `eta = n1 / n2` (Snell's law), or
/// `None` under total internal reflection.
#[must_use]
pub fn refract(d: DVec3, n: DVec3, eta: f64) -> Option<DVec3> {
    let cos_i = -n.dot(d);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    if k < 0.0 {
        return None;
    }
    Some(d * eta + n * (eta * cos_i - k.sqrt()))
}

/// Schlick's approximation of the Fresnel reflectance between media `n1`
/// and `n2`, from the cosines of the incident and transmitted angles (the
/// larger angle's cosine is used, so that it is right from either side).
#[must_use]
pub fn schlick(n1: f64, n2: f64, cos_i: f64, cos_t: f64) -> f64 {
    let r0 = ((n1 - n2) / (n1 + n2)).powi(2);
    let c = if n1 <= n2 { cos_i } else { cos_t };
    r0 + (1.0 - r0) * (1.0 - c).powi(5)
}

/// A rendered image and what it took.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear RGB, rows from the top.
    pub color: Vec<DVec3>,
    /// What each pixel's first sample (its centre at 1 spp) hit first;
    /// empty when the render did not keep it.
    pub first: Vec<Option<FirstHit>>,
    /// Rays by kind.
    pub counts: RayCounts,
    /// Seconds spent tracing.
    pub seconds: f64,
}

/// Edge of the square tiles rendered in parallel: each tile's camera rays
/// test only the objects whose image rectangle meets it, and a band is one
/// tile high. 8 culls a little finer than 16 (bench1: 1 % fewer
/// instructions) and gives two threads twice as many bands to share out.
pub const TILE: u32 = 8;

/// Renders `w × h` pixels through `camera` with `spp` stratified samples
/// per pixel, in parallel over bands of tiles; `progress` is told as tiles
/// complete. Keeps every pixel's first hit (see [`render_with`]).
#[must_use]
pub fn render(tracer: &Tracer, camera: &Camera, spp: u32, progress: &(dyn Fn(u64) + Sync)) -> Frame {
    render_with(tracer, camera, spp, true, progress)
}

/// As [`render`]; `keep_first` says whether to keep each pixel's first hit
/// (for the depth and normal images): without it, [`Frame::first`] is empty.
///
/// Workers take bands one tile high and write straight into the frame;
/// within a band, each tile's camera rays test only the objects whose image
/// rectangle meets the tile.
#[must_use]
pub fn render_with(
    tracer: &Tracer,
    camera: &Camera,
    spp: u32,
    keep_first: bool,
    progress: &(dyn Fn(u64) + Sync),
) -> Frame {
    let (w, h) = (camera.width, camera.height);
    let start = Instant::now();
    let n = w as usize * h as usize;
    // Zeroed by the allocator: fresh pages come zeroed and are faulted in by
    // the bands that write them, on every thread, instead of all being
    // written once here first (`vec![DVec3::ZERO; n]` does not know that
    // its value is all zero bits: 3 ms of a 57 ms trace at 640×480).
    let mut color: Vec<DVec3> = bytemuck::zeroed_vec(n);
    let mut first: Vec<Option<FirstHit>> = if keep_first { vec![None; n] } else { Vec::new() };
    let band = TILE as usize * w as usize;
    let job = Band {
        tracer,
        camera,
        spp,
        // Each object's image rectangle.
        rects: tracer.bounds.iter().map(|b| camera.screen_bounds(b)).collect(),
        progress,
    };
    let counts = if keep_first {
        color
            .par_chunks_mut(band)
            .zip(first.par_chunks_mut(band))
            .enumerate()
            .map_init(Scratch::default, |scratch, (b, (c, f))| {
                job.render(b as u32 * TILE, c, Some(f), scratch)
            })
            .reduce(RayCounts::default, add_counts)
    } else {
        color
            .par_chunks_mut(band)
            .enumerate()
            .map_init(Scratch::default, |scratch, (b, c)| job.render(b as u32 * TILE, c, None, scratch))
            .reduce(RayCounts::default, add_counts)
    };
    Frame { width: w, height: h, color, first, counts, seconds: start.elapsed().as_secs_f64() }
}

fn add_counts(mut a: RayCounts, b: RayCounts) -> RayCounts {
    a += b;
    a
}

/// What every band of a render shares.
struct Band<'a, 's> {
    tracer: &'a Tracer<'s>,
    camera: &'a Camera,
    spp: u32,
    rects: Vec<Option<[f64; 4]>>,
    progress: &'a (dyn Fn(u64) + Sync),
}

impl Band<'_, '_> {
    /// Renders the rows from `y0` (one band, `color.len() / width` rows)
    /// into `color` and, if given, `first`.
    fn render(
        &self,
        y0: u32,
        color: &mut [DVec3],
        mut first: Option<&mut [Option<FirstHit>]>,
        scratch: &mut Scratch,
    ) -> RayCounts {
        let (w, spp) = (self.camera.width, self.spp);
        let y1 = y0 + (color.len() / w as usize) as u32;
        let nx = f64::from(spp).sqrt().ceil() as u32;
        let ny = spp.div_ceil(nx);
        let mut counts = RayCounts::default();
        let mut candidates: Vec<u32> = Vec::with_capacity(self.rects.len());
        let mut order: Vec<(f64, u32)> = Vec::with_capacity(self.rects.len());
        // A tile row's camera rays are made before any is traced: each is a
        // chain of divisions and a root (about 140 cycles end to end), and
        // made in one loop the chains overlap instead of stalling every pixel.
        let mut rays: Vec<Ray> = Vec::with_capacity(TILE as usize * spp as usize);
        for x0 in (0..w).step_by(TILE as usize) {
            let x1 = (x0 + TILE).min(w);
            // One pixel of slack on every side covers rounding in the projection.
            let (fx0, fx1, fy0, fy1) =
                (f64::from(x0) - 1.0, f64::from(x1) + 1.0, f64::from(y0) - 1.0, f64::from(y1) + 1.0);
            // Nearest box first along the tile's middle ray: an object met
            // in front of a larger one (a floor) spares the larger one's
            // solve, which the nearer crossing then clips away.
            let middle = self.camera.ray(f64::from(x0 + x1) / 2.0, f64::from(y0 + y1) / 2.0);
            order.clear();
            order.extend((0..self.rects.len() as u32).filter_map(|k| match self.rects[k as usize] {
                Some([a, b, c, d]) if !(a <= fx1 && b >= fx0 && c <= fy1 && d >= fy0) => None,
                _ => {
                    let clip = self.tracer.bounds[k as usize].clip(&middle, 0.0, f64::INFINITY);
                    Some((clip.map_or(f64::INFINITY, |w| w.0), k))
                }
            }));
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            candidates.clear();
            candidates.extend(order.iter().map(|&(_, k)| k));
            for j in y0..y1 {
                rays.clear();
                for i in x0..x1 {
                    for k in 0..spp {
                        let (dx, dy) = if spp == 1 {
                            (0.5, 0.5)
                        } else {
                            let (sx, sy) = (k % nx, k / nx);
                            let (a, b) = jitter(i, j, k);
                            ((f64::from(sx) + a) / f64::from(nx), (f64::from(sy) + b) / f64::from(ny))
                        };
                        rays.push(self.camera.ray(f64::from(i) + dx, f64::from(j) + dy));
                    }
                }
                let mut row = rays.iter();
                for i in x0..x1 {
                    let at = (j - y0) as usize * w as usize + i as usize;
                    let mut sum = DVec3::ZERO;
                    for (k, ray) in (0..spp).zip(row.by_ref()) {
                        // The first sample's first hit, when it is kept.
                        let seen = first.as_deref_mut().filter(|_| k == 0).map(|f| &mut f[at]);
                        sum += self.tracer.camera_ray_among(
                            ray,
                            candidates.iter().copied(),
                            seen,
                            scratch,
                            &mut counts,
                        );
                    }
                    color[at] = sum / f64::from(spp);
                }
            }
            (self.progress)(1);
        }
        counts
    }
}

/// Two reproducible numbers in `[0, 1)` for sample `k` of pixel `(i, j)`
/// (splitmix64 of the three).
fn jitter(i: u32, j: u32, k: u32) -> (f64, f64) {
    let mut z = (u64::from(i) << 40 ^ u64::from(j) << 20 ^ u64::from(k)).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let unit = |x: u64| (x >> 11) as f64 / (1u64 << 53) as f64;
    (unit(z), unit(z.rotate_left(32)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::{Format, parse_scene};

    /// Culling objects per tile by their image rectangles changes no pixel:
    /// every pixel equals the camera ray tested against every object.
    #[test]
    fn tile_culling_changes_nothing() {
        let desc = parse_scene(crate::bench::BENCH1_SCENE_NAME, crate::bench::BENCH1_SCENE, Format::Ron)
            .expect("bench1 parses");
        let scene = Scene::build(desc).expect("bench1 builds");
        let (w, h) = (96, 72);
        let camera = scene.camera.unwrap_or_default().resolve(&scene.framed_bounds(), w, h);
        let tracer = Tracer::new(&scene, Shading::Whitted);
        let frame = render(&tracer, &camera, 1, &|_| {});
        let mut scratch = Scratch::default();
        let mut counts = RayCounts::default();
        let mut hits = 0;
        for j in 0..h {
            for i in 0..w {
                let ray = camera.ray(f64::from(i) + 0.5, f64::from(j) + 0.5);
                let (c, first) = tracer.camera_ray(&ray, &mut scratch, &mut counts);
                assert_eq!(frame.color[(j * w + i) as usize], c, "pixel ({i}, {j})");
                hits += usize::from(first.is_some());
            }
        }
        // The scene's objects are in view, so culling had work to do.
        let culled =
            (0..scene.objects.len()).filter(|&k| camera.screen_bounds(&tracer.bounds[k]).is_some()).count();
        assert!(culled >= 4 && hits > 0, "{culled} objects with image rectangles, {hits} hits");
    }

    #[test]
    fn fusion_lists_name_the_larger_neighbours_and_fall_back_when_crowded() {
        let cube = |c: f64, h: f64| Aabb::new(DVec3::splat(c - h), DVec3::splat(c + h));
        // A big box, two small ones inside it, one small one far away.
        let bounds = [cube(0.0, 10.0), cube(1.0, 0.5), cube(-1.0, 0.5), cube(100.0, 0.5)];
        let tols = [1e-8, 1e-9, 2e-9, 1e-9];
        let lists = fusion_lists(&bounds, &tols);
        let near = |k: usize| match &lists[k] {
            Fusion::Near(own, list) => (*own, list.clone()),
            Fusion::Scene(t) => panic!("object {k} fell back to the scene tolerance {t}"),
        };
        assert_eq!(near(0), (1e-8, vec![]));
        assert_eq!(near(1), (1e-9, vec![0]));
        assert_eq!(near(2), (2e-9, vec![0]));
        assert_eq!(near(3), (1e-9, vec![]));
        // Nested boxes, each with a larger tolerance than the one inside:
        // the innermost has too many larger neighbours to list.
        let n = MAX_FUSION_NEIGHBOURS + 3;
        let bounds: Vec<Aabb> = (0..n).map(|k| cube(0.0, 1.0 + k as f64)).collect();
        let tols: Vec<f64> = (0..n).map(|k| 1e-9 * (1.0 + k as f64)).collect();
        let lists = fusion_lists(&bounds, &tols);
        assert!(matches!(lists[0], Fusion::Scene(t) if t == tols[n - 1]), "{:?}", lists[0]);
        assert!(matches!(&lists[n - 1], Fusion::Near(_, l) if l.is_empty()), "{:?}", lists[n - 1]);
        assert!(matches!(&lists[n - 3], Fusion::Near(_, l) if l.len() == 2), "{:?}", lists[n - 3]);
    }
}
