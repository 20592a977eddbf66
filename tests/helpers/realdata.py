"""The real sample data of ``../shared/realdata/`` (read-only), for tests that skip cleanly without it."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
REALDATA = Path(os.environ.get("SEMSTRUCT_REALDATA", REPO.parent / "shared" / "realdata"))
REDKITCHEN = REALDATA / "7scenes_redkitchen"
"""150 real 7-Scenes frames (640x480, depth in mm, KinectFusion poses); see its README."""

needs_redkitchen = pytest.mark.skipif(
    not REDKITCHEN.is_dir(),
    reason=f"real 7-Scenes sample not found at {REDKITCHEN} (set SEMSTRUCT_REALDATA to the realdata folder)",
)
