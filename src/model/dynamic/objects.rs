//! Moving objects: the residual that ego-motion leaves, one horizontal shift per object.
//!
//! After ego-motion compensation the static world lies on itself from one sweep to the next; what does not is
//! a vehicle, a cyclist, a person. Their points are moved here as whole objects:
//! 1. The nearer sweep's points between [`MIN_RANGE`] and [`MAX_RANGE`] and more than [`GROUND_BAND`] above the
//!    lowest point of their 1 m ground cell's 3 × 3 block are grouped into objects: voxels of
//!    [`ObjectMotionConfig::voxel`] that touch (26-connected). Groups wider than
//!    [`ObjectMotionConfig::max_extent`] are structure (walls, hedges), not objects.
//! 2. An object is a candidate when at least [`MIN_CHANGED_VOXELS`] of its voxels (their first points) lie
//!    farther than [`ObjectMotionConfig::changed`] (or [`RANGE_SHARE`] of their range: the far field's rings are
//!    sparse) from the other sweep's points above the ground (the ground grid is the two sweeps' together); at
//!    most [`MAX_CANDIDATES`] per sweep pair and direction, those with the most changed voxels.
//! 3. A candidate is registered onto the other sweep's points above the ground: a horizontal shift, point to plane
//!    on the steep surfaces' horizontal normals, over a shrinking correspondence radius ([`RADII`]; once a step is
//!    shorter than [`SETTLED`], the rest of that radius's iterations are skipped). Point to point would not do: a
//!    car's side fixes no shift along itself, and its ring samples pull the shift back to where they were; the
//!    front and back fix it. Roofs and bonnets have no steep normal and are left out of the fit.
//! 4. The shift is kept when it is at least [`ObjectMotionConfig::min_shift`], at most
//!    [`ObjectMotionConfig::max_shift`], and brings the object's mean squared distance to the other sweep
//!    (truncated at the last radius) to at most [`ObjectMotionConfig::accept_ratio`] of what it was. A parked
//!    car or a pole whose ring pattern changed finds no shift that does; a car that drove on does.
//! 5. Both ways (`both_ways`): point to plane onto the other sweep's surfaces is not symmetric. A car passing
//!    beside the sensor that shows only its side in the other sweep fixes no shift there, while its front, seen
//!    in the nearer one, fixes the way back. So around the candidates that found no shift ([`REVERSE_REACH`]),
//!    the other sweep's objects are registered onto the nearer one's points; a failed candidate that such an
//!    object lands on ([`OVERLAP_SHARE`]) takes that shift reversed, if it passes step 4's test.
//! 6. Confirmed (`confirm`, given the sweep on the nearer one's far side, [`Beyond`]): at constant velocity the
//!    object lay a time share of its shift back when that sweep was taken; a shift is dropped when that sweep
//!    shows the object where it is now ([`STOOD`]) at least as well as moved back so. A parked car whose samples
//!    changed between two sweeps registers to some shift, but it lies on the third where it stood.
//! 7. The object's points move by the other sweep's time share of the shift: constant velocity across the
//!    interval, as the blend assumes for every other point.
//!
//! This is how the learned models' residual is represented for moving objects (`objects`): fitted
//! in the few milliseconds a live window has, on 1024 points, the network's per-point residual is mostly noise,
//! and on a car sliding along its own side the nearest-neighbour losses it is fitted with see little motion. An
//! object's points share one motion, and registering the object as a whole uses all of their evidence at once.
//! The network's residual still moves the moving points that belong to no registered object.

use std::hash::BuildHasherDefault;

use rayon::prelude::*;

use crate::cloud::buckets::counting_sort;
use crate::cloud::voxel_ids::VoxelIds;
use crate::cloud::voxel_key::{floor_to_i32, voxel_key, VoxelKeyHasher};
use crate::cloud::NearestNeighbors;
use crate::model::ego::normal_of;
use crate::schema::{above, real, settings, switch};

/// Ground grid cell (m): a point within [`GROUND_BAND`] of the lowest point of its cell's 3 × 3 block is ground.
pub const GROUND_CELL: f32 = 1.0;
/// Height (m) above the local lowest point that is still ground.
pub const GROUND_BAND: f32 = 0.3;
/// Returns nearer than this (m) are the ego vehicle's own body or noise.
pub const MIN_RANGE: f32 = 2.0;
/// Returns farther than this (m) are too sparse to group.
pub const MAX_RANGE: f32 = 60.0;
/// A voxel changed when it is farther from the other sweep than this share of its range (and than `changed`).
pub const RANGE_SHARE: f32 = 0.02;
/// Most objects registered per sweep pair and direction (those with the most changed voxels; PandaSet has 15–25).
pub const MAX_CANDIDATES: usize = 64;
/// Fewest changed voxels that make an object a candidate: one or two are mostly a parked car's or a tree's ring
/// samples falling differently (1 or 2 score the same on the replay, and their registrations cost CPU).
pub const MIN_CHANGED_VOXELS: usize = 3;
/// Fewest points of an object worth registering.
pub const MIN_OBJECT_POINTS: usize = 20;
/// Points of an object used to register it (an even stride through them).
pub const SAMPLE_POINTS: usize = 256;
/// Correspondence radii (m) of the registration's iterations, widest first; the last one scores it.
pub const RADII: [f32; 16] = [2.5, 2.5, 2.0, 2.0, 1.5, 1.5, 1.0, 1.0, 0.7, 0.7, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5];

/// A registration step shorter than this (m) has settled at its radius: the next radius follows at once.
pub const SETTLED: f32 = 0.002;

settings! {
    /// The moving objects: the nearer sweep's objects that moved, registered onto the other sweep as wholes.
    #[derive(Copy)]
    pub struct ObjectMotionConfig {
        /// Move whole objects, one horizontal shift each (the learned models).
        pub enabled: bool = true => switch(),
        /// Voxel edge objects are grouped in (touching voxels above the ground are one object).
        pub voxel: f32 = 0.5 => real(0.1, 5.0).unit("m").advanced(),
        /// A voxel farther than this from the other sweep changed (its object becomes a candidate).
        pub changed: f32 = 0.3 => real(0.01, 10.0).unit("m").advanced(),
        /// Widest horizontal extent of an object; wider groups are structure.
        pub max_extent: f32 = 12.0 => real(0.5, 100.0).unit("m").advanced(),
        /// Shortest shift between the two sweeps that is applied (a shift outside `min_shift`..`max_shift` is
        /// refused, so a `min_shift` above `max_shift` moves nothing).
        pub min_shift: f32 = 0.1 => real(0.0, 10.0).unit("m").advanced(),
        /// Longest shift between the two sweeps (the registration's widest radius, 2.5 m, bounds what it finds).
        pub max_shift: f32 = 5.0 => real(0.1, 100.0).unit("m").advanced(),
        /// A shift is kept when it brings the object's mean squared distance to the other sweep to this share.
        pub accept_ratio: f32 = 0.6 => above(0.0, 1.0).advanced(),
        /// Drop a shift that the sweep on the nearer one's far side refutes (a parked car whose ring samples
        /// changed).
        pub confirm: bool = true => switch().advanced(),
        /// Around the candidates that found no shift, register the other sweep's objects back and take their
        /// shift reversed (a car that shows only its side in the other sweep).
        pub both_ways: bool = true => switch().advanced(),
    }
}

/// One object that moved: its points (indices into the nearer sweep) and its shift to the other sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct MovedObject {
    pub points: Vec<u32>,
    pub shift: [f32; 3],
}

/// A sweep's points above the ground (the other sweep's; or the nearer one's, registering back), with their k-d
/// tree.
struct Surface {
    points: Vec<[f32; 3]>,
    tree: NearestNeighbors,
}

impl Surface {
    fn new(points: Vec<[f32; 3]>) -> Self {
        Self { tree: NearestNeighbors::new(&points), points }
    }
}

/// The sweep on the far side of the nearer one from the other (in the same frame), which confirms or refutes a
/// shift: at constant velocity the object lay at `−time_ratio ×` its shift when this sweep was taken
/// (`time_ratio`: the time from it to the nearer sweep over the time from the nearer sweep to the other). A shift
/// is dropped when this sweep's points above the ground show the object where it is ([`STOOD`]) at least as
/// well as moved back by that much: a parked car whose ring samples changed between two sweeps registers to some
/// shift, but it lies on the third sweep where it stands. (Above the ground by the nearer and other sweeps'
/// ground grid.)
#[derive(Debug, Clone, Copy)]
pub struct Beyond<'a> {
    pub points: &'a [[f32; 3]],
    pub time_ratio: f32,
}

/// The objects of `near` that moved on the way to `other` (both in one frame: the static world on itself),
/// found both ways when `config.both_ways` is set, and confirmed by `beyond` when it is given and
/// `config.confirm` is set.
pub fn moved_objects(
    near: &[[f32; 3]],
    other: &[[f32; 3]],
    beyond: Option<Beyond>,
    config: &ObjectMotionConfig,
) -> Vec<MovedObject> {
    let ground = GroundGrid::of(&[near, other]);
    let above = |p: &[f32; 3]| {
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        (MIN_RANGE..=MAX_RANGE).contains(&r) && p[2].abs() <= MAX_RANGE && !ground.is_ground(p)
    };
    // Each point's test once: the way back asks it again of both sweeps.
    let (near_up, other_up) = (above_mask(near, &above), above_mask(other, &above));
    let near_above = indices_where(&near_up, |_| true);
    let other_above = points_where(other, &other_up, |_| true);
    if near_above.is_empty() || other_above.is_empty() {
        return Vec::new();
    }
    let forward = registered(near, &near_above, &other_above, config);
    let mut moved = forward.moved;
    if config.both_ways && !forward.failed.is_empty() {
        // Only around the objects that found no shift: the other sweep's objects there, registered back.
        let region = Region::around(near, forward.failed.iter().map(|f| f.as_slice()), REVERSE_REACH);
        let near_inside = points_where(near, &near_up, |p| region.contains(p));
        let other_inside = indices_where(&other_up, |i| region.contains(&other[i]));
        let backward = registered(other, &other_inside, &near_inside, config);
        moved.extend(reversed(near, &forward.failed, other, &backward.moved, &forward.surface, config));
    }
    match beyond.filter(|_| config.confirm && !moved.is_empty()) {
        Some(beyond) => confirmed(near, moved, beyond, &above, config),
        None => moved,
    }
}

/// Whether each point of `xyz` is above the ground (`above`).
fn above_mask(xyz: &[[f32; 3]], above: &(impl Fn(&[f32; 3]) -> bool + Sync)) -> Vec<bool> {
    xyz.par_iter().map(above).collect()
}

/// The indices of the points marked in `mask` for which `keep` (given the index) holds, in order.
fn indices_where(mask: &[bool], keep: impl Fn(usize) -> bool + Sync) -> Vec<u32> {
    (0..mask.len() as u32).into_par_iter().filter(|&i| mask[i as usize] && keep(i as usize)).collect()
}

/// The points of `xyz` marked in `mask` for which `keep` holds, in order.
fn points_where(xyz: &[[f32; 3]], mask: &[bool], keep: impl Fn(&[f32; 3]) -> bool + Sync) -> Vec<[f32; 3]> {
    xyz.par_iter().zip(mask).filter(|&(p, &up)| up && keep(p)).map(|(p, _)| *p).collect()
}

/// One direction's registrations: the objects that moved onto the other sweep, the candidates that found no
/// shift, and the other sweep's surface around the candidates, which they were registered onto.
struct Registered {
    moved: Vec<MovedObject>,
    failed: Vec<Vec<u32>>,
    surface: Surface,
}

/// Groups the points `indices` of `near` (above the ground) into objects and registers those that changed onto
/// `target` (the other sweep's points above the ground). A voxel changed when no target point lies within its
/// limit ([`Occupancy`]); the candidates are registered onto the target's points around them (as far as a
/// registration can reach: the longest shift, the widest radius and the normals' neighbourhood), so the k-d
/// tree holds the few objects that changed, not the whole sweep.
fn registered(near: &[[f32; 3]], indices: &[u32], target: &[[f32; 3]], config: &ObjectMotionConfig) -> Registered {
    let empty = || Registered { moved: Vec::new(), failed: Vec::new(), surface: Surface::new(Vec::new()) };
    if indices.is_empty() || target.is_empty() {
        return empty();
    }
    let objects = group(near, indices, config);
    // A voxel of an object changed when its first point is far from the other sweep.
    let firsts: Vec<[f32; 3]> = objects.iter().flat_map(|o| o.voxel_firsts.iter().map(|&i| near[i as usize])).collect();
    let limit = |p: &[f32; 3]| config.changed.max(RANGE_SHARE * norm(p));
    let widest = firsts.iter().map(limit).fold(config.changed, f32::max);
    let occupied = Occupancy::new(target, widest);
    let changed: Vec<bool> = firsts.par_iter().map(|p| !occupied.any_within(p, limit(p))).collect();
    let mut offset = 0;
    let mut candidates: Vec<(usize, Object)> = Vec::new();
    for object in objects {
        let voxels = object.voxel_firsts.len();
        let count = changed[offset..offset + voxels].iter().filter(|&&c| c).count();
        if count >= MIN_CHANGED_VOXELS {
            candidates.push((count, object));
        }
        offset += voxels;
    }
    // Bounded work per sweep pair: the objects with the most changed voxels first.
    candidates.sort_by_key(|&(count, _)| std::cmp::Reverse(count));
    candidates.truncate(MAX_CANDIDATES);
    if candidates.is_empty() {
        return empty();
    }
    let reach = config.max_shift + RADII[0] + SURFACE_NEIGHBOURHOOD;
    let region = Region::around(near, candidates.iter().map(|(_, o)| o.points.as_slice()), reach);
    let surface = Surface::new(target.par_iter().copied().filter(|p| region.contains(p)).collect());
    let shifts: Vec<Option<[f32; 3]>> =
        candidates.par_iter().map(|(_, object)| register(near, &object.points, &surface, config)).collect();
    let (mut moved, mut failed) = (Vec::new(), Vec::new());
    for ((_, object), shift) in candidates.into_iter().zip(shifts) {
        match shift {
            Some(shift) => moved.push(MovedObject { points: object.points, shift }),
            None => failed.push(object.points),
        }
    }
    Registered { moved, failed, surface }
}

/// How far (m) around a registered point the normals' neighbours lie at most that matter.
const SURFACE_NEIGHBOURHOOD: f32 = 1.0;

/// Points in a hash grid of cubes, for one question: does any lie within a distance of a point? Exact: with
/// cubes as wide as the largest distance asked, the point's cube and the 26 around it hold every candidate. The
/// points are stored cube by cube in one array (a cube is a range of it).
struct Occupancy {
    inverse: f32,
    cells: VoxelIds,
    /// Cube `c`'s points are `points[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    points: Vec<[f32; 3]>,
}

impl Occupancy {
    /// The points in cubes of `cell` (m), which must be at least every distance [`Occupancy::any_within`] asks.
    fn new(points: &[[f32; 3]], cell: f32) -> Self {
        let inverse = 1.0 / cell;
        let mut cells = VoxelIds::with_capacity(points.len() / 8);
        let cell_of: Vec<u32> = points.iter().map(|p| cells.id_or_insert(voxel_key(p, inverse))).collect();
        let (start, order) = counting_sort(&cell_of, cells.len());
        Self { inverse, cells, start, points: order.iter().map(|&i| points[i as usize]).collect() }
    }

    /// Whether a point lies within `distance` of `p` (its own cube first: that is where one usually is).
    fn any_within(&self, p: &[f32; 3], distance: f32) -> bool {
        let d2 = distance * distance;
        let key = voxel_key(p, self.inverse);
        let near = |cell: &[i32; 3]| {
            self.cells.get(cell).is_some_and(|c| {
                let points = &self.points[self.start[c as usize] as usize..self.start[c as usize + 1] as usize];
                points.iter().any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2) <= d2)
            })
        };
        if near(&key) {
            return true;
        }
        (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| (dx, dy, dz) != (0, 0, 0) && near(&[key[0] + dx, key[1] + dy, key[2] + dz]))
            })
        })
    }
}

/// How far (m) around an object that found no shift the other sweep's objects are registered back: the widest
/// registration radius and a half metre more.
pub const REVERSE_REACH: f32 = 3.0;

/// Share of a failed object's sample that must lie within [`OVERLAP_RADIUS`] of an object of the other sweep,
/// moved by its own shift, for that shift (reversed) to be tried.
pub const OVERLAP_SHARE: f32 = 0.5;
/// See [`OVERLAP_SHARE`] (m).
pub const OVERLAP_RADIUS: f32 = 0.5;

/// The objects of `near` that found no shift onto `other` (`failed`) but lie where an object of `other`
/// (`back`) lands when it is registered the other way: they take its shift reversed, when that passes the same
/// test as their own would ([`accepted`]). Registration is point to plane on the target's steep surfaces, so it
/// is not symmetric: a car passing beside the sensor that shows only its side in `other` fixes no shift along
/// itself there, while its end, seen in `near`, fixes the way back.
fn reversed(
    near: &[[f32; 3]],
    failed: &[Vec<u32>],
    other: &[[f32; 3]],
    back: &[MovedObject],
    surface: &Surface,
    config: &ObjectMotionConfig,
) -> Vec<MovedObject> {
    let landed: Vec<NearestNeighbors> = back
        .iter()
        .map(|object| {
            let s = object.shift;
            let points: Vec<[f32; 3]> = object
                .points
                .iter()
                .map(|&i| other[i as usize])
                .map(|p| [p[0] + s[0], p[1] + s[1], p[2] + s[2]])
                .collect();
            NearestNeighbors::new(&points)
        })
        .collect();
    failed
        .par_iter()
        .filter_map(|points| {
            let sample = sample_of(near, points);
            let overlap = |tree: &NearestNeighbors| {
                let found = tree.nearest(&sample);
                let close = found.sq_dist.iter().filter(|&&d2| d2 <= OVERLAP_RADIUS * OVERLAP_RADIUS).count();
                close as f32 / sample.len() as f32
            };
            let (best, share) =
                landed.iter().enumerate().map(|(k, tree)| (k, overlap(tree))).max_by(|a, b| a.1.total_cmp(&b.1))?;
            if share < OVERLAP_SHARE {
                return None;
            }
            let s = back[best].shift;
            let shift = [-s[0], -s[1], 0.0];
            accepted(&sample, [shift[0], shift[1]], surface, config)
                .then(|| MovedObject { points: points.clone(), shift })
        })
        .collect()
}

/// An even stride of at most [`SAMPLE_POINTS`] of `points` (indices into `xyz`).
fn sample_of(xyz: &[[f32; 3]], points: &[u32]) -> Vec<[f32; 3]> {
    let stride = points.len().div_ceil(SAMPLE_POINTS).max(1);
    points.iter().step_by(stride).map(|&i| xyz[i as usize]).collect()
}

/// The sample's mean squared distance to `surface`, moved horizontally by `shift`, each term truncated at the
/// last registration radius.
fn truncated_cost(sample: &[[f32; 3]], shift: [f32; 2], surface: &Surface) -> f32 {
    let last = *RADII.last().expect("radii");
    let moved: Vec<[f32; 3]> = sample.iter().map(|p| [p[0] + shift[0], p[1] + shift[1], p[2]]).collect();
    let found = surface.tree.nearest(&moved);
    found.sq_dist.iter().map(|&d2| d2.min(last * last)).sum::<f32>() / sample.len().max(1) as f32
}

/// Whether `shift` is kept for an object with this sample: within `min_shift`..`max_shift`, and bringing its
/// truncated cost to at most `accept_ratio` of what it is where it stands.
fn accepted(sample: &[[f32; 3]], shift: [f32; 2], surface: &Surface, config: &ObjectMotionConfig) -> bool {
    let length = shift[0].hypot(shift[1]);
    length >= config.min_shift
        && length <= config.max_shift
        && truncated_cost(sample, shift, surface) <= config.accept_ratio * truncated_cost(sample, [0.0; 2], surface)
}

/// A shift is refuted only where the third sweep shows the object standing: its truncated mean squared distance
/// to that sweep where it is now under this share of the truncation (and no larger than moved back). An object
/// the third sweep does not show (hidden, out of view, not yet there) keeps its shift.
pub const STOOD: f32 = 0.5;

/// The objects of `moved` whose shift `beyond` does not refute (see [`Beyond`], [`STOOD`]).
fn confirmed(
    near: &[[f32; 3]],
    moved: Vec<MovedObject>,
    beyond: Beyond,
    above: &(impl Fn(&[f32; 3]) -> bool + Sync),
    config: &ObjectMotionConfig,
) -> Vec<MovedObject> {
    // Only around the moved objects: as far back as the longest shift goes, and the cost's radius.
    let last = *RADII.last().expect("radii");
    let objects = moved.iter().map(|o| o.points.as_slice());
    let region = Region::around(near, objects, beyond.time_ratio * config.max_shift + last);
    let points: Vec<[f32; 3]> = beyond.points.par_iter().copied().filter(|p| region.contains(p) && above(p)).collect();
    if points.is_empty() {
        // Nothing there to refute a shift with.
        return moved;
    }
    let surface = Surface::new(points);
    moved
        .into_par_iter()
        .filter(|object| {
            let sample = sample_of(near, &object.points);
            // Shifts are horizontal: back by the time share of x and y.
            let back = [-beyond.time_ratio * object.shift[0], -beyond.time_ratio * object.shift[1]];
            let (standing, moved_back) =
                (truncated_cost(&sample, [0.0; 2], &surface), truncated_cost(&sample, back, &surface));
            moved_back < standing || standing >= STOOD * last * last
        })
        .collect()
}

/// The ground grid's cells within some margin of some objects' horizontal bounding boxes.
struct Region {
    /// Row-major like the ground grid.
    covered: Vec<bool>,
}

impl Region {
    /// The cells within `margin` (m) of the bounding box of each object (indices into `xyz`).
    fn around<'a>(xyz: &[[f32; 3]], objects: impl Iterator<Item = &'a [u32]>, margin: f32) -> Self {
        let side = (2 * GRID_HALF) as usize;
        let mut covered = vec![false; side * side];
        let clamp = |v: f32| {
            (floor_to_i32((v / GROUND_CELL).clamp(-(GRID_HALF as f32), GRID_HALF as f32 - 1.0)) + GRID_HALF) as usize
        };
        for points in objects {
            let (lo, hi) = horizontal_bounds(xyz, points);
            if lo[0] > hi[0] {
                continue;
            }
            let (c0, c1) = (clamp(lo[0] - margin), clamp(hi[0] + margin));
            let (r0, r1) = (clamp(lo[1] - margin), clamp(hi[1] + margin));
            for row in r0..=r1 {
                covered[row * side + c0..=row * side + c1].fill(true);
            }
        }
        Self { covered }
    }

    fn contains(&self, p: &[f32; 3]) -> bool {
        cell(p).is_some_and(|c| self.covered[c])
    }
}

/// Cells from the sensor to the ground grid's edge.
const GRID_HALF: i32 = (MAX_RANGE / GROUND_CELL) as i32 + 1;

/// The ground height at each cell of a square grid around the sensor: the lowest point of the cell's 3 × 3 block.
struct GroundGrid {
    /// Row-major, `2·GRID_HALF` cells a side; `+∞` where the block holds no point.
    low: Vec<f32>,
}

impl GroundGrid {
    fn of(clouds: &[&[[f32; 3]]]) -> Self {
        let side = (2 * GRID_HALF) as usize;
        let mut lowest = vec![f32::INFINITY; side * side];
        for p in clouds.iter().flat_map(|c| c.iter()) {
            if let Some(c) = cell(p) {
                lowest[c] = lowest[c].min(p[2]);
            }
        }
        let mut low = vec![f32::INFINITY; side * side];
        for row in 0..side {
            for col in 0..side {
                let mut z = f32::INFINITY;
                for r in row.saturating_sub(1)..(row + 2).min(side) {
                    for c in col.saturating_sub(1)..(col + 2).min(side) {
                        z = z.min(lowest[r * side + c]);
                    }
                }
                low[row * side + col] = z;
            }
        }
        Self { low }
    }

    /// Within [`GROUND_BAND`] of the lowest point of the 3 × 3 block around its cell (outside the grid: not).
    fn is_ground(&self, p: &[f32; 3]) -> bool {
        cell(p).is_some_and(|c| p[2] < self.low[c] + GROUND_BAND)
    }
}

/// The grid cell holding `p`, if the grid covers it (the bounds checked before any integer conversion).
fn cell(p: &[f32; 3]) -> Option<usize> {
    let (x, y) = (p[0] / GROUND_CELL, p[1] / GROUND_CELL);
    let half = GRID_HALF as f32;
    // Whole cells: the floor lies inside exactly when the value does.
    ((-half..half).contains(&x) && (-half..half).contains(&y)).then(|| {
        let (col, row) = (floor_to_i32(x) + GRID_HALF, floor_to_i32(y) + GRID_HALF);
        row as usize * (2 * GRID_HALF) as usize + col as usize
    })
}

fn norm(p: &[f32; 3]) -> f32 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// A group of touching voxels: its points and the first point of each voxel.
struct Object {
    points: Vec<u32>,
    voxel_firsts: Vec<u32>,
}

/// Groups the points `indices` of `xyz` into objects of 26-connected voxels, keeping those with at least
/// [`MIN_OBJECT_POINTS`] points and a horizontal extent of at most `max_extent`.
fn group(xyz: &[[f32; 3]], indices: &[u32], config: &ObjectMotionConfig) -> Vec<Object> {
    let inverse = 1.0 / config.voxel;
    let mut voxels = VoxelIds::with_capacity((indices.len() / 4).min(1 << 16));
    let voxel_of: Vec<u32> =
        indices.iter().map(|&i| voxels.id_or_insert(voxel_key(&xyz[i as usize], inverse))).collect();
    let keys = voxels.keys();
    // Each voxel's points, in their order: voxel `v`'s are `members[start[v]..start[v + 1]]` (of `indices`).
    let (start, members) = counting_sort(&voxel_of, keys.len());
    // Union-find over touching voxels.
    let mut parent: Vec<usize> = (0..keys.len()).collect();
    fn root(parent: &mut [usize], mut v: usize) -> usize {
        while parent[v] != v {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        v
    }
    // Each touching pair once: from every voxel to the 13 of its 26 neighbours that come after it in (x, y, z)
    // order; the other 13 reach it from their side.
    const FORWARD: [[i32; 3]; 13] = [
        [1, -1, -1],
        [1, -1, 0],
        [1, -1, 1],
        [1, 0, -1],
        [1, 0, 0],
        [1, 0, 1],
        [1, 1, -1],
        [1, 1, 0],
        [1, 1, 1],
        [0, 1, -1],
        [0, 1, 0],
        [0, 1, 1],
        [0, 0, 1],
    ];
    for (v, key) in keys.iter().enumerate() {
        for d in FORWARD {
            if let Some(u) = voxels.get(&[key[0] + d[0], key[1] + d[1], key[2] + d[2]]) {
                let u = u as usize;
                let (a, b) = (root(&mut parent, v), root(&mut parent, u));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut slot: Vec<Option<usize>> = vec![None; keys.len()];
    let mut objects: Vec<Object> = Vec::new();
    for v in 0..keys.len() {
        let r = root(&mut parent, v);
        let o = *slot[r].get_or_insert_with(|| {
            objects.push(Object { points: Vec::new(), voxel_firsts: Vec::new() });
            objects.len() - 1
        });
        let members = &members[start[v] as usize..start[v + 1] as usize];
        objects[o].voxel_firsts.push(indices[members[0] as usize]);
        objects[o].points.extend(members.iter().map(|&m| indices[m as usize]));
    }
    objects.retain(|o| o.points.len() >= MIN_OBJECT_POINTS && extent(xyz, &o.points) <= config.max_extent);
    objects
}

/// The diagonal (m) of the points' horizontal bounding box.
fn extent(xyz: &[[f32; 3]], points: &[u32]) -> f32 {
    let (lo, hi) = horizontal_bounds(xyz, points);
    ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt()
}

/// The lowest and highest x and y of the points `points` of `xyz` (+∞ and −∞ for none).
fn horizontal_bounds(xyz: &[[f32; 3]], points: &[u32]) -> ([f32; 2], [f32; 2]) {
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for &i in points {
        let p = xyz[i as usize];
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Neighbours that fix the normal of a point of the other sweep.
pub const NORMAL_NEIGHBORS: usize = 8;

/// The horizontal shift that lays the object's points onto `other` (see the module doc), if it is kept:
/// point to plane, on the vertical surfaces' horizontal normals (a car's side fixes no shift along itself, and
/// point to point would pull it back to where the side's samples were; the front and back fix that shift).
fn register(xyz: &[[f32; 3]], points: &[u32], other: &Surface, config: &ObjectMotionConfig) -> Option<[f32; 3]> {
    let sample = sample_of(xyz, points);
    let shifted = |shift: [f32; 2]| -> Vec<[f32; 3]> {
        sample.iter().map(|p| [p[0] + shift[0], p[1] + shift[1], p[2]]).collect()
    };
    // Keyed by the surface point: a multiplicative hash (SipHash costs more than the lookups' other work).
    let mut normals: std::collections::HashMap<u32, Option<[f32; 2]>, BuildHasherDefault<VoxelKeyHasher>> =
        Default::default();
    let mut shift = [0.0f32; 2];
    let mut step = 0;
    while step < RADII.len() {
        let radius = RADII[step];
        let moved = shifted(shift);
        let found = other.tree.nearest(&moved);
        let mut missing: Vec<u32> = found.index.iter().copied().filter(|j| !normals.contains_key(j)).collect();
        missing.sort_unstable();
        missing.dedup();
        normals.extend(missing.iter().copied().zip(horizontal_normals(other, &missing)));
        // Normal equations of Σ (n · (q + δ − m))² + ε |δ|² over the horizontal normals n.
        let (mut a, mut b, mut n) = ([0.0f64; 3], [0.0f64; 2], 0usize);
        for ((q, &j), &d2) in moved.iter().zip(&found.index).zip(&found.sq_dist) {
            if d2 > radius * radius {
                continue;
            }
            let Some(normal) = normals[&j] else { continue };
            let m = other.points[j as usize];
            let r = (normal[0] * (m[0] - q[0]) + normal[1] * (m[1] - q[1])) as f64;
            let (nx, ny) = (normal[0] as f64, normal[1] as f64);
            a[0] += nx * nx;
            a[1] += nx * ny;
            a[2] += ny * ny;
            b[0] += nx * r;
            b[1] += ny * r;
            n += 1;
        }
        if n < MIN_OBJECT_POINTS.min(sample.len()) / 2 {
            return None;
        }
        let epsilon = 1e-2 * n as f64;
        let (a00, a01, a11) = (a[0] + epsilon, a[1], a[2] + epsilon);
        let det = a00 * a11 - a01 * a01;
        let delta = [((a11 * b[0] - a01 * b[1]) / det) as f32, ((a00 * b[1] - a01 * b[0]) / det) as f32];
        shift[0] += delta[0];
        shift[1] += delta[1];
        // Settled at this radius: on to the next smaller one (done at the last).
        step += 1;
        if delta[0].hypot(delta[1]) < SETTLED {
            while step < RADII.len() && RADII[step] >= radius {
                step += 1;
            }
        }
    }
    accepted(&sample, shift, other, config).then_some([shift[0], shift[1], 0.0])
}

/// The horizontal unit normal of the surface at each point `other[j]` of `points`, from its nearest neighbours;
/// `None` where the surface is not steep (a roof, a bonnet, the ground: its normal fixes no horizontal shift).
fn horizontal_normals(other: &Surface, points: &[u32]) -> Vec<Option<[f32; 2]>> {
    if points.is_empty() {
        return Vec::new();
    }
    let (tree, other) = (&other.tree, &other.points);
    let k = NORMAL_NEIGHBORS.min(tree.len());
    let queries: Vec<[f32; 3]> = points.iter().map(|&j| other[j as usize]).collect();
    let found = tree.k_nearest(&queries, k);
    (0..points.len())
        .map(|q| {
            let normal = normal_of(other, found.row(q).0);
            let horizontal = (normal[0] * normal[0] + normal[1] * normal[1]).sqrt();
            (horizontal > 0.7).then(|| [(normal[0] / horizontal) as f32, (normal[1] / horizontal) as f32])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat ground patch and a box (a car, 4 × 2 × 1.5 m) standing on it at `x`, plus a pole at (-10, 5).
    fn scene(car_x: f32) -> Vec<[f32; 3]> {
        let mut points = Vec::new();
        for i in -60..60 {
            for j in -60..60 {
                points.push([i as f32 * 0.25, j as f32 * 0.25, -1.8]);
            }
        }
        // The box's faces at 0.1 m spacing.
        let (x0, y0, z0) = (car_x, 6.0f32, -1.7f32);
        for a in 0..=40 {
            for b in 0..=15 {
                let (u, h) = (a as f32 * 0.1, b as f32 * 0.1);
                points.push([x0 + u, y0, z0 + h]);
                points.push([x0 + u, y0 + 2.0, z0 + h]);
                if a <= 20 {
                    points.push([x0, y0 + u, z0 + h]);
                    points.push([x0 + 4.0, y0 + u, z0 + h]);
                }
            }
        }
        for b in 0..30 {
            points.push([-10.0, 5.0, -1.7 + b as f32 * 0.1]);
        }
        points
    }

    #[test]
    fn a_car_that_drove_on_is_found_with_its_shift() {
        let config = ObjectMotionConfig { enabled: true, ..Default::default() };
        let objects = moved_objects(&scene(2.0), &scene(2.8), None, &config);
        assert_eq!(objects.len(), 1, "only the car moved");
        let s = objects[0].shift;
        assert!((s[0] - 0.8).abs() < 0.05 && s[1].abs() < 0.05 && s[2] == 0.0, "shift {s:?}");
        // Every point of the car above the ground band, none of the ground or the pole.
        let near = scene(2.0);
        assert!(objects[0].points.iter().all(|&i| near[i as usize][0] >= 1.99 && near[i as usize][2] > -1.51));
        let car = near.iter().filter(|p| p[0] >= 1.99 && p[1] >= 5.99 && p[2] > -1.45).count();
        assert!(objects[0].points.len() >= car, "{} of the car's {car} points", objects[0].points.len());
    }

    #[test]
    fn a_static_scene_moves_nothing() {
        let config = ObjectMotionConfig { enabled: true, ..Default::default() };
        assert!(moved_objects(&scene(2.0), &scene(2.0), None, &config).is_empty());
        // Nor does a shift below min_shift.
        let config = ObjectMotionConfig { min_shift: 0.5, ..config };
        assert!(moved_objects(&scene(2.0), &scene(2.3), None, &config).is_empty());
    }

    #[test]
    fn a_shift_the_third_sweep_refutes_is_dropped() {
        let config = ObjectMotionConfig { enabled: true, ..Default::default() };
        let (near, other) = (scene(2.0), scene(2.8));
        // Constant velocity: the sweep before the nearer one had the car 0.8 m further back.
        let before = scene(1.2);
        let beyond = Beyond { points: &before, time_ratio: 1.0 };
        let objects = moved_objects(&near, &other, Some(beyond), &config);
        assert_eq!(objects.len(), 1, "confirmed");
        assert!((objects[0].shift[0] - 0.8).abs() < 0.05, "shift {:?}", objects[0].shift);
        // A car that stood where the nearer sweep has it: the change is not a motion at constant velocity.
        let stood = scene(2.0);
        let beyond = Beyond { points: &stood, time_ratio: 1.0 };
        assert!(moved_objects(&near, &other, Some(beyond), &config).is_empty());
        // Without confirmation the shift stands.
        let unconfirmed = ObjectMotionConfig { confirm: false, ..config };
        assert_eq!(moved_objects(&near, &other, Some(beyond), &unconfirmed).len(), 1);
        // Twice as long before: 1.6 m back.
        let earlier = scene(0.4);
        let beyond = Beyond { points: &earlier, time_ratio: 2.0 };
        assert_eq!(moved_objects(&near, &other, Some(beyond), &config).len(), 1, "confirmed at twice the time");
        let beyond = Beyond { points: &stood, time_ratio: 2.0 };
        assert!(moved_objects(&near, &other, Some(beyond), &config).is_empty());
        // A third sweep without the car (hidden, not yet there) refutes nothing.
        let bare: Vec<[f32; 3]> = stood.iter().copied().filter(|p| p[2] < -1.75).collect();
        let beyond = Beyond { points: &bare, time_ratio: 1.0 };
        assert_eq!(moved_objects(&near, &other, Some(beyond), &config).len(), 1, "no evidence against it");
    }

    /// Ground, and a car (4 × 2 × 1.5 m) at `x` seen from the side (its face at y = 6) and, when `end`, from
    /// its front (x + 4), both at 0.1 m spacing.
    fn passing_car(x: f32, end: bool) -> Vec<[f32; 3]> {
        let mut points = Vec::new();
        for i in -60..60 {
            for j in -60..60 {
                points.push([i as f32 * 0.25, j as f32 * 0.25, -1.8]);
            }
        }
        for b in 0..=15 {
            let h = -1.7 + b as f32 * 0.1;
            for a in 0..=40 {
                points.push([x + a as f32 * 0.1, 6.0, h]);
            }
            if end {
                for a in 0..=20 {
                    points.push([x + 4.0, 6.0 + a as f32 * 0.1, h]);
                }
            }
        }
        points
    }

    #[test]
    fn a_car_that_shows_only_its_side_in_the_other_sweep_is_found_the_way_back() {
        // The nearer sweep sees the car's side and front; the other only its side, 1.5 m further on. Onto a
        // side alone no shift along it is fixed; the way back, onto the front, it is.
        let config = ObjectMotionConfig { enabled: true, confirm: false, ..Default::default() };
        let (near, other) = (passing_car(2.0, true), passing_car(3.5, false));
        let one_way = ObjectMotionConfig { both_ways: false, ..config };
        assert!(moved_objects(&near, &other, None, &one_way).is_empty(), "one way finds no shift");
        let objects = moved_objects(&near, &other, None, &config);
        assert_eq!(objects.len(), 1, "found the way back");
        let s = objects[0].shift;
        assert!((s[0] - 1.5).abs() < 0.1 && s[1].abs() < 0.05 && s[2] == 0.0, "shift {s:?}");
        // All of the car's points above the ground band move, front included.
        let car = near.iter().filter(|p| p[1] >= 5.99 && p[2] > -1.45).count();
        assert!(objects[0].points.len() >= car, "{} of the car's {car} points", objects[0].points.len());
    }

    #[test]
    fn settings_out_of_range_are_named() {
        use crate::schema::Block;
        let config = ObjectMotionConfig { accept_ratio: 1.5, ..Default::default() };
        assert_eq!(config.check("o").unwrap_err().to_string(), "parameter 'o.accept_ratio': 1.5 is outside (0, 1]");
        ObjectMotionConfig::default().check("o").unwrap();
    }
}
