"""Positional encodings of PlanarNeRF (§3.3.1): multi-resolution hash grid and one-blob.

§3.3.1 adopts "hash and one-blob encoding for positional data" from Co-SLAM. Co-SLAM takes
both from tiny-cuda-nn; this module is a pure-torch, CPU-friendly equivalent.

:class:`HashGrid` is the Instant-NGP multi-resolution hash encoding (Müller et al. 2022):
``L`` levels with resolutions growing geometrically from ``base_resolution`` to
``finest_resolution`` by the factor ``b = exp((ln N_max − ln N_min) / (L − 1))`` (the
``per_level_scale`` of Co-SLAM ``model/encodings.py``), a table of ``T = 2**log2_table``
entries of ``F`` features per level, the eight corners of a point's cell looked up by the
spatial hash ``(x·1 ⊕ y·2654435761 ⊕ z·805459861) mod T`` (or directly, when the level's
``(N + 1)³`` vertices fit in ``T``, as tiny-cuda-nn does) and trilinearly interpolated.
Points are normalised to ``[0, 1]³`` by the scene bounds first, as Co-SLAM does before its
tcnn encodings (``model/scene_rep.py`` ``run_network``).

:func:`one_blob` is the one-blob encoding (Müller et al. 2019, "Neural importance
sampling"): each coordinate in ``[0, 1]`` rasterises a Gaussian of standard deviation
``1 / bins`` into ``bins`` equal bins (the Gaussian's mass in each bin). tiny-cuda-nn uses a
quartic kernel as a cheap stand-in for the Gaussian; the encodings agree in shape.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["HashGrid", "one_blob", "normalize_points", "level_resolutions"]

# Instant-NGP's spatial hash primes; the first is 1 so neighbouring x share cache lines.
_PRIMES = (1, 2654435761, 805459861)
# The eight corners of a unit cell, (8, 3), bit d of corner k is its offset along axis d.
_CORNERS = torch.tensor([[(k >> d) & 1 for d in range(3)] for k in range(8)], dtype=torch.long)


def normalize_points(x: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
    """World points ``(..., 3)`` mapped to ``[0, 1]³`` by ``bounds`` ``(2, 3)`` (min row, max row); clamped."""
    lo, hi = bounds[0], bounds[1]
    return ((x - lo) / (hi - lo)).clamp(0.0, 1.0)


def level_resolutions(levels: int, base_resolution: int, finest_resolution: int) -> list[int]:
    """Grid resolution ``N_l = floor(N_min · b**l)`` of each level, ``b = (N_max / N_min)**(1 / (L − 1))``."""
    if levels == 1:
        return [int(base_resolution)]
    b = math.exp((math.log(finest_resolution) - math.log(base_resolution)) / (levels - 1))
    # The epsilon keeps N_max itself from rounding down to N_max − 1.
    return [int(math.floor(base_resolution * b**level + 1e-6)) for level in range(levels)]


def one_blob(x: torch.Tensor, bins: int = 16) -> torch.Tensor:
    """One-blob encoding ``(N, D · bins)`` of normalised coordinates ``x`` ``(N, D)`` in ``[0, 1]``.

    Feature ``d · bins + k`` is the mass of the Gaussian ``N(x_d, (1 / bins)²)`` inside bin
    ``[k / bins, (k + 1) / bins]`` (Co-SLAM's ``pos: {enc: OneBlob, n_bins: 16}``). The
    encoding is smooth in ``x`` and activates about three neighbouring bins.
    """
    # Bin mass = Φ(upper edge) − Φ(lower edge), Φ(t) = (1 + erf((t − x) / (σ√2))) / 2, σ = 1 / bins;
    # the constant halves cancel in the difference, and the scale is applied to the (D,) and
    # (bins + 1,) factors rather than to the (N, D, bins + 1) grid.
    scale = bins / math.sqrt(2.0)
    edges = torch.linspace(0.0, scale, bins + 1, dtype=x.dtype, device=x.device)  # (bins + 1,)
    erf = torch.erf(edges - (x * scale)[..., None])  # (N, D, bins + 1)
    return (0.5 * (erf[..., 1:] - erf[..., :-1])).reshape(*x.shape[:-1], x.shape[-1] * bins)


def _gather_column(column: torch.Tensor, rows: torch.Tensor, nd: int, hashed_start: int, out: torch.Tensor) -> None:
    """``out[l, k, n] = column[rows[l, k, n]]`` (dense levels ``[:nd]``) or ``column[hashed_start + rows[l, k, n]]`` (hashed), in place."""
    n_levels = rows.shape[0]
    if nd:
        torch.index_select(column, 0, rows[:nd].reshape(-1), out=out[:nd].view(-1))
    if nd < n_levels:
        torch.index_select(column[hashed_start:], 0, rows[nd:].reshape(-1), out=out[nd:].view(-1))


class _WeightedGather(torch.autograd.Function):
    """Trilinear lookup ``(N, L · F)`` from corner-major rows and weights; gradients for ``table`` and ``weights``.

    ``rows`` and ``weights`` are ``(L, 8, N)``: level ``l``, corner ``k``, point ``n``
    (points innermost, so every elementwise op runs over long contiguous rows). Rows of the
    first ``nd`` (dense) levels index ``table`` directly; rows of the hashed levels index
    ``table[hashed_start:]``. Output feature ``l · F + f`` of point ``n`` is
    ``Σ_k weights[l, k, n] · table[rows[l, k, n], f]``.

    Per feature column ``f`` the forward is a 1-D gather of the column (``index_select``)
    and a weighted sum over the corners; the backward is the matching 1-D scatter
    (``index_add_``) of ``weights · grad``, one feature column at a time, and, when the
    weights need one (gradients with respect to the points, e.g. camera tracking), the
    gradient ``Σ_f table[rows, f] · grad[:, l · F + f]`` of each weight from the same gathers.
    """

    @staticmethod
    def forward(ctx, table, rows, weights, nd, hashed_start):
        n_levels, _, n = rows.shape
        n_rows, n_feat = table.shape
        ctx.save_for_backward(rows, weights)
        ctx.meta = (n_rows, n_feat, nd, hashed_start)
        ctx.table = table if ctx.needs_input_grad[2] else None
        cols = table.detach().t().contiguous()  # (F, T): each feature column contiguous
        out = torch.empty(n_levels, n_feat, n, dtype=weights.dtype, device=weights.device)  # (L, F, N)

        g = torch.empty_like(weights)
        for f in range(n_feat):
            _gather_column(cols[f], rows, nd, hashed_start, g)
            torch.sum(g.mul_(weights), dim=1, out=out[:, f])
        # Column l · F + f of the result is out[l, f]: a transposed view, no copy (mm takes it as is).
        return out.view(n_levels * n_feat, n).t()

    @staticmethod
    def backward(ctx, grad_out):
        rows, weights = ctx.saved_tensors
        n_rows, n_feat, nd, hashed_start = ctx.meta
        n_levels, _, n = rows.shape
        g = grad_out.to(weights.dtype).t().reshape(n_levels, n_feat, n).transpose(0, 1).contiguous()  # (F, L, N)
        grad_table = grad_weights = None
        if ctx.needs_input_grad[0]:
            grad = torch.zeros(n_feat, n_rows, dtype=weights.dtype, device=weights.device)
            buf = torch.empty_like(weights)
            for f in range(n_feat):
                src = torch.mul(weights, g[f][:, None, :], out=buf)
                if nd:
                    grad[f].index_add_(0, rows[:nd].reshape(-1), src[:nd].reshape(-1))
                if nd < n_levels:
                    grad[f, hashed_start:].index_add_(0, rows[nd:].reshape(-1), src[nd:].reshape(-1))
            grad_table = grad.t().contiguous().to(grad_out.dtype)
        if ctx.needs_input_grad[2]:
            cols = ctx.table.detach().t().contiguous()  # (F, T)
            grad_weights = torch.zeros_like(weights)
            vals = torch.empty_like(weights)
            for f in range(n_feat):
                _gather_column(cols[f], rows, nd, hashed_start, vals)
                grad_weights.addcmul_(vals, g[f][:, None, :])
        return grad_table, None, grad_weights, None, None


class HashGrid(nn.Module):
    """Multi-resolution hash encoding of world points ``(N, 3)`` → features ``(N, L · F)``.

    Parameters
    ----------
    bounds : (2, 3) array-like
        Scene box, first row the minimum corner, second the maximum; points are normalised
        by it (and clamped to it).
    levels, features : int
        ``L`` levels of ``F`` features each (Co-SLAM / tcnn: 16 and 2).
    log2_table : int
        ``log2 T`` of the per-level table. Co-SLAM uses 16 (Replica) to 19 (ScanNet); the
        default 14 keeps a CPU model small.
    base_resolution, finest_resolution : int
        ``N_min`` and ``N_max``. Co-SLAM sets ``N_max = max extent / voxel_sdf``.
    init_scale : float
        Table entries start uniform in ``[−init_scale, init_scale]`` (Instant-NGP: 1e-4).

    The table of all levels is one parameter ``embeddings`` ``(Σ_l T_l, F)``, level ``l``
    at rows ``offsets[l]:offsets[l + 1]``; a level that needs fewer than ``T`` rows for a
    dense grid gets only those.
    """

    def __init__(
        self,
        bounds,
        levels: int = 16,
        features: int = 2,
        log2_table: int = 14,
        base_resolution: int = 16,
        finest_resolution: int = 256,
        init_scale: float = 1e-4,
    ):
        super().__init__()
        bounds_t = torch.as_tensor(bounds, dtype=torch.float32).reshape(2, 3)
        if not bool((bounds_t[1] > bounds_t[0]).all()):
            raise ValueError(f"bounds must have max > min on every axis, got {bounds_t.tolist()}")
        if finest_resolution < base_resolution:
            raise ValueError(f"finest_resolution {finest_resolution} < base_resolution {base_resolution}")
        self.register_buffer("bounds", bounds_t)
        self.levels, self.features, self.table_size = int(levels), int(features), 1 << int(log2_table)
        res = level_resolutions(self.levels, base_resolution, finest_resolution)
        sizes = [min(self.table_size, (r + 1) ** 3) for r in res]
        self.register_buffer("resolutions", torch.tensor(res, dtype=torch.long))
        self.register_buffer("dense", torch.tensor([(r + 1) ** 3 <= self.table_size for r in res]))
        self.register_buffer("offsets", torch.tensor([0, *torch.tensor(sizes).cumsum(0).tolist()], dtype=torch.long))
        self.register_buffer("primes", torch.tensor(_PRIMES, dtype=torch.long))
        self.register_buffer("corners", _CORNERS.clone())
        self.embeddings = nn.Parameter(torch.empty(int(self.offsets[-1]), self.features).uniform_(-init_scale, init_scale))

    @property
    def out_dim(self) -> int:
        """``L · F``."""
        return self.levels * self.features

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """World points ``(..., 3)`` → ``[0, 1]³``."""
        return normalize_points(x, self.bounds)

    def _indices(self, cells: torch.Tensor) -> torch.Tensor:
        """Table rows ``(N, L, 8)`` of the integer corner coordinates ``cells`` ``(N, L, 8, 3)``."""
        res1 = (self.resolutions + 1)[None, :, None]  # (1, L, 1)
        dense_idx = cells[..., 0] + res1 * (cells[..., 1] + res1 * cells[..., 2])
        h = cells * self.primes
        hashed = torch.bitwise_xor(torch.bitwise_xor(h[..., 0], h[..., 1]), h[..., 2]) & (self.table_size - 1)
        local = torch.where(self.dense[None, :, None], dense_idx, hashed)
        return local + self.offsets[:-1][None, :, None]

    def encode_normalized(self, u: torch.Tensor) -> torch.Tensor:
        """Features ``(N, L · F)`` of normalised points ``u`` ``(N, 3)`` in ``[0, 1]³``.

        Equivalent to looking up :meth:`_indices` of the eight corners and weighting them
        trilinearly (:meth:`_encode_reference`). The per-axis terms (index contribution and
        weight) are computed for the two corner offsets only and combined by broadcasting
        (corner ``k`` = ``4 z + 2 y + x``). When ``u`` needs no gradient (rendering and
        training: the sample points are data; tracking: they depend on the pose) and has
        the table's dtype, rows and weights are built corner-major, ``(L, 8, N)`` in int32
        (:meth:`_rows_and_weights`), and the lookup is :class:`_WeightedGather` (1-D gathers
        per feature column, hand-written backwards). When ``u`` needs a gradient, the
        weights are rebuilt with autograd (:meth:`_corner_weights`) so that it flows
        through them; rows are piecewise constant in ``u``. Other dtypes use the
        differentiable :meth:`_encode_differentiable`. The result may be a transposed
        (non-contiguous) view.
        """
        if u.dtype != self.embeddings.dtype:
            return self._encode_differentiable(u)
        with torch.no_grad():
            rows, w = self._rows_and_weights(u)  # (L, 8, N) each
        if u.requires_grad and torch.is_grad_enabled():
            w = self._corner_weights(u)
        nd = int(self._level_rows()[-1])
        return _WeightedGather.apply(self.embeddings, rows, w, nd, self._level_rows()[nd])

    def _corner_weights(self, u: torch.Tensor) -> torch.Tensor:
        """Trilinear weights ``(L, 8, N)`` of ``u`` ``(N, 3)``, corner ``k = 4 z + 2 y + x``, differentiable in ``u``."""
        res_f = self.resolutions.to(u.dtype)[:, None, None]  # (L, 1, 1)
        pos = u.t()[None] * res_f  # (L, 3, N)
        cell_f = torch.minimum(pos.detach().floor(), res_f - 1).clamp_min(0)
        frac = pos - cell_f
        wa = torch.stack([1.0 - frac, frac], dim=2)  # (L, 3, 2, N)
        w = wa[:, 2, :, None, None] * wa[:, 1, None, :, None] * wa[:, 0, None, None, :]  # (L, z, y, x, N)
        return w.reshape(self.levels, 8, u.shape[0])

    def _level_rows(self) -> list[int]:
        """``offsets`` as Python ints, with the number of dense levels appended (cached)."""
        cached = getattr(self, "_offsets_list", None)
        if cached is None:
            cached = self._offsets_list = [*(int(v) for v in self.offsets.tolist()), int(self.dense.sum())]
        return cached

    def _rows_and_weights(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Corner-major table rows ``(L, 8, N)`` and trilinear weights ``(L, 8, N)`` of ``u`` ``(N, 3)`` (no autograd).

        Corner ``k = 4 z + 2 y + x``. Rows of the dense levels ``[:nd]`` are rows of
        ``embeddings``; rows of the hashed levels are relative to ``offsets[nd]``: the
        hashed levels are ``T`` rows each, so level ``nd + j`` starts ``j · T`` after it,
        which has no bits in common with a hash ``< T`` and is XOR-ed in with the ``y, z``
        terms instead of added over all eight corners. Rows are int32 when every
        intermediate fits (always for CPU-sized tables): the hash needs only its low
        ``log2 T`` bits, so each prime is reduced mod ``T`` and ``c · (p mod T) < 2**31``.
        """
        n, nl = u.shape[0], self.levels
        offsets = self._level_rows()
        nd = offsets[-1]  # dense levels are the coarse ones, levels[:nd]
        mask = self.table_size - 1
        small = (int(self.resolutions.max()) + 1) * mask < 2**31 and offsets[nl] < 2**31
        itype = torch.int32 if small else torch.long
        res_f = self.resolutions.to(u.dtype)[:, None, None]  # (L, 1, 1)
        pos = u.t()[None] * res_f  # (L, 3, N), vertex coordinates in [0, N_l]
        # Clamping the cell to N_l − 1 puts u = 1 at the far face of the last cell (frac = 1).
        cell_f = torch.minimum(pos.floor(), res_f - 1).clamp_min_(0)
        frac = pos.sub_(cell_f)
        ax = torch.empty(nl, 3, 2, n, dtype=itype, device=u.device)  # (L, 3, 2, N): coordinate of offset 0/1 along each axis
        ax[:, :, 0].copy_(cell_f)
        torch.add(ax[:, :, 0], 1, out=ax[:, :, 1])
        rows = torch.empty(nl, 2, 2, 2, n, dtype=itype, device=u.device)  # (L, z, y, x, N)
        if nd:
            r1 = (self.resolutions[:nd] + 1).to(itype)[:, None, None]
            a = ax[:nd]
            zy = (a[:, 2] * (r1 * r1))[:, :, None] + (a[:, 1] * r1)[:, None, :]  # (nd, 2, 2, N)
            x = a[:, 0] + self.offsets[:nd].to(itype)[:, None, None]  # (nd, 2, N)
            torch.add(zy[:, :, :, None], x[:, None, None], out=rows[:nd])
        if nd < nl:
            primes = (self.primes & mask).to(itype)  # p mod T: same low bits of the product
            h = (ax[nd:] * primes[:, None, None]).bitwise_and_(mask)  # (L − nd, 3, 2, N)
            zy = torch.bitwise_xor(h[:, 2, :, None], h[:, 1, None, :])  # (L − nd, 2, 2, N)
            level_start = torch.arange(nl - nd, dtype=itype, device=u.device) * self.table_size
            zy.bitwise_or_(level_start[:, None, None, None])
            torch.bitwise_xor(zy[:, :, :, None], h[:, 0, None, None], out=rows[nd:])
        wa = torch.empty(nl, 3, 2, n, dtype=u.dtype, device=u.device)  # (L, 3, 2, N): weights of offset 0/1
        torch.sub(1.0, frac, out=wa[:, :, 0])
        wa[:, :, 1].copy_(frac)
        w = torch.empty(nl, 2, 2, 2, n, dtype=u.dtype, device=u.device)
        torch.mul((wa[:, 2, :, None] * wa[:, 1, None, :])[:, :, :, None], wa[:, 0, None, None], out=w)
        return rows.view(nl, 8, n), w.view(nl, 8, n)

    def _encode_differentiable(self, u: torch.Tensor) -> torch.Tensor:
        """:meth:`encode_normalized` with autograd through ``u`` too (index_select + weighted sum)."""
        n = u.shape[0]
        res_f = self.resolutions.to(u.dtype)  # (L,)
        pos = u[:, None, :] * res_f[None, :, None]  # (N, L, 3), vertex coordinates in [0, N_l]
        cell_f = torch.minimum(pos.floor(), (res_f - 1)[None, :, None]).clamp_min(0)
        frac = pos - cell_f
        cell = cell_f.long()
        two = torch.arange(2, device=u.device)
        ax = cell[..., None] + two  # (N, L, 3, 2): coordinate of offset 0/1 along each axis
        nd = int(self.dense.sum())
        parts = []
        if nd:
            r1 = (self.resolutions[:nd] + 1)[None, :, None, None, None]
            a = ax[:, :nd]
            idx = (a[:, :, 2, :, None, None] * r1 + a[:, :, 1, None, :, None]) * r1 + a[:, :, 0, None, None, :]
            parts.append(idx.reshape(n, nd, 8))
        if nd < self.levels:
            h = ax[:, nd:] * self.primes[None, None, :, None]  # (N, L − nd, 3, 2)
            idx = torch.bitwise_xor(torch.bitwise_xor(h[:, :, 2, :, None, None], h[:, :, 1, None, :, None]), h[:, :, 0, None, None, :])
            parts.append((idx & (self.table_size - 1)).reshape(n, self.levels - nd, 8))
        rows = torch.cat(parts, dim=1) + self.offsets[:-1][None, :, None]  # (N, L, 8)
        wa = torch.stack([1.0 - frac, frac], dim=-1)  # (N, L, 3, 2)
        w = (wa[:, :, 2, :, None, None] * wa[:, :, 1, None, :, None] * wa[:, :, 0, None, None, :]).reshape(n, self.levels, 8)
        feats = self.embeddings.index_select(0, rows.reshape(-1)).reshape(n, self.levels, 8, self.features)
        return (w[..., None] * feats).sum(2).reshape(n, self.out_dim)

    def _encode_reference(self, u: torch.Tensor) -> torch.Tensor:
        """Straightforward ``(N, L, 8, 3)`` version of :meth:`encode_normalized`, for tests."""
        res = self.resolutions.to(u.dtype)[None, :, None]
        pos = u[:, None, :] * res
        cell = torch.minimum(pos.floor().long(), self.resolutions[None, :, None] - 1).clamp_min(0)
        frac = pos - cell.to(u.dtype)
        c = self.corners.to(u.dtype)
        w = (frac[:, :, None, :] * c + (1.0 - frac[:, :, None, :]) * (1.0 - c)).prod(-1)
        feats = self.embeddings[self._indices(cell[:, :, None, :] + self.corners)]
        return (w[..., None] * feats).sum(2).reshape(u.shape[0], self.out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Features ``(N, L · F)`` of world points ``x`` ``(N, 3)``."""
        return self.encode_normalized(self.normalize(x))
