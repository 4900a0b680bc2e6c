"""The public boundary's array checks (hullmocap.validate): the messages name the argument, what
was expected and, for non-finite values, where the first one is (the frame, for per-frame
arrays)."""

from __future__ import annotations

import numpy as np
import pytest

from hullmocap.validate import as_array, positive


def test_as_array_names_the_argument_the_shape_and_the_first_bad_frame():
    good = np.zeros((4, 5, 3))
    assert as_array(good, "features", (None, 5, 3)).shape == (4, 5, 3)
    with pytest.raises(ValueError, match=r"features: expected shape .*got \(4, 3\)"):
        as_array(np.zeros((4, 3)), "features", (None, 5, 3))
    bad = good.copy()
    bad[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"features: expected finite numbers.*index \(2, 1, 0\), frame 2"):
        as_array(bad, "features", (None, 5, 3))
    with pytest.raises(ValueError, match=r"fps: expected a positive number"):
        positive(-1, "fps")
