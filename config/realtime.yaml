# lidar_upsampler — low-latency parameters (a ROS 2 params file).
#
# NeuroGauss4D-PCI inside one 10 Hz sweep period on 2 CPU cores: ego-motion first, then a small network (W = 32, 16 Gaussians) fitted
# on 1024 points per sweep, 3 iterations per window from the previous window's network (warm start: three of the
# four sweeps are shared), predicted at full resolution with one evaluation per 0.6 m voxel and blended; the objects
# that moved are then moved as wholes (src/model/object_motion.rs). The newest interval is filled (no extra sweep of
# latency) and the real sweeps are republished so the output is one uniform stream.
# Measured with `lidar_upsampler bench --bag ../shared/data/pandaset-002 --topic /pandar64/points --config
# config/realtime.yaml` (README, "Real time"). `lidar_upsampler node --ros-args --params-file config/realtime.yaml`.
/**:
  ros__parameters:
    # ---- engine (src/pipeline/params.rs) -------------------------------------------------------------------
    # Scene model: nearest, rigid, neuralpci or neurogauss.
    model: neurogauss
    # latest: fill between the newest two sweeps (lowest latency; the model sees no sweep after the interval).
    interval: latest
    # A step between consecutive sweeps longer than this (s) and than 2.5 recent input periods starts a new window.
    max_gap_s: 0.3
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
    # Republish the real sweeps so the output topic is one stream at the raised rate.
    publish_originals: true
    # Do not wait to fill edge intervals (live use).
    fill_edges: false

    # ---- model settings: model_settings.<model>.<setting> (unknown keys are errors) --------------------------
    model_settings:
      rigid:
        icp:
          # Coarser voxels (m): fewer points to register, a few cm less accurate.
          # (Each sweep is prepared and registered once: a window reuses its three older pairs.) 1 m voxels:
          # the replay protocol scores the same as 0.4 m (PandaSet ×2 CD 0.0780, KITTI-360 0.0653) at a third of
          # the time.
          voxel: 1.0
          # Neighbours used to estimate a target point's normal (point-to-plane ICP).
          normal_neighbors: 10
          # Final correspondence distance (m); the first coarse_iterations use three times this.
          max_correspondence: 1.0
          # Iterations at the coarse (3×) correspondence distance first.
          coarse_iterations: 4
          # Iteration limit per sweep pair.
          max_iterations: 12
          # Stop when the update's rotation (rad) and translation (m) are both below this.
          tolerance: 1.0e-4
        blend:
          # Blend the nearer sweep towards the other sweep of the interval (both moved to t): closer to the
          # real sweep at t than either neighbour (src/model/blend.rs). false: the nearer sweep alone.
          enabled: true
          # Largest distance (m) to the other sweep's point that is still the same surface.
          radius: 2.0
        ground_rays:
          # Last, the ground (src/model/ground_rays.rs): each ground point of the synthetic sweep re-cast along
          # its own ray onto the ground the two sweeps of the interval show at t, so the ground rings sit where
          # the sensor draws them at t. Replay ×2, rigid: KITTI-360 CD 0.0653 → 0.0580, F 0.808 → 0.852;
          # PandaSet (deskewed clouds: too few rays pass the incidence gate) 0.0779 / 0.902 unchanged.
          enabled: true
          # Ground grid cell (m); each cell's plane is fitted over its 3 × 3 block.
          cell: 0.5
          # A point within this height (m) of its cell's plane is on the ground.
          band: 0.15
          # Largest RMS residual (m) of a plane that is still ground.
          max_residual: 0.05
          # Smallest sine of the ray–ground angle (at grazing incidence a cm of plane error is metres of range).
          min_incidence: 0.1
          # Farthest (m) a re-cast point may land from where ego-motion put it.
          max_shift: 2.0
        render:
          # Scan-pattern rendering (src/model/render.rs): the nearer sweep's own rays from the pose at t, each
          # given the range where it meets the moved sweep. Off: on the replay protocol it loses on PandaSet
          # (×2 CD 0.0864 / F 0.894 against 0.0780 / 0.901) and is even on KITTI-360 (0.0659 / 0.813 against
          # 0.0653 / 0.808).
          enabled: false

      neurogauss:
        # Latent width W of the 4D field and the head (the paper's 128 costs ~15× more).
        width: 32
        # Hidden W→W layers of the field (NeuralPCI: 5).
        field_layers: 2
        # Hidden W→W layers of the head (NeuralPCI: 1).
        head_layers: 1
        # Gaussians M.
        gaussians: 16
        # Gaussian feature width F.
        feature_dim: 16
        # Width of the deformation graph's convolutions.
        deform_width: 32
        # Attention width of the latent–geometric fusion.
        attention_dim: 16
        # EM iterations of the Gaussian clustering (run once: a warm start keeps the Gaussians).
        cluster_iterations: 3
        fit:
          # Adam steps per window.
          iterations: 3
          # Adam learning rate.
          lr: 0.003
          # Continue from the previous window's network and optimiser state.
          warm_start: true
          # Fitting subsample per sweep.
          fit_points: 1024
          # The blend moves a point towards the weighted mean of its 3 nearest points of the other sweep (as
          # default.yaml, quality.yaml): PandaSet ×2 CD 0.0691 / F 0.921 against 0.0696 / 0.918 with the nearest
          # alone (1); one k-d tree search per point that stops at the nearest when it is within 3 cm keeps it
          # within the real-time window (bench: 0 of 37 windows skipped at 10 Hz in 4 of 5 runs, 1 in the
          # slowest).
          blend_neighbors: 3
          # The nearer sweep warped to t and blended towards the other sweep of the interval as registered
          # (ego-motion first: through that sweep's own k-d tree, no second prediction). Replay PandaSet ×2:
          # CD 0.0745 / F 0.902 / above ground 0.0758 (0.0728 before the midpoint tie rule) against 0.0811 / 0.881 /
          # 0.0793 with `nearest`; `bench`
          # fit 58.0 ms + prediction 40.9 ms per window, 0 of 37 windows skipped at 10 Hz.
          assembly: blended
          # One network evaluation per voxel of this edge (m) at full resolution.
          predict_voxel: 0.6
          # Ego-motion first (src/model/fit.rs): the window registered (each sweep pair once), the network fitted
          # to what is left in the first sweep's frame, and a residual under residual_gate (m) zeroed: on the
          # replay protocol (×2) PandaSet CD 0.1293 → 0.1130, F 0.660 → 0.845; KITTI-360 0.1117 → 0.0714,
          # F 0.671 → 0.798 (every point's residual). Fitted on every point, the residual of 3 iterations on 1024
          # points is mostly noise; on the moving points only (below) it helps.
          ego_motion:
            # Register the window and fit only the residual.
            enabled: true
            # Residuals shorter than this (m) are zeroed: the point stays where ego-motion puts it.
            residual_gate: 0.3
            # The residual is fitted on, and applied to, only the points that moved (src/model/moving_points.rs):
            # after registration, farther than threshold (m) from every point of the neighbouring sweeps.
            # Replay ×2 (CD / F / CD above ground): PandaSet 0.1130 / 0.845 / 0.1212 → 0.0811 / 0.881 / 0.0793,
            # KITTI-360 0.0714 / 0.798 / 0.0751 → 0.0688 / 0.801 / 0.0719 (thresholds 0.5 and 1.0 m: KITTI-360
            # above ground 0.1208 and 0.0847). At 5 Hz input 2 m is 10 m/s; a 10 Hz input flags half the speeds less.
            moving_points:
              # Fit the residual on the moving points only.
              enabled: true
              # Voxel (m) the sweeps are compared in. 0.6 (not 0.3): a static surface's representatives stay within
              # √3 × 0.6 ≈ 1 m of the neighbour's, half the threshold, and the test is a quarter of the work.
              # Replay (CD, realtime): PandaSet ×2 0.0698 → 0.0696, ×3 0.0906 → 0.0899, KITTI-360 ×2 0.0558 and
              # Ouster ×3 0.7603 → 0.7601 (0.9 m: Ouster above ground 0.503 → 0.577).
              voxel: 0.6
              # Distance (m) to the neighbouring sweeps beyond which a voxel moved.
              threshold: 2.0
              # ... or this share of its range, whichever is larger (the sparse far field).
              range_share: 0.02
            # The ground points of the blended sweep re-cast along their own rays (src/model/ground_rays.rs).
            # Replay ×2: KITTI-360 CD 0.0658 → 0.0585, F 0.808 → 0.852; PandaSet unchanged (0.0728 / 0.902).
            ground_rays:
              # Re-cast the ground.
              enabled: true
              # Ground grid cell (m); each cell's plane is fitted over its 3 × 3 block.
              cell: 0.5
              # A point within this height (m) of its cell's plane is on the ground.
              band: 0.15
              # Largest RMS residual (m) of a plane that is still ground.
              max_residual: 0.05
              # Smallest sine of the ray–ground angle.
              min_incidence: 0.1
              # Farthest (m) a re-cast point may land from where ego-motion put it.
              max_shift: 2.0
            # Last, the objects that moved, one horizontal shift each (src/model/object_motion.rs). Replay ×2
            # (CD / F / CD above ground): PandaSet 0.0745 / 0.902 / 0.0758 → 0.0699 / 0.914 / 0.0675, KITTI-360
            # 0.0557 / 0.852 / 0.0596 → 0.0558 / 0.852 / 0.0598; demo 0.0326 / 0.1231 (rigid's) → 0.0316 / 0.1188.
            objects:
              # Move whole objects.
              enabled: true
              # Voxel edge (m) objects are grouped in (touching voxels above the ground are one object).
              voxel: 0.5
              # A voxel farther than this (m) from the other sweep changed (its object is registered).
              changed: 0.3
              # Widest horizontal extent (m) of an object; wider groups are structure.
              max_extent: 12.0
              # Shortest shift (m) between the two sweeps that is applied.
              min_shift: 0.1
              # Longest shift (m) between the two sweeps.
              max_shift: 5.0
              # Keep a shift when it brings the object's mean squared distance to this share.
              accept_ratio: 0.6
              # Drop a shift when the sweep on the nearer one's far side shows the object standing where it is
              # rather than where constant velocity puts it (a parked car whose ring samples changed is not
              # moved). Replay PandaSet ×2: CD / F / above ground 0.0691 / 0.921 / 0.0669 → 0.0690 / 0.923 /
              # 0.0668 (measured with a stricter first rule; see README).
              confirm: true
              # Around the candidates that found no shift, register the other sweep's objects back and take
              # their shift reversed (a car that shows only its side in the other sweep). Replay PandaSet ×2
              # 0.0690 / 0.923 / 0.0668 → 0.0667 / 0.929 / 0.0632, ×3 0.0896 / 0.907 → 0.0872 / 0.911;
              # KITTI-360 and Ouster unchanged.
              both_ways: true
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
    # points_in history depth (best effort, keep last): shallow, the newest sweep matters.
    input_qos_depth: 2
    # points_out history depth (keep last): bounds what a reliable writer holds for a slow reader.
    output_qos_depth: 4
    # points_out reliability. best_effort (sensor-data QoS, as LiDAR drivers publish): the writer keeps only
    # output_qos_depth clouds. A reliable rustdds writer holds every cloud until all readers acknowledge it and
    # frees acknowledged ones only every 6 s (README, "Memory"); subscribe with best-effort QoS (RViz: Best Effort).
    output_reliability: best_effort
    # Sweeps queued for the worker; the oldest are dropped beyond this.
    queue_depth: 4
    # Period of /diagnostics (s, node clock).
    diagnostics_period_s: 1.0
    # Fixed frame (e.g. odom) in which /tf and /tf_static give the sensor frame's pose (the clouds' frame_id,
    # through any chain of transforms): ego-motion from odometry instead of registering the sweeps. "": register.
    odom_frame: ""
