//! Scan-pattern rendering: the synthetic sweep at t is what the sensor's own rays see from its pose at t.
//!
//! A spinning LiDAR fires a fixed set of rays (fixed elevations per beam, azimuths per firing) from its own
//! origin. Moving a real sweep rigidly to the pose at t places static surfaces right but carries its old rings
//! with it: a ground ring seen from 1 m further back lies 1 m off the ring the sensor draws at t. Rendering keeps
//! the rays instead — each point's direction in its own sensor frame, with its fields and per-point time — and
//! gives each ray the range at which it meets the scene at t (the moved, blended sweep, expressed in the sensor
//! frame at t). A ray that meets nothing close enough is dropped ([`render`]; [`render_far`] keeps its moved
//! point instead).
//!
//! How a ray meets the scene: the scene's points are binned by azimuth into columns of [`RenderConfig::column_deg`]
//! and sorted by elevation within each. For a ray, the nearest scene point above it and the nearest below it in
//! elevation are taken from its column and the two beside it (angular distance, azimuth scaled by cos
//! elevation). When one of them lies on the ray (within [`EXACT_ANGLE`]) its range is the ray's, so a sweep
//! rendered from its own rays at its own pose gives itself back. Otherwise the ray's range is where it crosses the
//! segment between the two points in its vertical plane (exact for flat ground and for a wall between two rings);
//! when the two ranges differ by more than the occlusion step (`edge_ratio` of the range, at least `edge_min`)
//! they are two surfaces, and the one nearer in angle wins (which also stops the interpolation between adjacent
//! ground rings far out, metres apart in range: the open problem of grazing ground); with only one of them (a ray beyond the scene's
//! outermost ring), its range along the ray.
//!
//! Which rays are rendered depends on the sensor (the assembler reads its ring spacing). Where its rings lie
//! close, every ray rendered loses to the moved, blended sweep (PandaSet: its deskewed sweeps' rays do not start
//! at the origin, and near surfaces, the ground above all, are where occlusion steps and grazing incidence are),
//! and only the far field is drawn ([`render_far`]): where a moved sweep's sparse samples sit between the rays
//! the sensor fires at t, and only where the rendered point stays near the moved one. Where the rings lie far
//! apart but within reach of a ray between two of them, every ray is drawn ([`render_onto`]), onto the interval's
//! two sweeps at t, and a ray whose rendered point lies far from its moved one keeps the moved point.

use rayon::prelude::*;

use crate::cloud::buckets::counting_sort;
use crate::schema::{above, real, settings, switch};

/// Angular distance (rad) under which a scene point lies on the ray: its range is taken as it is.
pub const EXACT_ANGLE: f32 = 2e-5;

settings! {
    /// Scan-pattern rendering: the nearer sweep's own rays from the pose at t, each given the range where it
    /// meets the moved sweep.
    #[derive(Copy)]
    pub struct RenderConfig {
        /// Render the sweep along the sensor's rays (off: the moved points as they are).
        pub enabled: bool = true => switch(),
        /// Render only the far field: the rays whose moved point lies at least this far from the sensor
        /// (horizontally); every other ray, and every ray that meets nothing, keeps its moved point, so the sweep
        /// keeps its points, order and count. 0: render every ray and drop those that meet nothing (a sparse sweep
        /// whose rings lie within twice `max_angle_deg` has every ray rendered, whatever this is).
        pub min_range: f32 = 40.0 => real(0.0, 1000.0).unit("m"),
        /// In the far field, a rendered point farther than this from the moved point is another surface (an
        /// occlusion edge, a gap in the scene): the ray keeps its moved point.
        pub max_shift: f32 = 0.3 => above(0.0, 100.0).unit("m").advanced(),
        /// Azimuth width of the scene's columns.
        pub column_deg: f32 = 0.12 => above(0.0, 10.0).unit("deg").advanced(),
        /// A ray farther than this from every scene point meets nothing.
        pub max_angle_deg: f32 = 2.0 => above(0.0, 45.0).unit("deg").advanced(),
        /// Two scene points whose ranges differ by more than this share of the range are different surfaces.
        pub edge_ratio: f32 = 0.01 => above(0.0, 10.0).advanced(),
        /// ... or by more than this, whichever is larger.
        pub edge_min: f32 = 0.3 => above(0.0, 100.0).unit("m").advanced(),
        /// The same, where every ray of a sparse sweep is rendered: adjacent sparse rings on the ground lie
        /// metres apart in range, and a smaller step takes the nearer ring's range for the ray's.
        pub sparse_edge_min: f32 = 3.0 => above(0.0, 100.0).unit("m").advanced(),
        /// Where every ray of a sparse sweep is rendered, a rendered point farther than this from the ray's moved
        /// point is another surface, or none: the ray keeps its moved point.
        pub sparse_max_shift: f32 = 4.0 => above(0.0, 100.0).unit("m").advanced(),
        /// Interpolate between the scene points above and below a ray (off: the nearest one in angle, along the
        /// ray).
        pub interpolate: bool = true => switch().advanced(),
    }
}

/// A scene point seen from the sensor: its direction (azimuth, elevation, rad), range and horizontal range, and
/// its index in the scene.
#[derive(Debug, Clone, Copy)]
pub(super) struct Seen {
    pub(super) azimuth: f32,
    pub(super) elevation: f32,
    pub(super) range: f32,
    pub(super) horizontal: f32,
    pub(super) z: f32,
    pub(super) index: u32,
}

/// The best scene point on one side of a ray so far: its angular distance and the point.
type Candidate = Option<(f32, Seen)>;

fn seen(p: &[f32; 3], index: u32) -> Seen {
    let horizontal = (p[0] * p[0] + p[1] * p[1]).sqrt();
    Seen {
        azimuth: p[1].atan2(p[0]),
        elevation: p[2].atan2(horizontal),
        range: (horizontal * horizontal + p[2] * p[2]).sqrt(),
        horizontal,
        z: p[2],
        index,
    }
}

/// A scene as a sensor at the origin sees it: points binned by azimuth column, sorted by elevation in each (equal
/// ones by index).
pub struct SceneView {
    columns: usize,
    column_width: f32,
    /// Column c holds `points[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    points: Vec<Seen>,
}

impl SceneView {
    /// Bins `scene` (points in the sensor frame at t; points at the origin are left out).
    pub fn new(scene: &[[f32; 3]], column_deg: f32) -> Self {
        let column_width = column_deg.to_radians();
        let columns = ((std::f32::consts::TAU / column_width).ceil() as usize).max(1);
        let (column_of, seen_points): (Vec<u32>, Vec<Seen>) = scene
            .par_iter()
            .zip(0..scene.len() as u32)
            .filter(|(p, _)| p[0] != 0.0 || p[1] != 0.0 || p[2] != 0.0)
            .map(|(p, index)| {
                let s = seen(p, index);
                (column_index(s.azimuth, column_width, columns) as u32, s)
            })
            .unzip();
        // Grouped by column (each in index order), then each column sorted by elevation.
        let (starts, order) = counting_sort(&column_of, columns);
        let mut points: Vec<Seen> = order.iter().map(|&i| seen_points[i as usize]).collect();
        let mut slices = Vec::with_capacity(columns);
        let mut rest = points.as_mut_slice();
        for c in 0..columns {
            let (column, tail) = rest.split_at_mut((starts[c + 1] - starts[c]) as usize);
            slices.push(column);
            rest = tail;
        }
        slices.par_iter_mut().with_min_len(64).for_each(|column| {
            column.sort_unstable_by(|a, b| a.elevation.total_cmp(&b.elevation).then(a.index.cmp(&b.index)))
        });
        Self { columns, column_width, starts, points }
    }

    /// Column `c`'s points, lowest first.
    pub(super) fn column(&self, c: usize) -> &[Seen] {
        &self.points[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// How many columns there are.
    pub(super) fn columns(&self) -> usize {
        self.columns
    }

    /// The range at which the ray of direction `ray` (any length) meets the scene, if it does.
    pub fn range_along(&self, ray: &[f32; 3], config: &RenderConfig) -> Option<f32> {
        let u = seen(ray, u32::MAX); // a ray, no scene point
        if u.range == 0.0 {
            return None;
        }
        let cos_el = u.elevation.cos();
        let angle = |s: &Seen| {
            let mut da = (s.azimuth - u.azimuth).abs();
            if da > std::f32::consts::PI {
                da = std::f32::consts::TAU - da;
            }
            ((da * cos_el).powi(2) + (s.elevation - u.elevation).powi(2)).sqrt()
        };
        let centre = column_index(u.azimuth, self.column_width, self.columns);
        let (mut above, mut below): (Candidate, Candidate) = (None, None);
        let consider = |slot: &mut Candidate, s: Seen| {
            let a = angle(&s);
            if slot.is_none_or(|(best, _)| a < best) {
                *slot = Some((a, s));
            }
        };
        for offset in [self.columns - 1, 0, 1] {
            let column = self.column((centre + offset) % self.columns);
            let split = column.partition_point(|s| s.elevation < u.elevation);
            if let Some(&s) = column.get(split) {
                consider(&mut above, s);
            }
            if split > 0 {
                consider(&mut below, column[split - 1]);
            }
        }
        let max_angle = config.max_angle_deg.to_radians();
        let above = above.filter(|(a, _)| *a <= max_angle);
        let below = below.filter(|(a, _)| *a <= max_angle);
        let along = |s: &Seen, a: f32| s.range * a.cos();
        match (above, below) {
            (None, None) => None,
            (Some((a, s)), None) | (None, Some((a, s))) => Some(along(&s, a)),
            (Some((aa, sa)), Some((ab, sb))) => {
                let (nearer, a_near) = if aa <= ab { (sa, aa) } else { (sb, ab) };
                if a_near <= EXACT_ANGLE || !config.interpolate {
                    return Some(nearer.range);
                }
                let step = (sa.range - sb.range).abs();
                if step > (config.edge_ratio * nearer.range).max(config.edge_min) {
                    return Some(along(&nearer, a_near));
                }
                Some(crossing(&u, &sa, &sb).unwrap_or_else(|| along(&nearer, a_near)))
            }
        }
    }

    /// [`SceneView::range_along`] for every ray, in parallel.
    pub fn ranges_along(&self, rays: &[[f32; 3]], config: &RenderConfig) -> Vec<Option<f32>> {
        rays.par_iter().with_min_len(1024).map(|r| self.range_along(r, config)).collect()
    }
}

fn column_index(azimuth: f32, width: f32, columns: usize) -> usize {
    (((azimuth + std::f32::consts::PI) / width) as usize).min(columns - 1)
}

/// Where the ray of elevation `u.elevation` crosses the segment from `a` to `b` in the vertical (horizontal
/// range, z) plane: its range, if the crossing lies on the segment (a little beyond its ends allowed).
fn crossing(u: &Seen, a: &Seen, b: &Seen) -> Option<f32> {
    let slope = u.elevation.tan();
    let (dh, dz) = (a.horizontal - b.horizontal, a.z - b.z);
    let denominator = dz - dh * slope;
    if denominator.abs() < 1e-9 {
        return None;
    }
    let w = (b.horizontal * slope - b.z) / denominator;
    if !(-0.25..=1.25).contains(&w) {
        return None;
    }
    let (h, z) = (b.horizontal + w * dh, b.z + w * dz);
    let r = (h * h + z * z).sqrt();
    r.is_finite().then_some(r)
}

/// The point at `range` along the direction of `ray`.
fn on_ray(ray: &[f32; 3], range: f32) -> [f32; 3] {
    let s = range / (ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]).sqrt();
    ray.map(|v| v * s)
}

/// Renders the rays `rays` (directions in the sensor frame; a real sweep's own points will do) into the scene
/// `scene` (points in the same sensor frame): for each ray that meets the scene, its index and the point where it
/// does.
pub fn render(rays: &[[f32; 3]], scene: &[[f32; 3]], config: &RenderConfig) -> (Vec<usize>, Vec<[f32; 3]>) {
    let view = SceneView::new(scene, config.column_deg);
    let ranges = view.ranges_along(rays, config);
    let mut kept = Vec::with_capacity(rays.len());
    let mut xyz = Vec::with_capacity(rays.len());
    for (i, (ray, range)) in rays.iter().zip(ranges).enumerate() {
        let Some(range) = range else { continue };
        kept.push(i);
        xyz.push(on_ray(ray, range));
    }
    (kept, xyz)
}

/// Share of [`RenderConfig::min_range`] from which the scene's points are in the far field's view.
pub const FAR_SCENE_SHARE: f32 = 0.75;

/// The far field rendered, the rest as it is: `moved` (a real sweep moved to t, in the sensor frame at t) with
/// each point at least [`RenderConfig::min_range`] from the sensor (horizontally) replaced by where its ray (the
/// same point of `rays`, the sweep in its own frame) meets the far field of `moved`, unless that lies more than
/// [`RenderConfig::max_shift`] from it or the ray meets nothing. Far out a moved sweep's samples sit between
/// the rays the sensor fires at t (at 50 m two firings 0.2° apart are 0.17 m apart): rendered, they lie on them.
///
/// Rendered far rays raise the F-score on every shared recording at an unchanged CD. Without the shift limit the
/// rare ray that meets another surface costs more than the rest gain; with the whole moved sweep as the scene
/// (near points too) the gain is smaller and the view costs more (docs/design.md, "Assembly").
pub fn render_far(rays: &[[f32; 3]], moved: &[[f32; 3]], config: &RenderConfig) -> Vec<[f32; 3]> {
    render_onto(rays, moved, moved, config)
}

/// [`render_far`] onto `scene` (in the sensor frame at t), which holds the moved points and may hold more: a ray
/// whose moved point lies nearer than `min_range`, that meets nothing, or whose rendered point lies more than
/// `max_shift` from its moved point keeps the moved point.
pub fn render_onto(rays: &[[f32; 3]], moved: &[[f32; 3]], scene: &[[f32; 3]], config: &RenderConfig) -> Vec<[f32; 3]> {
    assert_eq!(rays.len(), moved.len(), "one ray per moved point");
    let (min2, max2) = (config.min_range * config.min_range, config.max_shift * config.max_shift);
    // A far ray's rendered point lies within `max_shift` of its far moved point: the scene it meets is the far
    // field (from FAR_SCENE_SHARE of `min_range` on; in `render_far`, a fifth of a sweep to bin and sort).
    let from2 = min2 * FAR_SCENE_SHARE * FAR_SCENE_SHARE;
    let far: Vec<[f32; 3]> = scene.par_iter().filter(|p| p[0] * p[0] + p[1] * p[1] >= from2).copied().collect();
    let view = SceneView::new(&far, config.column_deg);
    moved
        .par_iter()
        .zip(rays.par_iter())
        .with_min_len(1024)
        .map(|(p, ray)| {
            if p[0] * p[0] + p[1] * p[1] < min2 {
                return *p;
            }
            let Some(range) = view.range_along(ray, config) else { return *p };
            let q = on_ray(ray, range);
            let d2 = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
            if d2 <= max2 {
                q
            } else {
                *p
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rings of a 16-beam sensor at height 1.8 m over flat ground, 0.1° azimuth steps.
    fn ground_rings(origin_x: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for beam in 0..16 {
            let el = (-2.0 - beam as f32 * 1.0).to_radians();
            for k in 0..3600 {
                let az = (k as f32 * 0.1).to_radians();
                let r = 1.8 / -el.sin();
                let h = r * el.cos();
                out.push([h * az.cos() - origin_x, h * az.sin(), -1.8]);
            }
        }
        out
    }

    /// A wall at x = 50 m as 9 beams (−2…+2°) see it at 0.1° azimuth steps (−10…+10°), at `offset_deg` of azimuth.
    fn wall(offset_deg: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for beam in 0..9 {
            let el = (-2.0 + beam as f32 * 0.5).to_radians();
            for k in 0..=200 {
                let az = (-10.0 + k as f32 * 0.1 + offset_deg).to_radians();
                let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                let r = 50.0 / d[0];
                out.push([d[0] * r, d[1] * r, d[2] * r]);
            }
        }
        out
    }

    #[test]
    fn the_far_field_is_rendered_along_its_rays_and_the_rest_kept() {
        // The moved sweep's far points sit between the rays (half a step of azimuth off): each far one is
        // replaced by where its ray meets the wall; a near point and a ray shifted too far keep the moved point.
        let mut moved = wall(0.0);
        let mut rays = wall(0.05);
        moved.push([5.0, 0.0, -1.0]);
        rays.push([5.0, 0.3, -1.0]);
        let config = RenderConfig { enabled: true, min_range: 40.0, max_shift: 0.3, ..Default::default() };
        let out = render_far(&rays, &moved, &config);
        assert_eq!(out.len(), moved.len());
        assert_eq!(*out.last().unwrap(), [5.0, 0.0, -1.0]);
        let mut replaced = 0;
        let (mut worst, mut total) = (0.0f32, 0.0f32);
        for ((p, q), ray) in moved.iter().zip(&out).zip(&rays).take(moved.len() - 1) {
            if q == p {
                continue;
            }
            replaced += 1;
            // On its ray.
            let (r, q64) = (ray.map(|v| v as f64), q.map(|v| v as f64));
            let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cos = (r[0] * q64[0] + r[1] * q64[1] + r[2] * q64[2]) / (norm(&r) * norm(&q64));
            assert!(1.0 - cos < 1e-9, "{q:?} off its ray {ray:?}");
            worst = worst.max((q[0] - 50.0).abs());
            total += (q[0] - 50.0).abs();
        }
        // On the wall within the interpolation between beams 0.44 m apart.
        assert!(worst < 0.03 && total / (replaced as f32) < 0.006, "off the wall by {worst} m at worst");
        // Nearly every far ray is rendered (a few at the wall's ends and top and bottom beams may have no scene
        // point on one side and keep their point or land within the limit).
        assert!(replaced >= 9 * 195, "{replaced} of {} far rays rendered", 9 * 201);
        // A shift limit under the rays' 4 cm offset keeps every moved point.
        let tight = RenderConfig { max_shift: 0.01, ..config };
        assert_eq!(render_far(&rays, &moved, &tight), moved);
    }

    #[test]
    fn a_sweep_rendered_from_its_own_rays_gives_itself_back() {
        let sweep = ground_rings(0.0);
        let (kept, xyz) = render(&sweep, &sweep, &RenderConfig::default());
        assert_eq!(kept.len(), sweep.len());
        for (p, q) in sweep.iter().zip(&xyz) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(d < 1e-3 * (1.0 + p[0].abs()), "{p:?} → {q:?}");
        }
    }

    #[test]
    fn rays_of_a_moved_sensor_land_on_the_ground_plane() {
        // The scene: rings seen from x = 0, expressed in the frame of a sensor 0.7 m further along x (so the
        // scene points sit 0.7 m back). The rays: the sensor's own rays. Every rendered point must lie on the
        // ground (z = −1.8), on its own ray.
        let scene = ground_rings(0.7);
        let rays = ground_rings(0.0);
        // The few left pair points of two different azimuth columns. Adjacent ground rings far out differ in
        // range by more than the default occlusion step: they count as two surfaces and are not interpolated (the
        // renderer's weakness on grazing ground). Here the step is opened so that the crossing itself is tested.
        let config = RenderConfig { edge_ratio: 10.0, ..Default::default() };
        let (kept, xyz) = render(&rays, &scene, &config);
        assert!(kept.len() > rays.len() * 99 / 100, "{} of {} rays kept", kept.len(), rays.len());
        let (mut within, mut inner) = (0usize, 0usize);
        for (&i, q) in kept.iter().zip(&xyz) {
            // The outermost beams look past the moved scene's outermost ring in places (no point on one side):
            // those rays take the nearest point's range along the ray, so only the inner beams are counted.
            if (1..15).contains(&(i / 3600)) {
                inner += 1;
                within += usize::from((q[2] + 1.8).abs() < 0.02);
            }
            let r = rays[i];
            let cross = [r[1] * q[2] - r[2] * q[1], r[2] * q[0] - r[0] * q[2], r[0] * q[1] - r[1] * q[0]];
            let off = (cross[0].powi(2) + cross[1].powi(2) + cross[2].powi(2)).sqrt()
                / (r[0].powi(2) + r[1].powi(2) + r[2].powi(2)).sqrt();
            assert!(off < 1e-3 * (1.0 + q[0].abs()), "off the ray by {off}");
        }
        let share = within as f64 / inner as f64;
        assert!(share > 0.97, "{share} of the inner beams' rays land within 2 cm of the ground");
    }

    #[test]
    fn across_an_occlusion_edge_the_nearer_surface_in_angle_wins() {
        // A wall at 5 m in front of a wall at 20 m, seen at one elevation from above and below: the two
        // bracketing points are 15 m apart in range, so no crossing is interpolated between them.
        let near = seen(&[5.0, 0.0, 0.05], 0);
        let far = seen(&[20.0, 0.0, -0.3], 1);
        let view =
            SceneView { columns: 1, column_width: std::f32::consts::TAU, starts: vec![0, 2], points: vec![far, near] };
        let r = view.range_along(&[1.0, 0.0, 0.009], &RenderConfig::default()).unwrap();
        assert!((r - 5.0).abs() < 0.01, "{r}");
        assert!(view.range_along(&[0.0, 1.0, 0.0], &RenderConfig::default()).is_none(), "nothing within 2°");
    }
}
