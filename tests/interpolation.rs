//! Interpolation quality on real data, without DDS: the PandaSet bag with every other sweep withheld (5 Hz),
//! upsampled ×2 by the engine the node uses, each synthetic sweep compared (Chamfer) with the withheld real sweep
//! at its stamp and with the two real neighbours it was made from.

mod common;

use lidar_upsampler::bag::BagReader;
use lidar_upsampler::cloud::{decode, Cloud};
use lidar_upsampler::metrics::chamfer;
use lidar_upsampler::model::{ModelKind, ModelSettings};
use lidar_upsampler::pipeline::{
    Interval, ModelConfig, OutputConfig, OutputKind, Schedule, Upsampler, UpsamplerConfig, WindowConfig,
};

const TOPIC: &str = "/pandar64/points";

/// Per interval: Chamfer (m², every point) of the synthetic sweep, the previous and the next real sweep, each
/// against the withheld sweep. (Not a strided subset: the points are stored ring by ring, so every k-th point
/// picks a different set of rings whenever a sweep drops a point, and the score then measures that phase.)
fn midpoint_scores(settings: ModelSettings) -> Vec<(f64, f64, f64)> {
    let bag = BagReader::open(common::data("pandaset-002")).unwrap();
    let all: Vec<Cloud> =
        bag.messages(&[TOPIC]).unwrap().map(|m| decode(&m.unwrap().point_cloud2().unwrap()).unwrap().0).collect();
    let inputs: Vec<&Cloud> = all.iter().step_by(2).collect();
    let mut engine = Upsampler::new(UpsamplerConfig {
        window: WindowConfig { interval: Interval::Middle, max_gap_s: 0.5, ..Default::default() },
        model: ModelConfig { kind: ModelKind::Rigid, settings },
        schedule: Schedule::Factor(2),
        output: OutputConfig { publish_originals: false, fill_edges: true },
        ..Default::default()
    });
    let mut out = Vec::new();
    for sweep in &inputs {
        out.extend(engine.push_sweep((*sweep).clone()).unwrap());
    }
    out.extend(engine.finish().unwrap());
    assert_eq!(out.len(), inputs.len() - 1, "one synthetic sweep per interval");
    out.iter()
        .enumerate()
        .map(|(k, o)| {
            assert_eq!(o.kind, OutputKind::Synthetic);
            let truth = &all[2 * k + 1].xyz;
            let (a, b) = (inputs[k].stamp.as_nanos(), inputs[k + 1].stamp.as_nanos());
            assert!((o.cloud.stamp.as_nanos() - (a + b) / 2).abs() <= 1, "synthetic sweep at the midpoint");
            (
                chamfer(&o.cloud.xyz, truth) as f64,
                chamfer(&inputs[k].xyz, truth) as f64,
                chamfer(&inputs[k + 1].xyz, truth) as f64,
            )
        })
        .collect()
}

fn report(name: &str, scores: &[(f64, f64, f64)]) -> (usize, f64, f64, f64) {
    let wins = scores.iter().filter(|(s, a, b)| s < a && s < b).count();
    let mean = |f: fn(&(f64, f64, f64)) -> f64| scores.iter().map(f).sum::<f64>() / scores.len() as f64;
    let (ms, ma, mb) = (mean(|x| x.0), mean(|x| x.1), mean(|x| x.2));
    eprintln!("{name}: synthetic {ms:.4}, previous {ma:.4}, next {mb:.4} m²; wins {wins}/{}", scores.len());
    (wins, ms, ma, mb)
}

#[test]
fn rigid_midpoint_sweeps_beat_both_real_neighbours() {
    let blended = midpoint_scores(ModelSettings::default());
    let (wins, ms, ma, mb) = report("rigid, blended", &blended);
    assert!(2 * wins > blended.len(), "synthetic closer than both neighbours in only {wins}/{}", blended.len());
    assert!(ms < ma && ms < mb, "on average synthetic {ms} vs neighbours {ma}, {mb}");

    // Without the blend the midpoint sweep is the earlier neighbour moved by the ego-motion: better on average
    // but not in most intervals (while the ego stands still it *is* the earlier neighbour), and worse than blended.
    let mut plain = ModelSettings::default();
    plain.assembly.blend.enabled = false;
    let (_, ms_plain, _, _) = report("rigid, nearer sweep only", &midpoint_scores(plain));
    assert!(ms < ms_plain, "blended {ms} vs nearer-only {ms_plain}");
}
