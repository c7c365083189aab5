//! Fast-LG-Fusion: attention from each point's latent feature (the neural field's h_i) to the M Gaussians'
//! geometric features F_m, biased by the point's soft assignment.
//!
//! `q_i = h_i W_q + b_q`, `k_m = F_m W_k + b_k`, `v_m = F_m W_v + b_v` (attention width d, default 32, one head),
//! `α_im = softmax_m(q_i·k_m/√d + ln w_im)`, `fused_i = h_i + (Σ_m α_im v_m) W_o + b_o`. The `ln w` bias makes the
//! attention start as the assignment pooling and learn where to look beyond it; the residual form keeps the
//! field's latent intact when the geometric branch carries nothing. One head: with d = 32 and M ≤ 64 more heads
//! would split an already small key space (a decision, not measured against alternatives). With attention off
//! (the ablation), `α = w`: plain assignment-weighted pooling of the values (`g_i = Σ_m w_im v_m`).
//!
//! `q` depends only on the frame, so it is computed in `begin_frame` and its gradient summed over the frame's
//! passes and back-propagated once in `end_frame`. The N × M parts run on rayon lanes of points, one GEMM chain
//! per lane, with per-lane partial parameter gradients summed at the end.

use rayon::prelude::*;

use crate::nn::{softmax_rows, softmax_rows_backward, CpuGemm, Gemm, Linear, MatMut, MatRef, Matrix, ParamStore};

#[derive(Clone, Debug, PartialEq)]
pub struct Fusion {
    width: usize,
    feature_dim: usize,
    dim: usize,
    attention: bool,
    wq: Linear,
    wk: Linear,
    wv: Linear,
    wo: Linear,
    gemm: CpuGemm,
}

/// One lane's scratch and partial gradients.
#[derive(Debug, Default)]
pub struct FusionLane {
    du: Vec<f32>,
    d_alpha: Vec<f32>,
    d_wo: Vec<f32>,
    d_bo: Vec<f32>,
    d_k: Vec<f32>,
    d_v: Vec<f32>,
    d_wq: Vec<f32>,
    d_bq: Vec<f32>,
}

#[derive(Debug, Default)]
pub struct FusionWorkspace {
    q: Matrix,
    dq: Matrix,
    alpha: Matrix,
    u: Matrix,
    k: Matrix,
    v: Matrix,
    dk: Matrix,
    dv: Matrix,
    lanes: Vec<FusionLane>,
}

impl Fusion {
    pub fn new(
        store: &mut ParamStore,
        width: usize,
        feature_dim: usize,
        dim: usize,
        attention: bool,
        rng: &mut impl rand::Rng,
    ) -> Self {
        Self {
            width,
            feature_dim,
            dim,
            attention,
            wq: Linear::new(store, width, dim, rng),
            wk: Linear::new(store, feature_dim, dim, rng),
            wv: Linear::new(store, feature_dim, dim, rng),
            wo: Linear::new(store, dim, width, rng),
            gemm: CpuGemm::detect(),
        }
    }

    fn scale(&self) -> f32 {
        1.0 / (self.dim as f32).sqrt()
    }

    /// Queries of the frame's latents `h` (N × W); clears the frame's query gradient.
    pub fn begin_frame(&self, values: &[f32], h: MatRef<'_>, lane_rows: usize, ws: &mut FusionWorkspace) {
        let n = h.rows();
        ws.q.resize(n, self.dim);
        ws.dq.resize(n, self.dim);
        ws.dq.as_mut_slice().fill(0.0);
        if !self.attention {
            return;
        }
        let (w, d) = (self.width, self.dim);
        h.as_slice().par_chunks(lane_rows * w).zip(ws.q.as_mut_slice().par_chunks_mut(lane_rows * d)).for_each(
            |(h, q)| {
                let rows = h.len() / w;
                self.wq.forward(&self.gemm, values, &[MatRef::new(rows, w, h)], MatMut::new(rows, d, q));
            },
        );
    }

    /// `fused = h + (α V) W_o + b_o` for the Gaussians' features `feats` (M × F) and assignments `w`, `log_w` (N × M).
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        values: &[f32],
        h: MatRef<'_>,
        w: &[f32],
        log_w: &[f32],
        feats: MatRef<'_>,
        lane_rows: usize,
        ws: &mut FusionWorkspace,
        fused: MatMut<'_>,
    ) {
        let (n, m, d, width) = (h.rows(), feats.rows(), self.dim, self.width);
        ws.k.resize(m, d);
        ws.v.resize(m, d);
        self.wk.forward(&self.gemm, values, &[feats], ws.k.view_mut());
        self.wv.forward(&self.gemm, values, &[feats], ws.v.view_mut());
        ws.alpha.resize(n, m);
        ws.u.resize(n, d);
        let scale = self.scale();
        let (k, v) = (ws.k.view(), ws.v.view());
        let bo = &values[self.wo.bias().range()];
        let wo = self.wo.weight().view(values);
        h.as_slice()
            .par_chunks(lane_rows * width)
            .zip(ws.q.as_slice().par_chunks(lane_rows * d))
            .zip(w.par_chunks(lane_rows * m))
            .zip(log_w.par_chunks(lane_rows * m))
            .zip(ws.alpha.as_mut_slice().par_chunks_mut(lane_rows * m))
            .zip(ws.u.as_mut_slice().par_chunks_mut(lane_rows * d))
            .zip(fused.into_slice().par_chunks_mut(lane_rows * width))
            .for_each(|((((((h, q), w), log_w), alpha), u), fused)| {
                let rows = h.len() / width;
                if self.attention {
                    let mut scores = MatMut::new(rows, m, alpha);
                    self.gemm.matmul_nt(MatRef::new(rows, d, q), k, scores.reborrow(), false);
                    for (s, l) in scores.as_mut_slice().iter_mut().zip(log_w) {
                        *s = *s * scale + l;
                    }
                    softmax_rows(scores);
                } else {
                    alpha.copy_from_slice(w);
                }
                self.gemm.matmul(MatRef::new(rows, m, alpha), v, MatMut::new(rows, d, u), false);
                fused.copy_from_slice(h);
                self.gemm.matmul(MatRef::new(rows, d, u), wo, MatMut::new(rows, width, fused), true);
                for row in fused.chunks_exact_mut(width) {
                    row.iter_mut().zip(bo).for_each(|(f, b)| *f += b);
                }
            });
    }

    /// The backward of the last `forward`: accumulates W_o, W_k, W_v (and biases) gradients, adds dL/dh (the
    /// residual path) to `d_h`, adds the query gradient to the frame's sum, and writes dL/d(feats) (M × F).
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        store: &mut ParamStore,
        d_fused: MatRef<'_>,
        lane_rows: usize,
        ws: &mut FusionWorkspace,
        d_h: MatMut<'_>,
        mut d_feats: MatMut<'_>,
        feats: MatRef<'_>,
    ) {
        let (n, m, d, width) = (d_fused.rows(), ws.k.rows(), self.dim, self.width);
        let count = n.div_ceil(lane_rows);
        ws.lanes.resize_with(ws.lanes.len().max(count), FusionLane::default);
        let scale = self.scale();
        let (values, grads) = store.values_and_grads_mut();
        let wo = self.wo.weight().view(values);
        let (k, v) = (ws.k.view(), ws.v.view());
        ws.lanes[..count]
            .par_iter_mut()
            .zip(d_fused.as_slice().par_chunks(lane_rows * width))
            .zip(ws.q.as_slice().par_chunks(lane_rows * d))
            .zip(ws.dq.as_mut_slice().par_chunks_mut(lane_rows * d))
            .zip(ws.alpha.as_slice().par_chunks(lane_rows * m))
            .zip(ws.u.as_slice().par_chunks(lane_rows * d))
            .zip(d_h.into_slice().par_chunks_mut(lane_rows * width))
            .for_each(|((((((lane, df), q), dq), alpha), u), dh)| {
                let rows = df.len() / width;
                let g = &self.gemm;
                dh.iter_mut().zip(df).for_each(|(a, b)| *a += b);
                let df = MatRef::new(rows, width, df);
                lane.du.resize(rows * d, 0.0);
                g.matmul_nt(df, wo, MatMut::new(rows, d, &mut lane.du), false);
                lane.d_wo.resize(d * width, 0.0);
                g.matmul_tn(MatRef::new(rows, d, u), df, MatMut::new(d, width, &mut lane.d_wo), false);
                lane.d_bo.clear();
                lane.d_bo.resize(width, 0.0);
                for row in df.as_slice().chunks_exact(width) {
                    lane.d_bo.iter_mut().zip(row).for_each(|(b, r)| *b += r);
                }
                let du = MatRef::new(rows, d, &lane.du);
                lane.d_v.resize(m * d, 0.0);
                g.matmul_tn(MatRef::new(rows, m, alpha), du, MatMut::new(m, d, &mut lane.d_v), false);
                lane.d_k.resize(m * d, 0.0);
                if !self.attention {
                    lane.d_k.fill(0.0);
                    return;
                }
                lane.d_alpha.resize(rows * m, 0.0);
                let mut ds = MatMut::new(rows, m, &mut lane.d_alpha);
                g.matmul_nt(du, v, ds.reborrow(), false);
                softmax_rows_backward(MatRef::new(rows, m, alpha), ds.reborrow());
                ds.as_mut_slice().iter_mut().for_each(|s| *s *= scale);
                let ds = MatRef::new(rows, m, &lane.d_alpha);
                g.matmul(ds, k, MatMut::new(rows, d, dq), true);
                g.matmul_tn(ds, MatRef::new(rows, d, q), MatMut::new(m, d, &mut lane.d_k), false);
            });
        ws.dk.resize(m, d);
        ws.dv.resize(m, d);
        ws.dk.as_mut_slice().fill(0.0);
        ws.dv.as_mut_slice().fill(0.0);
        for lane in &ws.lanes[..count] {
            add(&mut grads[self.wo.weight().range()], &lane.d_wo);
            add(&mut grads[self.wo.bias().range()], &lane.d_bo);
            add(ws.dk.as_mut_slice(), &lane.d_k);
            add(ws.dv.as_mut_slice(), &lane.d_v);
        }
        self.wk.backward_params(&self.gemm, grads, &[feats], ws.dk.view());
        self.wv.backward_params(&self.gemm, grads, &[feats], ws.dv.view());
        let f = self.feature_dim;
        self.wk.input_grad(&self.gemm, values, ws.dk.view(), 0..f, d_feats.reborrow(), false);
        self.wv.input_grad(&self.gemm, values, ws.dv.view(), 0..f, d_feats, true);
    }

    /// Back-propagates the frame's summed query gradient: W_q, b_q gradients, and dL/dh added to `d_h`.
    pub fn end_frame(
        &self,
        store: &mut ParamStore,
        h: MatRef<'_>,
        lane_rows: usize,
        ws: &mut FusionWorkspace,
        d_h: MatMut<'_>,
    ) {
        if !self.attention {
            return;
        }
        let (n, d, width) = (h.rows(), self.dim, self.width);
        let count = n.div_ceil(lane_rows);
        ws.lanes.resize_with(ws.lanes.len().max(count), FusionLane::default);
        let (values, grads) = store.values_and_grads_mut();
        let wq = self.wq.weight().view(values);
        ws.lanes[..count]
            .par_iter_mut()
            .zip(h.as_slice().par_chunks(lane_rows * width))
            .zip(ws.dq.as_slice().par_chunks(lane_rows * d))
            .zip(d_h.into_slice().par_chunks_mut(lane_rows * width))
            .for_each(|(((lane, h), dq), dh)| {
                let rows = h.len() / width;
                let dq = MatRef::new(rows, d, dq);
                lane.d_wq.resize(width * d, 0.0);
                self.gemm.matmul_tn(MatRef::new(rows, width, h), dq, MatMut::new(width, d, &mut lane.d_wq), false);
                lane.d_bq.clear();
                lane.d_bq.resize(d, 0.0);
                for row in dq.as_slice().chunks_exact(d) {
                    lane.d_bq.iter_mut().zip(row).for_each(|(b, r)| *b += r);
                }
                self.gemm.matmul_nt(dq, wq, MatMut::new(rows, width, dh), true);
            });
        for lane in &ws.lanes[..count] {
            add(&mut grads[self.wq.weight().range()], &lane.d_wq);
            add(&mut grads[self.wq.bias().range()], &lane.d_bq);
        }
    }
}

fn add(total: &mut [f32], part: &[f32]) {
    total.iter_mut().zip(part).for_each(|(t, p)| *t += p);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::{assert_gradient_close, numeric_gradient, weighted_sum, Tolerance};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(attention: bool) {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (n, m, width, f, d) = (13, 5, 6, 4, 3);
        let mut store = ParamStore::new();
        let fusion = Fusion::new(&mut store, width, f, d, attention, &mut rng);
        let h = Matrix::from_fn(n, width, |_, _| rng.random_range(-1.0..1.0));
        let feats = Matrix::from_fn(m, f, |_, _| rng.random_range(-1.0..1.0));
        let mut w = Matrix::from_fn(n, m, |_, _| rng.random_range(-2.0..2.0));
        softmax_rows(w.view_mut());
        let log_w: Vec<f32> = w.as_slice().iter().map(|v| v.ln()).collect();
        let r: Vec<f32> = (0..n * width).map(|_| rng.random_range(-1.0..1.0)).collect();
        let lane_rows = 4;
        let run = |values: &[f32], h: &[f32], feats: &[f32]| {
            let mut ws = FusionWorkspace::default();
            let h = MatRef::new(n, width, h);
            fusion.begin_frame(values, h, lane_rows, &mut ws);
            let mut fused = Matrix::zeros(n, width);
            fusion.forward(
                values,
                h,
                w.as_slice(),
                &log_w,
                MatRef::new(m, f, feats),
                lane_rows,
                &mut ws,
                fused.view_mut(),
            );
            weighted_sum(fused.as_slice(), &r)
        };
        // Two passes sharing a frame, as the fit runs them.
        let mut ws = FusionWorkspace::default();
        store.zero_grads();
        fusion.begin_frame(store.values(), h.view(), lane_rows, &mut ws);
        let mut d_h = Matrix::zeros(n, width);
        let mut d_feats = Matrix::zeros(m, f);
        let mut fused = Matrix::zeros(n, width);
        fusion.forward(
            store.values(),
            h.view(),
            w.as_slice(),
            &log_w,
            feats.view(),
            lane_rows,
            &mut ws,
            fused.view_mut(),
        );
        let d_fused = Matrix::from_vec(n, width, r.clone());
        fusion.backward(
            &mut store,
            d_fused.view(),
            lane_rows,
            &mut ws,
            d_h.view_mut(),
            d_feats.view_mut(),
            feats.view(),
        );
        fusion.end_frame(&mut store, h.view(), lane_rows, &mut ws, d_h.view_mut());
        let analytic = store.grads().to_vec();

        let mut values = store.values().to_vec();
        let numeric = numeric_gradient(&mut values, 1e-3, |v| run(v, h.as_slice(), feats.as_slice()));
        assert_gradient_close("fusion params", &analytic, &numeric, Tolerance::F32);
        let values = store.values().to_vec();
        let mut hv = h.as_slice().to_vec();
        let numeric = numeric_gradient(&mut hv, 1e-3, |x| run(&values, x, feats.as_slice()));
        assert_gradient_close("fusion d_h", d_h.as_slice(), &numeric, Tolerance::F32);
        let mut fv = feats.as_slice().to_vec();
        let numeric = numeric_gradient(&mut fv, 1e-3, |x| run(&values, h.as_slice(), x));
        assert_gradient_close("fusion d_feats", d_feats.as_slice(), &numeric, Tolerance::F32);
    }

    #[test]
    fn attention_backward_matches_finite_differences() {
        check(true);
    }

    #[test]
    fn pooling_backward_matches_finite_differences() {
        check(false);
    }
}
