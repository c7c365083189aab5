//! Elementwise activations, applied in place, with backward passes that need only the activation's output.
//!
//! Every backward here reads `y = f(x)` rather than `x`, so a layer keeps one buffer per activation. ReLU and
//! LeakyReLU derive their mask from the sign of `y` (valid for slopes ≥ 0) and apply it arithmetically: the masks stay
//! branchless, which matters: a branchy ReLU backward is much slower.

/// An elementwise nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    Identity,
    Relu,
    /// `max(x, slope·x)` with `0 ≤ slope ≤ 1`.
    LeakyRelu {
        slope: f32,
    },
    Sigmoid,
    Tanh,
}

impl Activation {
    /// `torch.nn.LeakyReLU()` with its default slope, as NeuralPCI uses it.
    pub const LEAKY_RELU: Activation = Activation::LeakyRelu { slope: 0.01 };

    /// `x ← f(x)`.
    pub fn forward(self, x: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
            Activation::LeakyRelu { slope } => {
                assert!((0.0..=1.0).contains(&slope), "LeakyReLU slope must lie in [0, 1]");
                x.iter_mut().for_each(|v| *v = v.max(slope * *v));
            }
            Activation::Sigmoid => x.iter_mut().for_each(|v| *v = 1.0 / (1.0 + (-*v).exp())),
            Activation::Tanh => x.iter_mut().for_each(|v| *v = v.tanh()),
        }
    }

    /// `grad ← grad ⊙ f′(x)`, turning dL/dy into dL/dx, where `y = f(x)` is the forward output.
    pub fn backward(self, y: &[f32], grad: &mut [f32]) {
        assert_eq!(y.len(), grad.len(), "activation backward: lengths differ");
        let pairs = grad.iter_mut().zip(y);
        match self {
            Activation::Identity => {}
            Activation::Relu => pairs.for_each(|(g, &y)| *g *= positive(y)),
            Activation::LeakyRelu { slope } => pairs.for_each(|(g, &y)| *g *= slope + (1.0 - slope) * positive(y)),
            Activation::Sigmoid => pairs.for_each(|(g, &y)| *g *= y * (1.0 - y)),
            Activation::Tanh => pairs.for_each(|(g, &y)| *g *= 1.0 - y * y),
        }
    }
}

/// 1 where `y > 0`, else 0, without a branch.
#[inline(always)]
fn positive(y: f32) -> f32 {
    f32::from(u8::from(y > 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::{assert_gradient_close, numeric_gradient, weighted_sum, Tolerance};

    const ALL: [Activation; 6] = [
        Activation::Identity,
        Activation::Relu,
        Activation::LEAKY_RELU,
        Activation::LeakyRelu { slope: 0.2 },
        Activation::Sigmoid,
        Activation::Tanh,
    ];

    #[test]
    fn forward_values() {
        let mut x = [-2.0, 0.5];
        Activation::LEAKY_RELU.forward(&mut x);
        assert_eq!(x, [-0.02, 0.5]);
        let mut x = [-2.0, 0.5];
        Activation::Relu.forward(&mut x);
        assert_eq!(x, [0.0, 0.5]);
        let mut x = [0.0];
        Activation::Sigmoid.forward(&mut x);
        assert_eq!(x, [0.5]);
    }

    #[test]
    fn every_backward_matches_finite_differences() {
        // Points away from ReLU's kink, so that ±step never crosses it.
        let mut x: Vec<f32> = (0..24).map(|i| (i as f32 - 11.7) * 0.23).collect();
        let weights: Vec<f32> = (0..24).map(|i| ((i * 7) % 5) as f32 - 2.0).collect();
        for activation in ALL {
            let mut y = x.clone();
            activation.forward(&mut y);
            let mut grad = weights.clone();
            activation.backward(&y, &mut grad);
            let numeric = numeric_gradient(&mut x, 1e-3, |x| {
                let mut y = x.to_vec();
                activation.forward(&mut y);
                weighted_sum(&y, &weights)
            });
            assert_gradient_close(&format!("{activation:?}"), &grad, &numeric, Tolerance::F32);
        }
    }
}
