use super::*;
use crate::model::neuralpci::NeuralPciNetwork;
use crate::model::test_scenes::blob;
use crate::nn::gradcheck::{assert_piecewise_gradient_close, numeric_gradient_piecewise, weighted_sum, Tolerance};
use rand::Rng;

fn tiny_config(modules: Modules) -> NeuroGaussConfig {
    NeuroGaussConfig {
        width: 8,
        field_layers: 1,
        head_layers: 1,
        gaussians: 4,
        feature_dim: 4,
        cluster_iterations: 3,
        rbf_kernels: 3,
        graph_neighbors: 2,
        deform_width: 6,
        attention_dim: 3,
        modules,
        ..NeuroGaussConfig::default()
    }
}

/// L = Σ_d ⟨r_d, displacement(t_d)⟩ over three target times of one frame, the way the fit runs its passes.
fn frame_loss(net: &mut NeuroGaussNetwork, points: &[[f32; 3]], times: &[f32], r: &[Vec<[f32; 3]>]) -> f64 {
    net.begin_frame(points, 1.0 / 3.0);
    let mut total = 0.0;
    for (&t, r) in times.iter().zip(r) {
        total += weighted_sum(net.forward_time(t).as_flattened(), r.as_flattened());
    }
    total
}

fn check_end_to_end(modules: Modules) {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut net = NeuroGaussNetwork::new(&tiny_config(modules), 5);
    net.set_chunk_rows(4);
    let frames: Vec<Vec<[f32; 3]>> = (0..4).map(|k| blob(9, 0.2 * k as f32)).collect();
    net.prepare(&frames, &[0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
    // Move every parameter off its initial value (the RBF coefficients and the motion head start at zero).
    for v in net.params_mut().values_mut() {
        *v += rng.random_range(-0.15..0.15);
    }
    net.set_freeze_assignments(true);
    let points = &frames[1];
    let times = [0.0, 0.5, 1.0];
    let r: Vec<Vec<[f32; 3]>> = times
        .iter()
        .map(|_| (0..points.len()).map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0))).collect())
        .collect();

    net.params_mut().zero_grads();
    net.begin_frame(points, 1.0 / 3.0);
    for (&t, r) in times.iter().zip(&r) {
        net.forward_time(t);
        net.backward_time(r);
    }
    net.end_frame();
    let analytic = net.params().grads().to_vec();
    let mut values = net.params().values().to_vec();
    let numeric = numeric_gradient_piecewise(&mut values, 1e-3, |v| {
        net.params_mut().values_mut().copy_from_slice(v);
        frame_loss(&mut net, points, &times, &r)
    });
    // A tighter floor than `Tolerance::F32`: some Gaussian-feature gradients are ~1e-3 of the largest here.
    let tolerance = Tolerance { floor: 4e-4, rel: 2e-2 };
    assert_piecewise_gradient_close(&format!("end to end {modules:?}"), &analytic, &numeric, tolerance);
}

#[test]
fn end_to_end_gradient_with_every_module() {
    check_end_to_end(Modules::default());
}

#[test]
fn end_to_end_gradient_with_each_module_off() {
    for modules in [
        Modules { rbf: false, ..Modules::default() },
        Modules { deform: false, ..Modules::default() },
        Modules { fusion: false, ..Modules::default() },
        Modules { gaussians: false, ..Modules::default() },
    ] {
        check_end_to_end(modules);
    }
}

#[test]
fn without_gaussians_it_is_neuralpci() {
    let config = NeuroGaussConfig {
        width: 16,
        modules: Modules { gaussians: false, ..Modules::default() },
        ..Default::default()
    };
    let mut ours = NeuroGaussNetwork::new(&config, 7);
    let mut reference = NeuralPciNetwork::new(16, 7);
    assert_eq!(ours.num_params(), reference.params().len());
    assert_eq!(ours.params().values(), reference.params().values());
    let points = blob(50, 0.0);
    assert_eq!(ours.predict(&points, 1.0 / 3.0, 0.5), reference.predict(&points, 1.0 / 3.0, 0.5));
}

#[test]
fn predict_matches_the_training_forward() {
    let mut net = NeuroGaussNetwork::new(&tiny_config(Modules::default()), 2);
    let frames: Vec<Vec<[f32; 3]>> = (0..4).map(|k| blob(40, 0.2 * k as f32)).collect();
    net.prepare(&frames, &[0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
    for v in net.params_mut().values_mut() {
        *v += 0.01;
    }
    net.begin_frame(&frames[2], 2.0 / 3.0);
    let trained = net.forward_time(0.4).to_vec();
    net.end_frame();
    let predicted = net.predict(&frames[2], 2.0 / 3.0, 0.4);
    for (a, b) in trained.iter().flatten().zip(predicted.iter().flatten()) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

/// A small blob translating at constant velocity: a short fit must beat copy-nearest at the midpoint.
#[test]
fn a_short_fit_learns_a_translation() {
    let mut model = neurogauss(NeuroGaussConfig {
        width: 32,
        gaussians: 8,
        fit: FitConfig { iterations: 100, lr: 3e-3, ..FitConfig::default() },
        ..NeuroGaussConfig::default()
    });
    crate::model::test_scenes::assert_learns_a_translation(&mut model);
}

/// Milliseconds per fit iteration of the network alone (8 passes, a trivial loss, Adam), NeuroGauss against
/// NeuralPCI at the same width. Run: `cargo test --release --lib neurogauss::tests::iteration_timing -- --ignored
/// --nocapture`.
#[test]
#[ignore]
fn iteration_timing() {
    use crate::nn::{Adam, AdamConfig};
    use std::time::Instant;
    let times = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];
    for n in [1024usize, 8192] {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let frames: Vec<Vec<[f32; 3]>> =
            (0..4).map(|_| (0..n).map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0))).collect()).collect();
        let variants: Vec<(&str, Box<dyn FlowNetwork>)> = vec![
            ("neuralpci", Box::new(NeuralPciNetwork::new(128, 1))),
            ("neurogauss M=32", Box::new(NeuroGaussNetwork::new(&NeuroGaussConfig::default(), 1))),
            (
                "neurogauss M=64",
                Box::new(NeuroGaussNetwork::new(&NeuroGaussConfig { gaussians: 64, ..Default::default() }, 1)),
            ),
        ];
        for (name, mut net) in variants {
            net.prepare(&frames, &times);
            let mut adam = Adam::new(AdamConfig::adam(1e-3));
            let mut d = vec![[0.0f32; 3]; n];
            let iterations = if n > 2000 { 10 } else { 30 };
            let mut elapsed = 0.0;
            for it in 0..iterations + 3 {
                let start = Instant::now();
                net.params_mut().zero_grads();
                for s in [1, 2] {
                    net.begin_frame(&frames[s], times[s]);
                    for t in times {
                        let flow = net.forward_time(t);
                        for (d, f) in d.iter_mut().zip(flow) {
                            *d = f.map(|v| 2.0 * v / n as f32);
                        }
                        net.backward_time(&d);
                    }
                    net.end_frame();
                }
                adam.step(net.params_mut());
                if it >= 3 {
                    elapsed += start.elapsed().as_secs_f64();
                }
            }
            eprintln!("N={n} {name}: {:.1} ms/iteration", 1e3 * elapsed / iterations as f64);
        }
    }
}

/// DHB swing, first windows: NeuralPCI against NeuroGauss and its ablations at one budget (CD, EMD ×10³).
/// Run: `NG_WINDOWS=3 NG_ITERS=300 cargo test --release --lib neurogauss::tests::dhb_comparison -- --ignored
/// --nocapture` from the project root.
#[test]
#[ignore]
fn dhb_comparison() {
    use crate::eval::{evaluate, load_dhb, EvalOptions};
    use crate::model::losses::LossConfig;
    use crate::model::neuralpci::{neuralpci, NeuralPciConfig};
    let env = |k: &str, d: usize| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let (windows, iterations, width) = (env("NG_WINDOWS", 2), env("NG_ITERS", 300), env("NG_WIDTH", 128));
    let sequence = load_dhb(std::path::Path::new("../shared/data/dhb-swing/swing.npy")).unwrap();
    let fit = FitConfig {
        iterations,
        losses: LossConfig { emd_weight: 50.0, smooth_weight: 0.0, ..LossConfig::default() },
        ..FitConfig::default()
    };
    let options = EvalOptions { skip: env("NG_SKIP", 0), windows: Some(windows), points: None, seed: 0 };
    let base = NeuroGaussConfig { width, fit, ..NeuroGaussConfig::default() };
    let mut models: Vec<(String, Box<dyn SceneModel>)> =
        vec![("neuralpci".into(), Box::new(neuralpci(NeuralPciConfig { width, fit })))];
    let only = std::env::var("NG_ONLY").unwrap_or_default();
    for (name, modules) in [
        ("neurogauss", Modules::default()),
        ("  rbf off", Modules { rbf: false, ..Modules::default() }),
        ("  deform off", Modules { deform: false, ..Modules::default() }),
        ("  fusion off", Modules { fusion: false, ..Modules::default() }),
    ] {
        if only.is_empty() || name.trim() == only {
            models.push((name.into(), Box::new(neurogauss(NeuroGaussConfig { modules, ..base }))));
        }
    }
    for (name, mut model) in models {
        let report = evaluate(&sequence, model.as_mut(), &options, |_, _| {}).unwrap();
        eprintln!(
            "{name:14} CD {:.3} EMD {:.3}  fit {:.1} s",
            report.cd_mean * 1e3,
            report.emd_mean * 1e3,
            report.fit_ms_median / 1e3
        );
    }
}
