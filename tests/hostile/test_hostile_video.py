"""Hostile video files: every refusal names the file, and FFmpeg's own log lines stay quiet."""

import pytest

from semstruct.data.formats.video import read_video


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        (lambda p: None, FileNotFoundError, "video file not found"),
        (lambda p: p.mkdir(), FileNotFoundError, "video file not found"),
        (lambda p: p.write_bytes(b""), ValueError, "cannot open video file"),
        (lambda p: p.write_bytes(b"garbage" * 50), ValueError, "cannot open video file"),
        (lambda p: p.write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100), ValueError, "video file"),
    ],
)
def test_bad_videos_name_the_file(tmp_path, capfd, make, error, message):
    path = tmp_path / "clip.mp4"
    make(path)
    with pytest.raises(error, match=message) as err:
        read_video(path)
    assert str(path) in str(err.value)
    assert capfd.readouterr().err == ""
