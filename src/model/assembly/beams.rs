//! Beams: which of the sensor's beams a point lies on, learned from a real sweep's own points.
//!
//! Spinning-LiDAR drivers (Velodyne, Ouster, Hesai, RoboSense) tag each point with the beam that fired it, a
//! `ring` field (0 … beams − 1). A synthetic point that was moved from a real one no longer lies on that beam's
//! ray: a car 1 m nearer a wall sees a wall point of beam 20 at the elevation of beam 23. The beam a synthetic
//! point should name is the one whose ray passes through it, and the real sweep it came from shows where each
//! beam's rays are: every real point lies on a ray of its own beam.
//!
//! A beam's rays form a cone about the spin axis, but seen from the frame's origin its elevation is not one
//! number. The sensor may sit tilted in its frame (the elevation then drifts with azimuth), and each laser fires
//! from its own spot a few centimetres off the origin (the elevation of its points from the origin then changes
//! with range, as `offset / range`). So each beam is fitted, by least squares over its real points, as
//! `elevation = e[sector] + h / range`: an elevation per azimuth sector of [`SECTORS`] and one range term `h`
//! (rad·m, the laser's vertical offset) shared by all sectors. A point names the beam whose fitted elevation at
//! the point's azimuth and range is nearest its own; a point between two beams (on no ray) names the nearer.
//!
//! On the KITTI-360 bag (HDL-64E; beams from the scan order) nearly every real point gets its own beam from the
//! fit to the scan before it (the test pins the share); one elevation per beam without the range term, or the
//! nearest real ray in angle, name far fewer right, and more sectors than 12 gain nothing.

use std::collections::HashMap;

use rayon::prelude::*;

/// Azimuth sectors per beam.
pub const SECTORS: usize = 12;

/// The most distinct beams a field may name to be fitted as beams (a field with more is not a beam number).
pub const MAX_BEAMS: usize = 512;

/// The field names that carry a point's beam.
pub const BEAM_FIELDS: [&str; 2] = ["ring", "channel"];

/// Azimuth sector, elevation (rad) and inverse range (1/m) of a point; `None` at the origin or when not finite.
fn seen(p: &[f32; 3]) -> Option<(usize, f32, f32)> {
    let [x, y, z] = *p;
    let horizontal = (x * x + y * y).sqrt();
    let range = (horizontal * horizontal + z * z).sqrt();
    if !(range.is_finite() && range > 0.0) {
        return None;
    }
    let turn = (y.atan2(x) + std::f32::consts::PI) / std::f32::consts::TAU;
    let sector = ((turn * SECTORS as f32) as usize).min(SECTORS - 1);
    Some((sector, z.atan2(horizontal), 1.0 / range))
}

/// Points nearer than this (m) are left out of the fit: each point's weight in the range term grows as
/// 1/range², and a return off dust or the housing would outweigh the whole beam.
pub const MIN_FIT_RANGE: f32 = 1.0;

/// Sums over a beam's points in one sector: count, Σ elevation, Σ u, Σ elevation·u, Σ u² (u = 1 / range).
type Sums = [f64; 5];

/// The beams of one real sweep: per beam its value in the field, its elevation (rad) per sector at infinite
/// range and its range term (rad·m).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamModel {
    values: Vec<f64>,
    /// Sector-major: `elevation[sector · beams + beam]`, so that one sector's beams lie side by side.
    elevation: Vec<f32>,
    per_inverse_range: Vec<f32>,
}

/// Each point's beam as an index into the distinct values (in order of first appearance), `u32::MAX` for a
/// non-finite value, and the values; `None` beyond [`MAX_BEAMS`] of them. Integral values below
/// [`MAX_BEAMS`] (every driver's ring numbers) take a table, others a hash map.
fn beam_indices(beams: &[f64]) -> Option<(Vec<u32>, Vec<f64>)> {
    let mut table = vec![u32::MAX; MAX_BEAMS];
    let mut others: HashMap<u64, u32> = HashMap::new();
    let mut values = Vec::new();
    let mut indices = Vec::with_capacity(beams.len());
    for &value in beams {
        if !value.is_finite() {
            indices.push(u32::MAX);
            continue;
        }
        let slot = if value >= 0.0 && value < MAX_BEAMS as f64 && value.fract() == 0.0 {
            &mut table[value as usize]
        } else {
            others.entry(value.to_bits()).or_insert(u32::MAX)
        };
        if *slot == u32::MAX {
            if values.len() == MAX_BEAMS {
                return None;
            }
            *slot = values.len() as u32;
            values.push(value);
        }
        indices.push(*slot);
    }
    Some((indices, values))
}

impl BeamModel {
    /// Fits the beams of `xyz` (a real sweep in its own sensor frame), `beams` giving each point's beam. `None`
    /// when no point can be fitted or the field names more than [`MAX_BEAMS`] distinct values.
    pub fn fit(xyz: &[[f32; 3]], beams: &[f64]) -> Option<Self> {
        let (indices, values) = beam_indices(beams)?;
        let count = values.len();
        if count == 0 {
            return None;
        }
        let slots = count * SECTORS;
        let sums = xyz
            .par_iter()
            .zip(indices.par_iter())
            .with_min_len(4096)
            .fold(
                || vec![[0.0f64; 5]; slots],
                |mut sums, (p, &k)| {
                    let fitted = seen(p).filter(|&(_, _, u)| u <= 1.0 / MIN_FIT_RANGE);
                    if let (Some((sector, elevation, u)), true) = (fitted, k != u32::MAX) {
                        let (e, u) = (elevation as f64, u as f64);
                        let s = &mut sums[k as usize * SECTORS + sector];
                        for (total, add) in s.iter_mut().zip([1.0, e, u, e * u, u * u]) {
                            *total += add;
                        }
                    }
                    sums
                },
            )
            .reduce(
                || vec![[0.0f64; 5]; slots],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(&b) {
                        x.iter_mut().zip(y).for_each(|(x, y)| *x += y);
                    }
                    a
                },
            );
        let mut elevation = vec![f32::NAN; slots];
        let mut per_inverse_range = Vec::with_capacity(count);
        let mut fitted_any = false;
        for (k, sectors) in sums.chunks_exact(SECTORS).enumerate() {
            let (fitted, h) = fit_beam(sectors);
            per_inverse_range.push(h);
            let Some(fitted) = fitted else { continue };
            fitted_any = true;
            for (sector, e) in fitted.into_iter().enumerate() {
                elevation[sector * count + k] = e;
            }
        }
        fitted_any.then_some(Self { values, elevation, per_inverse_range })
    }

    fn beams(&self) -> usize {
        self.values.len()
    }

    /// The beam whose fitted elevation at the azimuth and range of `p` (in the same sensor frame) is nearest the
    /// elevation of `p`; `None` for the origin or a non-finite point.
    pub fn beam_of(&self, p: &[f32; 3]) -> Option<f64> {
        let (sector, elevation, u) = seen(p)?;
        let count = self.beams();
        let row = &self.elevation[sector * count..(sector + 1) * count];
        let (mut best, mut best_off) = (None, f32::INFINITY);
        for (k, (&e, &h)) in row.iter().zip(&self.per_inverse_range).enumerate() {
            // A beam without points (NaN) is never nearer.
            let off = (e + h * u - elevation).abs();
            if off < best_off {
                (best, best_off) = (Some(k), off);
            }
        }
        best.map(|k| self.values[k])
    }

    /// [`BeamModel::beam_of`] for every point, in parallel.
    pub fn beams_of(&self, points: &[[f32; 3]]) -> Vec<Option<f64>> {
        points.par_iter().with_min_len(1024).map(|p| self.beam_of(p)).collect()
    }
}

/// The least-squares fit of `elevation = e[sector] + h·u` to one beam's sums: `h` from the deviations from each
/// sector's means pooled over the sectors; a sector without points gets the beam's mean elevation. `None` for
/// the elevations of a beam without points.
fn fit_beam(sectors: &[Sums]) -> (Option<[f32; SECTORS]>, f32) {
    let (mut covariance, mut variance) = (0.0, 0.0);
    for [n, e, u, eu, uu] in sectors.iter().filter(|s| s[0] > 0.0) {
        covariance += eu - e * u / n;
        variance += uu - u * u / n;
    }
    let h = if variance > 1e-12 { covariance / variance } else { 0.0 };
    let total: Sums = sectors.iter().fold([0.0; 5], |mut t, s| {
        t.iter_mut().zip(s).for_each(|(a, b)| *a += b);
        t
    });
    if total[0] == 0.0 {
        return (None, 0.0);
    }
    let mean = (total[1] - h * total[2]) / total[0];
    let mut elevation = [0.0f32; SECTORS];
    for (e, &[n, sum_e, sum_u, ..]) in elevation.iter_mut().zip(sectors) {
        *e = (if n > 0.0 { (sum_e - h * sum_u) / n } else { mean }) as f32;
    }
    (Some(elevation), h as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `beams` rings of a sensor whose lasers fire from `lift` m above the origin, 1.8 m over flat ground with a
    /// wall 8 m ahead: elevations `el0 + i·step` degrees, a ray every 0.2° of azimuth, each point with its beam.
    fn sweep(el0: f32, step: f32, beams: usize, lift: f32) -> (Vec<[f32; 3]>, Vec<f64>) {
        let (mut xyz, mut beam) = (Vec::new(), Vec::new());
        for b in 0..beams {
            let el = (el0 + step * b as f32).to_radians();
            for k in 0..1800 {
                let az = (k as f32 * 0.2).to_radians();
                let (d, z) = (el.cos(), el.sin());
                let (dx, dy) = (d * az.cos(), d * az.sin());
                // The wall x = 8 in front, the ground z = -1.8 elsewhere (or beyond 60 m: no return).
                let to_wall = if dx > 0.0 { 8.0 / dx } else { f32::INFINITY };
                let to_ground = if z < 0.0 { -(1.8 + lift) / z } else { f32::INFINITY };
                let r = to_wall.min(to_ground);
                if r < 60.0 {
                    xyz.push([dx * r, dy * r, lift + z * r]);
                    beam.push(b as f64);
                }
            }
        }
        (xyz, beam)
    }

    #[test]
    fn a_sweep_names_its_own_beams() {
        let (xyz, beams) = sweep(-20.0, 0.8, 32, 0.0);
        let model = BeamModel::fit(&xyz, &beams).unwrap();
        let found: Vec<f64> = model.beams_of(&xyz).into_iter().map(Option::unwrap).collect();
        assert_eq!(found, beams);
    }

    #[test]
    fn lasers_off_the_origin_are_learned_with_their_range_term() {
        // Lasers 0.15 m above the origin: seen from the origin, a beam's ground points climb from 1.7° above its
        // elevation at 5 m to 0.15° at 60 m, across its neighbours 0.8° apart.
        let (xyz, beams) = sweep(-20.0, 0.8, 32, 0.15);
        let model = BeamModel::fit(&xyz, &beams).unwrap();
        let found: Vec<f64> = model.beams_of(&xyz).into_iter().map(Option::unwrap).collect();
        let right = found.iter().zip(&beams).filter(|(a, b)| a == b).count();
        assert_eq!(right, beams.len(), "{right} of {}", beams.len());
        // The beams above the horizon see the wall at every range from 8 m out: their range term is the lift.
        // (A beam that sees only level ground sees it at one range per sector, where elevation alone fits.)
        for (value, h) in model.values.iter().zip(&model.per_inverse_range) {
            if *value >= 26.0 {
                assert!((h - 0.15).abs() < 0.015, "beam {value}: range term {h}");
            }
        }
        // One elevation per beam from the origin, without the range term, names the wrong beam for many.
        let flat = BeamModel { per_inverse_range: vec![0.0; model.beams()], ..model.clone() };
        let wrong = flat.beams_of(&xyz).iter().zip(&beams).filter(|(a, b)| a.unwrap() != **b).count();
        assert!(wrong > beams.len() / 10, "{wrong}");
    }

    #[test]
    fn a_moved_point_names_the_beam_whose_ray_it_lies_on() {
        let (xyz, beams) = sweep(-10.0, 1.0, 21, 0.0);
        let model = BeamModel::fit(&xyz, &beams).unwrap();
        // The sensor 2 m nearer the wall: its points rise in elevation (atan(z / 6) for atan(z / 8)), onto the
        // rays of higher beams.
        let mut checked = 0;
        for (p, &b) in xyz.iter().zip(&beams) {
            if p[0] < 7.99 || p[1].abs() > 2.0 || p[2] < 0.3 {
                continue;
            }
            let moved = [p[0] - 2.0, p[1], p[2]];
            let elevation = moved[2].atan2((moved[0] * moved[0] + moved[1] * moved[1]).sqrt()).to_degrees();
            let nearest = elevation + 10.0;
            // Directions above the top beam or halfway between two beams are left out.
            if nearest > 20.0 || (nearest.fract() - 0.5).abs() < 0.1 {
                continue;
            }
            let expected = nearest.round() as f64;
            assert!(expected > b, "the moved point lies on a higher beam");
            assert_eq!(model.beam_of(&moved), Some(expected), "{p:?} of beam {b} moved to {moved:?}");
            checked += 1;
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn what_cannot_be_fitted_names_no_beam() {
        let (xyz, beams) = sweep(-20.0, 0.8, 4, 0.0);
        let model = BeamModel::fit(&xyz, &beams).unwrap();
        assert_eq!(model.beam_of(&[0.0; 3]), None);
        assert_eq!(model.beam_of(&[f32::NAN, 0.0, 1.0]), None);
        assert_eq!(BeamModel::fit(&[], &[]), None);
        // A field with a value per point is no beam number.
        let many: Vec<f64> = (0..xyz.len()).map(|i| i as f64).collect();
        assert_eq!(BeamModel::fit(&xyz, &many), None);
    }
}
