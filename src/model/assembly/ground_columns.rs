//! Ground by azimuth column: which of a sweep's points lie on the ground, read along each azimuth column of the
//! sweep from its lowest ray up.
//!
//! A spinning LiDAR's beams sweep the same azimuths, one above the other. Along one azimuth the lowest rays meet
//! the ground nearest the sensor, and the ground returns follow one another outwards at nearly the same height
//! however far apart their rings land; a wall, a vehicle or a pole rises steeply from the last ground return
//! below it. So each column of [`COLUMN_DEG`] (the render's [`SceneView`]) is walked in order of elevation: a
//! return is ground when its height lies within [`MAX_SLOPE_DEG`] of the last ground return's over the range it
//! lies beyond it, plus [`STEP`] (two returns of one ring at nearly the same range differ by their range noise;
//! a return nearer than the last ground return gets the step alone). The walk starts at the first return within
//! [`ANCHOR_BAND`] of the sweep's ground plane; a return that rises more is not ground, and the walk goes on past
//! it from the last ground return.
//!
//! This reads the ground where a grid cell's plane cannot: on an 8-beam sensor the ground rings lie metres apart,
//! and a cell's 3 × 3 block holds one ring beside returns at other heights (the lowest ring of a wall or a car
//! next to it), so its plane fails the residual gate and the ring's points there count as no ground at all. It
//! needs the rays to start at the frame's origin, as the raw scans of spinning sensors do (docs/design.md,
//! "Assembly").

use super::ground_rays::Plane;
use super::render::SceneView;

/// Azimuth width (degrees) of a column: one or two returns per ring and column on the shared sparse sensors
/// (docs/design.md, "Assembly", on how little the width matters).
pub const COLUMN_DEG: f32 = 0.35;
/// Steepest rise (degrees, over the range between them) from one ground return to the next along a column.
pub const MAX_SLOPE_DEG: f32 = 4.0;
/// Height (m) a ground return may differ from the last one beside the slope: range noise between returns of one
/// ring at nearly the same range.
pub const STEP: f32 = 0.05;
/// Height (m) from the sweep's ground plane within which a column's first ground return lies.
pub const ANCHOR_BAND: f64 = 0.3;
/// Returns nearer than this (m, horizontally) are the sensor's own mount or noise, never ground.
pub const NEAREST_GROUND: f32 = 0.5;

/// One flag per point of `points` (a sweep in its own frame): on the ground, walked along its column from the
/// first return within [`ANCHOR_BAND`] of `sweep_ground`, the sweep's ground plane. Without that plane nothing
/// is ground.
pub fn ground_by_columns(points: &[[f32; 3]], sweep_ground: Option<&Plane>) -> Vec<bool> {
    let mut ground = vec![false; points.len()];
    let Some(plane) = sweep_ground else { return ground };
    let view = SceneView::new(points, COLUMN_DEG);
    let rise = MAX_SLOPE_DEG.to_radians().tan();
    for c in 0..view.columns() {
        let mut last: Option<(f32, f32)> = None;
        for seen in view.column(c) {
            let (range, z) = (seen.horizontal, seen.z);
            if !(range.is_finite() && z.is_finite()) || range < NEAREST_GROUND {
                continue;
            }
            let is_ground = match last {
                None => {
                    let p = &points[seen.index as usize];
                    (z as f64 - plane.height(p[0] as f64, p[1] as f64)).abs() <= ANCHOR_BAND
                }
                Some((last_range, last_z)) => (z - last_z).abs() <= rise * (range - last_range).max(0.0) + STEP,
            };
            if is_ground {
                ground[seen.index as usize] = true;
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
    fn the_ground_beyond_an_object_is_ground_again_and_nothing_nearer_than_the_ground_seen_is() {
        // A return 0.8 m up, 3 m out, between the ground returns at 2.2 and 7.1 m: no ground; the one beyond it is.
        let above = |azimuth: f32, range: f32, z: f32| ray(azimuth, z.atan2(range).to_degrees(), range);
        let points = [on_ground(1.0, -34.0), above(1.0, 3.0, -0.7), on_ground(1.0, -12.0)];
        assert_eq!(ground_by_columns(&points, Some(&LEVEL)), vec![true, false, true]);
        // After the ground 43 m out, a higher ray meets a return 7.5 m out, 1.3 m up: nearer than the ground seen
        // already, it is no ground, however far the ground it would continue lies.
        let points = [on_ground(1.0, -34.0), on_ground(1.0, -2.0), above(1.0, 7.5, -0.2)];
        assert!(points[2][2].atan2(7.5) > (-2.0f32).to_radians(), "a higher ray than the 43 m ground's");
        assert_eq!(ground_by_columns(&points, Some(&LEVEL)), vec![true, true, false]);
    }

    #[test]
    fn each_column_is_walked_on_its_own() {
        // A return 0.28 m over the plane, 3 m out: alone in its column it starts a walk (within the anchor band);
        // after the ground 2.2 m out in the same column it rises too steeply from it.
        let low = |azimuth: f32| ray(azimuth, (-1.22f32).atan2(3.0).to_degrees(), 3.0);
        let apart = [on_ground(0.0, -34.0), low(2.0)];
        assert_eq!(ground_by_columns(&apart, Some(&LEVEL)), vec![true, true]);
        let together = [on_ground(0.0, -34.0), low(0.0)];
        assert_eq!(ground_by_columns(&together, Some(&LEVEL)), vec![true, false]);
    }

    #[test]
    fn the_walk_starts_at_the_first_return_on_the_sweeps_ground_plane() {
        // The lowest ray meets a car beside the sensor (0.5 m up, 1 m out): not within the anchor band of the
        // plane, so the walk starts at the ground return after it.
        let points = [[1.0f32, 0.0, -1.0], on_ground(0.0, -24.0), on_ground(0.0, -12.0)];
        assert!(points[0][2].atan2(points[0][0]) < points[1][2].atan2(points[1][0]), "the car's is the lowest ray");
        assert_eq!(ground_by_columns(&points, Some(&LEVEL)), vec![false, true, true]);
        // The anchor is taken on the plane's own slope: a return 0.4 m over level, 3 m out along x, lies on a
        // plane rising 0.4 / 3 along x.
        let rising = Plane { a: 0.4 / 3.0, b: 0.0, c: -1.5 };
        let on_rise = [[3.0f32, 0.0, -1.1]];
        assert_eq!(ground_by_columns(&on_rise, Some(&rising)), vec![true]);
        assert_eq!(ground_by_columns(&on_rise, Some(&LEVEL)), vec![false]);
        // Returns nearer than the nearest ground, or with a height that is not finite, are never ground.
        let odd = [[0.2f32, 0.0, -1.5], [3.0, 0.0, f32::NAN]];
        assert_eq!(ground_by_columns(&odd, Some(&LEVEL)), vec![false, false]);
    }
}
