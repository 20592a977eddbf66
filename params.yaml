# Parameters of every chapter. `profile` picks a row of `profiles` whose overrides are laid
# over the chapter sections below: smoke (about a minute per chapter, CI), default (the CPU
# reproduction), paper (the dissertation's own settings, for a GPU with real data).
# Change one value for an experiment: dvc exp run -S ch7_wireframes.iou_radius=0.25
profile: default

profiles:
  smoke:
    ch7_wireframes:
      n_buildings: 6
      severities: [0.5, 1.0]
      property_trials: 4
      smoothness_steps: 5
      sample_spacing: 0.5
      mixed_per_building: 3
      n_raters: 6
      triplets_per_rater: 60
  default: {}
  paper:
    ch7_wireframes:
      n_buildings: 100
      property_trials: 100
      iou_method: mesh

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
