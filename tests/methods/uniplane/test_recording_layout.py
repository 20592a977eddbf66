"""Chapter 2 recording: GT planes beside each method's planes, the keyframe below, every view with data."""

import numpy as np

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane.recording import log_fragment_occupancy, log_method_planes, log_room, room_layout
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.recording import close_recording, open_recording


def test_room_layout_lists_only_methods_that_logged_planes(tmp_path):
    room = make_fragment_scene(0, np.random.default_rng(2), FragmentSettings(max_fragments=1))
    frag = room.fragments[0]
    keep = frag.labels.reshape(-1) > 0
    used, compact = np.unique(frag.labels.reshape(-1)[keep], return_inverse=True)
    oracle = PlaneSet(room.scene.planes[used - 1], frag.centers()[keep], compact + 1, frag.voxel_size)
    empty = PlaneSet(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0, int), frag.voxel_size)
    rec = open_recording(tmp_path, "ch2")
    base = "uniplane/set_A/room0"
    log_room(rec, base, room)
    logged = {name: entity for name, entity, planes in (("Oracle", "oracle", oracle), ("Nothing", "nothing", empty))
              if log_method_planes(rec, base, entity, planes)}
    log_fragment_occupancy(rec, base, room, [f.occupancy.astype(float) for f in room.fragments])
    send_layout(rec, room_layout({base: logged}), timeline="frame")
    close_recording(rec)
    path = tmp_path / "ch2.rrd"
    assert logged == {"Oracle": "oracle"}
    assert views_without_data(path) == []
    names = {v.name: v for v in recorded_views(path)}
    assert set(names) == {"GT planes (evaluation points)", "Oracle", "occupancy of the current fragment, keyframe camera", "input keyframe"}
    assert names["input keyframe"].kind == "2D" and names["Oracle"].contents == (f"/{base}/oracle/**",)
