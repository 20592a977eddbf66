"""Planes from a real RGB-D sequence: one call per method, scored against the input depth.

The ``semstruct planes`` tool and the chapters' real-scene sections share this code:

* :func:`load_scene` reads a scene folder (any layout of
  :func:`~semstruct.data.formats.rgbd_scene.read_rgbd_scene`), picks frames by a
  ``START:STOP:STEP`` slice and loads them at a working resolution;
* :func:`run_method` runs one method on those frames and returns a plane-labelled mesh
  (:class:`PlaneMesh`):

  - ``planarnerf-ss`` — PlanarNeRF-SS (Ch. 3, needs no labels): the online loop with the
    lightweight fitter and the memory bank, marching cubes over the field, culled to the
    frames (§3.3–3.4); with ``track`` the poses after the first are tracked (§3.2);
  - ``tsdf-ransac`` — the depth fused into a TSDF (:func:`~semstruct.geometry.plane_voxels.fuse_tsdf`),
    meshed by marching cubes, and its oriented vertices split by sequential RANSAC
    (Eqs. (7.5)–(7.6), PlanarRecon's Seq-RANSAC baseline);
  - ``peac`` — PEAC planes of every frame's depth, merged across frames by PlanarRecon's
    heuristic tracker (the "ESTDepth + PEAC" row of Table 2.1 with measured depth), shown
    on the fused TSDF mesh: each mesh vertex takes the label of the nearest merged plane
    point within 1.5 voxels;

* :func:`depth_agreement` scores a mesh against the fused depth points (Acc, Comp, Prec,
  Recall, F-score at ``threshold``, 2 cm down-sampling, as NeuralRecon's ``eval_mesh``)
  and reports the planar share (vertices on a plane) and the plane count;
* :func:`plane_table` lists each plane's ``(n, d)`` (least squares on its vertices,
  Eq. (7.6)), area and vertex count.

``uniplane`` and ``planarrecon`` run Chapter 2's saved networks (trained on synthetic
procedural rooms; the mesh's ``note`` says so) on fragments of 9 consecutive frames at
Chapter 2's image size and voxel grid, and their planes are shown on the fused TSDF mesh
like PEAC's. ``ominiplane`` runs the query network §7.1 saved (also trained on synthetic
rooms only) on the cloud of the chosen frames built as the chapter builds its clouds
(:func:`ominiplane_cloud`), and its planes are shown on the fused TSDF mesh.
:func:`learned_weights` names a missing weights file and how to make it.

Where a scene folder comes with PlanarRecon's ground truth (``annotation/planes.npy`` and
``plane_points.npy``, :func:`find_planarrecon_annotation`), :func:`annotation_metrics` scores
a mesh's plane labels by PlanarRecon's protocol (VOI, RI, SC; each GT vertex takes the label
of its nearest predicted vertex).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from semstruct.chapters.ch3_planarnerf import Ch3PlanarnerfParams, online_settings, tracking_settings
from semstruct.chapters.plane_methods import GEOMETRIC_METHODS, LEARNED_WEIGHTS, METHODS
from semstruct.data.formats.rgbd_scene import FORMATS, read_rgbd_scene, scene_views
from semstruct.geometry.camera import backproject
from semstruct.geometry.peac import peac_planes
from semstruct.geometry.plane_voxels import fuse_tsdf
from semstruct.geometry.planes import planes_from_labels
from semstruct.geometry.ransac import PLANARRECON_NORMAL_THRESHOLD_DEG, sequential_ransac
from semstruct.metrics.geometry import geometry_metrics
from semstruct.types.plane_set import PlaneSet, project_points
from semstruct.types.room_views import RoomViews

__all__ = [
    "METHODS", "GEOMETRIC_METHODS", "LEARNED_WEIGHTS", "RealSceneSettings", "RealScene", "PlaneMesh",
    "parse_frames", "load_scene", "learned_weights", "run_method", "depth_agreement", "plane_table", "fused_depth_points",
    "run_real_scene", "NO_ANNOTATION_NOTE", "ANNOTATION_NOTE", "segmentation_note", "find_planarrecon_annotation",
    "annotation_metrics", "ominiplane_cloud",
]

NO_ANNOTATION_NOTE = (
    "Real scenes carry no plane annotation, so only the agreement with the input depth is reported "
    "(no VOI/RI/SC: those need GT plane labels)."
)

ANNOTATION_NOTE = (
    "VOI/RI/SC are reported for the scenes with PlanarRecon ground truth ({with_gt}), by PlanarRecon's protocol: "
    "each GT plane vertex takes the label of its nearest predicted mesh vertex, label 0 an ordinary cluster; "
    "scenes without it ({without}) get none."
)



@dataclass(frozen=True)
class RealSceneSettings:
    """How a real scene is loaded, reconstructed and scored.

    Attributes
    ----------
    width : int
        working image width (pixels); height keeps the aspect.
    max_depth : float
        depth readings beyond this (m) are dropped (Kinect noise grows with z²).
    voxel_size : float
        TSDF voxel (m) of ``tsdf-ransac`` / ``peac`` and of the PEAC merge.
    ransac_threshold : float
        inlier distance (m) of sequential RANSAC; PlanarRecon's 0.25 m merges a kitchen's
        counters and cabinet fronts, so the tool defaults to 5 cm.
    ransac_min_inliers : int
        smallest RANSAC plane (mesh vertices).
    threshold : float
        F-score distance (m), 5 cm as NeuralRecon/PlanarRecon.
    down_sample : float
        voxel (m) both clouds are down-sampled to before scoring (2 cm as the peers).
    planarnerf : Ch3PlanarnerfParams
        Chapter 3's parameters of the PlanarNeRF-SS run (its schema defaults: the default profile).
    seed : int
        seed of RANSAC and PlanarNeRF.
    """

    width: int = 160
    max_depth: float = 4.0
    voxel_size: float = 0.04
    ransac_threshold: float = 0.05
    ransac_min_inliers: int = 100
    threshold: float = 0.05
    down_sample: float = 0.02
    planarnerf: Ch3PlanarnerfParams = field(default_factory=Ch3PlanarnerfParams)
    seed: int = 0


@dataclass(frozen=True)
class RealScene:
    """Frames of a real scene ready for the methods.

    Attributes
    ----------
    folder : Path
        the scene folder.
    format : str
        its layout (one of :data:`~semstruct.data.formats.rgbd_scene.FORMATS`).
    frame_ids : list[int]
        the scene's ids of the F chosen frames.
    views : RoomViews
        the F frames at the working resolution, with the scene's (GT) poses.
    """

    folder: Path
    format: str
    frame_ids: list[int]
    views: RoomViews


@dataclass
class PlaneMesh:
    """A method's plane-labelled mesh of a real scene.

    Attributes
    ----------
    method : str
        one of :data:`METHODS`.
    vertices : np.ndarray
        (V, 3) float64 world points.
    faces : np.ndarray
        (F, 3) int64.
    labels : np.ndarray
        (V,) int64 plane ids, 0 = non-planar, 1..K.
    seconds : float
        wall time of the method.
    poses : np.ndarray or None
        (F, 4, 4) poses the method estimated (``planarnerf-ss`` with tracking), else None.
    note : str
        what the reader of the output should know (e.g. trained on synthetic rooms).
    """

    method: str
    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    seconds: float
    poses: np.ndarray | None = None
    note: str = ""


def parse_frames(text: str | None, n: int) -> range:
    """Frame indices of a ``START:STOP:STEP`` slice (each part optional) over ``n`` frames.

    Parameters
    ----------
    text : str or None
        e.g. ``"0:150:5"``, ``"::2"``, ``"10:"``; None = all frames.
    n : int
        frames the scene has.

    Returns
    -------
    range
        non-empty indices into the scene's frame list.

    Raises
    ------
    ValueError
        naming the slice, if it is not integers, the step is not positive, START or STOP
        lies beyond the ``n`` frames, or no frame is left.
    """
    if text is None:
        text = ":"
    parts = text.split(":")
    if len(parts) > 3:
        raise ValueError(f"--frames {text!r}: expected START:STOP:STEP")
    try:
        values = [int(p) if p.strip() else None for p in parts] + [None] * (3 - len(parts))
    except ValueError:
        raise ValueError(f"--frames {text!r}: START, STOP and STEP must be integers") from None
    start, stop, step = values
    start, stop, step = 0 if start is None else start, n if stop is None else stop, 1 if step is None else step
    if step < 1:
        raise ValueError(f"--frames {text!r}: STEP must be a positive integer")
    if not 0 <= start < n or not start < stop <= n:
        raise ValueError(f"--frames {text!r}: out of range, the scene has {n} frames (allowed 0 <= START < STOP <= {n})")
    return range(start, stop, step)


def load_scene(folder: str | Path, format: str = "auto", frames: str | None = None, *, settings: RealSceneSettings | None = None) -> RealScene:
    """Read a scene folder and load the chosen frames at the working resolution.

    Parameters
    ----------
    folder : str or Path
        the scene folder.
    format : str
        ``"auto"`` or one of :data:`~semstruct.data.formats.rgbd_scene.FORMATS`.
    frames : str, optional
        ``START:STOP:STEP`` over the scene's frames (:func:`parse_frames`).
    settings : RealSceneSettings, optional
        working width and depth cut.

    Returns
    -------
    RealScene
    """
    from semstruct.data.formats.rgbd_scene import detect_format

    settings = settings or RealSceneSettings()
    layout = detect_format(folder) if format == "auto" else format
    if layout not in FORMATS:
        raise ValueError(f"--format {format!r}: allowed auto, {', '.join(FORMATS)}")
    scene = read_rgbd_scene(folder, layout)
    chosen = [scene.frame_ids[i] for i in parse_frames(frames, len(scene.frame_ids))]
    views = scene_views(scene, chosen, width=settings.width, max_depth=settings.max_depth)
    return RealScene(Path(folder), layout, chosen, views)


def learned_weights(method: str, root: str | Path = ".") -> Path:
    """The trained weights of a learned method, checked to exist.

    Parameters
    ----------
    method : str
        a key of :data:`LEARNED_WEIGHTS`.
    root : str or Path
        the repository root the chapters wrote their outputs under.

    Returns
    -------
    Path
        the weights file.

    Raises
    ------
    FileNotFoundError
        naming the file and the command that makes it (or that none does yet).
    """
    relative, command = LEARNED_WEIGHTS[method]
    path = Path(root) / relative
    if not path.is_file():
        if command is None:
            raise FileNotFoundError(f"{method} needs the network trained on synthetic rooms at {path}, and no stage saves it yet")
        raise FileNotFoundError(f"{method} needs the network trained on synthetic rooms at {path}; make it with `{command}`")
    return path


def fused_depth_points(views: RoomViews) -> np.ndarray:
    """(P, 3) world points of every valid depth pixel of every frame (the reference surface)."""
    return np.concatenate([backproject(f.depth.astype(np.float64), views.K, p)[0] for f, p in zip(views.frames, views.poses)])


def _box(views: RoomViews, margin: float) -> np.ndarray:
    points = fused_depth_points(views)
    if len(points) == 0:
        raise ValueError("the chosen frames hold no valid depth")
    return np.stack([points.min(0) - margin, points.max(0) + margin])


def _tsdf_mesh(views: RoomViews, voxel_size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Marching-cubes mesh ``(vertices, faces, normals)`` of the frames' depth fused into one TSDF."""
    from semstruct.methods.uniplane.baselines import fragment_mesh

    box = _box(views, 3 * voxel_size)
    dims = np.ceil((box[1] - box[0]) / voxel_size).astype(np.int64) + 1
    depths = [f.depth for f in views.frames]
    tsdf, weight = fuse_tsdf(depths, views.K, views.poses, box[0], dims, voxel_size)
    return fragment_mesh(tsdf, box[0], voxel_size)


def _tsdf_ransac(views: RoomViews, settings: RealSceneSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    verts, faces, normals = _tsdf_mesh(views, settings.voxel_size)
    labels = np.zeros(len(verts), np.int64)
    if len(verts) >= settings.ransac_min_inliers:
        _, labels = sequential_ransac(
            verts, settings.seed, threshold=settings.ransac_threshold, min_inliers=settings.ransac_min_inliers,
            normals=normals, normal_threshold_deg=PLANARRECON_NORMAL_THRESHOLD_DEG,
        )
    return verts, faces, labels


def _peac(views: RoomViews, settings: RealSceneSettings, progress: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from semstruct.core.progress import tqdm

    from semstruct.methods.planarrecon.tracking import heuristic_track

    per_frame = []
    for frame, pose in tqdm(list(zip(views.frames, views.poses)), desc="PEAC", unit="frame", disable=not progress):
        depth = frame.depth.astype(np.float64)
        planes, labels = peac_planes(depth, views.K, pose)
        points, pix = backproject(np.where(labels > 0, depth, 0.0), views.K, pose)
        per_frame.append(PlaneSet(planes, points, labels.reshape(-1)[pix], settings.voxel_size))
    merged = heuristic_track(per_frame, voxel_size=settings.voxel_size)
    verts, faces, _ = _tsdf_mesh(views, settings.voxel_size)
    labels = np.zeros(len(verts), np.int64)
    planar = merged.labels > 0
    if planar.any() and len(verts):
        dist, nearest = cKDTree(merged.points[planar]).query(verts)
        labels = np.where(dist <= 1.5 * settings.voxel_size, merged.labels[planar][nearest], 0)
    return verts, faces, _compact(labels)


def _compact(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 1..K in order of first use (0 stays 0)."""
    ids = np.unique(labels[labels > 0])
    lookup = np.zeros(int(labels.max(initial=0)) + 1, np.int64)
    lookup[ids] = np.arange(1, len(ids) + 1)
    return lookup[labels]


def _planarnerf(views: RoomViews, settings: RealSceneSettings, track: bool, progress: bool):
    from semstruct.methods.planarnerf.mesh import cull_to_views, extract_mesh
    from semstruct.methods.planarnerf.online import run_online

    params = settings.planarnerf
    online = replace(online_settings(params), seed=settings.seed, tracking=tracking_settings(params) if track else None)
    result = run_online(views, online, bounds=_box(views, 0.1), progress=progress)
    verts, faces, labels = extract_mesh(result.field, result.bounds, params.mesh_resolution)
    depths = np.stack([f.depth for f in views.frames])
    verts, faces, labels = cull_to_views(verts, faces, labels, views.K, result.poses, depths, margin=params.trunc)
    return verts, faces, _compact(labels), (result.poses if track else None)


SYNTHETIC_NOTE = (
    "{method}: the network was trained by Chapter 2 on synthetic procedural rooms ({path}); "
    "on a real capture it runs out of its training domain"
)


def _ch2_fragments(views: RoomViews, params: dict, per_fragment: int = 9) -> list:
    """The frames cut into fragments of ``per_fragment`` consecutive keyframes at Chapter 2's image size and voxel grid.

    Each fragment's grid is the box of its frustums up to 3 m (PlanarRecon's
    ``compute_global_volume``); TSDF and occupancy come from the measured depth; plane
    labels are unknown (zeros).
    """
    from semstruct.data.formats.rgbd_scene import resize_views
    from semstruct.geometry.plane_voxels import frustum_volume, occupancy
    from semstruct.types.fragments import Fragment

    small = resize_views(views, int(params["width"]))
    voxel = float(params["voxel_size"])
    h, w = small.frames[0].depth.shape
    fragments = []
    for fid, start in enumerate(range(0, len(small.frames), per_fragment)):
        idx = np.arange(start, min(start + per_fragment, len(small.frames)))
        poses = small.poses[idx]
        depths = np.stack([np.where(small.frames[i].depth <= 3.0, small.frames[i].depth, 0.0) for i in idx]).astype(np.float32)
        origin, dims = frustum_volume(small.K, poses, w, h, voxel_size=voxel, max_depth=3.0)
        tsdf, weight = fuse_tsdf(list(depths), small.K, poses, origin, dims, voxel, trunc_voxels=2.0)
        fragments.append(Fragment(
            scene=0, fragment_id=fid, frame_ids=idx, K=small.K, poses=poses,
            colors=np.stack([small.frames[i].color for i in idx]), depths=depths, plane_ids=np.zeros(depths.shape, np.int32),
            origin=origin, voxel_size=voxel, tsdf=tsdf, weight=weight, occupancy=occupancy(tsdf, weight),
            labels=np.zeros(tsdf.shape, np.int64),
        ))
    return fragments


def _learned(method: str, views: RoomViews, settings: RealSceneSettings, root: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """UniPlane (query tracking) or PlanarRecon (mean-shift + heuristic tracking) with Chapter 2's saved networks,
    their planes shown on the fused TSDF mesh of the input (nearest plane point within 1.5 Chapter 2 voxels)."""
    import json

    from semstruct.methods.uniplane.artifacts import load_uniplane_net
    from semstruct.methods.uniplane.baselines import planarrecon_planes
    from semstruct.methods.uniplane.tracking import predict_fragment, query_track

    path = learned_weights(method, root)
    run_file = path.parent.parent / "run.json"
    if not run_file.is_file():
        raise FileNotFoundError(f"{run_file}: missing, the parameters Chapter 2 trained {path.name} with (run `dvc repro ch2_uniplane`)")
    params = json.loads(run_file.read_text())["params"]
    net = load_uniplane_net(path)
    fragments = _ch2_fragments(views, params)
    thresholds = {k: params[k] for k in ("occupancy_threshold", "class_threshold", "mask_threshold")}
    if method == "uniplane":
        planes = query_track(net, fragments, **thresholds, plane_params=params["plane_params"])
    else:
        preds = [predict_fragment(net, f, **thresholds) for f in fragments]
        planes = planarrecon_planes([(p.centers, p.normals, p.offsets, p.plane_centers) for p in preds], voxel_size=float(params["voxel_size"]))
    verts, faces, _ = _tsdf_mesh(views, settings.voxel_size)
    labels = np.zeros(len(verts), np.int64)
    planar = planes.labels > 0
    if planar.any() and len(verts):
        dist, nearest = cKDTree(planes.points[planar]).query(verts)
        labels = np.where(dist <= 1.5 * float(params["voxel_size"]), planes.labels[planar][nearest], 0)
    return verts, faces, _compact(labels)


OMINIPLANE_NOTE = (
    "ominiplane: the query network was trained by §7.1 on synthetic procedural rooms ({path}: {trained_on}); "
    "on a real capture it runs out of its training domain, and its semantic input s_v is the 'no label' class 0 "
    "(the chapter's oracle material labels do not exist for a real scene)"
)


def ominiplane_cloud(views: RoomViews, pixel_stride: int, max_points: int, rng: np.random.Generator):
    """Eq. (7.2) on real frames: the chapter's per-frame vertex features (Eq. 7.1), aggregated and thinned to ``max_points``.

    Each frame goes through :func:`~semstruct.data.synth.geometric_prior.observe` with its
    measured depth in place of the prior's (normals estimated from that depth, every
    ``pixel_stride``-th pixel), as §7.1 builds its clouds; a real scene has no semantic
    labels, so every point gets class 0, and no plane ids (zeros).

    Returns
    -------
    PointCloud
        at most ``max_points`` points in the world frame.
    """
    from semstruct.data.synth.geometric_prior import observe
    from semstruct.types.point_cloud import aggregate

    clouds = []
    for i, (frame, pose) in enumerate(zip(views.frames, views.poses)):
        depth = frame.depth.astype(np.float64)
        blank = np.zeros(depth.shape, np.int64)
        clouds.append(observe(depth, views.K, pose, blank, blank, frame_index=i, stride=pixel_stride))
    cloud = aggregate(clouds, max_points, rng)
    if len(cloud) == 0:
        raise ValueError("the chosen frames give no point with a usable normal")
    return cloud


def _ominiplane(views: RoomViews, settings: RealSceneSettings, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """§7.1's saved query network and detection-guided RANSAC on the frames' cloud, its planes on the fused TSDF mesh.

    A mesh vertex takes the plane of its nearest cloud point when that point lies within
    3 voxels and the vertex within ``max(ε, voxel)`` of that point's plane (ε: the saved
    RANSAC threshold of Eq. (7.5)).
    """
    from semstruct.methods.ominiplane.artifacts import load_query_net
    from semstruct.methods.ominiplane.model import ominiplane_predict

    if not path.is_file():
        raise FileNotFoundError(f"ominiplane needs the network trained on synthetic rooms at {path}; make it with `dvc repro ch7_omniplane`")
    saved = load_query_net(path)
    rng = np.random.default_rng(settings.seed)
    cloud = ominiplane_cloud(views, saved.pixel_stride, saved.max_points, rng)
    planes, point_labels = ominiplane_predict(saved.net, cloud, saved.n_semantic, rng, saved.ransac, use_normals=saved.use_normals)
    verts, faces, _ = _tsdf_mesh(views, settings.voxel_size)
    labels = np.zeros(len(verts), np.int64)
    if len(planes) and len(verts):
        dist, nearest = cKDTree(cloud.points).query(verts)
        near = point_labels[nearest]
        plane = planes[np.maximum(near, 1) - 1]
        off = np.abs(np.sum(verts * plane[:, :3], axis=1) - plane[:, 3])
        ok = (near > 0) & (dist <= 3 * settings.voxel_size) & (off <= max(saved.ransac.threshold, settings.voxel_size))
        labels = np.where(ok, near, 0)
    note = OMINIPLANE_NOTE.format(path=path, trained_on=saved.trained_on)
    return verts, faces, _compact(labels), note


def run_method(
    method: str, scene: RealScene, settings: RealSceneSettings | None = None, *, track: bool = False, progress: bool = False,
    root: str | Path = ".", weights: str | Path | None = None,
) -> PlaneMesh:
    """Planes of a real scene by one method, as a plane-labelled mesh.

    Parameters
    ----------
    method : str
        one of :data:`GEOMETRIC_METHODS` (see the module docstring), ``uniplane`` /
        ``planarrecon`` with Chapter 2's saved networks (:func:`_learned`), or ``ominiplane``
        with §7.1's saved query network (:func:`_ominiplane`).
    scene : RealScene
        frames of :func:`load_scene`.
    settings : RealSceneSettings, optional
    track : bool
        ``planarnerf-ss`` only: track the poses of every frame after the first.
    progress : bool
        a progress bar over frames (PlanarNeRF-SS, PEAC; TSDF fusion takes well under a second per frame).
    root : str or Path
        repository root holding ``reports/ch2_uniplane`` and ``reports/ch7_omniplane`` (learned methods).
    weights : str or Path, optional
        ``ominiplane`` only: the model file to run instead of the one under ``root``
        (the notebook's own output folder).

    Returns
    -------
    PlaneMesh
    """
    settings = settings or RealSceneSettings()
    if method not in METHODS:
        raise ValueError(f"--method {method!r}: allowed {', '.join(METHODS)}")
    if track and method != "planarnerf-ss":
        raise ValueError(f"--track: only planarnerf-ss tracks camera poses, not {method}")
    start = time.perf_counter()
    poses, note = None, ""
    if method == "ominiplane":
        path = Path(weights) if weights is not None else learned_weights(method, root)
        verts, faces, labels, note = _ominiplane(scene.views, settings, path)
    elif method in LEARNED_WEIGHTS:
        verts, faces, labels = _learned(method, scene.views, settings, root)
        note = SYNTHETIC_NOTE.format(method=method, path=learned_weights(method, root))
    elif method == "planarnerf-ss":
        verts, faces, labels, poses = _planarnerf(scene.views, settings, track, progress)
    elif method == "tsdf-ransac":
        verts, faces, labels = _tsdf_ransac(scene.views, settings)
    else:
        verts, faces, labels = _peac(scene.views, settings, progress)
    return PlaneMesh(method, verts, faces, labels, time.perf_counter() - start, poses, note)


def depth_agreement(mesh: PlaneMesh, scene: RealScene, settings: RealSceneSettings | None = None) -> dict[str, float]:
    """Agreement of a mesh with the scene's fused depth points, planar share and plane count.

    Parameters
    ----------
    mesh : PlaneMesh
    scene : RealScene
        whose frames' depth (at the working resolution, GT poses) is the reference.
    settings : RealSceneSettings, optional
        ``threshold`` and ``down_sample``.

    Returns
    -------
    dict[str, float]
        ``acc, comp, prec, recall, fscore`` (:func:`~semstruct.metrics.geometry.geometry_metrics`),
        ``planar_share`` (vertices with a plane label / all vertices, 0 for an empty mesh),
        ``plane_acc``, ``plane_prec`` (the same for the planar vertices moved onto their
        least-squares planes: how well the planes alone explain the depth),
        ``planes`` (distinct labels > 0), ``frames``, ``seconds`` and ``seconds_per_frame``.
    """
    settings = settings or RealSceneSettings()
    reference = fused_depth_points(scene.views)
    out = geometry_metrics(mesh.vertices, reference, threshold=settings.threshold, down_sample=settings.down_sample)
    planar = mesh.labels > 0
    planes = planes_from_labels(mesh.vertices, mesh.labels) if planar.any() else np.zeros((0, 4))
    snapped = project_points(mesh.vertices[planar], planes[mesh.labels[planar] - 1])
    snapped = snapped[np.isfinite(snapped).all(axis=1)]
    on_planes = geometry_metrics(snapped, reference, threshold=settings.threshold, down_sample=settings.down_sample)
    n_frames = len(scene.views.frames)
    out.update(
        plane_acc=on_planes["acc"],
        plane_prec=on_planes["prec"],
        planar_share=float(np.mean(mesh.labels > 0)) if len(mesh.labels) else 0.0,
        planes=float(len(np.unique(mesh.labels[mesh.labels > 0]))),
        frames=float(n_frames),
        seconds=float(mesh.seconds),
        seconds_per_frame=float(mesh.seconds / n_frames),
    )
    return out


def find_planarrecon_annotation(folder: str | Path) -> Path | None:
    """The folder of PlanarRecon's ground truth for a scene folder, or None when it has none.

    Looked for, in this order: ``folder`` itself (``folder/annotation/planes.npy``), a
    ``planes_9/<name>`` beside it (what :func:`~semstruct.data.synth.plane_fragments.write_fragment_scene`
    writes) and one level up (PlanarRecon's ``scannet/{scans,planes_9}/<name>``).

    Returns
    -------
    Path or None
        the folder holding ``annotation/``.
    """
    folder = Path(folder)
    for candidate in (folder, folder.parent / "planes_9" / folder.name, folder.parent.parent / "planes_9" / folder.name):
        if (candidate / "annotation" / "planes.npy").is_file():
            return candidate
    return None


def annotation_metrics(mesh: PlaneMesh, gt_dir: str | Path) -> dict[str, float]:
    """VOI, RI and SC of a mesh's plane labels against PlanarRecon's ground truth (§2.4.4, PlanarRecon's protocol).

    The GT vertices are the annotation's plane points (plane ``k`` of ``planes.npy`` has
    label ``k + 1``); each takes the label of its nearest vertex of ``mesh`` (no distance
    cut-off, :func:`~semstruct.metrics.segmentation.transfer_labels`), and
    :func:`~semstruct.metrics.segmentation.plane_segmentation_metrics` compares the two
    labelings (label 0 an ordinary cluster). Every GT vertex of the scene counts, also those
    the chosen frames did not see.

    Parameters
    ----------
    mesh : PlaneMesh
        in the world frame of the scene's poses (that of the annotation).
    gt_dir : str or Path
        folder holding ``annotation/`` (:func:`find_planarrecon_annotation`).

    Returns
    -------
    dict[str, float]
        ``voi``, ``ri``, ``sc``, ``gt_planes`` and ``gt_vertices``.

    Raises
    ------
    PlanarReconFormatError
        naming the file when the annotation is missing or malformed.
    ValueError
        when the annotation holds no plane point.
    """
    from semstruct.data.formats.planarrecon_gt import read_planarrecon_annotation
    from semstruct.metrics.segmentation import plane_segmentation_metrics, transfer_labels

    annotation = read_planarrecon_annotation(gt_dir)
    gt_points = np.concatenate([np.zeros((0, 3)), *annotation.points])
    if len(gt_points) == 0:
        raise ValueError(f"{Path(gt_dir) / 'annotation'}: the annotation holds no plane point")
    gt_labels = np.repeat(np.arange(1, len(annotation.points) + 1), [len(p) for p in annotation.points])
    pred = transfer_labels(gt_points, mesh.vertices, mesh.labels.astype(np.int64))
    seg = plane_segmentation_metrics(gt_labels, pred)
    return {**seg, "gt_planes": float(len(annotation.points)), "gt_vertices": float(len(gt_points))}


def segmentation_note(rows: list[dict]) -> str:
    """What a real-scene table says about VOI/RI/SC: for which scenes they are reported and how, or that none are."""
    with_gt = sorted({r["scene"] for r in rows if "voi" in r})
    without = sorted({r["scene"] for r in rows} - set(with_gt))
    if not with_gt:
        return NO_ANNOTATION_NOTE
    return ANNOTATION_NOTE.format(with_gt=", ".join(with_gt), without=", ".join(without) or "none")


def plane_table(mesh: PlaneMesh) -> list[dict]:
    """Per plane: ``id``, unit normal ``n``, offset ``d`` (``n · x = d``, least squares on its vertices), ``area`` (m², faces whose three vertices carry the label) and ``vertices``."""
    planes = planes_from_labels(mesh.vertices, mesh.labels) if len(mesh.vertices) else np.zeros((0, 4))
    corners = mesh.vertices[mesh.faces] if len(mesh.faces) else np.zeros((0, 3, 3))
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    face_labels = mesh.labels[mesh.faces] if len(mesh.faces) else np.zeros((0, 3), np.int64)
    whole = (face_labels == face_labels[:, :1]).all(axis=1)
    rows = []
    for k in range(1, len(planes) + 1):
        count = int(np.sum(mesh.labels == k))
        if count == 0:
            continue
        plane = planes[k - 1]
        rows.append({
            "id": k,
            "n": [float(x) for x in plane[:3]] if np.isfinite(plane).all() else None,
            "d": float(plane[3]) if np.isfinite(plane).all() else None,
            "area": float(areas[whole & (face_labels[:, 0] == k)].sum()),
            "vertices": count,
        })
    return rows


def run_real_scene(
    folder: str | Path, methods: list[str], *, frames: str | None = None, settings: RealSceneSettings | None = None,
    track: bool = False, progress: bool = False, weights: dict[str, str | Path] | None = None,
) -> tuple[RealScene, list[PlaneMesh], list[dict]]:
    """Every method of ``methods`` on one real scene: the chapters' real-scene sections.

    Parameters
    ----------
    folder : str or Path
        the scene folder (any layout).
    methods : list[str]
        names of :data:`METHODS` (learned ones need their weights, see :func:`run_method`).
    frames : str, optional
        ``START:STOP:STEP`` slice of the scene's frames.
    settings : RealSceneSettings, optional
    track : bool
        track the camera in the ``planarnerf-ss`` run.
    progress : bool
        progress bars.
    weights : dict[str, str or Path], optional
        model file per learned method (``{"ominiplane": …}``), instead of the ones under the
        repository root.

    Returns
    -------
    tuple[RealScene, list[PlaneMesh], list[dict]]
        the scene, one mesh per method, and one table row per method (``scene``,
        ``method``, the :func:`depth_agreement` numbers and, where the scene has
        PlanarRecon ground truth, the :func:`annotation_metrics`).
    """
    settings = settings or RealSceneSettings()
    weights = dict(weights or {})
    scene = load_scene(folder, frames=frames, settings=settings)
    gt_dir = find_planarrecon_annotation(folder)
    meshes, rows = [], []
    for method in methods:
        mesh = run_method(method, scene, settings, track=track and method == "planarnerf-ss", progress=progress, weights=weights.get(method))
        meshes.append(mesh)
        seg = {} if gt_dir is None else annotation_metrics(mesh, gt_dir)
        rows.append({"scene": Path(folder).name, "method": method, **depth_agreement(mesh, scene, settings), **seg})
    return scene, meshes, rows
