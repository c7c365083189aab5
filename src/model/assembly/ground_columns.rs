//! Ground by firing column: which of a sweep's points lie on the ground, read along each azimuth column of the
//! sweep from its lowest ray up.
//!
//! A spinning LiDAR fires its beams in columns, one azimuth and every elevation. Along a column the lowest rays
//! meet the ground nearest the sensor, and the ground returns follow one another outwards at nearly the same
//! height however far apart their rings land; a wall, a vehicle or a pole rises steeply from the last ground
//! return below it. So each column ([`COLUMNS`] azimuth bins) is walked in order of elevation: a return is ground
//! when it lies within [`MAX_SLOPE_DEG`] of the last ground return's height over the range between them (plus
//! [`STEP`]: two returns of one ring at nearly the same range differ by their range noise), and the walk starts
//! at the first return within [`ANCHOR_BAND`] of the sweep's ground plane. Returns in between that rise
//! too steeply are not ground, and the walk goes on from the last ground return beneath them.
//!
//! This reads the ground where a grid cell's plane cannot: on an 8-beam sensor the ground rings lie metres apart,
//! and a cell's 3 × 3 block holds one ring beside returns at other heights (the lowest ring of a wall or a car
//! next to it), so its plane fails the residual gate and the ring's points there count as no ground at all. It
//! needs the rays to start at the frame's origin, as the raw scans of spinning sensors do (docs/design.md,
//! "Assembly").

use super::ground_rays::Plane;

/// Azimuth bins of the walk (0.35° each): about one return per ring and bin on the shared sparse sensors, and
/// the result is the same at 720 or 2048 bins.
pub const COLUMNS: usize = 1024;
/// Steepest rise (degrees, over the range between them) from one ground return to the next along a column.
pub const MAX_SLOPE_DEG: f64 = 4.0;
/// Height (m) a ground return may differ from the last one beside the slope: range noise between returns of one
/// ring at nearly the same range.
pub const STEP: f64 = 0.05;
/// Height (m) from the sweep's ground plane within which a column's first ground return lies.
pub const ANCHOR_BAND: f64 = 0.3;
/// Returns nearer than this (m, horizontally) are the sensor's own mount or noise, never ground.
pub const MIN_RANGE: f64 = 0.5;

/// One flag per point of `points` (a sweep in its own frame): on the ground, walked along its column from the
/// first return within [`ANCHOR_BAND`] of `sweep_ground`, the sweep's ground plane. Without that plane nothing
/// is ground.
pub fn ground_by_columns(points: &[[f32; 3]], sweep_ground: Option<&Plane>) -> Vec<bool> {
    let mut ground = vec![false; points.len()];
    let Some(plane) = sweep_ground else { return ground };
    // The usable returns by column (a counting sort), each as (elevation's tangent, range, height, index).
    let column_of = |p: &[f32; 3]| {
        let range = p[0].hypot(p[1]);
        (range.is_finite() && p[2].is_finite() && range >= MIN_RANGE as f32).then(|| {
            let turn = (p[1].atan2(p[0]) + std::f32::consts::PI) / std::f32::consts::TAU;
            ((turn * COLUMNS as f32) as usize).min(COLUMNS - 1)
        })
    };
    let columns: Vec<Option<usize>> = points.iter().map(column_of).collect();
    let mut start = vec![0usize; COLUMNS + 1];
    for c in columns.iter().flatten() {
        start[c + 1] += 1;
    }
    for c in 0..COLUMNS {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut returns = vec![(0.0f32, 0.0f32, 0.0f32, 0u32); start[COLUMNS]];
    for (i, (p, c)) in points.iter().zip(&columns).enumerate() {
        if let Some(c) = *c {
            let range = p[0].hypot(p[1]);
            returns[next[c]] = (p[2] / range, range, p[2], i as u32);
            next[c] += 1;
        }
    }
    let rise = MAX_SLOPE_DEG.to_radians().tan() as f32;
    for c in 0..COLUMNS {
        let column = &mut returns[start[c]..start[c + 1]];
        column.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.3.cmp(&b.3)));
        let mut last: Option<(f32, f32)> = None;
        for &(_, range, z, i) in column.iter() {
            let is_ground = match last {
                None => {
                    let p = &points[i as usize];
                    (z as f64 - plane.height(p[0] as f64, p[1] as f64)).abs() <= ANCHOR_BAND
                }
                Some((last_range, last_z)) => (z - last_z).abs() <= rise * (range - last_range).abs() + STEP as f32,
            };
            if is_ground {
                ground[i as usize] = true;
                last = Some((range, z));
            }
        }
    }
    ground
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor 1.5 m over level ground.
    const LEVEL: Plane = Plane { a: 0.0, b: 0.0, c: -1.5 };

    /// The return at `range` m (horizontally) along the ray at `azimuth` (rad) and `elevation` (degrees).
    fn ray(azimuth: f32, elevation: f32, range: f32) -> [f32; 3] {
        [range * azimuth.cos(), range * azimuth.sin(), range * elevation.to_radians().tan()]
    }

    /// Where the ray at `elevation` (degrees, below the horizon) meets the level ground.
    fn on_ground(azimuth: f32, elevation: f32) -> [f32; 3] {
        ray(azimuth, elevation, 1.5 / (-elevation).to_radians().tan())
    }

    #[test]
    fn rings_metres_apart_on_level_ground_are_ground_and_a_wall_is_not() {
        // An 8-beam sensor's rays below the horizon meet the ground 2.2, 3.4, 7.1 and 43 m out.
        let open: Vec<[f32; 3]> = [-34.0, -24.0, -12.0, -2.0].iter().map(|&e| on_ground(0.3, e)).collect();
        assert_eq!(ground_by_columns(&open, Some(&LEVEL)), vec![true; 4]);
        // A wall 5 m out: the two lowest rays reach the ground before it, the others meet the wall (0.44 m up and
        // higher).
        let mut walled = open[..2].to_vec();
        walled.extend([-12.0, -2.0, 6.0, 14.0].iter().map(|&e| ray(0.3, e, 5.0)));
        assert_eq!(ground_by_columns(&walled, Some(&LEVEL)), vec![true, true, false, false, false, false]);
        // Without the sweep's ground plane there is nothing to start a walk from.
        assert_eq!(ground_by_columns(&open, None), vec![false; 4]);
    }

    #[test]
    fn the_ground_beyond_an_object_is_ground_again() {
        // A return 0.8 m up, 3 m out, between the ground returns at 2.2 and 7.1 m: no ground; the one beyond it is.
        let points = [on_ground(1.0, -34.0), ray(1.0, (-0.7f32).atan2(3.0).to_degrees(), 3.0), on_ground(1.0, -12.0)];
        assert_eq!(ground_by_columns(&points, Some(&LEVEL)), vec![true, false, true]);
        // Two columns apart: each is walked on its own (the same returns at azimuth 1 rad and −2 rad).
        let mut two = points.to_vec();
        two.extend([on_ground(-2.0, -34.0), ray(-2.0, (-0.7f32).atan2(3.0).to_degrees(), 3.0)]);
        assert_eq!(ground_by_columns(&two, Some(&LEVEL)), vec![true, false, true, true, false]);
    }

    #[test]
    fn the_walk_starts_at_the_first_return_on_the_sweeps_ground_plane() {
        // The lowest ray meets a car beside the sensor (0.5 m up, 1 m out): not within the anchor band of the
        // plane, so the walk starts at the ground return after it.
        let points = [[1.0f32, 0.0, -1.0], on_ground(0.0, -24.0), on_ground(0.0, -12.0)];
        assert!(points[0][2].atan2(points[0][0]) < points[1][2].atan2(points[1][0]), "the car's is the lowest ray");
        assert_eq!(ground_by_columns(&points, Some(&LEVEL)), vec![false, true, true]);
        // Ground sloping up at 5 % along x, and the sweep's plane with it.
        let tilted = Plane { a: 0.05, b: 0.0, c: -1.5 };
        let up: Vec<[f32; 3]> = [-34.0, -24.0, -12.0]
            .iter()
            .map(|&e| on_ground(0.0, e))
            .map(|p| [p[0], p[1], p[2] + 0.05 * p[0]])
            .collect();
        assert_eq!(ground_by_columns(&up, Some(&tilted)), vec![true; 3]);
        // The same returns against a level plane 0.5 m lower: no return starts a walk.
        let low = Plane { c: -2.0, ..LEVEL };
        assert_eq!(ground_by_columns(&[[1.0, 0.0, -1.5], [3.0, 0.0, -1.5]], Some(&low)), vec![false, false]);
        // Returns nearer than the minimum range, or not finite, are never ground.
        let odd = [[0.2f32, 0.0, -1.5], [f32::NAN, 0.0, -1.5]];
        assert_eq!(ground_by_columns(&odd, Some(&LEVEL)), vec![false, false]);
    }
}
