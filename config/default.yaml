# lidar_upsampler — default parameters (a ROS 2 params file).
#
# Used by the node (`lidar_upsampler node --ros-args --params-file config/default.yaml`) and by the offline
# tools (`lidar_upsampler bag … --config config/default.yaml`, `lidar_upsampler demo --config …`), which read the
# same file. `/**` applies the parameters to the node whatever it is named or namespaced as.
# Balanced: the papers' window interval, 2× the sensor's rate, the rigid ego-motion model.
/**:
  ros__parameters:
    # ---- engine (src/pipeline/params.rs) -------------------------------------------------------------------
    # Scene model fitted to each window of 4 sweeps: nearest (copy the nearest real sweep) or rigid (ICP
    # ego-motion, SE(3) interpolation; exact for a static world). Neural models are added here as they land.
    model: rigid
    # Which interval of the window is filled: middle (between the two middle sweeps; the papers' setting, the
    # model sees context on both sides, one sweep period more latency) or latest (between the newest two).
    interval: middle
    # A step between consecutive sweeps longer than this (s) and than 2.5 recent input periods starts a new
    # window (a dropout, a paused bag).
    max_gap_s: 0.5
    # k: k − 1 evenly spaced synthetic sweeps between two real ones (2 doubles the rate; 1..=100).
    upsample_factor: 2
    # > 0: synthetic sweeps at every multiple of 1/rate that falls between two real sweeps instead (Hz, ≤ 1000);
    # wins over upsample_factor. 0 turns it off.
    output_rate_hz: 0.0
    # Non-empty: one synthetic sweep at the header stamp of every message on this topic (a camera); wins over
    # both of the above. `bag` reads it from the recording (--trigger-topic overrides it).
    trigger_topic: ""
    # Message type of trigger_topic for the node (any type starting with a std_msgs/Header works offline).
    trigger_type: sensor_msgs/msg/Image
    # Trigger stamps kept waiting for their interval (1..=100000); beyond this the oldest is dropped, counted
    # as triggers_overflow in /diagnostics. 300 holds 10 s of a 30 Hz camera.
    trigger_queue_depth: 300
    # A trigger stamp further than this (s) from the newest sweep is refused, counted as triggers_out_of_span
    # (another clock, or no interval the window can fill); 0.001..=86400.
    trigger_span_s: 10.0
    # Also republish the real sweeps on the output, so it is one uniform stream in stamp order.
    # (`bag` ignores this: the originals are in the output bag already.)
    publish_originals: false
    # Also fill the first interval (from the first window) and the last one (at the end of input). Live this
    # delays nothing but the very first output; `bag` and `demo` always fill every interval.
    fill_edges: false

    # ---- model settings: model_settings.<model>.<setting> (every key optional; unknown keys are errors) -----
    model_settings:
      rigid:
        icp:
          # Voxel edge (m) both sweeps are downsampled to before registration.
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
          # Move towards the inverse-square-weighted mean of this many nearest points of the other sweep (1..=4):
          # its surface, not one of its samples. Replay, 1 → 3 (CD / F): PandaSet ×2 0.0762 / 0.907 → 0.0755 /
          # 0.910, ×3 0.0943 / 0.891 → 0.0939 / 0.892; KITTI-360 ×2 0.0557 / 0.852 → 0.0554 / 0.855.
          neighbors: 3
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
          # Scan-pattern rendering of the far field (src/model/render.rs, render_far): each point moved to
          # at least min_range (m) from the sensor is replaced by where its own ray (its direction in its own frame)
          # meets the far field of the moved sweep at t, unless that lies more than max_shift (m) from it. Far out
          # a moved sweep's samples sit between the rays the sensor fires at t; rendered, they lie on them. Replay
          # ×2, F@0.1 m: PandaSet rigid 0.902 → 0.907 (with the 3-neighbour blend 0.906 → 0.910, all of it in
          # the driving intervals), real-time NeuroGauss 0.914 → 0.918 (CD unchanged); KITTI-360 and Ouster
          # unchanged. Rendering every ray (min_range 0, rigid only: rays that meet nothing are dropped) loses on
          # PandaSet (×2 CD 0.0836 / F 0.895 against 0.0763 / 0.902).
          enabled: true
          # Horizontal range (m) from which the rays are rendered (0: every ray, rigid only).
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
