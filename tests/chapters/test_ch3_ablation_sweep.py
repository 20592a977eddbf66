"""Tests of the Chapter 3 ablation sweep: each distinct setting runs once per room, rows keep room order."""

from dataclasses import dataclass

import pytest

from semstruct.chapters.ch3_planarnerf import AblationSweep
from semstruct.methods.planarnerf import runs
from semstruct.data.synth import plane_fragments
from semstruct.nn import scene_spread


@dataclass(frozen=True)
class FakeSettings:
    tau_dist: float


class FakeOutcome:
    def __init__(self, settings, room):
        self._row = {"fscore": settings.tau_dist * 10 + room, "room": room}

    def row(self):
        return dict(self._row)


def test_each_distinct_setting_runs_once_per_room_in_room_order(monkeypatch):
    calls = []

    def fake_run(views, settings, *, room, threshold, mesh_resolution):
        calls.append((settings.tau_dist, room))
        return FakeOutcome(settings, room)

    monkeypatch.setattr(runs, "run_and_score", fake_run)
    monkeypatch.setattr(plane_fragments, "fragment_views", lambda room: None)
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.setattr(scene_spread, "local_workers", lambda runtime: 1)  # in this process, so the calls are seen here
    sweep = AblationSweep([0, 1, 2], threshold=0.05, mesh_resolution=16)
    table = sweep("tau_dist", [0.1, 0.3, 0.1], lambda v: FakeSettings(v))
    assert calls == [(0.1, 0), (0.1, 1), (0.1, 2), (0.3, 0), (0.3, 1), (0.3, 2)]
    assert table["fscore"].tolist() == pytest.approx([2.0, 4.0, 2.0])  # mean over rooms 0, 1, 2 of tau·10 + room
    assert sweep.per_room[("tau_dist", 0.3)]["room"].tolist() == [0, 1, 2]
    # a later sweep that reaches an already-run setting reuses it
    sweep("psi", [0.3], lambda v: FakeSettings(v))
    assert len(calls) == 6
