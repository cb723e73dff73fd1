"""Anatomical letters and views (LPS), and scale-bar lengths."""
import numpy as np
import pytest

from volumina.core.anatomy import VIEWS, direction_letters, edge_letters, view_axes
from volumina.core.errors import ParameterError
from volumina.core.ticks import scale_bar_length


def test_letters_of_the_lps_axes_and_oblique_directions():
    assert [direction_letters(v) for v in np.eye(3)] == ["L", "P", "S"]
    assert [direction_letters(-v) for v in np.eye(3)] == ["R", "A", "I"]
    assert direction_letters((0.8, -0.5, 0.05)) == "LA"      # the larger component first
    with pytest.raises(ParameterError):
        direction_letters((0, 0, 0))


def test_anterior_view_puts_the_patients_left_on_the_images_right():
    right, up, towards = view_axes("front")
    assert edge_letters(right, up) == {"right": "L", "left": "R", "top": "S", "bottom": "I"}
    assert direction_letters(towards) == "A"                  # the camera stands in front


@pytest.mark.parametrize("view", list(VIEWS))
def test_every_view_is_a_right_handed_camera_looking_at_the_study(view):
    right, up, towards = view_axes(view)
    # camera space: x right, y up, z toward the viewer (Blender/OpenGL)
    assert np.allclose(np.cross(right, up), towards)
    assert abs(np.dot(right, up)) < 1e-12


def test_side_and_top_views_read_as_radiology_does():
    assert edge_letters(*view_axes("left")[:2])["right"] == "P"       # facing the patient's left side
    top = edge_letters(*view_axes("top")[:2])
    assert top["top"] == "A" and top["right"] == "R"                  # from above, anterior up


@pytest.mark.parametrize("width, expected", [(250.0, 50.0), (100.0, 20.0), (7.0, 2.0), (1000.0, 200.0),
                                             (33.4, 10.0), (16.0, 2.0)])
def test_scale_bar_is_the_longest_nice_length_under_a_third(width, expected):
    got = scale_bar_length(width, 0.3)
    assert got == pytest.approx(expected)
    mantissa = got / 10 ** np.floor(np.log10(got))
    assert round(mantissa, 9) in (1.0, 2.0, 5.0) and got <= 0.3 * width
