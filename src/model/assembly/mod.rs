//! The last stage of every model but copy-nearest: the synthetic sweep at t assembled from the interval's nearer
//! real sweep, whose points earlier stages moved to t (ego-motion, the learned residual).
//!
//! One [`Assembler`] runs the same steps for the rigid and the learned models:
//! 1. [`render`] — the far field drawn along the nearer sweep's own rays from the pose at t; where its rings lie
//!    far apart ([`ring_gap`]) but within reach of a ray between two of them, every ray, onto the interval's two
//!    sweeps at t (a ray whose rendered point lies far from its moved one keeps the moved point); with
//!    `render.min_range` 0, every ray of every sweep, dropping those that meet nothing;
//! 2. [`ground_rays`] — the ground points re-cast along their rays onto the ground the two sweeps show at t; on a
//!    sweep whose rings lie far apart, and in a forecast (nothing later to blend towards), kept at their own ranges
//!    (between two sparse sweeps, read by azimuth column too: [`ground_columns`]);
//! 3. [`blend`] — every other point moved towards the other sweep's surface by that sweep's share of the time;
//! 4. the points a later stage placed (the moving objects, computed beside steps 2–3);
//! 5. [`output`] — the real sweep's layout, fields and per-point times, with the geometric fields (range, beam
//!    via [`beams`]) recomputed;
//! 6. [`outliers`] — optionally, statistical outlier removal.
//!
//! The output keeps the nearer sweep's scan pattern: its points (or the rendered subset), order and attributes.

pub mod beams;
pub mod blend;
pub mod ground_columns;
pub mod ground_rays;
pub mod outliers;
pub mod output;
pub mod render;
pub mod ring_gap;

pub use blend::BlendConfig;
pub use ground_rays::{GroundRaysConfig, OwnGround};
pub use outliers::OutlierConfig;
pub use render::RenderConfig;

use nalgebra::Isometry3;

use super::ego::transform_point;
use super::stages::Stage;
use crate::cloud::{Cloud, NearestNeighbors, Time};
use crate::schema::{real, settings, BLOCK};

settings! {
    /// How a synthetic sweep is assembled.
    #[derive(Copy)]
    pub struct AssemblyConfig {
        /// A sweep whose rings lie at least this far apart in elevation (the median step between a firing
        /// column's points) is sparse: its ground points keep their own ranges, and where its rings also lie
        /// within twice `render.max_angle_deg` every ray is rendered onto the interval's two sweeps at t
        /// (docs/design.md, "Assembly"). 180: never.
        pub sparse_ring_gap: f32 = 0.7 => real(0.0, 180.0).unit("deg"),
        pub render: RenderConfig => BLOCK,
        pub blend: BlendConfig => BLOCK,
        pub ground_rays: GroundRaysConfig => BLOCK,
        pub outliers: OutlierConfig => BLOCK,
    }
}

/// The interval's other real sweep, as the blend and the ground re-cast see it.
pub struct OtherSweep<'a> {
    /// Its points, in their own frame.
    pub points: &'a [[f32; 3]],
    /// Their k-d tree, where the blend needs one ([`Assembler::blends`]).
    pub tree: Option<&'a NearestNeighbors>,
    /// From that frame into the sensor frame at t.
    pub to_sensor: Isometry3<f64>,
    /// Its share of the time between the two sweeps (0 ≤ weight ≤ ½).
    pub weight: f32,
}

impl OtherSweep<'_> {
    /// Whether it has a share in the points at t: not when t lies beyond the window (a forecast, whose other
    /// sweep is the one before the nearer) or at the nearer sweep's own stamp (weight 0 either way). Without a
    /// share the nearer sweep keeps its own ground and blends towards nothing.
    pub fn has_share(&self) -> bool {
        self.weight > 0.0
    }
}

/// How a sweep's rings lie, as its drawing sees them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rings {
    /// Closer than `sparse_ring_gap`: the far field rendered, the ground re-cast onto the ground at t.
    Dense,
    /// At least `sparse_ring_gap` apart: the ground keeps its own ranges; `every_ray` where a ray between two
    /// rings of the scene reaches both (the rings within twice `render.max_angle_deg`).
    Sparse { every_ray: bool },
}

/// Points of the nearer sweep that a later stage placed, by index, in the sensor frame at t.
pub type Placed = Vec<(u32, [f32; 3])>;

/// Assembles synthetic sweeps.
#[derive(Debug, Clone)]
pub struct Assembler {
    config: AssemblyConfig,
}

impl Assembler {
    pub fn new(config: AssemblyConfig) -> Self {
        Self { config }
    }

    pub fn config(&self) -> &AssemblyConfig {
        &self.config
    }

    /// Does a sweep whose other sweep has the time share `weight` blend (and so need that sweep's k-d tree)?
    pub fn blends(&self, weight: f32) -> bool {
        self.config.blend.enabled && weight > 0.0
    }

    /// Does such a sweep read the other sweep at all (to blend, for the ground at t, or as part of the scene a
    /// sparse sweep's rays are rendered onto)?
    pub fn reads_other(&self, weight: f32) -> bool {
        self.blends(weight) || self.config.ground_rays.enabled || self.config.render.enabled
    }

    /// How far apart `nearer`'s rings lie, and so how it is drawn (docs/design.md, "Assembly").
    fn rings_of(&self, nearer: &Cloud) -> Rings {
        let AssemblyConfig { sparse_ring_gap, render, ground_rays, .. } = &self.config;
        if !(render.enabled || ground_rays.enabled) {
            return Rings::Dense;
        }
        match ring_gap::ring_gap_deg(&nearer.xyz) {
            Some(gap) if gap >= *sparse_ring_gap => Rings::Sparse { every_ray: gap < 2.0 * render.max_angle_deg },
            _ => Rings::Dense,
        }
    }

    /// What the interval shows at t, for rendering every ray: the moved sweep and the other one, whose samples
    /// fill the gaps between the moved rings (on a sparse sensor, most of what a ray meets).
    fn scene_at_t(moved: &[[f32; 3]], other: Option<&OtherSweep>) -> Vec<[f32; 3]> {
        let mut scene = Vec::with_capacity(moved.len() + other.map_or(0, |o| o.points.len()));
        scene.extend_from_slice(moved);
        if let Some(other) = other {
            scene.extend(other.points.iter().map(|p| transform_point(&other.to_sensor, p)));
        }
        scene
    }

    /// The sweep at `stamp` from the real sweep `nearer`, whose points, moved to t and seen from the sensor at t,
    /// are `moved` (in `nearer`'s order). `other` is the interval's other sweep (`None`: nothing to blend towards
    /// or to take the ground from); `placed` runs beside the blend and the ground re-cast, and the points it
    /// returns are put where it says last.
    pub fn assemble(
        &self,
        nearer: &Cloud,
        moved: Vec<[f32; 3]>,
        other: Option<OtherSweep>,
        placed: impl FnOnce() -> Placed + Send,
        stamp: Time,
    ) -> Cloud {
        let AssemblyConfig { render, blend, ground_rays, outliers, .. } = &self.config;
        assert_eq!(moved.len(), nearer.len(), "one moved point per point of the nearer sweep");
        let rings = self.rings_of(nearer);
        // The rays are the nearer sweep's points, in its own frame: their directions are the sensor's rays at t.
        let (kept, xyz) = Stage::Render.time(|| {
            if !render.enabled {
                (None, moved)
            } else if rings == (Rings::Sparse { every_ray: true }) {
                let sparse = RenderConfig {
                    min_range: 0.0,
                    edge_min: render.sparse_edge_min,
                    max_shift: render.sparse_max_shift,
                    ..*render
                };
                let scene = Self::scene_at_t(&moved, other.as_ref());
                (None, render::render_onto(&nearer.xyz, &moved, &scene, &sparse))
            } else if render.min_range == 0.0 {
                let (kept, xyz) = render::render(&nearer.xyz, &Self::scene_at_t(&moved, other.as_ref()), render);
                (Some(kept), xyz)
            } else {
                (None, render::render_far(&nearer.xyz, &moved, render))
            }
        });
        let subset: Option<Vec<[f32; 3]>> = kept.as_ref().map(|kept| kept.iter().map(|&i| nearer.xyz[i]).collect());
        let rays = subset.as_deref().unwrap_or(&nearer.xyz);
        // The ground and the blend, and beside them whatever `placed` computes (it reads only the raw sweeps):
        // the sequential parts of each overlap the other's parallel ones. The ground comes first: a point it puts
        // on its ray takes no part in the blend (its planes are fitted to both sweeps at t, the two measurements
        // the blend would average).
        let (mut xyz, placed) = rayon::join(
            || {
                let mut xyz = xyz;
                let on_ground = ground_rays.enabled.then(|| {
                    Stage::Ground.time(|| match (rings, &other) {
                        // Between two sweeps the ground is read by column too and a grazing ray goes on as the
                        // other points do; without the other's share (a forecast) the cells' ground is kept
                        // (docs/design.md, "Assembly").
                        (Rings::Sparse { .. }, Some(o)) if o.has_share() => {
                            Some(ground_rays::keep_own_ground(&mut xyz, rays, ground_rays, OwnGround::Steep))
                        }
                        (Rings::Sparse { .. }, _) => {
                            Some(ground_rays::keep_own_ground(&mut xyz, rays, ground_rays, OwnGround::Cells))
                        }
                        // No share for the other sweep (a forecast, or t at the nearer sweep's own stamp): in a
                        // forecast the planes at t would come from the sweep before, moved twice as far, and on
                        // level ground the sensor draws its rings where it drew them; the sweep keeps its own
                        // ground, as a sparse one does (docs/design.md, "Forecast").
                        (Rings::Dense, Some(o)) if !o.has_share() => {
                            Some(ground_rays::keep_own_ground(&mut xyz, rays, ground_rays, OwnGround::Cells))
                        }
                        (Rings::Dense, Some(o)) => {
                            Some(ground_rays::recast_ground(&mut xyz, rays, o.points, &o.to_sensor, ground_rays))
                        }
                        (Rings::Dense, None) => None,
                    })
                });
                let on_ground = on_ground.flatten();
                match &other {
                    Some(OtherSweep { points, tree: Some(tree), to_sensor, weight }) if self.blends(*weight) => {
                        Stage::Blend.time(|| {
                            let placed = on_ground.as_deref();
                            blend::blend_towards_registered(&xyz, placed, tree, points, to_sensor, *weight, *blend)
                        })
                    }
                    _ => xyz,
                }
            },
            placed,
        );
        for (i, p) in placed {
            let slot = match &kept {
                None => Some(i as usize),
                // Rendered rays keep their order: a placed point that was not rendered is gone.
                Some(kept) => kept.binary_search(&(i as usize)).ok(),
            };
            if let Some(slot) = slot {
                xyz[slot] = p;
            }
        }
        let cloud = Stage::Output.time(|| match &kept {
            Some(kept) => output::moved_subset(nearer, kept, xyz, stamp),
            None => output::moved_sweep(nearer, xyz, stamp),
        });
        if !outliers.enabled {
            return cloud;
        }
        let keep = outliers::inlier_indices(&cloud.xyz, outliers.neighbors, outliers.std_ratio);
        if keep.len() == cloud.len() {
            cloud
        } else {
            cloud.select(&keep)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat floor seen by a sensor 1.5 m up, and a post.
    fn sweep(stamp_ms: i64) -> Cloud {
        let mut xyz = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                xyz.push([1.0 + 0.2 * i as f32, -6.0 + 0.2 * j as f32, -1.5]);
            }
        }
        xyz.extend((0..20).map(|k| [5.0, 0.0, -1.5 + 0.1 * k as f32]));
        Cloud::from_xyz("lidar", Time::from_nanos(stamp_ms * 1_000_000), xyz)
    }

    fn nothing() -> Placed {
        Vec::new()
    }

    /// A 16-beam sensor 1.8 m over flat ground with a wall 15 m ahead, seen from `x` along the x axis: rings 2°
    /// apart from −15°, 0.5° azimuth steps over ±40°.
    fn sparse_sweep(x: f32) -> Vec<[f32; 3]> {
        rings_sweep(x, 16, 2.0)
    }

    /// `beams` rings `step`° apart from −15° up, over the ground and the wall of [`sparse_sweep`].
    fn rings_sweep(x: f32, beams: usize, step: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for k in 0..=160 {
            let az = (-40.0 + 0.5 * k as f32).to_radians();
            for b in 0..beams {
                let el = (-15.0 + step * b as f32).to_radians();
                let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                let to_ground = if d[2] < 0.0 { 1.8 / -d[2] } else { f32::INFINITY };
                let to_wall = (15.0 - x) / d[0];
                let r = to_ground.min(to_wall);
                out.push([d[0] * r, d[1] * r, d[2] * r]);
            }
        }
        out
    }

    #[test]
    fn sparse_rings_are_drawn_along_the_rays_from_the_pose_at_t() {
        // The nearer sweep from x = 0, the other from x = 1, the synthetic one at x = 0.5. Moved by ego-motion,
        // its rings lie where the sensor at t draws none (the wall's 0.5 m nearer: each ring 2 % lower or higher
        // on it); drawn along its rays they lie where the sensor at t sees the wall and the ground.
        // The ground step off: this is the render's part (the ground's is the next test's).
        let sparse = AssemblyConfig {
            blend: BlendConfig { enabled: false, ..Default::default() },
            ground_rays: GroundRaysConfig { enabled: false, ..Default::default() },
            ..Default::default()
        };
        let mut dense = sparse;
        dense.sparse_ring_gap = 180.0;
        let nearer = Cloud::from_xyz("lidar", Time::from_nanos(0), sparse_sweep(0.0));
        assert_eq!(Assembler::new(sparse).rings_of(&nearer), Rings::Sparse { every_ray: true });
        assert_eq!(Assembler::new(dense).rings_of(&nearer), Rings::Dense);
        let moved: Vec<[f32; 3]> = nearer.xyz.iter().map(|p| [p[0] - 0.5, p[1], p[2]]).collect();
        let (other_points, truth) = (sparse_sweep(1.0), sparse_sweep(0.5));
        let other = || OtherSweep {
            points: &other_points,
            tree: None,
            to_sensor: Isometry3::translation(0.5, 0.0, 0.0),
            weight: 0.5,
        };
        // The mean distance from the inner beams' points to the nearest point of the sweep at t.
        let error = |out: &Cloud| -> f32 {
            assert_eq!(out.len(), nearer.len(), "every ray kept, in order");
            let inner = |i: usize| (2..14).contains(&(i % 16)) && (20..140).contains(&(i / 16));
            let nearest = |p: &[f32; 3]| {
                truth
                    .iter()
                    .map(|t| (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2))
                    .fold(f32::INFINITY, f32::min)
            };
            let errs: Vec<f32> =
                out.xyz.iter().enumerate().filter(|(i, _)| inner(*i)).map(|(_, p)| nearest(p).sqrt()).collect();
            errs.iter().sum::<f32>() / errs.len() as f32
        };
        let stamp = Time::from_nanos(50_000_000);
        let placed = || vec![(3u32, [9.0, 9.0, 9.0])];
        let drawn = Assembler::new(sparse).assemble(&nearer, moved.clone(), Some(other()), placed, stamp);
        assert_eq!(drawn.xyz[3], [9.0, 9.0, 9.0], "a placed point goes last");
        let moved_only = Assembler::new(dense).assemble(&nearer, moved.clone(), Some(other()), nothing, stamp);
        let alone = Assembler::new(sparse).assemble(&nearer, moved, None, nothing, stamp);
        let (drawn, moved_only, alone) = (error(&drawn), error(&moved_only), error(&alone));
        eprintln!("drawn {drawn} m, moved {moved_only} m, drawn onto the moved sweep alone {alone} m");
        assert!(drawn < 0.5 * moved_only, "drawn {drawn} m against moved {moved_only} m");
        // Without the other sweep the scene is the moved rings alone: a ray between two of them on the ground
        // takes the nearer one's range (their ranges differ by more than the occlusion step).
        assert!(alone < moved_only && drawn < 0.5 * alone, "onto the moved sweep alone {alone} m, drawn {drawn} m");
    }

    #[test]
    fn a_sparse_sweeps_ground_keeps_its_own_ranges_and_rings_far_apart_are_not_rendered() {
        // Four beams 11° apart (−15°: the ground; −4°, 7°, 18°: the wall), the sensor 1 m further on at t, and
        // its pose 5 cm and 0.3° off: the ground points keep the ranges of their own rays, the wall points stay
        // where the pose puts them (no ray between two rings 11° apart reaches either).
        let config =
            AssemblyConfig { blend: BlendConfig { enabled: false, ..Default::default() }, ..Default::default() };
        let nearer = Cloud::from_xyz("lidar", Time::from_nanos(0), rings_sweep(0.0, 4, 11.0));
        let assembler = Assembler::new(config);
        assert_eq!(assembler.rings_of(&nearer), Rings::Sparse { every_ray: false });
        let off_pose = Isometry3::new(nalgebra::Vector3::new(-1.05, 0.0, 0.0), nalgebra::Vector3::new(0.005, 0.0, 0.0));
        let moved: Vec<[f32; 3]> = nearer.xyz.iter().map(|p| transform_point(&off_pose, p)).collect();
        let other_points = rings_sweep(2.0, 4, 11.0);
        let other = OtherSweep {
            points: &other_points,
            tree: None,
            to_sensor: Isometry3::translation(1.0, 0.0, 0.0),
            weight: 0.5,
        };
        let stamp = Time::from_nanos(50_000_000);
        let out = assembler.assemble(&nearer, moved.clone(), Some(other), nothing, stamp);
        assert_eq!(out.len(), nearer.len());
        let on_ground = |p: &[f32; 3]| (p[2] + 1.8).abs() < 1e-3;
        let ground = nearer.xyz.iter().filter(|p| on_ground(p)).count();
        assert!(ground > nearer.len() / 5, "{ground} of {} on the ground", nearer.len());
        // The −4° ring is the wall's lowest: where a cell fits its points a plane of their own it passes for ground
        // there, but its rays dip under the incidence gate (sin 4° < 0.1), so between two sweeps it is moved as the
        // rings above it are (ground_rays::OwnGround::Steep).
        let (mut on_wall, mut lowest) = (0, 0);
        for ((ray, moved), drawn) in nearer.xyz.iter().zip(&moved).zip(&out.xyz) {
            if on_ground(ray) {
                assert_eq!(drawn, ray, "a ground ray keeps its own range");
            } else {
                assert_eq!(drawn, moved, "a wall ray keeps its moved point: {ray:?}");
                on_wall += 1;
                lowest += usize::from(ray[2] < 0.0);
            }
        }
        assert!(on_wall > nearer.len() / 3 && lowest > nearer.len() / 8, "{on_wall} on the wall, {lowest} lowest");
        // A forecast (nothing later: weight 0) keeps the cells' ground: the ground rays, and the rays of the wall's
        // lowest ring wherever a cell fits its points a plane of their own.
        let older = OtherSweep {
            points: &other_points,
            tree: None,
            to_sensor: Isometry3::translation(1.0, 0.0, 0.0),
            weight: 0.0,
        };
        let forecast = assembler.assemble(&nearer, moved.clone(), Some(older), nothing, stamp);
        let mut kept = 0;
        for ((ray, moved), drawn) in nearer.xyz.iter().zip(&moved).zip(&forecast.xyz) {
            if on_ground(ray) {
                assert_eq!(drawn, ray, "forecast, a ground ray");
            } else if ray[2] > 0.0 {
                assert_eq!(drawn, moved, "forecast, an upper wall ray");
            } else {
                kept += usize::from(drawn == ray);
            }
        }
        assert!(kept > lowest / 4, "forecast: {kept} of {lowest} on the wall's lowest ring kept");
    }

    #[test]
    fn a_forecast_keeps_a_dense_sweeps_own_ground_and_an_interpolation_re_casts_it() {
        // 32 rings 0.5° apart from −15° (dense), the sensor 1 m further on at t and its pose 5 cm and 0.3° off.
        // Forecast (the other sweep, the one before, has weight 0): every ground point keeps the range of its own
        // ray. Interpolated (weight ½): the ground is re-cast onto the planes both sweeps show at t instead.
        let config = AssemblyConfig {
            blend: BlendConfig { enabled: false, ..Default::default() },
            render: RenderConfig { enabled: false, ..Default::default() },
            ..Default::default()
        };
        let nearer = Cloud::from_xyz("lidar", Time::from_nanos(100_000_000), rings_sweep(0.0, 32, 0.5));
        let assembler = Assembler::new(config);
        assert_eq!(assembler.rings_of(&nearer), Rings::Dense);
        let off_pose = Isometry3::new(nalgebra::Vector3::new(-1.05, 0.0, 0.0), nalgebra::Vector3::new(0.005, 0.0, 0.0));
        let moved: Vec<[f32; 3]> = nearer.xyz.iter().map(|p| transform_point(&off_pose, p)).collect();
        let other_points = rings_sweep(-1.0, 32, 0.5);
        let other = |weight| OtherSweep {
            points: &other_points,
            tree: None,
            to_sensor: Isometry3::translation(-2.0, 0.0, 0.0),
            weight,
        };
        let on_ground = |p: &[f32; 3]| (p[2] + 1.8).abs() < 1e-3;
        let ground = nearer.xyz.iter().filter(|p| on_ground(p)).count();
        assert!(ground > nearer.len() / 3, "{ground} of {} on the ground", nearer.len());
        let stamp = Time::from_nanos(200_000_000);
        let ahead = assembler.assemble(&nearer, moved.clone(), Some(other(0.0)), nothing, stamp);
        let between = assembler.assemble(&nearer, moved.clone(), Some(other(0.5)), nothing, stamp);
        let (mut kept, mut re_cast) = (0, 0);
        for (i, ray) in nearer.xyz.iter().enumerate() {
            if on_ground(ray) {
                kept += usize::from(ahead.xyz[i] == *ray);
                re_cast += usize::from(between.xyz[i] != *ray && between.xyz[i] != moved[i]);
            } else if ray[2] > 0.0 {
                assert_eq!(ahead.xyz[i], moved[i], "a wall point above the sensor keeps its moved position");
            }
        }
        eprintln!("{ground} on the ground: {kept} kept ahead, {re_cast} re-cast between");
        assert!(kept >= ground * 19 / 20, "ahead, {kept} kept of {ground} on the ground");
        assert!(re_cast > ground / 2, "interpolated, {re_cast} of {ground} ground points re-cast");
    }

    #[test]
    fn with_every_step_off_the_sweep_is_the_moved_points_restamped() {
        let off = AssemblyConfig {
            render: RenderConfig { enabled: false, ..Default::default() },
            blend: BlendConfig { enabled: false, ..Default::default() },
            ground_rays: GroundRaysConfig { enabled: false, ..Default::default() },
            ..Default::default()
        };
        let nearer = sweep(0);
        let moved: Vec<[f32; 3]> = nearer.xyz.iter().map(|p| [p[0] - 0.5, p[1], p[2]]).collect();
        let out = Assembler::new(off).assemble(&nearer, moved.clone(), None, nothing, Time::from_nanos(50_000_000));
        assert_eq!(out.xyz, moved);
        assert_eq!(out.stamp, Time::from_nanos(50_000_000));
    }

    #[test]
    fn the_ground_is_re_cast_first_and_only_the_rest_is_blended() {
        // Dense rings (0.3° apart) over flat ground and a wall 15 m ahead; the other sweep is the same scene drawn
        // from 0.3 m further along x, so its samples lie between the nearer sweep's.
        let config =
            AssemblyConfig { render: RenderConfig { enabled: false, ..Default::default() }, ..Default::default() };
        let nearer = Cloud::from_xyz("lidar", Time::from_nanos(0), rings_sweep(0.0, 64, 0.3));
        let other_points = rings_sweep(0.3, 64, 0.3);
        let tree = NearestNeighbors::new(&other_points);
        let other = OtherSweep {
            points: &other_points,
            tree: Some(&tree),
            to_sensor: Isometry3::translation(0.3, 0.0, 0.0),
            weight: 0.5,
        };
        let out = Assembler::new(config).assemble(&nearer, nearer.xyz.clone(), Some(other), nothing, nearer.stamp);
        let (mut ground, mut wall_moved) = (0, 0);
        for (p, q) in nearer.xyz.iter().zip(&out.xyz) {
            if p[2] < -1.79 && p[0].hypot(p[1]) < 10.0 && p[1].abs() < 0.7 * p[0] {
                // Steep enough to be re-cast, inside the sweep's edges: on its own ray where that meets the
                // ground, and not blended off the ray (the other sweep's ground samples lie centimetres beside it).
                ground += 1;
                let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let off_ray = [p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]];
                let off_ray = off_ray.iter().map(|v| v * v).sum::<f32>().sqrt() / r;
                assert!(off_ray < 1e-4 && (q[2] + 1.8).abs() < 0.01, "{p:?} → {q:?}: {off_ray} m off its ray");
            } else if (p[0] - 15.0).abs() < 1e-3 && p[2] > -1.0 {
                // The wall is blended towards the other sweep's samples of it, and stays on it.
                assert!((q[0] - 15.0).abs() < 1e-3, "{p:?} → {q:?}");
                wall_moved += usize::from((0..3).any(|k| (p[k] - q[k]).abs() > 1e-3));
            }
        }
        assert!(ground > 1000 && wall_moved > 100, "{ground} ground points, {wall_moved} wall points moved");
    }

    #[test]
    fn the_blend_moves_towards_the_other_sweep_and_placed_points_go_last() {
        let config = AssemblyConfig {
            render: RenderConfig { enabled: false, ..Default::default() },
            blend: BlendConfig { neighbors: 1, ..Default::default() },
            ground_rays: GroundRaysConfig { enabled: false, ..Default::default() },
            ..Default::default()
        };
        let nearer = sweep(0);
        // The other sweep is the same scene 0.1 m higher, in a frame 1 m further along x.
        let other_points: Vec<[f32; 3]> = nearer.xyz.iter().map(|p| [p[0] - 1.0, p[1], p[2] + 0.1]).collect();
        let tree = NearestNeighbors::new(&other_points);
        let other = OtherSweep {
            points: &other_points,
            tree: Some(&tree),
            to_sensor: Isometry3::translation(1.0, 0.0, 0.0),
            weight: 0.5,
        };
        let placed = || vec![(0u32, [9.0, 9.0, 9.0])];
        let out = Assembler::new(config).assemble(&nearer, nearer.xyz.clone(), Some(other), placed, nearer.stamp);
        assert_eq!(out.xyz[0], [9.0, 9.0, 9.0]);
        // The floor rises halfway to the other sweep's (the post's points find their copies one sample up).
        for (p, q) in nearer.xyz.iter().zip(&out.xyz).take(3600).skip(1) {
            assert!((q[2] - (p[2] + 0.05)).abs() < 1e-4 && (q[0] - p[0]).abs() < 1e-4, "{p:?} → {q:?}");
        }
    }
}
