//! The small numeric core the scene models are built from: dense layers with hand-written forward and backward
//! passes, activations, encodings, Adam(W) and finite-difference gradient checks.
//!
//! Conventions: matrices are row-major `f32` with one row per point and one column per feature ([`Matrix`]); all of
//! a model's parameters live in one flat [`ParamStore`] that layers index by [`ParamRange`]; every backward pass
//! accumulates parameter gradients (reset them with [`ParamStore::zero_grads`] once per step) and is checked against
//! finite differences in its unit tests. Products go through the [`Gemm`] interface; [`Mlp`] runs row chunks in
//! parallel with single-threaded GEMMs inside. A fitting step reads:
//!
//! ```
//! use lidar_upsampler::nn::{Adam, AdamConfig, NeuralPciField, ParamStore};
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

pub mod activation;
pub mod adam;
pub mod concat;
pub mod fourier;
#[allow(unsafe_code)] // the GEMM kernels take raw pointers and strides
pub mod gemm;
pub mod gradcheck;
pub mod linear;
pub mod matrix;
pub mod mlp;
pub mod neural_field;
pub mod params;
pub mod softmax;

pub use activation::Activation;
pub use adam::{Adam, AdamConfig, WeightDecay};
pub use concat::{concat_cols, split_cols};
pub use fourier::FourierEncoding;
pub use gemm::{CpuGemm, Gemm, Transpose};
pub use linear::Linear;
pub use matrix::{MatMut, MatRef, Matrix};
pub use mlp::{Mlp, MlpBackward, MlpBuilder, MlpWorkspace, DEFAULT_CHUNK_ROWS};
pub use neural_field::{NeuralPciField, NeuralPciWorkspace};
pub use params::{ParamRange, ParamStore};
pub use softmax::{softmax_rows, softmax_rows_backward};
