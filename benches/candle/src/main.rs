//! One window's fit of the NeuralPCI field, hand-written core against candle (CPU, autograd), at the real-time
//! size (W = 32, 1024 points per sweep, 3 steps) and at the paper's size (W = 128, 8192
//! points, 1 step). A step is what the engine's fitting loop does: both middle frames, each encoded once and
//! warped to the four frame times (8 passes), a loss per pass, backward, one Adam step. The loss is Σ‖flow‖²/N
//! (the Chamfer terms cost the same in both and are left out). Prints one JSON line per size: medians in ms.

use std::time::Instant;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use lidar_upsampler::model::residual::neuralpci::NeuralPciField;
use lidar_upsampler::nn::{Adam, AdamConfig, ParamStore};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TIMES: [f32; 4] = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];
const SOURCES: [f32; 2] = [1.0 / 3.0, 2.0 / 3.0];

fn frames(n: usize) -> Vec<Vec<[f32; 3]>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    (0..2).map(|_| (0..n).map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0))).collect()).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Milliseconds per window (`steps` steps) of the hand-written field.
fn ours(width: usize, n: usize, steps: usize, repeats: usize) -> f64 {
    let frames = frames(n);
    let mut store = ParamStore::new();
    let field = NeuralPciField::new(width, &mut store, &mut ChaCha8Rng::seed_from_u64(1));
    let mut ws = field.workspace();
    let mut adam = Adam::new(AdamConfig::adam(1e-3));
    let mut d_flow = vec![[0.0f32; 3]; n];
    let mut times = Vec::new();
    for _ in 0..repeats + 1 {
        let start = Instant::now();
        for _ in 0..steps {
            store.zero_grads();
            for (frame, &t_src) in frames.iter().zip(&SOURCES) {
                field.begin_frame(&store, frame, t_src, &mut ws);
                for t_dst in TIMES {
                    let flow = field.forward_time(&store, t_dst, &mut ws);
                    for (d, f) in d_flow.iter_mut().zip(flow) {
                        *d = f.map(|v| 2.0 * v / n as f32);
                    }
                    field.backward_time(&mut store, &mut ws, &d_flow);
                }
                field.end_frame(&mut store, &mut ws, None);
            }
            adam.step(&mut store);
        }
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    median(times[1..].to_vec())
}

/// A linear layer as candle variables, initialised like PyTorch's `nn.Linear`.
struct Linear {
    w: Var,
    b: Var,
}

impl Linear {
    fn new(fan_in: usize, fan_out: usize, device: &Device) -> Linear {
        let bound = 1.0 / (fan_in as f32).sqrt();
        let w = Var::rand(-bound, bound, (fan_in, fan_out), device).unwrap();
        let b = Var::rand(-bound, bound, fan_out, device).unwrap();
        Linear { w, b }
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        x.matmul(self.w.as_tensor()).unwrap().broadcast_add(self.b.as_tensor()).unwrap()
    }
}

fn leaky(x: &Tensor) -> Tensor {
    // max(x, 0.01 x)
    x.maximum(&(x * 0.01).unwrap()).unwrap()
}

/// [v, sin v, cos v] of each row.
fn fourier(v: &Tensor) -> Tensor {
    Tensor::cat(&[v, &v.sin().unwrap(), &v.cos().unwrap()], 1).unwrap()
}

/// Milliseconds per window (`steps` steps) of the same field in candle.
fn candle(width: usize, n: usize, steps: usize, repeats: usize) -> f64 {
    let device = Device::Cpu;
    let frames = frames(n);
    let mut encoder = vec![Linear::new(12, width, &device)];
    encoder.extend((0..5).map(|_| Linear::new(width, width, &device)));
    let head = [Linear::new(width + 3, width, &device), Linear::new(width, width, &device), Linear::new(width, 3, &device)];
    let vars: Vec<Var> = encoder.iter().chain(&head).flat_map(|l| [l.w.clone(), l.b.clone()]).collect();
    let mut adam = AdamW::new(vars, ParamsAdamW { lr: 1e-3, weight_decay: 0.0, ..Default::default() }).unwrap();
    let inputs: Vec<Tensor> = frames
        .iter()
        .zip(&SOURCES)
        .map(|(frame, &t)| {
            let flat: Vec<f32> = frame.iter().flat_map(|p| [p[0], p[1], p[2], t]).collect();
            Tensor::from_vec(flat, (n, 4), &device).unwrap()
        })
        .collect();
    let time_rows: Vec<Tensor> = TIMES
        .iter()
        .map(|&t| Tensor::from_vec(vec![t, t.sin(), t.cos()], (1, 3), &device).unwrap().broadcast_as((n, 3)).unwrap())
        .collect();
    let mut times = Vec::new();
    for _ in 0..repeats + 1 {
        let start = Instant::now();
        for _ in 0..steps {
            let mut loss = Tensor::zeros((), DType::F32, &device).unwrap();
            for input in &inputs {
                let mut h = leaky(&encoder[0].forward(&fourier(input)));
                for layer in &encoder[1..] {
                    h = leaky(&layer.forward(&h));
                }
                for t in &time_rows {
                    let x = leaky(&head[0].forward(&Tensor::cat(&[&h, t], 1).unwrap()));
                    let x = leaky(&head[1].forward(&x));
                    let flow = head[2].forward(&x);
                    loss = (loss + (flow.sqr().unwrap().sum_all().unwrap() / n as f64).unwrap()).unwrap();
                }
            }
            adam.backward_step(&loss).unwrap();
        }
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    median(times[1..].to_vec())
}

fn main() {
    let threads = rayon_threads();
    for (width, n, steps, repeats) in [(32, 1024, 3, 30), (128, 8192, 1, 10)] {
        let (a, b) = (ours(width, n, steps, repeats), candle(width, n, steps, repeats));
        let line = serde_json::json!({
            "width": width, "points": n, "steps": steps, "threads": threads,
            "ours_ms_median": a, "candle_ms_median": b, "candle_over_ours": b / a,
        });
        println!("{line}");
    }
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
