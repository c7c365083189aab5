//! Ring spacing: how far apart in elevation a sweep's rings lie, read from its own points.
//!
//! A spinning LiDAR draws one ring per beam. Where the rings lie close (a Pandar64's 0.17° in its dense band, an
//! HDL-64E's 0.45°), a sweep moved rigidly to t puts its rings near rings the sensor draws at t; where they lie
//! far apart (1.0–1.3° on the shared 16-beam bag, 11° on an 8-beam OS0), the moved rings land between the
//! sensor's: the ground keeps its own ranges, and where a ray between two rings still reaches them, the sweep is
//! drawn along the sensor's own rays ([`super::render`]; the assembler's rule, docs/design.md "Assembly"). The
//! spacing is measured per sweep, so no sensor model or beam field is needed: in thin azimuth wedges
//! ([`WEDGE_HALF_WIDTH`] either side of the four axes) the points of one firing column are sorted by elevation,
//! and the median step between neighbours that are not the same ring ([`SAME_RING_DEG`]) is the
//! spacing. The median holds while most steps are between adjacent rings (a missing return, off the sky or glass,
//! makes one double step), and the steps between a ring's own points in a wedge are nearly zero and left out.

/// Half the azimuth width (rad) of a wedge: wide enough that every ring has a point in it down to about 520
/// columns per turn, narrow enough that the sensor's tilt and a deskewed sweep's drift stay far below a ring step.
pub const WEDGE_HALF_WIDTH: f32 = 0.006;
/// Elevation steps below this (degrees) are between two points of one ring.
pub const SAME_RING_DEG: f32 = 0.05;
/// Points nearer than this (m) are left out: a laser's few-centimetre offset from the origin shifts their
/// elevation by more than a dense sensor's ring step.
pub const MIN_RANGE: f32 = 3.0;

/// The median elevation step (degrees) between adjacent rings of `xyz` (points in their sensor's frame), or
/// `None` when the wedges hold fewer than two rings.
pub fn ring_gap_deg(xyz: &[[f32; 3]]) -> Option<f32> {
    // Wedge w holds the points within WEDGE_HALF_WIDTH of azimuth w · 90°: |across| < width · along, along > 0.
    let mut wedges: [Vec<f32>; 4] = Default::default();
    let min2 = MIN_RANGE * MIN_RANGE;
    for p in xyz {
        let [x, y, z] = *p;
        let horizontal2 = x * x + y * y;
        if !(horizontal2.is_finite() && z.is_finite()) || horizontal2 < min2 {
            continue;
        }
        let (w, along, across) = if x.abs() >= y.abs() {
            if x > 0.0 {
                (0, x, y)
            } else {
                (2, -x, y)
            }
        } else if y > 0.0 {
            (1, y, x)
        } else {
            (3, -y, x)
        };
        if across.abs() < WEDGE_HALF_WIDTH * along {
            wedges[w].push(z.atan2(horizontal2.sqrt()).to_degrees());
        }
    }
    let mut steps = Vec::new();
    for wedge in &mut wedges {
        wedge.sort_unstable_by(f32::total_cmp);
        steps.extend(wedge.windows(2).map(|w| w[1] - w[0]).filter(|&d| d >= SAME_RING_DEG));
    }
    if steps.is_empty() {
        return None;
    }
    let mid = steps.len() / 2;
    Some(*steps.select_nth_unstable_by(mid, f32::total_cmp).1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor 1.8 m above flat ground with walls 20 m out on every side: `beams` rings `step_deg` apart from
    /// −15° up, 0.2° azimuth steps.
    fn sweep(beams: usize, step_deg: f32) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for k in 0..1800 {
            let az = (k as f32 * 0.2).to_radians();
            for b in 0..beams {
                let el = (-15.0 + b as f32 * step_deg).to_radians();
                // The ground where the ray reaches it within 20 m, else the wall.
                let range = if el < 0.0 && 1.8 / -el.tan() < 20.0 { 1.8 / -el.sin() } else { 20.0 / el.cos() };
                let h = range * el.cos();
                out.push([h * az.cos(), h * az.sin(), range * el.sin()]);
            }
        }
        out
    }

    #[test]
    fn the_gap_is_the_step_between_the_rings() {
        for (beams, step) in [(64, 0.4), (16, 1.7), (8, 4.0), (128, 0.2)] {
            let gap = ring_gap_deg(&sweep(beams, step)).unwrap();
            assert!((gap - step).abs() < 0.01, "{beams} beams {step}°: {gap}");
        }
    }

    #[test]
    fn missing_returns_leave_the_median_alone() {
        // Every third ring's points are gone in the +x wedge (a double step there).
        let mut points = sweep(32, 1.0);
        points.retain(|p| {
            !(p[0] > 0.0 && p[1].abs() < 0.1 && ((p[2].atan2(p[0]).to_degrees() + 15.0).round() as i32) % 3 == 0)
        });
        assert!((ring_gap_deg(&points).unwrap() - 1.0).abs() < 0.01);
    }

    #[test]
    fn one_ring_or_none_has_no_gap() {
        assert_eq!(ring_gap_deg(&sweep(1, 1.0)), None);
        assert_eq!(ring_gap_deg(&[]), None);
    }

    #[test]
    fn points_that_are_not_finite_are_left_out() {
        // Sixteen rings 4° apart: a wedge holds 16 elevations, and 40 stray ones would move the median.
        let mut points = sweep(16, 4.0);
        for k in 0..40 {
            let v = k as f32;
            points.push([f32::INFINITY, 0.01 * v, 1.0]);
            points.push([20.0, 0.01 * v, f32::NAN]);
            points.push([f32::NEG_INFINITY, f32::NAN, -v]);
        }
        assert!((ring_gap_deg(&points).unwrap() - 4.0).abs() < 0.01);
    }
}
