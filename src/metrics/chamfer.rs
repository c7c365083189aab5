//! Chamfer distance, as the papers compute it: CD(X, Y) = mean over x of min over y of ‖x − y‖², plus the same
//! from Y to X (squared distances, a mean per direction, the two directions summed). Also its gradient with respect
//! to X, for the models' fitting losses.

use rayon::prelude::*;

use crate::cloud::NearestNeighbors;

/// CD(X, Y) with squared distances; `NaN` if either cloud is empty.
pub fn chamfer(x: &[[f32; 3]], y: &[[f32; 3]]) -> f32 {
    if x.is_empty() || y.is_empty() {
        return f32::NAN;
    }
    let (x_tree, y_tree) = rayon::join(|| NearestNeighbors::new(x), || NearestNeighbors::new(y));
    chamfer_with_trees(x, &x_tree, y, &y_tree)
}

/// CD(X, Y) when both k-d trees are already built (a target frame reused across iterations, say).
pub fn chamfer_with_trees(x: &[[f32; 3]], x_tree: &NearestNeighbors, y: &[[f32; 3]], y_tree: &NearestNeighbors) -> f32 {
    if x.is_empty() || y.is_empty() {
        return f32::NAN;
    }
    let (x_to_y, y_to_x) = rayon::join(|| y_tree.nearest(x), || x_tree.nearest(y));
    (x_to_y.mean_sq_dist() + y_to_x.mean_sq_dist()) as f32
}

/// CD(X, Y) and its gradient with respect to every point of X, nearest neighbours held fixed (the subgradient
/// autograd takes): x_k gets 2(x_k − y_nn(k)) / n from its own term and 2(x_k − y_l) / m from every y_l whose
/// nearest point it is. `y_tree` must be built from `y`. Panics if either cloud is empty.
pub fn chamfer_gradient(x: &[[f32; 3]], y: &[[f32; 3]], y_tree: &NearestNeighbors) -> (f32, Vec<[f32; 3]>) {
    assert!(!x.is_empty() && !y.is_empty(), "Chamfer gradient of an empty cloud");
    let x_tree = NearestNeighbors::new(x);
    let (x_to_y, y_to_x) = rayon::join(|| y_tree.nearest(x), || x_tree.nearest(y));
    let (n, m) = (x.len() as f32, y.len() as f32);
    let mut grad: Vec<[f32; 3]> = x
        .par_iter()
        .zip(x_to_y.index.par_iter())
        .map(|(p, &j)| {
            let q = y[j as usize];
            std::array::from_fn(|a| 2.0 * (p[a] - q[a]) / n)
        })
        .collect();
    for (q, &k) in y.iter().zip(&y_to_x.index) {
        let p = x[k as usize];
        for a in 0..3 {
            grad[k as usize][a] += 2.0 * (p[a] - q[a]) / m;
        }
    }
    ((x_to_y.mean_sq_dist() + y_to_x.mean_sq_dist()) as f32, grad)
}
