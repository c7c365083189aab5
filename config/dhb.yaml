# Model settings for object-scale clouds: the DHB human-motion sequences (1024 points per frame, every frame sees
# the whole body). Not a node params file: `lidar_upsampler eval --dhb FILE.npy --model neurogauss|neuralpci
# --config config/dhb.yaml`. With NeuroGauss on DHB swing (35 windows, paper protocol) it scores CD 0.446 /
# EMD 1.437 ×10³, fitting 15.5 s per window on 2 cores (README, "Accuracy").

neurogauss:
  # Gaussians M (the paper's help text says 32 for DHB; 64 measured better: 0.628 vs 0.663 CD with `blended`).
  gaussians: 64
  fit:
    # Iterations per window, each warping both middle frames to all four frame times.
    iterations: 300
    # Adam's learning rate (1e-3 and 1e-2 both measured worse on the hardest windows).
    lr: 0.003
    # Each point followed through the window: flowed to every frame time, snapped onto that frame with the
    # approximate EMD match, a cubic through its four positions (src/model/trajectory.rs).
    assembly: trajectory
    # auto: the approximate EMD match for frames up to 8192 points (DHB's 1024), the nearest point above.
    snap: auto
    losses:
      # The papers' DHB loss: Chamfer plus 50 × EMD with the match held fixed.
      emd_weight: 50.0
      # The match is recomputed every 10 iterations.
      emd_every: 10
      # No flow smoothness term (the papers use it on LiDAR only).
      smooth_weight: 0.0

neuralpci:
  # NeuralPCI at the same budget (the release: W = 512, 1000 iterations, lr 1e-3).
  width: 128
  fit:
    iterations: 300
    lr: 0.003
    assembly: trajectory
    snap: auto
    losses:
      emd_weight: 50.0
      emd_every: 10
      smooth_weight: 0.0
