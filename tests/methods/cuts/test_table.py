"""Tests for semstruct.methods.cuts.table (the rows of Table 6.1 and how each is trained)."""

import numpy as np
import pytest

from semstruct.methods.cuts.table import TABLE_6_1, ClipSets, CutTrainSettings, RowSpec, train_row, train_rows
from semstruct.methods.cuts.training import MIN_DISTANCE_S

pytestmark = pytest.mark.trains

#: The settings these tests were sized with: an eighth-width R3D-18 for one epoch, otherwise §6.4.3's optimiser.
SIZED = {"width": 0.125, "stem_pool": True, "rgb_input": "differences", "mask_input": "differences", "epochs": 1, "lr": 0.01, "momentum": 0.9, "optimizer": "sgd", "batch_size": 16, "patience": 3, "temperature": 0.07,
         "projection_dim": 64, "curriculum": (1, 2, 4), "seed": 0}


def settings(**overrides) -> CutTrainSettings:
    return CutTrainSettings(**{**SIZED, **overrides})


def test_table_has_the_ten_rows_of_the_dissertation():
    assert len(TABLE_6_1) == 10
    losses = [s.loss for s in TABLE_6_1]
    assert losses.count("ct") == 3 and losses.count("3way") == 1
    assert TABLE_6_1[-1].channels == ("rgb", "flow", "mask") and TABLE_6_1[-1].temporal_augmentation
    assert len({s.name for s in TABLE_6_1}) == 10


def _clip(target, rng, n_src=24):
    rgb = rng.random((3, 16, 8, 8), dtype=np.float32)
    import torch

    return {"rgb": torch.from_numpy(rgb), "target": target, "source": {"rgb": torch.rand(3, n_src, 8, 8)}}


@pytest.fixture(scope="module")
def sets():
    rng = np.random.default_rng(0)
    make = lambda n: [_clip(float(i % 2), rng) for i in range(n)]  # noqa: E731
    tasks = ("start", "end")
    return ClipSets(
        fit={t: make(8) for t in tasks}, val={t: make(4) for t in tasks},
        train_eval={t: make(4) for t in tasks}, test={t: make(6) for t in tasks},
        negatives={t: {d: [_clip(0.0, rng) for _ in range(4)] for d in MIN_DISTANCE_S} for t in tasks},
    )


@pytest.mark.parametrize("spec", [TABLE_6_1[0], TABLE_6_1[1], TABLE_6_1[2]], ids=lambda s: s.loss)
def test_train_row_reports_accuracies_on_a_grid_of_1_over_n(spec, sets):
    r = train_row(spec, sets, settings(batch_size=4, projection_dim=8), progress=False)
    assert set(r.accuracy) == {(t, s) for t in ("start", "end") for s in ("train", "test")}
    for (task, split), acc in r.accuracy.items():
        n = len(sets.test[task] if split == "test" else sets.train_eval[task])
        assert 0 <= acc <= 1 and round(acc * n) == pytest.approx(acc * n)
    if spec.loss == "3way":
        assert r.models["start"] is r.models["end"]
        assert r.models["start"].r3d.fc.out_features == 3


def test_bad_specs_are_rejected(sets):
    with pytest.raises(ValueError, match="loss"):
        train_row(RowSpec("x", ("rgb",), "mse"), sets, settings(), progress=False)
    no_pools = ClipSets(fit=sets.fit, val=sets.val, train_eval=sets.train_eval, test=sets.test)
    with pytest.raises(ValueError, match="curriculum negatives"):
        train_row(TABLE_6_1[2], no_pools, settings(), progress=False)


def test_train_rows_in_worker_processes_equal_training_them_here(sets):
    """Forked one-thread workers train the same models as this process at one thread: same per-clip results."""
    import torch

    specs = [TABLE_6_1[0], TABLE_6_1[1], TABLE_6_1[3]]
    s = settings(batch_size=4, projection_dim=8)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        here = train_rows(specs, sets, s, workers=1, progress=False)
    finally:
        torch.set_num_threads(threads)
    there = train_rows(specs, sets, s, workers=2, threads=1, progress=False)
    assert list(here) == list(there) == [spec.name for spec in specs]
    for name in here:
        a, b = here[name], there[name]
        assert a.accuracy == b.accuracy
        for key, correct in a.correct.items():
            np.testing.assert_array_equal(correct, b.correct[key])
            assert correct.mean() == a.accuracy[key] and len(correct) == len(getattr(sets, "test" if key[1] == "test" else "train_eval")[key[0]])
        for task in ("start", "end"):
            for p, q in zip(a.models[task].parameters(), b.models[task].parameters()):
                assert torch.equal(p, q)
