//! NeuralPCI's neural field (Zheng et al., CVPR 2023), layer for layer as released: it maps a point of a sweep taken
//! at `t_src` to its displacement at `t_dst`.
//!
//! (x, y, z, t_src) → [v, sin v, cos v] (12) → Linear 12→W, LeakyReLU → 5 × (Linear W→W, LeakyReLU)
//! → concat [t_dst, sin t_dst, cos t_dst] → Linear W+3→W, LeakyReLU → 1 × (Linear W→W, LeakyReLU) → Linear W→3.
//! LeakyReLU has PyTorch's default slope 0.01, there is no normalisation, and every layer starts with PyTorch's
//! `nn.Linear` initialisation (the release's default, `zero_init` off). W = 512 in the papers' runs (1.85 M
//! parameters). The fitting loop (losses, optimiser schedule) lives with the model that uses this field.
//!
//! The network is held as two [`Mlp`]s with the parameters in the release's order: the *encoder* (the first six
//! layers, which see only the frame) and the *time head* (the last three, which also see `t_dst`). A fit warps each
//! frame to several target times, so the encoder needs to run only once per frame: [`NeuralPciField::begin_frame`]
//! runs it, each [`NeuralPciField::forward_time`]/[`NeuralPciField::backward_time`] pair runs the head for one target
//! time and adds its feature gradient, and [`NeuralPciField::end_frame`] back-propagates the summed feature gradient
//! through the encoder once. The gradients are the same as for separate passes, for about half the work with four
//! target times. [`NeuralPciField::forward`]/[`NeuralPciField::backward`] are the single-pass shorthand.
//!
//! A fitting step reads:
//!
//! ```
//! use lidar_upsampler::model::residual::neuralpci::NeuralPciField;
//! use lidar_upsampler::nn::{Adam, AdamConfig, ParamStore};
//! use rand::SeedableRng;
//!
//! let mut store = ParamStore::new();
//! let field = NeuralPciField::new(32, &mut store, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
//! let mut adam = Adam::new(AdamConfig::adam(1e-3));
//! let mut ws = field.workspace();
//! let frame = vec![[0.5f32, -1.0, 2.0]; 100]; // a middle frame, taken at t = 1/3
//! let target = vec![[0.6f32, -1.0, 2.1]; 100]; // stands in for the frame at t_dst
//! let mut d_flow = vec![[0.0f32; 3]; 100];
//! for _ in 0..3 {
//!     store.zero_grads();
//!     field.begin_frame(&store, &frame, 1.0 / 3.0, &mut ws); // layers 1–6, once per frame
//!     for t_dst in [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0] {
//!         let flow = field.forward_time(&store, t_dst, &mut ws);
//!         // L = Σ ‖p + flow − target‖²  ⇒  dL/dflow = 2 (p + flow − target)
//!         for (i, d) in d_flow.iter_mut().enumerate() {
//!             *d = std::array::from_fn(|k| 2.0 * (frame[i][k] + flow[i][k] - target[i][k]));
//!         }
//!         field.backward_time(&mut store, &mut ws, &d_flow);
//!     }
//!     field.end_frame(&mut store, &mut ws, None); // the summed feature gradient through layers 1–6
//!     adam.step(&mut store);
//! }
//! ```

use rand::Rng;

use crate::nn::{
    Activation, CpuGemm, FourierEncoding, MatMut, MatRef, Matrix, Mlp, MlpBackward, MlpWorkspace, ParamStore,
};

/// Points per block in [`NeuralPciField::predict`], which bounds its memory on full-resolution sweeps.
const PREDICT_BLOCK: usize = 16384;

/// The field's structure; its parameters live in a [`ParamStore`].
#[derive(Clone, Debug, PartialEq)]
pub struct NeuralPciField {
    width: usize,
    encoder: Mlp,
    head: Mlp,
    encoding: FourierEncoding,
}

/// Buffers reused across calls: encoded inputs, the two networks' caches, frame features and displacements.
#[derive(Debug, Default)]
pub struct NeuralPciWorkspace {
    encoder: MlpWorkspace,
    head: MlpWorkspace,
    coords: Matrix,
    encoded: Matrix,
    features: Matrix,
    d_features: Matrix,
    time: Matrix,
    displacement: Vec<[f32; 3]>,
    d_encoded: Matrix,
    d_coords: Matrix,
    /// Points of the frame `begin_frame` encoded, if any.
    frame_rows: Option<usize>,
}

impl NeuralPciField {
    /// Hidden layers between the input layer and the time concatenation.
    pub const DEPTH_ENCODE: usize = 5;
    /// Hidden layers between the time layer and the output layer.
    pub const DEPTH_PRED: usize = 1;

    /// Allocates a `width`-wide field in `store`, initialised from `rng`.
    pub fn new(width: usize, store: &mut ParamStore, rng: &mut impl Rng) -> Self {
        let encoding = FourierEncoding::neural_pci();
        let act = Activation::LEAKY_RELU;
        let encoder = Mlp::builder(encoding.output_dim(4))
            .layer(width, act)
            .layers(Self::DEPTH_ENCODE, width, act)
            .build(store, rng);
        let head = Mlp::builder(width)
            .extra_input(encoding.output_dim(1))
            .layer(width, act)
            .layers(Self::DEPTH_PRED, width, act)
            .layer(3, Activation::Identity)
            .build(store, rng);
        Self { width, encoder, head, encoding }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn num_params(&self) -> usize {
        self.encoder.num_params() + self.head.num_params()
    }

    /// The first six layers: encoded (x, y, z, t_src) → frame features.
    pub fn encoder(&self) -> &Mlp {
        &self.encoder
    }

    /// The last three layers: frame features and encoded t_dst → displacement.
    pub fn head(&self) -> &Mlp {
        &self.head
    }

    pub fn set_gemm(&mut self, gemm: CpuGemm) {
        self.encoder.set_gemm(gemm);
        self.head.set_gemm(gemm);
    }

    pub fn set_chunk_rows(&mut self, rows: usize) {
        self.encoder.set_chunk_rows(rows);
        self.head.set_chunk_rows(rows);
    }

    pub fn workspace(&self) -> NeuralPciWorkspace {
        NeuralPciWorkspace::default()
    }

    /// Runs the time-independent part of the network on a frame taken at `t_src`, and clears the frame's
    /// accumulated feature gradient.
    pub fn begin_frame(&self, store: &ParamStore, points: &[[f32; 3]], t_src: f32, ws: &mut NeuralPciWorkspace) {
        self.encode_points(points, t_src, ws);
        let rows = points.len();
        ws.features.resize(rows, self.width);
        self.encoder.forward(store, ws.encoded.view(), None, &mut ws.encoder, ws.features.view_mut(), None);
        ws.d_features.resize(rows, self.width);
        ws.d_features.as_mut_slice().fill(0.0);
        ws.frame_rows = Some(rows);
    }

    /// The displacement of every point of the current frame to `t_dst`; caches what `backward_time` needs.
    pub fn forward_time<'w>(&self, store: &ParamStore, t_dst: f32, ws: &'w mut NeuralPciWorkspace) -> &'w [[f32; 3]] {
        let rows = ws.frame_rows.expect("neural field: forward_time needs begin_frame first");
        self.encode_time(rows, t_dst, ws);
        ws.displacement.resize(rows, [0.0; 3]);
        let output = MatMut::new(rows, 3, ws.displacement.as_flattened_mut());
        self.head.forward(store, ws.features.view(), Some(ws.time.view()), &mut ws.head, output, None);
        &ws.displacement
    }

    /// Back-propagates dL/d(displacement) of the last `forward_time` into the time head's parameter gradients, and
    /// adds its gradient with respect to the frame features to the frame's sum.
    pub fn backward_time(&self, store: &mut ParamStore, ws: &mut NeuralPciWorkspace, d_displacement: &[[f32; 3]]) {
        let d_output = MatRef::new(d_displacement.len(), 3, d_displacement.as_flattened());
        let args = MlpBackward::new(d_output).input_grad_added_to(ws.d_features.view_mut());
        self.head.backward(store, &mut ws.head, args);
    }

    /// Back-propagates the frame's summed feature gradient into the encoder's parameter gradients, and writes
    /// dL/d(points) into `d_points` when given.
    pub fn end_frame(&self, store: &mut ParamStore, ws: &mut NeuralPciWorkspace, d_points: Option<&mut [[f32; 3]]>) {
        let rows = ws.frame_rows.expect("neural field: end_frame needs begin_frame first");
        let Some(d_points) = d_points else {
            self.encoder.backward(store, &mut ws.encoder, MlpBackward::new(ws.d_features.view()));
            return;
        };
        assert_eq!(d_points.len(), rows, "neural field: d_points has the wrong length");
        ws.d_encoded.resize(rows, self.encoder.input_dim());
        let args = MlpBackward::new(ws.d_features.view()).input_grad_into(ws.d_encoded.view_mut());
        self.encoder.backward(store, &mut ws.encoder, args);
        ws.d_coords.resize(rows, 4);
        self.encoding.backward(ws.encoded.view(), ws.d_encoded.view(), ws.d_coords.view_mut());
        for (d, row) in d_points.iter_mut().zip(ws.d_coords.as_slice().chunks_exact(4)) {
            d.copy_from_slice(&row[..3]);
        }
    }

    /// One pass: the displacement of every point from `t_src` to `t_dst` (`begin_frame` and `forward_time`).
    pub fn forward<'w>(
        &self,
        store: &ParamStore,
        points: &[[f32; 3]],
        t_src: f32,
        t_dst: f32,
        ws: &'w mut NeuralPciWorkspace,
    ) -> &'w [[f32; 3]] {
        self.begin_frame(store, points, t_src, ws);
        self.forward_time(store, t_dst, ws)
    }

    /// The backward of one [`NeuralPciField::forward`] (`backward_time` and `end_frame`).
    pub fn backward(
        &self,
        store: &mut ParamStore,
        ws: &mut NeuralPciWorkspace,
        d_displacement: &[[f32; 3]],
        d_points: Option<&mut [[f32; 3]]>,
    ) {
        self.backward_time(store, ws, d_displacement);
        self.end_frame(store, ws, d_points);
    }

    /// The displacements from `t_src` to `t_dst` without caching anything, block by block: for predictions.
    pub fn predict(
        &self,
        store: &ParamStore,
        points: &[[f32; 3]],
        t_src: f32,
        t_dst: f32,
        ws: &mut NeuralPciWorkspace,
        displacement: &mut [[f32; 3]],
    ) {
        assert_eq!(displacement.len(), points.len(), "neural field: output has the wrong length");
        for (points, displacement) in points.chunks(PREDICT_BLOCK).zip(displacement.chunks_mut(PREDICT_BLOCK)) {
            let rows = points.len();
            self.encode_points(points, t_src, ws);
            ws.features.resize(rows, self.width);
            self.encoder.infer(store, ws.encoded.view(), None, &mut ws.encoder, ws.features.view_mut(), None);
            self.encode_time(rows, t_dst, ws);
            let output = MatMut::new(rows, 3, displacement.as_flattened_mut());
            self.head.infer(store, ws.features.view(), Some(ws.time.view()), &mut ws.head, output, None);
        }
        ws.frame_rows = None;
    }

    /// Fills `ws.encoded` with the encoding of (x, y, z, t_src) for every point.
    fn encode_points(&self, points: &[[f32; 3]], t_src: f32, ws: &mut NeuralPciWorkspace) {
        ws.coords.resize(points.len(), 4);
        for (row, p) in ws.coords.as_mut_slice().chunks_exact_mut(4).zip(points) {
            row.copy_from_slice(&[p[0], p[1], p[2], t_src]);
        }
        ws.encoded.resize(points.len(), self.encoding.output_dim(4));
        self.encoding.forward(ws.coords.view(), ws.encoded.view_mut());
    }

    /// Fills `ws.time` with `rows` copies of the encoded target time.
    fn encode_time(&self, rows: usize, t_dst: f32, ws: &mut NeuralPciWorkspace) {
        let mut time_row = [0.0; 3];
        self.encoding.forward(MatRef::new(1, 1, &[t_dst]), MatMut::new(1, 3, &mut time_row));
        ws.time.resize(rows, 3);
        for row in ws.time.as_mut_slice().chunks_exact_mut(3) {
            row.copy_from_slice(&time_row);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::{assert_piecewise_gradient_close, numeric_gradient_piecewise, weighted_sum, Tolerance};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn points(count: usize, rng: &mut ChaCha8Rng) -> Vec<[f32; 3]> {
        (0..count).map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0))).collect()
    }

    #[test]
    fn paper_width_has_the_published_parameter_count() {
        let mut store = ParamStore::new();
        let field = NeuralPciField::new(512, &mut store, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(field.num_params(), 1_848_323);
        assert_eq!(store.len(), 1_848_323);
    }

    #[test]
    fn layers_follow_the_release() {
        let mut store = ParamStore::new();
        let field = NeuralPciField::new(16, &mut store, &mut ChaCha8Rng::seed_from_u64(0));
        let shapes = |mlp: &Mlp| -> Vec<(usize, usize)> {
            (0..mlp.num_layers()).map(|l| mlp.layer_params(l).0).map(|w| (w.rows, w.cols)).collect()
        };
        let all = [shapes(field.encoder()), shapes(field.head())].concat();
        let w = 16;
        assert_eq!(all, vec![(12, w), (w, w), (w, w), (w, w), (w, w), (w, w), (w + 3, w), (w, w), (w, 3)]);
        assert_eq!(field.head().extra_dim(), 3);
        assert_eq!(field.encoder().param_range().end, field.head().param_range().start);
    }

    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut store = ParamStore::new();
        let mut field = NeuralPciField::new(8, &mut store, &mut rng);
        field.set_chunk_rows(4);
        let pts = points(13, &mut rng);
        let r: Vec<[f32; 3]> = points(13, &mut rng);
        let (t_src, t_dst) = (1.0 / 3.0, 5.0 / 12.0);
        let loss = |store: &ParamStore, pts: &[[f32; 3]]| {
            let mut ws = field.workspace();
            weighted_sum(field.forward(store, pts, t_src, t_dst, &mut ws).as_flattened(), r.as_flattened())
        };

        let mut ws = field.workspace();
        field.forward(&store, &pts, t_src, t_dst, &mut ws);
        let mut d_points = vec![[0.0; 3]; pts.len()];
        store.zero_grads();
        field.backward(&mut store, &mut ws, &r, Some(&mut d_points));
        let analytic = store.grads().to_vec();

        let mut values = store.values().to_vec();
        let numeric = numeric_gradient_piecewise(&mut values, 1e-3, |v| {
            store.values_mut().copy_from_slice(v);
            loss(&store, &pts)
        });
        assert_piecewise_gradient_close("NeuralPCI params", &analytic, &numeric, Tolerance::F32);

        // The points' gradient is ~1e-5 here, where the f32 forward pass's rounding turns a 1e-3 step's
        // differences into noise (an absolute floor of 2e-3 would pass any answer, zeros included). A 2e-2 step
        // resolves it to about 10 % of the largest entry; the tolerance says so, and still fails a zero gradient.
        let mut flat = pts.as_flattened().to_vec();
        let numeric = numeric_gradient_piecewise(&mut flat, 2e-2, |v| {
            let moved: Vec<[f32; 3]> = v.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
            loss(&store, &moved)
        });
        let points_tolerance = Tolerance { floor: 0.1, rel: 0.1 };
        assert_piecewise_gradient_close("NeuralPCI d_points", d_points.as_flattened(), &numeric, points_tolerance);
        let zeros = vec![0.0; flat.len()];
        let caught = std::panic::catch_unwind(|| {
            assert_piecewise_gradient_close("zeros", &zeros, &numeric, points_tolerance);
        });
        assert!(caught.is_err(), "a zero points gradient must fail this check");
    }

    #[test]
    fn shared_frame_passes_match_separate_passes() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut store = ParamStore::new();
        let mut field = NeuralPciField::new(16, &mut store, &mut rng);
        field.set_chunk_rows(7);
        let pts = points(30, &mut rng);
        let times = [0.0, 1.0 / 3.0, 1.0];
        let weights: Vec<Vec<[f32; 3]>> = times.iter().map(|_| points(30, &mut rng)).collect();
        let mut ws = field.workspace();

        let (mut d_separate, mut d_shared) = (vec![[0.0; 3]; 30], vec![[0.0; 3]; 30]);
        let mut d_sum = vec![[0.0f32; 3]; 30];
        store.zero_grads();
        for (&t_dst, r) in times.iter().zip(&weights) {
            field.forward(&store, &pts, 2.0 / 3.0, t_dst, &mut ws);
            field.backward(&mut store, &mut ws, r, Some(&mut d_separate));
            d_sum.iter_mut().flatten().zip(d_separate.iter().flatten()).for_each(|(s, d)| *s += d);
        }
        let separate = store.grads().to_vec();

        store.zero_grads();
        field.begin_frame(&store, &pts, 2.0 / 3.0, &mut ws);
        for (&t_dst, r) in times.iter().zip(&weights) {
            field.forward_time(&store, t_dst, &mut ws);
            field.backward_time(&mut store, &mut ws, r);
        }
        field.end_frame(&mut store, &mut ws, Some(&mut d_shared));

        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * (1.0 + y.abs()));
        assert!(close(store.grads(), &separate), "parameter gradients differ");
        assert!(close(d_shared.as_flattened(), d_sum.as_flattened()), "point gradients differ");
    }

    #[test]
    fn predict_matches_forward_across_blocks_and_depends_on_time() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut store = ParamStore::new();
        let field = NeuralPciField::new(8, &mut store, &mut rng);
        let pts = points(PREDICT_BLOCK + 5, &mut rng);
        let mut ws = field.workspace();
        let forward = field.forward(&store, &pts, 0.0, 0.5, &mut ws).to_vec();
        let mut predicted = vec![[0.0; 3]; pts.len()];
        field.predict(&store, &pts, 0.0, 0.5, &mut ws, &mut predicted);
        assert_eq!(forward, predicted);
        field.predict(&store, &pts, 0.0, 1.0, &mut ws, &mut predicted);
        assert_ne!(forward, predicted);
    }
}
