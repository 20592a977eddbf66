"""Triplet ranking data of §7.2.4.1 "Human wireframe ranking and its consistency".

In the study, 3D modelling experts are shown triplets of wireframes and rank each
triplet from best to worst; the rankings feed the Bradley-Terry model (Eqs. 7.10-7.11)
and the ratings-matrix SVD (Eqs. 7.12-7.13) in :mod:`semstruct.stats.preferences`.

The table format is a :class:`pandas.DataFrame` with exactly the columns
``rater, item_a, item_b, item_c, ranking``: ``rater`` and ``item_*`` are string ids and
``ranking`` is a permutation of the letters ``"abc"`` listing the shown items best to
worst (``"bca"``: ``item_b`` best, ``item_c`` middle, ``item_a`` worst).

The expert rankings themselves are not available, so :func:`simulate_panel` simulates
a panel of raters with individual noise levels and feature biases in their place.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from os import PathLike

import numpy as np
import pandas as pd

COLUMNS = ("rater", "item_a", "item_b", "item_c", "ranking")
_ITEM_COLUMNS = ("item_a", "item_b", "item_c")
_PERMUTATIONS = frozenset({"abc", "acb", "bac", "bca", "cab", "cba"})


def _check_rows(df: pd.DataFrame, where: Callable[[int], str]) -> None:
    """Raise ValueError naming ``where(row_position)`` for the first malformed row."""
    for pos, row in enumerate(df.itertuples(index=False)):
        values = row._asdict()
        for column in COLUMNS:
            value = values[column]
            if not isinstance(value, str) or value == "":
                raise ValueError(f"{where(pos)}: column '{column}' must be a non-empty string, got {value!r}")
        ranking = values["ranking"]
        if ranking not in _PERMUTATIONS:
            raise ValueError(f"{where(pos)}: ranking {ranking!r} is not a permutation of 'abc'")
        shown = [values[c] for c in _ITEM_COLUMNS]
        if len(set(shown)) != 3:
            raise ValueError(f"{where(pos)}: item repeated within the triplet {shown}")


def _check_columns(columns: Sequence[str], source: str) -> None:
    repeated = sorted({c for c in columns if list(columns).count(c) > 1})
    if repeated:
        raise ValueError(f"{source}: repeated column(s) {repeated}")
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"{source}: missing column(s) {missing}; expected exactly {list(COLUMNS)}")
    extra = [c for c in columns if c not in COLUMNS]
    if extra:
        raise ValueError(f"{source}: unexpected column(s) {extra}; expected exactly {list(COLUMNS)}")


def validate_rankings(df: pd.DataFrame) -> None:
    """Check that ``df`` is a triplet ranking table (see the module docstring).

    Parameters
    ----------
    df : pd.DataFrame
        the table to check; rows are referred to by their position in messages.

    Raises
    ------
    ValueError
        on missing or unexpected columns, a non-string or empty value, a
        ranking that is not a permutation of ``"abc"``, or an item repeated within
        a triplet; the message names the row and the problem.
    """
    _check_columns(list(df.columns), "rankings table")
    _check_rows(df, lambda pos: f"rankings table, row {pos}")


def read_rankings_csv(path: str | PathLike[str]) -> pd.DataFrame:
    """Read a triplet ranking table from a CSV file with a header line.

    The file is parsed with :mod:`csv` rather than :func:`pandas.read_csv`, which would
    silently turn a row with an extra field into an index column and would need care to
    keep ids such as ``"007"`` or ``"NA"`` as strings; here every value is kept verbatim.
    Line numbers in messages are physical lines of the file, the header being line 1;
    blank lines are skipped.

    Parameters
    ----------
    path : str or PathLike[str]
        the CSV file (UTF-8).

    Returns
    -------
    pd.DataFrame
        (T, 5) DataFrame with columns ``rater, item_a, item_b, item_c, ranking`` in that
        order, all values strings.

    Raises
    ------
    FileNotFoundError
        if the file does not exist.
    ValueError
        for an empty file, missing or unexpected columns, a row with the wrong
        number of fields, an empty value, a ranking that is not a permutation of
        ``"abc"``, or an item repeated within a triplet; the message names the file,
        the line (for row problems) and the problem.
    """
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise ValueError(f"{path}: file is empty; expected a header line {','.join(COLUMNS)}")
            _check_columns(header, str(path))
            rows, lines = [], []
            for fields in reader:
                if not fields:
                    continue
                if len(fields) != len(header):
                    raise ValueError(
                        f"{path}, line {reader.line_num}: expected {len(header)} fields, got {len(fields)}"
                    )
                rows.append(fields)
                lines.append(reader.line_num)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: rankings file not found") from None
    df = pd.DataFrame(rows, columns=header, dtype=object)[list(COLUMNS)]
    _check_rows(df, lambda pos: f"{path}, line {lines[pos]}")
    return df


def write_rankings_csv(df: pd.DataFrame, path: str | PathLike[str]) -> None:
    """Write a triplet ranking table as CSV (header line, no index column).

    Parameters
    ----------
    df : pd.DataFrame
        a table that passes :func:`validate_rankings`.
    path : str or PathLike[str]
        the destination file; overwritten if it exists.

    Raises
    ------
    ValueError
        if ``df`` is not a valid ranking table.
    """
    validate_rankings(df)
    df[list(COLUMNS)].to_csv(path, index=False)


def ordered_triplets(df: pd.DataFrame) -> np.ndarray:
    """The items of each triplet, best to worst.

    Parameters
    ----------
    df : pd.DataFrame
        (T, 5) triplet ranking table.

    Returns
    -------
    np.ndarray
        (T, 3) object array of item ids; row t is the triplet of row t of ``df``
        reordered by its ``ranking``.
    """
    validate_rankings(df)
    shown = df[list(_ITEM_COLUMNS)].to_numpy(dtype=object)
    order = np.array([["abc".index(letter) for letter in r] for r in df["ranking"]], dtype=np.int64)
    return np.take_along_axis(shown, order.reshape(-1, 3), axis=1)


def _draw_triplets(rng: np.random.Generator, members: list[np.ndarray], count: int) -> np.ndarray:
    """(count, 3) distinct item indices per row, each row within one uniformly drawn group."""
    group = rng.integers(len(members), size=count)
    shown = np.empty((count, 3), dtype=np.int64)
    for g, items in enumerate(members):
        rows = np.flatnonzero(group == g)
        shown[rows] = items[rng.random((len(rows), len(items))).argsort(axis=1)[:, :3]]
    return shown


def simulate_panel(
    quality: pd.Series,
    *,
    n_raters: int,
    triplets_per_rater: int,
    noise: float,
    bias_scale: float,
    rng: np.random.Generator | int,
    features: pd.DataFrame | None = None,
    groups: pd.Series | None = None,
    noise_log_sd: float = 0.75,
) -> pd.DataFrame:
    """Simulate a panel of raters ranking random triplets of items.

    This simulation stands in for the expert study of §7.2.4.1, whose rankings are not
    available. Rater ``r`` has noise scale ``noise_r = noise * exp(z_r)``,
    ``z_r ~ N(0, noise_log_sd**2)`` (a lognormal factor, so some raters are much noisier
    than others), and, if ``features`` is given, a bias vector
    ``beta_r ~ N(0, bias_scale**2 I)`` over the feature columns. For each of the
    rater's ``triplets_per_rater`` presentations, three distinct items are drawn
    uniformly at random (shown in the drawn order as a, b, c) and ranked by the utility
    ``quality + features @ beta_r + eps``, with ``eps ~ N(0, noise_r**2)`` drawn
    independently per item and presentation. Exact utility ties keep the shown order.

    Parameters
    ----------
    quality : pd.Series
        (n_items,) latent quality, indexed by unique string item ids; higher is
        better. ``n_items >= 3``.
    n_raters : int
        number of raters, >= 1; ids are ``"r00", "r01", ...``.
    triplets_per_rater : int
        triplets ranked by each rater, >= 1.
    noise : float
        base noise scale, >= 0 (0 gives noise-free rankings).
    bias_scale : float
        standard deviation of the per-rater feature weights, >= 0; unused
        when ``features`` is None.
    rng : np.random.Generator or int
        a numpy Generator or an integer seed; the output is a deterministic
        function of it.
    features : pd.DataFrame, optional
        optional (n_items, n_features) numeric table indexed by item id
        (e.g. counts of each corruption operation), covering every item of
        ``quality``.
    groups : pd.Series, optional
        optional item id → group label (e.g. the ground-truth building an item
        reconstructs). When given, each triplet is drawn within one group, the group
        uniformly among those with at least 3 items, as experts compare
        reconstructions of the same model.
    noise_log_sd : float, optional
        standard deviation of the log of the per-rater noise factor, >= 0.

    Returns
    -------
    pd.DataFrame
        (n_raters * triplets_per_rater, 5) ranking table (columns ``rater, item_a,
        item_b, item_c, ranking``), grouped by rater.

    Raises
    ------
    ValueError
        on invalid sizes, scales, ids, or features.
    """
    if not isinstance(quality, pd.Series):
        raise ValueError("quality must be a pandas Series indexed by item id")
    ids = list(quality.index)
    if not all(isinstance(i, str) for i in ids):
        raise ValueError("quality must be indexed by string item ids")
    if len(set(ids)) != len(ids):
        raise ValueError("quality has duplicated item ids")
    if len(ids) < 3:
        raise ValueError(f"need at least 3 items to form triplets, got {len(ids)}")
    q = quality.to_numpy(dtype=np.float64)
    if not np.all(np.isfinite(q)):
        raise ValueError("quality must be finite")
    if n_raters < 1 or triplets_per_rater < 1:
        raise ValueError(f"n_raters and triplets_per_rater must be >= 1, got {n_raters} and {triplets_per_rater}")
    for name, value in (("noise", noise), ("bias_scale", bias_scale), ("noise_log_sd", noise_log_sd)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value}")
    feature_values = None
    if features is not None:
        if not features.index.is_unique:
            raise ValueError("features has duplicated item ids in its index")
        missing = [i for i in ids if i not in features.index]
        if missing:
            raise ValueError(f"features has no row for item(s) {missing[:5]}")
        feature_values = features.loc[ids].to_numpy(dtype=np.float64)
        if not np.all(np.isfinite(feature_values)):
            raise ValueError("features must be finite")
    members = [np.arange(len(ids))]
    if groups is not None:
        missing = [i for i in ids if i not in groups.index]
        if missing:
            raise ValueError(f"groups has no entry for item(s) {missing[:5]}")
        labels = groups.loc[ids].to_numpy()
        members = [np.flatnonzero(labels == g) for g in pd.unique(labels)]
        members = [m for m in members if len(m) >= 3]
        if not members:
            raise ValueError("groups: no group has the 3 items a triplet needs")
    rng = np.random.default_rng(rng)
    n = len(ids)
    id_array = np.array(ids, dtype=object)
    letters = np.array(list("abc"))
    width = max(2, len(str(n_raters - 1)))
    blocks = []
    for r in range(n_raters):
        noise_r = noise * np.exp(rng.normal(0.0, noise_log_sd))
        utility = q
        if feature_values is not None:
            utility = q + feature_values @ rng.normal(0.0, bias_scale, size=feature_values.shape[1])
        shown = _draw_triplets(rng, members, triplets_per_rater)
        u = utility[shown] + rng.normal(0.0, 1.0, size=shown.shape) * noise_r
        best_first = np.argsort(-u, axis=1, kind="stable")
        blocks.append(
            pd.DataFrame(
                {
                    "rater": f"r{r:0{width}d}",
                    "item_a": id_array[shown[:, 0]],
                    "item_b": id_array[shown[:, 1]],
                    "item_c": id_array[shown[:, 2]],
                    "ranking": ["".join(x) for x in letters[best_first]],
                }
            )
        )
    return pd.concat(blocks, ignore_index=True)
