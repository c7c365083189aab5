# lidar_upsampler — low-latency parameters (a ROS 2 params file).
#
# For a robot that needs the synthetic sweeps as soon as possible: the newest interval is filled (no extra sweep
# of latency), ICP is coarser and shorter, and the real sweeps are republished so that the output is one uniform
# stream. `lidar_upsampler node --ros-args --params-file config/realtime.yaml`.
/**:
  ros__parameters:
    # ---- engine (src/pipeline/params.rs) -------------------------------------------------------------------
    # Scene model: nearest or rigid (neural models are added as they land). rigid costs a few ms per window.
    model: rigid
    # latest: fill between the newest two sweeps (lowest latency; the model sees no sweep after the interval).
    interval: latest
    # A step between consecutive sweeps longer than this (s) starts a new window.
    max_gap_s: 0.3
    # k − 1 evenly spaced synthetic sweeps between two real ones (1..=100).
    upsample_factor: 2
    # > 0: synthetic sweeps on a fixed clock at this rate (Hz) instead of upsample_factor; 0: off.
    output_rate_hz: 0.0
    # Non-empty: synthetic sweeps at this topic's header stamps (wins over the two above).
    trigger_topic: ""
    # Message type of trigger_topic (for the node).
    trigger_type: sensor_msgs/msg/Image
    # Republish the real sweeps so the output topic is one stream at the raised rate.
    publish_originals: true
    # Do not wait to fill edge intervals (live use).
    fill_edges: false

    # ---- model settings: model_settings.<model>.<setting> (unknown keys are errors) --------------------------
    model_settings:
      rigid:
        icp:
          # Coarser voxels (m): fewer points to register, a few cm less accurate.
          voxel: 0.6
          # Neighbours for a target normal.
          normal_neighbors: 8
          # Final correspondence distance (m); the coarse iterations use three times this.
          max_correspondence: 1.0
          # Iterations at the coarse (3×) correspondence distance first.
          coarse_iterations: 5
          # Fewer iterations: bounded time per window.
          max_iterations: 20
          # Convergence threshold on the update (rad and m).
          tolerance: 1.0e-5
        blend:
          # Blend the nearer sweep towards the other sweep of the interval (both moved to t): closer to the
          # real sweep at t than either neighbour (src/model/blend.rs). false: the nearer sweep alone.
          enabled: true
          # Largest distance (m) to the other sweep's point that is still the same surface.
          radius: 2.0

    # ---- node (src/ros) ------------------------------------------------------------------------------------
    # Reserved for the node's own parameters (QoS depths, reliability, queue, diagnostics); filled in with the
    # node. A real-time setup wants shallow queues here.
