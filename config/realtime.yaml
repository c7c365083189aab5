# lidar_upsampler: NeuroGauss4D-PCI in one 10 Hz sweep period — the newest interval filled, a small network (W = 32)
# warm-started from the last window, 3 steps per window; the real sweeps republished as one uniform stream.
# Cost and accuracy: docs/performance.md, docs/evaluation.md. Every parameter: docs/parameters.md.
/**:
  ros__parameters:
    model: neurogauss
    interval: latest              # fill the newest interval: the lowest latency
    max_gap_s: 0.3                # s, a longer step between sweeps starts a new window
    publish_originals: true       # one stream: real and synthetic sweeps in stamp order
    input_qos_depth: 2            # the newest sweep matters
    output_qos_depth: 4
    output_reliability: best_effort
    queue_depth: 4
    ego_motion:
      icp:
        voxel: 1.5                # m, coarser than the default: cheaper, no lower replay scores
        min_points: 300           # a sparse sweep (8 beams) keeps what the default voxel leaves it
    residual:
      predict_voxel: 0.6          # m, one network evaluation per voxel at full resolution
      moving_points:
        voxel: 0.9                # m, coarser than the default: cheaper, no lower replay scores
      fit:
        iterations: 3             # Adam steps per window
        lr: 0.003
        warm_start: true          # continue from the previous window's network
        fit_points: 1024          # fitting subsample per sweep
      neurogauss:
        width: 32
        field_layers: 2
        gaussians: 16
        feature_dim: 16
        deform_width: 32
        attention_dim: 16
        cluster_iterations: 3
