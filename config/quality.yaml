# lidar_upsampler — best-accuracy parameters (a ROS 2 params file).
#
# For offline densification and evaluation, where latency does not matter: NeuroGauss4D-PCI (W = 128), ego-motion
# first, fitted on 8192 points per sweep for 20 Adam steps per window from the previous window's network, the
# blended assembly towards 3 neighbours, the papers' middle interval, every interval filled; 100–150 ms a window on
# 2 cores. Replay protocol (README, "Accuracy at full resolution"), PandaSet CD / F: ×2 0.0665 / 0.929, ×3
# 0.0824 / 0.912, better than rigid and than realtime.yaml on CD (0.0667, 0.0872) and on F at ×3 (0.9121
# against 0.9115); at ×2 their F is equal to the fifth decimal (both blend towards 3 neighbours). On the papers'
# 8192-point protocol, whose windows do not overlap (the warm start carries a network from 4 sweeps away), it
# loses: CD 0.5298 / EMD 100.02, behind copy-nearest (0.5286 / 99.48), rigid and the 100-step cold fit (0.5234 /
# 99.54).
# `lidar_upsampler bag IN OUT --topic T --config config/quality.yaml` (or the node with --params-file).
/**:
  ros__parameters:
    # ---- engine (src/pipeline/params.rs) -------------------------------------------------------------------
    # Scene model: nearest, rigid, neuralpci or neurogauss.
    model: neurogauss
    # middle: fill between the two middle sweeps of the window (context on both sides; the papers' setting).
    interval: middle
    # A step between consecutive sweeps longer than this (s) and than 2.5 recent input periods starts a new window.
    max_gap_s: 0.5
    # k − 1 evenly spaced synthetic sweeps between two real ones (1..=100).
    upsample_factor: 2
    # > 0: synthetic sweeps on a fixed clock at this rate (Hz) instead of upsample_factor; 0: off.
    output_rate_hz: 0.0
    # Non-empty: synthetic sweeps at this topic's header stamps (wins over the two above).
    trigger_topic: ""
    # Message type of trigger_topic (for the node).
    trigger_type: sensor_msgs/msg/Image
    # Trigger stamps kept waiting for their interval (1..=100000); beyond this the oldest is dropped, counted
    # as triggers_overflow in /diagnostics. 300 holds 10 s of a 30 Hz camera.
    trigger_queue_depth: 300
    # A trigger stamp further than this (s) from the newest sweep is refused, counted as triggers_out_of_span
    # (another clock, or no interval the window can fill); 0.001..=86400.
    trigger_span_s: 10.0
    # The node republishes nothing but synthetic sweeps (`bag` never republishes: the originals are in the bag).
    publish_originals: false
    # Fill the first and last intervals from the first and last windows too (always on in `bag` and `demo`).
    fill_edges: true

    # ---- model settings: model_settings.<model>.<setting> (unknown keys are errors) --------------------------
    model_settings:
      rigid:
        icp:
          # Finer voxels (m): more points registered, more accurate, slower.
          voxel: 0.25
          # More neighbours for steadier normals.
          normal_neighbors: 15
          # Final correspondence distance (m); the coarse iterations use three times this.
          max_correspondence: 0.6
          # Iterations at the coarse (3×) correspondence distance first.
          coarse_iterations: 10
          # Room to converge.
          max_iterations: 80
          # Convergence threshold on the update (rad and m).
          tolerance: 1.0e-7
        blend:
          # Blend the nearer sweep towards the other sweep of the interval (both moved to t): closer to the
          # real sweep at t than either neighbour (src/model/blend.rs). false: the nearer sweep alone.
          enabled: true
          # Largest distance (m) to the other sweep's point that is still the same surface.
          radius: 2.0
          # Move towards the inverse-square-weighted mean of this many nearest points of the other sweep (1..=4),
          # as default.yaml (with `model: rigid`).
          neighbors: 3

      neurogauss:
        # Latent width W of the 4D field and the head (the paper's DHB setting; NeuralPCI used 512).
        width: 128
        fit:
          # Adam steps per window, from the previous window's network (warm start below). Replay PandaSet CD ×2 / ×3:
          # 20 warm 0.0689 / 0.0847; 100 cold steps 0.0715 / 0.0819 (behind realtime.yaml at ×2: the longer fit
          # follows the moving points' noise there); 300 cold 0.0798 / 0.0862; 10 warm 0.0698 / 0.0852; 50 warm
          # 0.0703 / 0.0855.
          iterations: 20
          # Continue from the previous window's network and optimiser state.
          warm_start: true
          # Adam learning rate.
          lr: 0.001
          # Fitting subsample per sweep.
          fit_points: 8192
          # The blend moves each point towards the inverse-square-weighted mean of its 3 nearest points of the other
          # sweep (src/model/blend.rs). This config, 1 → 3: PandaSet ×2 CD 0.0694 → 0.0689, F 0.918 → 0.921; ×3
          # 0.0850 → 0.0847, F 0.906 → 0.907.
          blend_neighbors: 3
          # Both middle sweeps warped to t, the nearer blended towards the other (src/model/blend.rs).
          assembly: blended
          # Ego-motion first, the residual fitted on and applied to the moving points only (as realtime.yaml).
          ego_motion:
            # Register the window and fit only the residual.
            enabled: true
            # Residuals shorter than this (m) are zeroed.
            residual_gate: 0.3
            moving_points:
              # Fit the residual on the moving points only.
              enabled: true
              # Voxel (m) the sweeps are compared in (as realtime.yaml; 0.3 m: PandaSet ×2 CD 0.0730 → 0.0720 at 0.6).
              voxel: 0.6
              # Distance (m) to the neighbouring sweeps beyond which a voxel moved.
              threshold: 2.0
            # The ground points of the blended sweep re-cast along their own rays (src/model/ground_rays.rs).
            ground_rays:
              # Re-cast the ground.
              enabled: true
              # Ground grid cell (m); each cell's plane is fitted over its 3 × 3 block.
              cell: 0.5
            # Last, the objects that moved, one horizontal shift each (src/model/object_motion.rs).
            objects:
              # Move whole objects.
              enabled: true
            render:
              # Scan-pattern rendering of the far field, first (src/model/render.rs, render_far): each point moved to
              # at least min_range (m) from the sensor is replaced by where its own ray (its direction in its own frame)
              # meets the far field of the moved sweep at t, unless that lies more than max_shift (m) from it. Far out
              # a moved sweep's samples sit between the rays the sensor fires at t; rendered, they lie on them. Replay
              # ×2, F@0.1 m: PandaSet rigid 0.902 → 0.907, real-time NeuroGauss 0.914 → 0.918 (CD unchanged);
              # KITTI-360 and Ouster unchanged. Only in the blended assembly with ego-motion (the rigid model
              # has its own: model_settings.rigid.render).
              enabled: true
              # Horizontal range (m) from which the rays are rendered (above 0 here: the sweep keeps every point).
              min_range: 40.0
              # Farthest (m) a rendered point may lie from the moved point (farther: another surface, kept as moved).
              max_shift: 0.3

    # ---- node (src/ros; the offline tools ignore these) ------------------------------------------------------
    # Several LiDARs in one node: their input topics, e.g. [/lidar/front/points, /lidar/rear/points]. Each has
    # its own window and schedule and is published on <input>/upsampled (remappable); one worker fits them in
    # turn. []: the one input points_in -> points_out.
    inputs: []
    # points_in history depth (best effort, keep last).
    input_qos_depth: 5
    # points_out history depth (keep last): bounds what a reliable writer holds for a slow reader.
    output_qos_depth: 10
    # points_out reliability: reliable or best_effort.
    output_reliability: reliable
    # Sweeps queued for the worker; the oldest are dropped beyond this.
    queue_depth: 8
    # Period of /diagnostics (s, node clock).
    diagnostics_period_s: 1.0
    # Fixed frame (e.g. odom) in which /tf and /tf_static give the sensor frame's pose (the clouds' frame_id,
    # through any chain of transforms): ego-motion from odometry instead of registering the sweeps. "": register.
    odom_frame: ""
