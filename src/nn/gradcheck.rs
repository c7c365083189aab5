//! Finite-difference gradient checks for hand-written backward passes.
//!
//! The forward passes run in `f32`; the checks perturb one `f32` input at a time by ±`step`, evaluate a scalar loss
//! accumulated in `f64` (typically [`weighted_sum`], L = Σ r ⊙ output with fixed random weights r), and compare the
//! central difference with the analytic gradient under a [`Tolerance`] that is relative per entry, with a floor
//! relative to the whole gradient's size. Networks with ReLU kinks use the piecewise variant, which also accepts a
//! matching one-sided difference.

/// How far an analytic gradient may be from its finite-difference estimate:
/// `|a − n| ≤ floor · scale + rel · max(|a|, |n|)`, where `scale` is the largest |entry| of the numeric gradient.
///
/// The floor scales with the gradient: an absolute floor would let an analytic gradient of zeros pass wherever
/// the true gradient is small (a whole gradient of 1e-3 under a floor of 2e-3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    pub floor: f64,
    pub rel: f64,
}

impl Tolerance {
    /// Suits central differences with a step of about 1e-3 through a few `f32` layers.
    pub const F32: Tolerance = Tolerance { floor: 2e-3, rel: 2e-2 };

    /// Does `analytic` match `numeric`, in a gradient whose largest numeric entry is `scale`?
    pub fn accepts(&self, analytic: f64, numeric: f64, scale: f64) -> bool {
        (analytic - numeric).abs() <= self.floor * scale + self.rel * analytic.abs().max(numeric.abs())
    }
}

/// The largest finite |entry| of a numeric gradient (what [`Tolerance::floor`] is a fraction of).
pub fn gradient_scale(numeric: impl IntoIterator<Item = f64>) -> f64 {
    numeric.into_iter().filter(|v| v.is_finite()).fold(0.0, |m, v| m.max(v.abs()))
}

/// L = Σ weights ⊙ values, accumulated in `f64`: a loss whose gradient with respect to `values` is `weights`.
pub fn weighted_sum(values: &[f32], weights: &[f32]) -> f64 {
    assert_eq!(values.len(), weights.len(), "weighted_sum: lengths differ");
    values.iter().zip(weights).map(|(&v, &w)| f64::from(v) * f64::from(w)).sum()
}

/// The central-difference gradient of `loss` at `x`, one coordinate at a time; `x` is restored afterwards.
pub fn numeric_gradient(x: &mut [f32], step: f32, mut loss: impl FnMut(&[f32]) -> f64) -> Vec<f64> {
    (0..x.len())
        .map(|i| {
            let original = x[i];
            let (plus, minus) = (original + step, original - step);
            x[i] = plus;
            let loss_plus = loss(x);
            x[i] = minus;
            let loss_minus = loss(x);
            x[i] = original;
            (loss_plus - loss_minus) / f64::from(plus - minus)
        })
        .collect()
}

/// Forward, central and backward differences of `loss` at `x`, for losses that are only piecewise smooth.
///
/// Through ReLU-like activations a ±`step` perturbation now and then straddles a kink, which spoils the central
/// difference; the one-sided difference on the far side of the kink is still right. Compare with
/// [`assert_piecewise_gradient_close`].
pub fn numeric_gradient_piecewise(x: &mut [f32], step: f32, mut loss: impl FnMut(&[f32]) -> f64) -> Vec<[f64; 3]> {
    let loss_here = loss(x);
    (0..x.len())
        .map(|i| {
            let original = x[i];
            let (plus, minus) = (original + step, original - step);
            x[i] = plus;
            let loss_plus = loss(x);
            x[i] = minus;
            let loss_minus = loss(x);
            x[i] = original;
            [
                (loss_plus - loss_here) / f64::from(plus - original),
                (loss_plus - loss_minus) / f64::from(plus - minus),
                (loss_here - loss_minus) / f64::from(original - minus),
            ]
        })
        .collect()
}

/// Panics unless every coordinate of `analytic` agrees with at least one of its three difference estimates.
pub fn assert_piecewise_gradient_close(what: &str, analytic: &[f32], estimates: &[[f64; 3]], tolerance: Tolerance) {
    assert_eq!(analytic.len(), estimates.len(), "gradient lengths differ");
    let scale = gradient_scale(estimates.iter().map(|e| e[1]));
    let bad: Vec<(usize, f64, [f64; 3])> = analytic
        .iter()
        .zip(estimates)
        .enumerate()
        .filter(|&(_, (&a, e))| !e.iter().any(|&n| tolerance.accepts(f64::from(a), n, scale)))
        .map(|(i, (&a, &e))| (i, f64::from(a), e))
        .collect();
    assert!(
        bad.is_empty(),
        "{what}: {} of {} gradient entries disagree with every finite difference (index, analytic, [fwd, central, bwd]): {:?}",
        bad.len(),
        analytic.len(),
        &bad[..bad.len().min(8)]
    );
}

/// The coordinates where `analytic` and `numeric` disagree beyond `tolerance`, as (index, analytic, numeric).
pub fn mismatches(analytic: &[f32], numeric: &[f64], tolerance: Tolerance) -> Vec<(usize, f64, f64)> {
    assert_eq!(analytic.len(), numeric.len(), "gradient lengths differ");
    let scale = gradient_scale(numeric.iter().copied());
    analytic
        .iter()
        .zip(numeric)
        .enumerate()
        .filter(|&(_, (&a, &n))| !tolerance.accepts(f64::from(a), n, scale))
        .map(|(i, (&a, &n))| (i, f64::from(a), n))
        .collect()
}

/// Panics, naming `what` and the worst coordinates, unless every coordinate of the two gradients agrees.
pub fn assert_gradient_close(what: &str, analytic: &[f32], numeric: &[f64], tolerance: Tolerance) {
    let bad = mismatches(analytic, numeric, tolerance);
    assert!(
        bad.is_empty(),
        "{what}: {} of {} gradient entries disagree with finite differences (index, analytic, numeric): {:?}",
        bad.len(),
        analytic.len(),
        &bad[..bad.len().min(8)]
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_gradient_of_a_smooth_function() {
        let mut x = vec![0.5f32, -1.25, 2.0];
        let f = |x: &[f32]| x.iter().map(|&v| f64::from(v).powi(3)).sum::<f64>();
        let numeric = numeric_gradient(&mut x, 1e-3, f);
        let analytic: Vec<f32> = x.iter().map(|&v| 3.0 * v * v).collect();
        assert_gradient_close("cubic", &analytic, &numeric, Tolerance::F32);
        assert_eq!(x, vec![0.5, -1.25, 2.0]);
    }

    #[test]
    fn piecewise_check_tolerates_a_kink_on_one_side() {
        // |x| near its kink: the central difference at x = 2e-4 is wrong, the forward difference is right.
        let mut x = vec![2e-4f32];
        let estimates = numeric_gradient_piecewise(&mut x, 1e-3, |x| f64::from(x[0]).abs());
        assert!((estimates[0][1] - 0.2).abs() < 1e-3);
        assert_piecewise_gradient_close("abs", &[1.0], &estimates, Tolerance::F32);
    }

    #[test]
    #[should_panic(expected = "disagree with every finite difference")]
    fn piecewise_check_still_rejects_a_wrong_gradient() {
        let mut x = vec![0.5f32];
        let estimates = numeric_gradient_piecewise(&mut x, 1e-3, |x| f64::from(x[0]).powi(2));
        assert_piecewise_gradient_close("square", &[2.0], &estimates, Tolerance::F32);
    }

    /// An absolute floor of 2e-3 would pass a gradient of zeros for f = 1e-3 · Σ x²; the tolerance must not.
    #[test]
    fn a_zero_gradient_fails_where_the_true_gradient_is_small() {
        let mut x = vec![0.5f32, -0.75, 1.0];
        let numeric = numeric_gradient(&mut x, 1e-3, |x| x.iter().map(|&v| 1e-3 * f64::from(v).powi(2)).sum());
        assert_eq!(mismatches(&[0.0, 0.0, 0.0], &numeric, Tolerance::F32).len(), 3);
        let analytic: Vec<f32> = x.iter().map(|&v| 2e-3 * v).collect();
        assert!(mismatches(&analytic, &numeric, Tolerance::F32).is_empty());
    }

    #[test]
    fn reports_a_wrong_gradient() {
        let bad = mismatches(&[1.0, 2.0], &[1.0, 3.0], Tolerance::F32);
        assert_eq!(bad, vec![(1, 2.0, 3.0)]);
    }
}
