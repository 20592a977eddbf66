# Parameters of every chapter. `profile` picks a row of `profiles` whose overrides are laid
# over the chapter sections below: smoke (about a minute per chapter, CI), default (the CPU
# reproduction), paper (the dissertation's own settings, for a GPU with real data).
# Change one value for an experiment: dvc exp run -S ch7_wireframes.iou_radius=0.25
profile: default

# Where every training and inference loop runs: device auto | cpu | cuda | cuda:N, precision
# 32 | bf16-mixed | 16-mixed (CUDA), torch threads (auto: the usable cores shared among the
# semstruct jobs running at once; 0: torch's default; or a fixed count), and the least seconds
# between two checkpoints of a running training (reports/<chapter>/checkpoints).
runtime:
  device: auto
  precision: 32
  threads: auto
  checkpoint_every_s: 120

profiles:
  smoke:
    ch2_uniplane:
      n_train_rooms: 3
      n_val_rooms: 2
      max_fragments: 2
      n_queries: 16
      epochs: 2
      seeds: 1
      sweep_depths: 24
      texture_rooms: 1
      texture_steps: 10
      texture_resolution: 32
    ch3_planarnerf:
      n_rooms: 1
      iterations_per_frame: 2
      first_frame_iterations: 5
      tracking_iterations: 5
      rays: 256
      n_samples: 8
      mesh_resolution: 48
      ablation_rooms: 1
      ablation_fragments: 1
      ablation_similarities: [corrected, points_to_plane]
      ablation_tau_dist: [0.1, 0.3]
      ablation_psi: [0.9, 0.999]
      ablation_rays: [256, 512]
      ablation_fitter:
        epsilon: [0.05]
      extra_frames: 8
      extra_width: 48
      extra_height: 36
      progress_steps: 2
    ch4_orientdream:
      n_objects: 16
      n_plain_objects: 16
      n_test_objects: 8
      views_per_object: 8
      unet_channels: [16, 32, 32]
      context_dim: 32
      base_steps: 30
      finetune_steps: 10
      batch_size: 16
      ddim_steps: 5
      n_prompts: 4
      samples_per_prompt: 2
      orientation_samples: 1
      evaluator_epochs: 2
      t3d_prompts: 1
      sds_iterations: 6
      decoupled_iterations: 3
      nerf_steps_per_eval: 2
      t3d_batch: 1
      t3d_samples: 12
      ablation_nerf_steps: [1, 2]
      ablation_schedules: [constant, linear]
      ring_views: 4
      janus_views: 8
      mesh_resolution: 16
    ch5_ea3d:
      scenes: ["leaf:ladybug+mug"]
      view_size: 32
      train_views: 12
      nerf_iterations: 40
      nerf_rays: 512
      segmenter_objects: 12
      segmenter_views: 3
      segmenter_steps: 20
      mask_views: 6
      occupancy_iterations: 30
      occupancy_rays: 256
      occupancy_samples: 12
      dmtet_resolution: 10
      init_iterations: 30
      distill_iterations: 10
      distill_views: 2
      segmentation_resolutions: [16, 32]
      ablation_distill_iterations: 5
      sds_iterations: 4
      clip_objects: 12
      clip_epochs: 1
    ch7_wireframes:
      n_buildings: 6
      severities: [0.5, 1.0]
      property_trials: 4
      smoothness_steps: 5
      sample_spacing: 0.5
      mixed_per_building: 3
      n_raters: 6
      triplets_per_rater: 60
    ch7_omniplane:
      n_train_scenes: 3
      n_test_scenes: 2
      frames_per_scene: 40
      width: 128
      height: 96
      max_points: 2048
      video_keyframes: 10
      epochs: 3
      ablation_queries: [4]
    ch6_cuts:
      n_videos: 6
      test_fraction: 0.4
      takes_per_video: 2
      take_seconds: 24.0
      n_clips: [3, 4]
      width: 0.125
      seeds: 1
      epochs: 1
      batch_size: 8
      curriculum: [1]
      n_raw_takes: 1
  # the chapter sections below as they are; each chapter keeps a row, since its DVC stage
  # depends on profiles.<profile>.<chapter> (its own rows only)
  default:
    ch2_uniplane: {}
    ch3_planarnerf: {}
    ch4_orientdream: {}
    ch5_ea3d: {}
    ch6_cuts: {}
    ch7_omniplane: {}
    ch7_wireframes: {}
  paper:
    runtime:
      precision: bf16-mixed
    ch2_uniplane:
      n_train_rooms: 1201
      n_val_rooms: 100
      max_fragments: 1000
      width: 640
      height: 480
      voxel_size: 0.04
      label_cutoff: 0.36
      alpha: 1.0
      feature_channels: 24
      trunk_width: 64
      embed_dim: 64
      n_queries: 100
      epochs: 50
      lr: 0.001
      seeds: 1
      texture_rooms: 100
      texture_steps: 500
      texture_resolution: 256
      geometry_threshold: 0.05
    ch3_planarnerf:
      n_rooms: 100
      iterations_per_frame: 10
      first_frame_iterations: 500
      tracking_iterations: 10
      tracking_lr: 0.001
      n_samples: 32
      n_planes: 128
      mesh_resolution: 256
      ablation_rooms: 10
      ablation_fragments: 1000
      extra_frames: 2000
      extra_width: 1200
      extra_height: 680
    ch4_orientdream:
      n_objects: 20000
      n_plain_objects: 20000
      n_test_objects: 2000
      views_per_object: 30
      image_size: 64
      unet_channels: [64, 128, 256]
      context_dim: 256
      base_steps: 200000
      finetune_steps: 50000
      batch_size: 64
      lr: 0.0001
      guidance_scale: 7.5
      ddim_steps: 50
      n_prompts: 397
      samples_per_prompt: 10
      orientation_samples: 4
      evaluator_epochs: 30
      t3d_prompts: 64
      sds_iterations: 10000
      sds_guidance: 100.0
      decoupled_iterations: 2500
      decoupled_guidance: 7.5
      t3d_batch: 4
      t3d_samples: 64
      ring_views: 16
      janus_views: 32
      mesh_resolution: 128
    ch5_ea3d:
      scenes: ["leaf:ladybug", "leaf:mouse", "leaf:bird", "leaf:mug", "bunny:hat", "bunny:crown", "pear:stem", "pear:candle",
               "leaf:ladybug+mug", "leaf:mouse+bird"]
      view_size: 256
      train_views: 100
      nerf_iterations: 10000
      nerf_rays: 4096
      segmenter_objects: 4000
      segmenter_views: 16
      segmenter_steps: 20000
      mask_views: 100
      occupancy_iterations: 5000
      occupancy_rays: 4096
      occupancy_samples: 128
      dmtet_resolution: 128
      init_iterations: 1000
      distill_iterations: 5000
      distill_views: 8
      segmentation_resolutions: [32, 64, 128, 256]
      ablation_distill_iterations: 2000
      sds_iterations: 10000
      sds_guidance: 100.0
      clip_objects: 4000
      clip_epochs: 30
    ch7_wireframes:
      n_buildings: 100
      property_trials: 100
      iou_method: mesh
    ch7_omniplane:
      n_train_scenes: 200
      n_test_scenes: 50
      frames_per_scene: 300
      width: 640
      height: 480
      max_points: 50000
      video_keyframes: 60
      n_queries: 100
      query_width: 256
      epochs: 50
      ablation_queries: [25, 50, 100]
    ch6_cuts:
      n_videos: 4000
      test_fraction: 0.2
      fps: 24.0
      size: 112
      actor_scale: 1.0
      width: 1.0
      rgb_input: pixels
      mask_input: labels
      seeds: 1
      lr: 0.1
      optimizer: sgd
      epochs: 50
      batch_size: 32
      projection_dim: 128
      curriculum: [5, 10, 20]
      n_raw_takes: 100
      stride: 3

# Chapter 2 UniPlane (notebooks/ch2_uniplane.ipynb)
ch2_uniplane:
  seed: 0
  n_train_rooms: 24
  n_val_rooms: 12
  max_fragments: 4
  width: 80
  height: 60
  voxel_size: 0.16
  label_cutoff: 0.32
  val_b_shape: l_shaped
  val_b_furniture: 7
  alpha: 0.5
  feature_channels: 16
  trunk_width: 32
  trunk_layers: 3
  embed_dim: 32
  n_queries: 48
  decoder_layers: 2
  epochs: 12
  lr: 0.002
  seeds: 2
  mnasnet_weights: null
  occupancy_threshold: 0.5
  class_threshold: 0.5
  mask_threshold: 0.5
  plane_params: query
  ransac_threshold: 0.25
  sweep_depths: 48
  texture_rooms: 2
  texture_steps: 60
  texture_resolution: 64
  geometry_threshold: 0.08
  real_scenes: []
  real_frames: "::1"
  real_width: 160

# Chapter 3 PlanarNeRF (notebooks/ch3_planarnerf.ipynb); reuses the ch2_uniplane run
ch3_planarnerf:
  seed: 0
  ch2_dir: reports/ch2_uniplane
  n_rooms: 3
  iterations_per_frame: 5
  first_frame_iterations: 20
  rays: 768
  n_samples: 16
  keyframe_every: 5
  lr: 0.01
  trunc: 0.1
  n_planes: 48
  mesh_resolution: 96
  similarity: points_to_plane
  tau_dist: 0.1
  psi: 0.999
  n_min: 1
  epsilon: 0.02
  epsilon_cluster: 1.0
  tau_n: 0.7
  p_hat: 0.3
  block_plane_gradients: true
  tracking: false
  tracking_iterations: 20
  tracking_lr: 0.003
  tracking_rays: 512
  tracking_samples: 16
  ablation_rooms: 3
  ablation_fragments: 1
  ablation_similarities: [raw, corrected, points_to_plane]
  ablation_tau_dist: [0.01, 0.1, 0.2, 0.3, 0.5, 0.7]
  ablation_psi: [0.6, 0.7, 0.8, 0.9, 0.99, 0.999]
  ablation_rays: [256, 512, 768, 1024, 2048, 4096]
  ablation_fitter:
    n_min: [1, 10]
    epsilon: [0.01, 0.05]
    epsilon_cluster: [0.25, 2.0]
    tau_n: [0.5, 0.9]
    p_hat: [0.1, 0.6]
  extra_frames: 40
  extra_width: 96
  extra_height: 72
  progress_steps: 4
  real_scenes: []
  real_frames: "::1"
  real_width: 160

# Chapter 4 OrientDream (notebooks/ch4_orientdream.ipynb)
ch4_orientdream:
  seed: 0
  n_objects: 120
  n_plain_objects: 120
  n_test_objects: 24
  views_per_object: 16
  image_size: 16
  unet_channels: [32, 48, 64]
  context_dim: 64
  unet_heads: 4
  unet_groups: 8
  base_steps: 1000
  finetune_steps: 600
  batch_size: 32
  lr: 0.001
  finetune_lr: 0.001
  p_uncond: 0.1
  prediction: v_prediction
  guidance_scale: 3.0
  ddim_steps: 20
  ddim_eta: 1.0
  n_prompts: 8
  samples_per_prompt: 8
  orientation_samples: 1
  view_elevation: 15.0
  evaluator_epochs: 10
  t3d_prompts: 8
  sds_iterations: 150
  sds_guidance: 20.0
  decoupled_iterations: 40
  nerf_steps_per_eval: 4
  decoupled_guidance: 3.0
  step_start: 1.0
  step_end: 0.25
  t3d_batch: 2
  t3d_lr: 0.01
  t3d_samples: 24
  ablation_nerf_steps: [1, 4]
  ablation_schedules: [constant, linear]
  ring_views: 8
  janus_views: 16
  mesh_resolution: 48

# Chapter 5 EA3D (notebooks/ch5_ea3d.ipynb)
ch5_ea3d:
  seed: 0
  ch4_dir: reports/ch4_orientdream
  sam_checkpoint: null
  sam_model_type: vit_b
  scenes: ["leaf:ladybug", "bunny:hat", "pear:stem", "leaf:ladybug+mug"]
  view_size: 64
  train_views: 32
  nerf_iterations: 300
  nerf_rays: 1024
  depth_threshold: 1.0
  depth_eps: 0.5
  segmenter_objects: 120
  segmenter_views: 6
  segmenter_steps: 400
  prompt: point
  mask_views: 16
  occupancy_iterations: 200
  occupancy_rays: 512
  occupancy_samples: 24
  global_weight: 1.0
  occupancy_threshold: 0.5
  dmtet_resolution: 24
  init_iterations: 200
  distill_iterations: 150
  distill_views: 4
  segmentation_resolutions: [32, 64, 128, 256]
  ablation_distill_iterations: 80
  edit_category: bird
  sds_iterations: 100
  sds_guidance: 20.0
  sds_lr: 0.01
  sds_batch: 2
  sds_samples: 24
  clip_objects: 160
  clip_epochs: 8
  clip_text_dim: 64

# §7.2 Aligning automated metrics with human experts (notebooks/ch7_wireframes.ipynb)
ch7_wireframes:
  seed: 0
  n_buildings: 40
  corruptions: [delete_vertex, split_and_perturb_edges, split_and_drop_pieces, split_edges,
                remove_fraction, add_wrong_edges, duplicate_vertices, move_vertices]
  severities: [0.25, 0.5, 1.0]
  property_trials: 40
  smoothness_steps: 10
  smoothness_step: 0.05
  vert_thresh: 0.5
  edge_thresh: 0.5
  iou_radius: 0.5
  sample_spacing: 0.25
  iou_method: points
  mixed_per_building: 6
  n_raters: 12
  triplets_per_rater: 300
  rater_noise: 0.05
  rater_bias: 0.3
  effort_vertex: 1.0
  effort_edge: 0.5
  effort_split_vertex: 0.1
  effort_duplicate: 0.5
  effort_per_metre: 1.0
  bt_reg: 0.01
  rankings_csv: null
  wireframes_dir: null

# §7.1 OminiPlane (notebooks/ch7_omniplane.ipynb)
ch7_omniplane:
  seed: 0
  n_train_scenes: 32
  n_test_scenes: 24
  frames_per_scene: 80
  width: 160
  height: 120
  pixel_stride: 2
  max_points: 4096
  sparse_views: [2, 5]
  video_keyframes: 20
  prior_strength: 1.0
  depth_noise: 0.0
  n_queries: 24
  query_width: 64
  epochs: 20
  lr: 0.003
  ransac_threshold: 0.04
  ransac_iterations: 200
  class_thresh: 0.5
  mask_thresh: 0.5
  min_plane_points: 30
  iou_thresh: 0.5
  normal_deg: 10.0
  offset_thresh: 0.1
  geometry_threshold: 0.05
  ablation_queries: [8, 48]
  ablation_prior_strength: [0.0, 2.0]
  ablation_no_normals: true
  real_scenes: []
  real_frames: "::1"
  real_width: 160

# Chapter 6 Learning where to cut (notebooks/ch6_cuts.ipynb)
ch6_cuts:
  seed: 0
  n_videos: 108
  takes_per_video: 2
  take_seconds: 30.0
  fps: 16.0
  size: 32
  actor_scale: 1.8
  clip_seconds: [4.0, 10.0]
  n_clips: [4, 6]
  editor_noise: 0.1
  test_fraction: 0.6
  val_fraction: 0.3
  negatives_per_cut: 1.0
  negative_distance_s: 2.0
  soft_per_cut: 1
  flow_method: farneback
  width: 0.25
  stem_pool: true
  rgb_input: differences
  mask_input: differences
  seeds: 2
  workers: 0
  epochs: 6
  patience: 3
  batch_size: 16
  lr: 0.001
  momentum: 0.9
  optimizer: adamw
  temperature: 0.07
  projection_dim: 64
  curriculum: [1, 2, 4]
  n_raw_takes: 6
  peak: 0.9
  valley: 0.1
  n_pairs: 20
  stride: 2
  min_gap_s: 1.0
