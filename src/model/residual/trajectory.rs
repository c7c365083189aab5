//! Following each point of a real sweep through the whole window: the fitted flow carries it to the other frame
//! times, where it is snapped onto the real sweep taken then, and a cubic through its four positions places it at
//! any time t.
//!
//! Why: a flow network's displacement at t_dst is only as good as its fit, and between the frame times nothing
//! pins it down; the real sweeps do pin the frame times. Snapping replaces the network's residual error at each
//! frame time by a real measurement, and the cubic (Lagrange, through the frames' actual times) uses all four
//! sweeps, so an accelerating limb follows a curve, not a chord. On DHB (the same NeuroGauss fits scored every
//! way) the snapped cubic beats the network at t, the blend and a chord between the snapped positions, and an
//! exact assignment gains little over the approximate match: the curve matters as much as the matching.
//!
//! Snapping: `approx_match` takes a point's partner in the approximate EMD match (its match-weighted mean): one to
//! one, so two points do not collapse onto one real point; it costs O(n·m) and suits object-scale clouds.
//! `nearest` takes the nearest real point (a k-d tree; any size). `auto` picks `approx_match` up to
//! [`APPROX_MATCH_MAX_POINTS`] points per frame and `nearest` above. A partner farther than `radius` from where the
//! flow put the point is another surface (occlusion, a point the other sweep did not see): the flow's position is
//! kept.
//!
//! On LiDAR subsampled to 8192 points the trajectory scores as the blend does (the nearest point of a
//! ring-patterned sweep is often on another ring; the one-to-one match avoids that), and a full-resolution sweep
//! is too large for the match, so the node's default is `blended`.

use serde::{Deserialize, Serialize};

use crate::cloud::NearestNeighbors;
use crate::metrics::approx_match;
use crate::schema::{above, one_of, serde_fields, settings, switch};

/// Frames up to this size are snapped with the approximate EMD match under [`Snap::Auto`] (its ten rounds each
/// evaluate all n·m distances three times: seconds per frame at this size). Full-resolution LiDAR sweeps are far
/// above it and use `nearest`.
pub const APPROX_MATCH_MAX_POINTS: usize = 8192;

/// How a flowed point is snapped onto a real sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Snap {
    #[default]
    Auto,
    ApproxMatch,
    Nearest,
}

impl Snap {
    /// The names a setting gives, in the order of the variants.
    pub const NAMES: [&'static str; 3] = ["auto", "approx_match", "nearest"];
}

serde_fields!(Snap);

settings! {
    /// The trajectory placement: each point of the nearer middle frame followed through the window.
    #[derive(Copy)]
    pub struct TrajectoryConfig {
        /// Place points on the cubic through their snapped positions at the four frame times instead of moving
        /// them by the flow alone (object-scale clouds that show the whole object in every frame).
        pub enabled: bool = false => switch(),
        /// How flowed points snap onto the real sweeps: `approx_match` (one to one, O(n·m)), `nearest`, or
        /// `auto` (the match up to 8192 points per frame).
        pub snap: Snap = Snap::Auto => one_of(&Snap::NAMES),
        /// Largest distance from a flowed point to its snapping partner that is still the same surface.
        pub radius: f32 = 2.0 => above(0.0, 1000.0).unit("m"),
    }
}

/// The Lagrange weights at `t` of the cubic through four samples at `times` (distinct): position(t) =
/// Σ_k w_k · position(times[k]). They sum to one, and `w_k = δ_jk` at `t = times[j]`.
pub fn lagrange_weights(times: &[f64; 4], t: f64) -> [f64; 4] {
    std::array::from_fn(|k| (0..4).filter(|&m| m != k).map(|m| (t - times[m]) / (times[k] - times[m])).product::<f64>())
}

/// `flowed` (points the flow moved to the time `frame` was taken) snapped onto `frame`, each kept where it is when
/// its partner is farther than `radius`.
pub fn snap(flowed: &[[f32; 3]], frame: &[[f32; 3]], method: Snap, radius: f32) -> Vec<[f32; 3]> {
    if flowed.is_empty() || frame.is_empty() {
        return flowed.to_vec();
    }
    let use_match = match method {
        Snap::ApproxMatch => true,
        Snap::Nearest => false,
        Snap::Auto => flowed.len().max(frame.len()) <= APPROX_MATCH_MAX_POINTS,
    };
    let partners: Vec<Option<[f32; 3]>> = if use_match {
        approx_match(flowed, frame).rows().iter().map(|row| (row.mass > 1e-6).then_some(row.target)).collect()
    } else {
        let found = NearestNeighbors::new(frame).nearest(flowed);
        found.index.iter().map(|&j| Some(frame[j as usize])).collect()
    };
    let r2 = radius * radius;
    flowed
        .iter()
        .zip(partners)
        .map(|(p, partner)| match partner {
            Some(q) if (0..3).map(|a| (q[a] - p[a]) * (q[a] - p[a])).sum::<f32>() <= r2 => q,
            _ => *p,
        })
        .collect()
}

/// Each point's positions at the four frame times (point i of every row is the same point).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    times: [f64; 4],
    positions: [Vec<[f32; 3]>; 4],
}

impl Trajectories {
    /// `positions[k]` are the points at `times[k]`; every row has the same length.
    pub fn new(times: [f64; 4], positions: [Vec<[f32; 3]>; 4]) -> Self {
        assert!(positions.iter().all(|p| p.len() == positions[0].len()), "one position per point and frame");
        Self { times, positions }
    }

    pub fn len(&self) -> usize {
        self.positions[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point at time `t`, on the cubic through its four positions.
    pub fn at(&self, t: f64) -> Vec<[f32; 3]> {
        let w = lagrange_weights(&self.times, t).map(|w| w as f32);
        (0..self.len())
            .map(|i| std::array::from_fn(|a| (0..4).map(|k| w[k] * self.positions[k][i][a]).sum::<f32>()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMES: [f64; 4] = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];

    #[test]
    fn lagrange_weights_match_a_hand_computed_case_and_reproduce_cubics() {
        // At t = 1/2 with equally spaced times: (−1, 9, 9, −1) / 16.
        let w = lagrange_weights(&TIMES, 0.5);
        for (got, want) in w.iter().zip([-1.0, 9.0, 9.0, -1.0].map(|v| v / 16.0)) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // At a frame time the weights pick that frame.
        assert_eq!(lagrange_weights(&TIMES, TIMES[2]).map(|v| (v * 1e9).round() / 1e9), [0.0, 0.0, 1.0, 0.0]);
        // Any cubic is reproduced exactly, also with uneven times.
        let times = [0.0, 0.3, 0.7, 1.1];
        let cubic = |t: f64| 2.0 - t + 3.0 * t * t - 1.5 * t * t * t;
        let w = lagrange_weights(&times, 0.45);
        let interpolated: f64 = (0..4).map(|k| w[k] * cubic(times[k])).sum();
        assert!((interpolated - cubic(0.45)).abs() < 1e-12);
    }

    #[test]
    fn a_point_on_a_cubic_path_is_placed_on_it() {
        // One point accelerating along x: x(t) = t³, seen at the four frame times.
        let positions = TIMES.map(|t| vec![[(t * t * t) as f32, 1.0, 0.0]]);
        let path = Trajectories::new(TIMES, positions);
        let p = path.at(0.5)[0];
        assert!((p[0] - 0.125).abs() < 1e-6 && (p[1] - 1.0).abs() < 1e-6, "{p:?}");
        // A chord between the middle frames would say (1/27 + 8/27) / 2 = 1/6.
        assert!((p[0] - 1.0 / 6.0).abs() > 0.04);
    }

    #[test]
    fn snapping_moves_points_onto_their_partner_within_the_radius() {
        let frame = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 5.0]];
        let flowed = vec![[0.1, 0.0, 0.0], [0.9, 0.1, 0.0], [9.0, 9.0, 9.0]];
        for method in [Snap::Nearest, Snap::ApproxMatch] {
            let out = snap(&flowed, &frame, method, 1.0);
            let near = |p: [f32; 3], q: [f32; 3]| (0..3).all(|a| (p[a] - q[a]).abs() < 1e-6);
            assert!(near(out[0], [0.0, 0.0, 0.0]) && near(out[1], [1.0, 0.0, 0.0]), "{method:?}: {out:?}");
            // The third point's partner is 6.9 m away: it keeps the flow's position.
            assert_eq!(out[2], [9.0, 9.0, 9.0], "{method:?}");
        }
    }

    #[test]
    fn the_approximate_match_keeps_two_points_off_one_partner() {
        // Both flowed points are nearest to frame[0]; the match gives the second one frame[1].
        let frame = vec![[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]];
        let flowed = vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        let nearest = snap(&flowed, &frame, Snap::Nearest, 1.0);
        assert_eq!(nearest[1], [0.0, 0.0, 0.0]);
        let matched = snap(&flowed, &frame, Snap::ApproxMatch, 1.0);
        assert!(matched[1][0] > 0.2, "{matched:?}");
        assert!(matched[0][0] < 0.1, "{matched:?}");
    }
}
