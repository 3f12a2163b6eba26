"""Today's dances are 3ba2d5c's (main after issue 32's grounding, before issue 35): the bundled
model, a click track, two takes.

Issue 35 made generation faster (features beside the model's loading, the onset envelope from
the MFCCs' spectrogram, a direct rigidify) and promised the same dances. They are: the joints
agree to 1e-9 m (measured 4e-16: the direct rigidify is 1e-15 from the round trip), the beats exactly.
The file was written by 3ba2d5c's own code (tests/fixtures/golden.py says how).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fixtures.audio import click_track
from fixtures.golden import SONG_SECONDS, TAKES, dances

GOLDEN = Path(__file__).parent / "data" / "golden_dances.npz"


@pytest.fixture(scope="module")
def today(tmp_path_factory):
    return dances(click_track(tmp_path_factory.mktemp("golden") / "click.wav", seconds=SONG_SECONDS))


@pytest.mark.parametrize("take", [name for name, _ in TAKES])
def test_the_bundled_model_dances_as_it_did_before_issue_35(today, take):
    with np.load(GOLDEN) as golden:
        np.testing.assert_array_equal(today[f"{take}_beat_times"], golden[f"{take}_beat_times"])
        joints, then = today[f"{take}_joints"], golden[f"{take}_joints"]
        assert joints.shape == then.shape and joints.shape[0] == int(SONG_SECONDS * 30)
        np.testing.assert_allclose(joints, then, rtol=0, atol=1e-9)
