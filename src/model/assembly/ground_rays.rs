//! Ground rays: the ground points of a synthetic sweep re-cast along the sensor's own rays onto the ground at t
//! (where the rings lie far apart, or in a forecast, kept at their own ranges: [`keep_own_ground`]; between two
//! sparse sweeps the ground is read by azimuth column too, [`super::ground_columns`]).
//!
//! A spinning LiDAR draws its ground rings at fixed distances from itself: ring radius is set by the beam's
//! elevation and the sensor's height. Moving a real sweep rigidly to the pose at t moves its rings with it, half
//! a metre or more off the rings the sensor draws at t, and on the near ground (the densest part of a sweep) that
//! is most of the error that is left. Here each ground point keeps its ray — the direction of the source point in
//! its own sensor frame, which is the ray's direction in the sensor frame at t too — and gets the range at which
//! that ray meets the ground as the interval's two sweeps, moved to t, show it. Rays start at the frame's origin: this holds for
//! the raw scans drivers publish (KITTI-360's Velodyne, Ouster), not for clouds that were deskewed and moved
//! between frames after capture; there the incidence gate (below) finds almost no ray steep enough.
//!
//! The ground at t: the points (already at t) within [`GRID_HALF_SPAN`] of the sensor are binned into square
//! cells of [`GroundRaysConfig::cell`]; in each cell the points within [`LOW_BAND`] of the cell's lowest are
//! ground candidates; every cell gets the plane
//! `z = a·x + b·y + c` fitted by least squares to the candidates of its 3 × 3 block, the slope pulled towards the
//! whole sweep's ground slope (a ridge of [`SLOPE_PRIOR`]: a block holding a single far ring is a line, and a line
//! fixes no slope across itself). A plane whose RMS residual is over [`GroundRaysConfig::max_residual`] or whose
//! slope is over [`MAX_SLOPE`] is not ground (kerbs, vegetation, car roofs). A point is re-cast when it lies
//! within [`GroundRaysConfig::band`] of its cell's plane, its ray meets the plane at an incidence of at least
//! [`GroundRaysConfig::min_incidence`] (the sine of the angle between ray and plane: at grazing incidence a
//! centimetre of plane error is metres of range) and no farther than [`GroundRaysConfig::max_shift`] from where
//! the point was, and the cell it lands in has a plane too (which is then used for a second, final intersection).
//!
//! On raw scans the re-cast is the largest single gain in F-score at 0.1 m; 0.5 m cells beat 1 m cells, and planes
//! from both sweeps beat planes from the nearer one. On deskewed clouds the incidence gate leaves almost every
//! point alone, where re-casting without it loses (docs/design.md, "Assembly").

use rayon::prelude::*;

use crate::cloud::voxel_key::floor_to_i32;
use crate::schema::{above, real, settings, switch};

/// Points within this height (m) above their cell's lowest point are ground candidates.
pub const LOW_BAND: f64 = 0.25;
/// Ridge weight (m²) pulling a cell's slope towards the sweep's ground slope.
pub const SLOPE_PRIOR: f64 = 0.05;
/// Steepest slope (rise over run, either axis) that is still ground.
pub const MAX_SLOPE: f64 = 0.3;
/// Fewest ground candidates in a 3 × 3 block to fit a plane to.
pub const MIN_BLOCK_POINTS: f64 = 4.0;

settings! {
    /// The ground re-cast: each ground point along its own ray onto the ground the interval's sweeps show at t.
    #[derive(Copy)]
    pub struct GroundRaysConfig {
        /// Re-cast the ground points along their rays.
        pub enabled: bool = true => switch(),
        /// Cell edge of the ground grid; each cell's plane is fitted over its 3 × 3 block.
        pub cell: f32 = 0.5 => real(0.2, 10.0).unit("m").advanced(),
        /// A point within this height of its cell's plane is on the ground.
        pub band: f32 = 0.15 => above(0.0, 10.0).unit("m").advanced(),
        /// Largest RMS residual of a plane that is still ground.
        pub max_residual: f32 = 0.05 => above(0.0, 10.0).unit("m").advanced(),
        /// Smallest sine of the angle between a ray and the ground it meets (at grazing incidence a centimetre
        /// of plane error is metres of range); between two sparse sweeps, also the least sine a ground ray that
        /// keeps its own range dips below the horizontal.
        pub min_incidence: f32 = 0.1 => above(0.0, 1.0).advanced(),
        /// Farthest a re-cast point may land from where it was.
        pub max_shift: f32 = 2.0 => above(0.0, 100.0).unit("m").advanced(),
        /// Sparse rings, between two sweeps: a point on the ground its azimuth column shows keeps its own range
        /// too, not only one on its cell's plane (docs/design.md, "Assembly").
        pub by_column: bool = true => switch().advanced(),
    }
}

/// A ground plane `z = a·x + b·y + c`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

impl Plane {
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.a * x + self.b * y + self.c
    }

    /// The range at which the ray from the origin along unit `d` meets the plane, if it meets it from above at
    /// an incidence (sine of the ray–plane angle) of at least `min_incidence`.
    fn range_along(&self, d: [f64; 3], min_incidence: f64) -> Option<f64> {
        let down = d[2] - self.a * d[0] - self.b * d[1];
        let normal = (self.a * self.a + self.b * self.b + 1.0).sqrt();
        if -down / normal < min_incidence {
            return None;
        }
        let range = self.c / down;
        (range > 0.0).then_some(range)
    }
}

/// Sums over a cell's ground candidates: count, Σx, Σy, Σz, Σxx, Σxy, Σyy, Σxz, Σyz, Σzz.
type Moments = [f64; 10];

fn moments_of(p: [f64; 3]) -> Moments {
    let [x, y, z] = p;
    [1.0, x, y, z, x * x, x * y, y * y, x * z, y * z, z * z]
}

fn add(into: &mut Moments, m: &Moments) {
    into.iter_mut().zip(m).for_each(|(a, b)| *a += b);
}

/// Half the side (m) of the square around the sensor that the ground grid covers. Beyond it a ray from a sensor
/// 2–4 m up meets level ground at an incidence of 0.05–0.1 or less: at or under the default gate.
pub const GRID_HALF_SPAN: f32 = 40.0;

/// The ground of one sweep: a plane per cell of a square grid around the sensor, where the ground is seen.
pub struct GroundPlanes {
    /// 1 / cell edge.
    inverse: f32,
    /// Cells from the centre to an edge of the grid.
    half: i32,
    /// Row-major, `2·half` cells a side.
    planes: Vec<Option<Plane>>,
    /// The whole sweep's ground plane ([`sweep_plane`]).
    sweep: Option<Plane>,
}

impl GroundPlanes {
    /// Fits the ground of `points` (see the module doc).
    pub fn fit(points: &[[f32; 3]], config: &GroundRaysConfig) -> Self {
        Self::fit_parts(&[points], config)
    }

    /// Fits the ground that the clouds `parts` (all in the same frame) show together.
    pub fn fit_parts(parts: &[&[[f32; 3]]], config: &GroundRaysConfig) -> Self {
        let inverse = 1.0 / config.cell;
        let half = (GRID_HALF_SPAN * inverse).ceil() as i32;
        let mut grid = Self { inverse, half, planes: Vec::new(), sweep: None };
        let cells = grid.side() * grid.side();
        let cell_of: Vec<Vec<u32>> = parts
            .iter()
            .map(|part| part.par_iter().map(|p| grid.cell(p[0], p[1]).map_or(u32::MAX, |c| c as u32)).collect())
            .collect();
        let indexed = || {
            parts.iter().zip(&cell_of).flat_map(|(part, cells)| {
                part.iter().zip(cells).filter(|(p, &c)| c != u32::MAX && p[2].is_finite()).map(|(p, &c)| (p, c))
            })
        };
        let mut lowest = vec![f32::INFINITY; cells];
        for (p, c) in indexed() {
            let z = &mut lowest[c as usize];
            *z = z.min(p[2]);
        }
        let mut sums = vec![[0.0f64; 10]; cells];
        for (p, c) in indexed() {
            if ((p[2] - lowest[c as usize]) as f64) <= LOW_BAND {
                add(&mut sums[c as usize], &moments_of(p.map(|v| v as f64)));
            }
        }
        grid.sweep = sweep_plane(sums.iter().filter(|m| m[0] > 0.0));
        let slope = grid.sweep.map_or((0.0, 0.0), |p| (p.a, p.b));
        let max_r2 = (config.max_residual as f64).powi(2);
        let side = grid.side() as i32;
        grid.planes = (0..cells)
            .into_par_iter()
            .map(|c| {
                if sums[c][0] == 0.0 {
                    return None;
                }
                let (row, column) = ((c as i32) / side, (c as i32) % side);
                let mut block = [0.0; 10];
                for r in (row - 1).max(0)..=(row + 1).min(side - 1) {
                    for k in (column - 1).max(0)..=(column + 1).min(side - 1) {
                        add(&mut block, &sums[(r * side + k) as usize]);
                    }
                }
                block_plane(&block, slope, max_r2)
            })
            .collect();
        grid
    }

    fn side(&self) -> usize {
        2 * self.half as usize
    }

    /// The grid cell holding (x, y), if the grid covers it.
    fn cell(&self, x: f32, y: f32) -> Option<usize> {
        let (row, column) = (x * self.inverse, y * self.inverse);
        let half = self.half as f32;
        // The bounds before any integer conversion (the half-width is whole, so they hold for the floor too);
        // NaN fails both comparisons.
        if !(row >= -half && row < half && column >= -half && column < half) {
            return None;
        }
        let (row, column) = (floor_to_i32(row) + self.half, floor_to_i32(column) + self.half);
        Some(row as usize * self.side() + column as usize)
    }

    /// The plane of the cell that holds (x, y).
    pub fn at(&self, x: f64, y: f64) -> Option<&Plane> {
        self.planes.get(self.cell(x as f32, y as f32)?)?.as_ref()
    }

    /// The plane fitted to the ground of every cell at once (its slope is the cells' prior).
    pub fn sweep_plane(&self) -> Option<&Plane> {
        self.sweep.as_ref()
    }

    /// How many cells have a ground plane.
    pub fn len(&self) -> usize {
        self.planes.iter().filter(|p| p.is_some()).count()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Re-casts the ground points among `points` (in the sensor frame at t) along their rays, the directions of
    /// `rays` (one per point: the source points in their own sensor frame). Returns which were re-cast.
    pub fn recast(&self, points: &mut [[f32; 3]], rays: &[[f32; 3]], config: &GroundRaysConfig) -> Vec<bool> {
        let band = config.band as f64;
        let incidence = config.min_incidence as f64;
        let max_shift2 = (config.max_shift as f64).powi(2);
        points
            .par_iter_mut()
            .zip(rays.par_iter())
            .map(|(point, ray)| {
                let p = point.map(|v| v as f64);
                let Some(plane) = self.at(p[0], p[1]) else { return false };
                if (p[2] - plane.height(p[0], p[1])).abs() > band {
                    return false;
                }
                let norm = (ray.iter().map(|&v| (v as f64).powi(2)).sum::<f64>()).sqrt();
                if norm.is_nan() || norm <= 0.0 {
                    return false;
                }
                let d = ray.map(|v| v as f64 / norm);
                let land = |plane: &Plane| {
                    let r = plane.range_along(d, incidence)?;
                    let q = d.map(|v| v * r);
                    let shift2: f64 = q.iter().zip(&p).map(|(a, b)| (a - b).powi(2)).sum();
                    (shift2 <= max_shift2).then_some(q)
                };
                let Some(first) = land(plane) else { return false };
                let Some(there) = self.at(first[0], first[1]) else { return false };
                let Some(q) = land(there) else { return false };
                *point = q.map(|v| v as f32);
                true
            })
            .collect()
    }
}

/// The re-cast of a synthetic sweep: `points` (the nearer sweep moved to t, in the sensor frame at t), `rays`
/// (the same sweep in its own frame, one per point), and the interval's other sweep `other` in its own frame with
/// `other_to_t` mapping it to t: the ground is fitted to both sweeps at t (twice the rings of one). Returns which
/// points were re-cast.
pub fn recast_ground(
    points: &mut [[f32; 3]],
    rays: &[[f32; 3]],
    other: &[[f32; 3]],
    other_to_t: &nalgebra::Isometry3<f64>,
    config: &GroundRaysConfig,
) -> Vec<bool> {
    use crate::model::ego::transform_point;
    let other_at_t: Vec<[f32; 3]> = other.par_iter().map(|p| transform_point(other_to_t, p)).collect();
    GroundPlanes::fit_parts(&[points, &other_at_t], config).recast(points, rays, config)
}

/// Which of a sweep's points keep their own ranges as its ground ([`keep_own_ground`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OwnGround {
    /// Those on their cell's plane: the forecast's rule, where a point left out is only moved by the motion
    /// continued, with nothing later to draw it onto.
    Cells,
    /// Between two sparse sweeps: those on their cell's plane or (with `by_column`) on their azimuth column's
    /// ground, whose rays dip below the horizontal by more than `min_incidence` (its sine). The rest goes on as
    /// every other point does: drawn along its ray where the rings allow it, else moved and blended.
    Steep,
}

/// The ground of a sparse sweep at t: each point of `rays` (the nearer sweep in its own frame) that lies on the
/// ground that sweep shows keeps its own position in `points` (the sensor frame at t, one per ray). Returns which
/// did.
///
/// With rings 1° or more apart the ground at t is known only on the rings the interval's sweeps drew, and the
/// sensor at t draws its own between them: the landing cell of a re-cast ray mostly holds no plane, and one fitted
/// across a ring from two sweeps turns a small roll error into metres of range on the grazing rings. On level
/// ground a sensor that keeps its height and attitude meets the ground along each ray at the same range, whatever
/// its motion: that range is the best the sweep knows, and no pose error can move it. The ground is the sweep's
/// own, fitted in its own frame as [`GroundPlanes::fit`] does; a wall's lowest ring, alone at its height in its
/// cells, passes for ground there and keeps its range too.
///
/// [`OwnGround::Steep`] reads the ground by azimuth column as well ([`super::ground_columns`]): where the rings lie
/// metres apart a cell's block mixes one ground ring with returns at other heights and holds no plane. And it
/// keeps only rays that meet level ground at least as steeply as the re-cast's `min_incidence`: along a ray
/// dipping by an angle δ a change of the sensor's attitude by ε moves the ground's range by about ε / δ of it (at
/// the 0.1 gate, δ ≈ 5.7°: 1.7 % of the range per 0.1°), so a grazing ray's own range is worth less than where
/// the two sweeps put its point.
pub fn keep_own_ground(
    points: &mut [[f32; 3]],
    rays: &[[f32; 3]],
    config: &GroundRaysConfig,
    rule: OwnGround,
) -> Vec<bool> {
    let own = GroundPlanes::fit(rays, config);
    let band = config.band as f64;
    let by_column = (rule == OwnGround::Steep && config.by_column)
        .then(|| super::ground_columns::ground_by_columns(rays, own.sweep_plane()));
    let min_incidence = config.min_incidence as f64;
    points
        .par_iter_mut()
        .zip(rays.par_iter())
        .enumerate()
        .map(|(i, (point, ray))| {
            let (x, y, z) = (ray[0] as f64, ray[1] as f64, ray[2] as f64);
            let on_cell = own.at(x, y).is_some_and(|plane| (z - plane.height(x, y)).abs() <= band);
            let on_column = by_column.as_ref().is_some_and(|ground| ground[i]);
            let steep = || -z > min_incidence * (x * x + y * y + z * z).sqrt();
            let keep = (on_cell || on_column) && (rule == OwnGround::Cells || steep());
            if keep {
                *point = *ray;
            }
            keep
        })
        .collect()
}

/// The sweep's ground plane: fitted to the candidates of all cells, refitted four times to the cells whose mean
/// lies within 0.3 m of it; `None` when there are too few.
fn sweep_plane<'a>(cells: impl Iterator<Item = &'a Moments> + Clone) -> Option<Plane> {
    let mut plane = None::<Plane>;
    for _ in 0..4 {
        let mut m = [0.0; 10];
        for cell in cells.clone() {
            let (x, y, z) = (cell[1] / cell[0], cell[2] / cell[0], cell[3] / cell[0]);
            if plane.is_none_or(|pl| (z - pl.height(x, y)).abs() < 0.3) {
                add(&mut m, cell);
            }
        }
        match block_plane(&m, (0.0, 0.0), f64::INFINITY) {
            Some(fitted) => plane = Some(fitted),
            None => break,
        }
    }
    plane
}

/// The least-squares plane of a block's moments with the slope pulled towards `prior` ([`SLOPE_PRIOR`]); `None`
/// for too few points, a mean squared residual over `max_r2` or a slope over [`MAX_SLOPE`].
fn block_plane(m: &Moments, prior: (f64, f64), max_r2: f64) -> Option<Plane> {
    let n = m[0];
    if n < MIN_BLOCK_POINTS {
        return None;
    }
    let (mx, my, mz) = (m[1] / n, m[2] / n, m[3] / n);
    let sxx = m[4] / n - mx * mx;
    let sxy = m[5] / n - mx * my;
    let syy = m[6] / n - my * my;
    let sxz = m[7] / n - mx * mz;
    let syz = m[8] / n - my * mz;
    let szz = m[9] / n - mz * mz;
    let (p, q, r) = (sxx + SLOPE_PRIOR, sxy, syy + SLOPE_PRIOR);
    let det = p * r - q * q;
    if det.is_nan() || det.abs() <= 1e-12 {
        return None;
    }
    let (u, v) = (sxz + SLOPE_PRIOR * prior.0, syz + SLOPE_PRIOR * prior.1);
    let a = (r * u - q * v) / det;
    let b = (p * v - q * u) / det;
    let residual = szz - 2.0 * (a * sxz + b * syz) + a * a * sxx + 2.0 * a * b * sxy + b * b * syy;
    if residual.is_nan() || residual > max_r2 || a.abs() > MAX_SLOPE || b.abs() > MAX_SLOPE {
        return None;
    }
    Some(Plane { a, b, c: mz - a * mx - b * my })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rings of a sensor `height` above flat ground: `beams` elevations, one point every `step` rad of azimuth,
    /// in the sensor's frame.
    fn rings(height: f32, beams: &[f32], step: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for &elevation in beams {
            let radius = height / elevation.tan();
            let mut azimuth = 0.0f32;
            while azimuth < std::f32::consts::TAU {
                out.push([radius * azimuth.cos(), radius * azimuth.sin(), -height]);
                azimuth += step;
            }
        }
        out
    }

    #[test]
    fn moved_rings_are_put_back_on_the_rings_the_sensor_draws() {
        let beams: Vec<f32> = (0..12).map(|i| (8.0 + 2.0 * i as f32).to_radians()).collect();
        let config = GroundRaysConfig::default();
        // Flat ground seen by a sensor 1.8 m up, 0.3 m behind the pose at t (the nearer sweep) and 0.3 m ahead
        // of it (the other sweep); each sweep in its own frame draws the same rings.
        let source = rings(1.8, &beams, 0.01);
        let moved: Vec<[f32; 3]> = source.iter().map(|p| [p[0] - 0.3, p[1], p[2]]).collect();
        let other_to_t = nalgebra::Isometry3::translation(0.3, 0.0, 0.0);
        let mut points = moved.clone();
        let recast = recast_ground(&mut points, &source, &source, &other_to_t, &config);
        let count = recast.iter().filter(|&&r| r).count();
        assert!(count > source.len() * 9 / 10, "{count} of {}", source.len());
        // What it reports re-cast is exactly what moved.
        assert!(recast.iter().zip(&points).zip(&moved).all(|((&r, p), m)| r == (p != m)));
        // The rings the sensor draws at t are where it drew them before, in its own frame.
        let worst = points
            .iter()
            .zip(&source)
            .zip(&moved)
            .filter(|((p, _), m)| p != m)
            .map(|((p, s), _)| (0..3).map(|i| (p[i] - s[i]).powi(2)).sum::<f32>().sqrt())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "worst re-cast error {worst} m");
    }

    #[test]
    fn a_plane_meets_a_ray_where_the_geometry_says() {
        // Ground 1.5 m below the sensor rising 0.1 along x; a ray 45° down along x meets it at x = z + 1.5 …
        let plane = Plane { a: 0.1, b: 0.0, c: -1.5 };
        let d = [std::f64::consts::FRAC_1_SQRT_2, 0.0, -std::f64::consts::FRAC_1_SQRT_2];
        let r = plane.range_along(d, 0.1).unwrap();
        let (x, z) = (d[0] * r, d[2] * r);
        assert!((z - (0.1 * x - 1.5)).abs() < 1e-12);
        assert!((x - 1.5 / 1.1).abs() < 1e-12);
        // … a ray upwards never does, and a grazing one is refused.
        assert_eq!(plane.range_along([0.0, 0.0, 1.0], 0.1), None);
        // 2.6° down along y, where the ground is level: 2.5° of incidence.
        let grazing = [0.0, 0.999f64, -(1.0f64 - 0.999 * 0.999).sqrt()];
        assert_eq!(plane.range_along(grazing, 0.1), None);
        assert!(plane.range_along(grazing, 0.001).is_some());
    }

    #[test]
    fn walls_are_not_ground() {
        let config = GroundRaysConfig::default();
        // A wall 10 m ahead, 4 m wide and 3 m high: each cell's lowest 0.25 m is a vertical strip whose points
        // spread 7 cm RMS about any plane.
        let wall: Vec<[f32; 3]> = (0..80)
            .flat_map(|i| (0..150).map(move |k| [10.0, -2.0 + 0.05 * i as f32, -1.5 + 0.02 * k as f32]))
            .collect();
        let planes = GroundPlanes::fit(&wall, &config);
        assert!(planes.is_empty());
        let mut points = wall.clone();
        assert!(planes.recast(&mut points, &wall, &config).iter().all(|&r| !r));
        assert_eq!(points, wall);
    }

    #[test]
    fn between_two_sparse_sweeps_the_ground_is_read_by_column_and_grazing_rays_are_left_to_the_scene() {
        // An 8-beam sensor 1.5 m up: ground rings 34°, 24°, 12° and 3° down (2.2, 3.4, 7.1 and 28.6 m out), and a
        // car's side 7.5 m out over half a radian of azimuth, 0.3–1.2 m up, beside the 7.1 m ring.
        let beams: Vec<f32> = [34.0f32, 24.0, 12.0, 3.0].iter().map(|e| e.to_radians()).collect();
        let mut rays = rings(1.5, &beams, 0.01);
        let ring_12 = |p: &[f32; 3]| (p[0].hypot(p[1]) - 1.5 / 12f32.to_radians().tan()).abs() < 1e-3;
        let beside = |p: &[f32; 3]| ring_12(p) && (0.0..0.5).contains(&p[1].atan2(p[0]));
        let side = (0..50).flat_map(|a| (0..10).map(move |k| (0.01 * a as f32, -1.2 + 0.1 * k as f32)));
        rays.extend(side.map(|(a, z)| [7.5 * a.cos(), 7.5 * a.sin(), z]));
        // The sweep moved to t: 0.3 m along x. A point kept as ground is back on its ray.
        let moved: Vec<[f32; 3]> = rays.iter().map(|p| [p[0] - 0.3, p[1], p[2]]).collect();
        let keep = |rule, config: &GroundRaysConfig| {
            let mut points = moved.clone();
            let kept = keep_own_ground(&mut points, &rays, config, rule);
            assert!(kept
                .iter()
                .zip(&points)
                .zip(rays.iter().zip(&moved))
                .all(|((&k, p), (r, m))| p == if k { r } else { m }));
            kept
        };
        let count = |flags: &[bool], of: &dyn Fn(&[f32; 3]) -> bool| {
            rays.iter().zip(flags).filter(|(p, _)| of(p)).fold((0, 0), |(k, n), (_, &f)| (k + usize::from(f), n + 1))
        };
        let config = GroundRaysConfig::default();
        let car = |p: &[f32; 3]| (p[0].hypot(p[1]) - 7.5).abs() < 1e-3;
        let far = |p: &[f32; 3]| p[0].hypot(p[1]) > 20.0;
        // The cells: where a block holds the ring beside the car's side, it holds no plane.
        let cells = keep(OwnGround::Cells, &config);
        let (kept, of) = count(&cells, &beside);
        assert!(of >= 50 && kept < of / 2, "{kept} of {of} ring points beside the car kept by the cells");
        assert_eq!(count(&cells, &car).0, 0, "the car's side is not ground");
        assert!(count(&cells, &far).0 > 0, "the cells keep the grazing ring where it has planes");
        // Between two sweeps: every point of the three steep rings keeps its range, by cell or by column; the car's
        // side and the grazing ring (3° down: under the 0.1 incidence gate) keep their moved points.
        let steep = keep(OwnGround::Steep, &config);
        let near_rings = |p: &[f32; 3]| p[2] == -1.5 && p[0].hypot(p[1]) < 10.0;
        let (kept, of) = count(&steep, &near_rings);
        assert!(of > 1800 && kept == of, "{kept} of {of} points of the steep rings kept");
        assert_eq!(count(&steep, &car).0, 0);
        assert_eq!(count(&steep, &far).0, 0);
        // Without the columns the ring beside the car is read by the cells alone.
        let no_columns = keep(OwnGround::Steep, &GroundRaysConfig { by_column: false, ..config });
        assert_eq!(count(&no_columns, &beside), count(&cells, &beside));
    }

    #[test]
    fn bad_settings_are_named() {
        use crate::schema::Block;
        let config = GroundRaysConfig { cell: 0.0, ..Default::default() };
        assert_eq!(config.check("g").unwrap_err().to_string(), "parameter 'g.cell': 0 is outside [0.2, 10] m");
        let config = GroundRaysConfig { min_incidence: f32::NAN, ..Default::default() };
        assert_eq!(config.check("g").unwrap_err().reason, "NaN is outside (0, 1]");
    }
}
