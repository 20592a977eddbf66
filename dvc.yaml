# One stage per chapter notebook, then the report. A chapter stage depends on what its notebook
# runs: its own method packages and chapter module first, then the shared layers and the runner
# (tests/test_dvc_stages.py derives that list from the import graph and checks it), and on its
# own parameters: its section and its row of each profile, and the runtime section. Its
# checkpoints persist across runs (reports/<ch>/checkpoints, keyed by configuration, inputs and
# code), so a rerun loads finished trainings and a killed run resumes. An edit to one method reruns only
# the chapters that use it.
stages:
  ch2_uniplane:
    cmd: semstruct run ch2_uniplane
    deps:
      - notebooks/ch2_uniplane.ipynb
      - src/semstruct/chapters/ch2_uniplane.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/chapters/plane_methods.py
      - src/semstruct/chapters/real_scene_outputs.py
      - src/semstruct/chapters/real_scene_params.py
      - src/semstruct/chapters/real_scenes.py
      - src/semstruct/methods/planarnerf
      - src/semstruct/methods/planarrecon
      - src/semstruct/methods/uniplane
      - src/semstruct/methods/ominiplane
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
    params:
      - profile
      - ch2_uniplane
      - profiles.smoke.ch2_uniplane
      - profiles.default.ch2_uniplane
      - profiles.paper.ch2_uniplane
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch2_uniplane/checkpoints:
          persist: true
          cache: false
      - reports/ch2_uniplane/ch2_uniplane.ipynb
      - reports/ch2_uniplane/ch2_uniplane.html
      - reports/ch2_uniplane/ch2_uniplane.rrd
      - reports/ch2_uniplane/figures
      - reports/ch2_uniplane/tables
      - reports/ch2_uniplane/models
      - reports/ch2_uniplane/scannet
      - reports/ch2_uniplane/claims.json
      - reports/ch2_uniplane/run.json
    metrics:
      - reports/ch2_uniplane/metrics.json
    plots:
      - reports/ch2_uniplane/plots

  ch3_planarnerf:
    cmd: semstruct run ch3_planarnerf
    deps:
      - notebooks/ch3_planarnerf.ipynb
      - src/semstruct/chapters/ch3_planarnerf.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/chapters/plane_methods.py
      - src/semstruct/chapters/real_scene_outputs.py
      - src/semstruct/chapters/real_scene_params.py
      - src/semstruct/chapters/real_scenes.py
      - src/semstruct/methods/planarnerf
      - src/semstruct/methods/planarrecon
      - src/semstruct/methods/uniplane
      - src/semstruct/methods/ominiplane
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
      - reports/ch2_uniplane/run.json
      - reports/ch2_uniplane/models
    params:
      - profile
      - ch3_planarnerf
      - profiles.smoke.ch3_planarnerf
      - profiles.default.ch3_planarnerf
      - profiles.paper.ch3_planarnerf
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch3_planarnerf/checkpoints:
          persist: true
          cache: false
      - reports/ch3_planarnerf/ch3_planarnerf.ipynb
      - reports/ch3_planarnerf/ch3_planarnerf.html
      - reports/ch3_planarnerf/ch3_planarnerf.rrd
      - reports/ch3_planarnerf/figures
      - reports/ch3_planarnerf/tables
      - reports/ch3_planarnerf/scenes
      - reports/ch3_planarnerf/claims.json
      - reports/ch3_planarnerf/run.json
    metrics:
      - reports/ch3_planarnerf/metrics.json
    plots:
      - reports/ch3_planarnerf/plots

  ch4_orientdream:
    cmd: semstruct run ch4_orientdream
    deps:
      - notebooks/ch4_orientdream.ipynb
      - src/semstruct/chapters/ch4_orientdream.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/methods/orientdream
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
    params:
      - profile
      - ch4_orientdream
      - profiles.smoke.ch4_orientdream
      - profiles.default.ch4_orientdream
      - profiles.paper.ch4_orientdream
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch4_orientdream/checkpoints:
          persist: true
          cache: false
      - reports/ch4_orientdream/ch4_orientdream.ipynb
      - reports/ch4_orientdream/ch4_orientdream.html
      - reports/ch4_orientdream/ch4_orientdream.rrd
      - reports/ch4_orientdream/figures
      - reports/ch4_orientdream/tables
      - reports/ch4_orientdream/models
      - reports/ch4_orientdream/objects
      - reports/ch4_orientdream/meshes
      - reports/ch4_orientdream/claims.json
      - reports/ch4_orientdream/run.json
    metrics:
      - reports/ch4_orientdream/metrics.json
    plots:
      - reports/ch4_orientdream/plots

  ch5_ea3d:
    cmd: semstruct run ch5_ea3d
    deps:
      - notebooks/ch5_ea3d.ipynb
      - src/semstruct/chapters/ch5_ea3d.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/methods/ea3d
      - src/semstruct/methods/orientdream
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
      - reports/ch4_orientdream/models
      - reports/ch4_orientdream/run.json
    params:
      - profile
      - ch5_ea3d
      - profiles.smoke.ch5_ea3d
      - profiles.default.ch5_ea3d
      - profiles.paper.ch5_ea3d
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch5_ea3d/checkpoints:
          persist: true
          cache: false
      - reports/ch5_ea3d/ch5_ea3d.ipynb
      - reports/ch5_ea3d/ch5_ea3d.html
      - reports/ch5_ea3d/ch5_ea3d.rrd
      - reports/ch5_ea3d/figures
      - reports/ch5_ea3d/tables
      - reports/ch5_ea3d/models
      - reports/ch5_ea3d/meshes
      - reports/ch5_ea3d/claims.json
      - reports/ch5_ea3d/run.json
    metrics:
      - reports/ch5_ea3d/metrics.json
    plots:
      - reports/ch5_ea3d/plots

  ch7_wireframes:
    cmd: semstruct run ch7_wireframes
    deps:
      - notebooks/ch7_wireframes.ipynb
      - src/semstruct/chapters/ch7_wireframes.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/methods/wireframes
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
    params:
      - profile
      - ch7_wireframes
      - profiles.smoke.ch7_wireframes
      - profiles.default.ch7_wireframes
      - profiles.paper.ch7_wireframes
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch7_wireframes/checkpoints:
          persist: true
          cache: false
      - reports/ch7_wireframes/ch7_wireframes.ipynb
      - reports/ch7_wireframes/ch7_wireframes.html
      - reports/ch7_wireframes/ch7_wireframes.rrd
      - reports/ch7_wireframes/figures
      - reports/ch7_wireframes/tables
      - reports/ch7_wireframes/wireframes
      - reports/ch7_wireframes/claims.json
      - reports/ch7_wireframes/run.json
    metrics:
      - reports/ch7_wireframes/metrics.json
    plots:
      - reports/ch7_wireframes/plots

  ch7_omniplane:
    cmd: semstruct run ch7_omniplane
    deps:
      - notebooks/ch7_omniplane.ipynb
      - src/semstruct/chapters/ch7_omniplane.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/chapters/plane_methods.py
      - src/semstruct/chapters/real_scene_outputs.py
      - src/semstruct/chapters/real_scene_params.py
      - src/semstruct/chapters/real_scenes.py
      - src/semstruct/methods/planarnerf
      - src/semstruct/methods/planarrecon
      - src/semstruct/methods/uniplane
      - src/semstruct/methods/ominiplane
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
    params:
      - profile
      - ch7_omniplane
      - profiles.smoke.ch7_omniplane
      - profiles.default.ch7_omniplane
      - profiles.paper.ch7_omniplane
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch7_omniplane/checkpoints:
          persist: true
          cache: false
      - reports/ch7_omniplane/ch7_omniplane.ipynb
      - reports/ch7_omniplane/ch7_omniplane.html
      - reports/ch7_omniplane/ch7_omniplane.rrd
      - reports/ch7_omniplane/figures
      - reports/ch7_omniplane/tables
      - reports/ch7_omniplane/scannet
      - reports/ch7_omniplane/models
      - reports/ch7_omniplane/claims.json
      - reports/ch7_omniplane/run.json
    metrics:
      - reports/ch7_omniplane/metrics.json
    plots:
      - reports/ch7_omniplane/plots

  ch6_cuts:
    cmd: semstruct run ch6_cuts
    deps:
      - notebooks/ch6_cuts.ipynb
      - src/semstruct/chapters/ch6_cuts.py
      - src/semstruct/chapters/schema.py
      - src/semstruct/chapters/__init__.py
      - src/semstruct/methods/cuts
      - src/semstruct/core
      - src/semstruct/types
      - src/semstruct/geometry
      - src/semstruct/render
      - src/semstruct/data
      - src/semstruct/nn
      - src/semstruct/metrics
      - src/semstruct/stats
      - src/semstruct/viz
      - src/semstruct/__init__.py
      - src/semstruct/config.py
      - src/semstruct/run.py
      - src/semstruct/report/claims.py
      - src/semstruct/report/tables.py
    params:
      - profile
      - ch6_cuts
      - profiles.smoke.ch6_cuts
      - profiles.default.ch6_cuts
      - profiles.paper.ch6_cuts
      - runtime
      - profiles.paper.runtime
    outs:
      - reports/ch6_cuts/checkpoints:
          persist: true
          cache: false
      - reports/ch6_cuts/ch6_cuts.ipynb
      - reports/ch6_cuts/ch6_cuts.html
      - reports/ch6_cuts/ch6_cuts.rrd
      - reports/ch6_cuts/cut_model.pt
      - reports/ch6_cuts/figures
      - reports/ch6_cuts/tables
      - reports/ch6_cuts/videos
      - reports/ch6_cuts/claims.json
      - reports/ch6_cuts/run.json
    metrics:
      - reports/ch6_cuts/metrics.json
    plots:
      - reports/ch6_cuts/plots

  report:
    cmd: semstruct report
    deps:
      - src/semstruct/report
      - src/semstruct/chapters/__init__.py
      - reports/ch2_uniplane/claims.json
      - reports/ch2_uniplane/run.json
      - reports/ch3_planarnerf/claims.json
      - reports/ch3_planarnerf/run.json
      - reports/ch4_orientdream/claims.json
      - reports/ch4_orientdream/run.json
      - reports/ch5_ea3d/claims.json
      - reports/ch5_ea3d/run.json
      - reports/ch7_wireframes/claims.json
      - reports/ch7_wireframes/run.json
      - reports/ch7_omniplane/claims.json
      - reports/ch7_omniplane/run.json
      - reports/ch6_cuts/claims.json
      - reports/ch6_cuts/run.json
    outs:
      - reports/README.md
      - reports/index.html

# Axes and titles of the curves the chapters write under reports/<chapter>/plots/.
plots:
  - reports/ch2_uniplane/plots/training_loss.csv:
      x: epoch
      y: loss
      title: "Chapter 2 training loss of the four networks (Table 2.3)"
  - reports/ch3_planarnerf/plots/samples_ablation.csv:
      x: rays
      y: fscore
      title: "Fig. 3.6 F-score against rays per iteration"
  - reports/ch4_orientdream/plots/diffusion_loss.csv:
      x: step
      y: loss
      title: "Chapter 4 Eq. (4.5) training loss of the base model and every fine-tune"
  - reports/ch5_ea3d/plots/fig5_7_init_convergence.csv:
      x: step
      y: loss
      title: "Fig. 5.7 distillation loss with 3D-mask and sphere initialisation"
  - reports/ch5_ea3d/plots/fig5_6_resolution.csv:
      x: resolution
      y: iou_3d
      title: "Fig. 5.6 3D mask IoU against segmentation resolution"
  - reports/ch7_wireframes/plots/scree.csv:
      x: factor
      y: variance_explained
      title: "§7.2.4 variance explained per SVD factor (Eq. 7.13)"
  - reports/ch7_wireframes/plots/alignment_corrupted.csv:
      template: bar_horizontal
      x: spearman
      y: metric
      title: "§7.2.4 metric-consensus Spearman, corrupted pool"
  - reports/ch7_wireframes/plots/alignment_mixed.csv:
      template: bar_horizontal
      x: spearman
      y: metric
      title: "§7.2.4 metric-consensus Spearman, mixed pool"
  - reports/ch7_omniplane/plots/training_loss.csv:
      x: step
      y: loss
      title: "§7.1 detection-query training loss"
  - reports/ch6_cuts/plots/score_vs_offset_start.csv:
      x: offset
      y: mean
      title: "Fig. 6.6 mean start score against the clip's offset after the cut"
  - reports/ch6_cuts/plots/score_vs_offset_end.csv:
      x: offset
      y: mean
      title: "Fig. 6.6 mean end score against the clip's offset before the cut"
