"""The lab's colours are told apart (app/viewer/style.py): every two of the outcome colours,
the elite's gold, the mark colours and the ground plane differ by at least 40 in CIELAB
(ΔE*ab, sRGB with D65 white), so a stopped-late body is not taken for the elite and a
vetoed one does not vanish on the ground."""

from itertools import combinations

import numpy as np

from app.viewer.style import ELITE_COLOR, GROUND_COLOR, HALO_COLOR, MARK_COLORS, OUTCOME_COLORS

LEAST = 40.0


def cielab(rgb) -> np.ndarray:
    c = np.asarray(rgb, float) / 255.0
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)  # sRGB to linear
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ c
    t = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_cielab_of_known_colours():
    np.testing.assert_allclose(cielab((255, 255, 255)), [100, 0, 0], atol=0.05)
    np.testing.assert_allclose(cielab((0, 0, 0)), [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(cielab((255, 0, 0)), [53.24, 80.09, 67.20], atol=0.1)


def test_every_two_colours_a_person_must_tell_apart_differ():
    colours = {**{f"outcome {k}": v for k, v in OUTCOME_COLORS.items()}, "elite": ELITE_COLOR,
               **{f"mark {k}": v for k, v in MARK_COLORS.items()}, "ground": GROUND_COLOR,
               "selection outline": HALO_COLOR}
    close = [(a, b, round(float(np.linalg.norm(cielab(ca) - cielab(cb))), 1))
             for (a, ca), (b, cb) in combinations(colours.items(), 2)
             if np.linalg.norm(cielab(ca) - cielab(cb)) < LEAST]
    assert close == []
