"""OminiPlane (§7.1): detection queries over a point cloud, then detection-guided RANSAC.

Pipeline (Fig. 7.2): vertex features f_v = {p_v, n_v, s_v} from a geometric prior
(Eq. 7.1) are aggregated over frames into one point cloud (Eq. 7.2); N learnable detection
queries predict one soft mask per plane instance, m_k = σ(W_k · F) (Eq. 7.3); a RANSAC
loop inside each mask finds the inliers I_k of a plane a_k (Eqs. 7.4–7.5) and refits it by
least squares (Eq. 7.6). The output is the plane coefficients and their masks (§7.1.1.5).

The point network is deliberately small (a PointNet-style encoder: per-point MLP, a
max-pooled scene context, fusion) so that it trains on the CPU on the synthetic rooms; the
queries attend to the point features through one transformer decoder layer, as mask-based
detectors do, and W_k is a linear map of each query's embedding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.geometry.planes import canonical_plane, fit_plane_lstsq
from semstruct.geometry.ransac import ransac_plane
from semstruct.nn.training_run import TrainingRun
from semstruct.types.point_cloud import PointCloud


def point_features(cloud: PointCloud, n_semantic: int, *, use_normals: bool = True) -> torch.Tensor:
    """(N, D) network input: centred and scaled positions, normals, n·p, one-hot semantics.

    The plane offset n·p is given explicitly because a plane is the set of points sharing
    (n, n·p); without normals (the ablation) only positions and semantics remain.
    """
    centre = cloud.points.mean(axis=0)
    scale = max(float(np.linalg.norm(cloud.points - centre, axis=1).max()), 1e-6)
    p = (cloud.points - centre) / scale
    parts = [p]
    if use_normals:
        parts += [cloud.normals, np.sum(cloud.normals * p, axis=1, keepdims=True)]
    onehot = np.zeros((len(cloud), n_semantic))
    onehot[np.arange(len(cloud)), np.clip(cloud.semantics, 0, n_semantic - 1)] = 1.0
    parts.append(onehot)
    return torch.as_tensor(np.concatenate(parts, axis=1), dtype=torch.float32)


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


class PlaneQueryNet(nn.Module):
    """Detection queries for plane instance segmentation (Eq. 7.3).

    ``forward(features (N, D))`` returns ``(mask_logits (N, Q), class_logits (Q, 2))`` where
    ``sigmoid(mask_logits[:, k])`` is m_k and class 1 means "a plane", class 0 "no object".
    """

    def __init__(self, in_dim: int, n_queries: int = 16, width: int = 64):
        super().__init__()
        self.point_mlp = _mlp([in_dim, width, width])
        self.fuse = _mlp([2 * width, width, width])
        self.queries = nn.Parameter(torch.randn(n_queries, width) * 0.5)
        self.decoder = nn.TransformerDecoderLayer(
            d_model=width, nhead=4, dim_feedforward=2 * width, dropout=0.0, batch_first=True
        )
        self.mask_embed = _mlp([width, width, width])
        self.class_head = nn.Linear(width, 2)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        local = self.point_mlp(features)
        context = local.max(dim=0).values.expand_as(local)
        F = self.fuse(torch.cat([local, context], dim=1))  # (N, width): the feature matrix F
        q = self.decoder(self.queries[None], F[None])[0]  # (Q, width)
        W = self.mask_embed(q)  # (Q, width): W_k
        return F @ W.T, self.class_head(q)


def _dice(prob: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(Q, G) dice loss between every predicted mask column and every target column."""
    inter = prob.T @ target
    return 1.0 - (2.0 * inter + 1.0) / (prob.sum(0)[:, None] + target.sum(0)[None, :] + 1.0)


def _bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(Q, G) mean binary cross-entropy of every mask column against every target column."""
    pos = nn.functional.softplus(-logits)  # -log σ(x)
    neg = nn.functional.softplus(logits)  # -log(1 - σ(x))
    return (pos.T @ target + neg.T @ (1.0 - target)) / logits.shape[0]


def instance_targets(plane_ids: np.ndarray, min_points: int) -> torch.Tensor:
    """(N, G) binary masks of the GT planes with at least ``min_points`` points."""
    ids, counts = np.unique(plane_ids[plane_ids > 0], return_counts=True)
    ids = ids[counts >= min_points]
    return torch.as_tensor(plane_ids[:, None] == ids[None, :], dtype=torch.float32)


def matching_loss(
    mask_logits: torch.Tensor, class_logits: torch.Tensor, targets: torch.Tensor, *, no_object_weight: float = 0.1
) -> torch.Tensor:
    """Hungarian-matched set loss: class cross-entropy + mask BCE + dice (as Eq. 2.1 of UniPlane).

    Queries are matched to GT planes by the same costs; unmatched queries are trained
    towards "no object" with a down-weighted cross-entropy.
    """
    prob = mask_logits.sigmoid()
    log_class = class_logits.log_softmax(dim=1)
    q = mask_logits.shape[1]
    device = mask_logits.device
    labels = torch.zeros(q, dtype=torch.long, device=device)
    loss_mask = mask_logits.sum() * 0.0
    if targets.shape[1]:
        cost_bce, cost_dice = _bce(mask_logits, targets), _dice(prob, targets)
        cost = cost_bce + cost_dice - log_class[:, 1:2].exp()
        rows, cols = linear_sum_assignment(cost.detach().cpu().numpy())
        rows_t, cols_t = torch.as_tensor(rows, device=device), torch.as_tensor(cols, device=device)
        labels[rows_t] = 1
        loss_mask = (cost_bce[rows_t, cols_t] + cost_dice[rows_t, cols_t]).mean()
    weight = torch.tensor([no_object_weight, 1.0], device=device)
    loss_class = nn.functional.nll_loss(log_class, labels, weight=weight)
    return loss_class + loss_mask


@dataclass(frozen=True, kw_only=True)
class TrainSettings:
    """Optimisation of the query network: epochs over the training clouds, Adam learning rate.

    §7.1's values come from :func:`semstruct.chapters.ch7_omniplane.train_settings`.
    """

    epochs: int
    lr: float
    min_points: int
    n_queries: int
    width: int
    use_normals: bool


def train_query_net(
    clouds: list[PointCloud], n_semantic: int, settings: TrainSettings, seed: int, *, progress: bool = True
) -> tuple[PlaneQueryNet, np.ndarray]:
    """Train :class:`PlaneQueryNet` on GT-labelled clouds, one cloud per step; returns the net and the loss per step."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    in_dim = point_features(clouds[0], n_semantic, use_normals=settings.use_normals).shape[1]
    net = PlaneQueryNet(in_dim, settings.n_queries, settings.width)
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.lr)
    inputs = [point_features(c, n_semantic, use_normals=settings.use_normals) for c in clouds]
    targets = [instance_targets(c.plane_ids, settings.min_points) for c in clouds]
    steps = [int(i) for _ in range(settings.epochs) for i in rng.permutation(len(clouds))]
    run = TrainingRun("query_net", {"settings": settings, "n_semantic": n_semantic, "seed": seed}, (inputs, targets), code=__name__)
    run.track(modules={"net": net}, optimizers={"adam": optimiser})
    status, done, saved = run.restore()
    losses = list(saved) if saved is not None else []
    if status != "finished":
        trained = run.distributed(net)
        device = run.device
        mine = run.share(steps)  # one cloud per process and step
        with run.joined(trained):
            for step in tqdm(range(done + 1, len(mine)), desc="training detection queries", disable=not progress):
                with run.autocast():
                    mask_logits, class_logits = trained(inputs[mine[step]].to(device))
                    loss = matching_loss(mask_logits.float(), class_logits.float(), targets[mine[step]].to(device))
                run.step(loss, optimiser)
                losses.append(loss.item())
                run.checkpoint(step, losses)
        run.finish(len(mine) - 1, losses)
    return net.eval(), np.array(losses)


@torch.no_grad()
def predict_masks(net: PlaneQueryNet, cloud: PointCloud, n_semantic: int, *, use_normals: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(mask_prob (N, Q), plane_prob (Q,))`` of a trained network on one cloud."""
    device = next(net.parameters()).device
    mask_logits, class_logits = net(point_features(cloud, n_semantic, use_normals=use_normals).to(device))
    return mask_logits.sigmoid().cpu().numpy(), class_logits.softmax(dim=1)[:, 1].cpu().numpy()


@dataclass(frozen=True, kw_only=True)
class RansacSettings:
    """Detection-guided RANSAC: inlier threshold ε of Eq. (7.5) and acceptance rules.

    §7.1's values come from :func:`semstruct.chapters.ch7_omniplane.ransac_settings`; only
    ``max_overlap`` (no chapter parameter) has a default.
    """

    threshold: float
    max_iterations: int
    class_thresh: float
    mask_thresh: float
    min_points: int
    max_overlap: float = 0.5


def detection_guided_ransac(
    points: np.ndarray, mask_prob: np.ndarray, plane_prob: np.ndarray, rng: np.random.Generator, settings: RansacSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (7.4)–(7.6): RANSAC inside every detected mask, then least-squares refit.

    Queries are taken by decreasing plane probability; a query's mask (m_k > mask_thresh)
    gives RANSAC its candidate points, the inliers I_k within ε of the RANSAC plane (Eq. 7.5)
    are refit by least squares (Eq. 7.6), and a plane whose inliers are mostly claimed by an
    earlier plane is a duplicate and dropped. Each point keeps the plane whose mask is most
    confident among the planes it is an inlier of.

    Parameters
    ----------
    points : np.ndarray
        (N, 3).
    mask_prob : np.ndarray
        (N, Q) soft masks m_k.
    plane_prob : np.ndarray
        (Q,) probability that each query is a plane.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(planes (K, 4), labels (N,))`` in the ``n·x − d = 0``, ``d ≥ 0`` convention, labels 0 = none.
    """
    n = len(points)
    best = np.zeros(n)
    labels = np.zeros(n, dtype=np.int64)
    planes = []
    for k in np.argsort(-plane_prob):
        if plane_prob[k] < settings.class_thresh:
            break
        candidates = np.flatnonzero(mask_prob[:, k] > settings.mask_thresh)
        if len(candidates) < settings.min_points:
            continue
        plane, inlier = ransac_plane(points[candidates], rng, threshold=settings.threshold, max_iterations=settings.max_iterations)
        members = candidates[inlier]
        if len(members) < settings.min_points:
            continue
        plane = fit_plane_lstsq(points[members])
        members = candidates[np.abs(points[candidates] @ plane[:3] - plane[3]) < settings.threshold]
        if len(members) < settings.min_points or np.mean(labels[members] > 0) > settings.max_overlap:
            continue
        planes.append(canonical_plane(plane[:3], plane[3]))
        take = members[mask_prob[members, k] > best[members]]
        labels[take] = len(planes)
        best[take] = mask_prob[take, k]
    return compact_labels(np.array(planes).reshape(-1, 4), labels, settings.min_points)


def ominiplane_predict(
    net: PlaneQueryNet,
    cloud: PointCloud,
    n_semantic: int,
    rng: np.random.Generator,
    settings: RansacSettings,
    *,
    use_normals: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The whole OminiPlane prediction of one cloud: masks (Eq. 7.3), then detection-guided RANSAC (Eqs. 7.4–7.6)."""
    mask_prob, plane_prob = predict_masks(net, cloud, n_semantic, use_normals=use_normals)
    return detection_guided_ransac(cloud.points, mask_prob, plane_prob, rng, settings)


def compact_labels(planes: np.ndarray, labels: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Drop planes left with fewer than ``min_points`` labelled points and renumber the rest 1..K."""
    counts = np.bincount(labels, minlength=len(planes) + 1)[1:]
    keep = np.flatnonzero(counts >= min_points)
    remap = np.zeros(len(planes) + 1, dtype=np.int64)
    remap[keep + 1] = np.arange(1, len(keep) + 1)
    return planes[keep], remap[labels]
