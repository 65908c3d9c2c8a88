"""The pictures with true proportions: the tubes' bodies along the predicted centerline
(ctr_model/tube_geometry.py), the centerline figure and the render (analysis/render.py). Pure,
no ROS.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctr_model.mechanics import solve
from ctr_model import tube_geometry
from ctr_model.params import load_tube_set
from ctr_rig_driver.analysis import plots, render
from ctr_rig_driver.analysis.steps import Steps

from conftest import CONFIG

PNG = b'\x89PNG\r\n\x1a\n'
TUBES = load_tube_set(CONFIG)
L1 = TUBES.outer.length


@pytest.mark.parametrize('translation', [0.02, 0.0, -0.02])
def test_each_tube_is_a_body_of_its_diameter_to_its_own_end(translation):
    sol = solve(TUBES, rotation=math.radians(90), translation=translation, samples=101)
    outer, inner = tube_geometry.tube_bodies(sol)
    assert (outer.diameter, inner.diameter) == (TUBES.outer.outer_diameter,
                                                TUBES.inner.outer_diameter)
    assert outer.s[-1] == pytest.approx(L1) and inner.s[-1] == pytest.approx(L1 + translation)
    np.testing.assert_allclose(outer.positions[0], [0, 0, 0], atol=1e-15)
    tip = max((outer, inner), key=lambda body: body.s[-1])
    np.testing.assert_allclose(tip.positions[-1], sol.positions[-1], atol=1e-12)
    if translation > 0:   # the inner tube's body runs on past the outer's end, along the curve
        past = np.vstack([outer.positions[-1], inner.positions[inner.s > L1]])
        length = np.sum(np.linalg.norm(np.diff(past, axis=0), axis=1))
        assert length == pytest.approx(translation, rel=1e-3)
        assert np.linalg.norm(inner.positions[-1] - outer.positions[-1]) > 0.99 * translation


def test_the_surface_is_a_circle_of_the_radius_about_the_centerline():
    sol = solve(TUBES, rotation=1.0, translation=0.02, samples=61)
    for body in tube_geometry.tube_bodies(sol):
        x, y, z = tube_geometry.tube_surface(body, sides=12)
        ring = np.stack([x, y, z], axis=-1) - body.positions[:, None, :]
        np.testing.assert_allclose(np.linalg.norm(ring, axis=-1), body.diameter / 2, rtol=1e-12)
        along = np.einsum('nkj,nj->nk', ring, body.rotations[:, :, 2])
        np.testing.assert_allclose(along, 0.0, atol=1e-15)   # in the cross-section plane


def test_a_side_view_is_a_band_of_the_diameter():
    t = np.linspace(0.0, 1.0, 50)
    arc = np.column_stack([np.cos(t), np.sin(t)])   # unit circle: the band is [1 - r, 1 + r]
    outline = tube_geometry.silhouette(arc, 0.2)
    radii = np.linalg.norm(outline, axis=1)
    np.testing.assert_allclose(np.sort(radii)[[0, -1]], [0.9, 1.1], atol=1e-3)
    straight = tube_geometry.silhouette(np.column_stack([np.zeros(5), np.arange(5.0)]), 0.5)
    np.testing.assert_allclose(np.abs(straight[:, 0]), 0.25)


def test_three_d_axes_are_equal():
    plt = plots._pyplot()
    ax = plt.figure().add_subplot(projection='3d')
    points = np.array([[0.0, 0.0, 0.0], [10.0, 40.0, 200.0]])
    plots._equal_3d(ax, points, pad=1.0)
    ranges = np.array([np.diff(ax.get_xlim())[0], np.diff(ax.get_ylim())[0],
                       np.diff(ax.get_zlim())[0]])
    np.testing.assert_allclose(ranges, [12.0, 42.0, 202.0])
    box = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(box / box[2], ranges / ranges[2])   # mm per unit of box: equal
    plt.close('all')


def test_centerline_figure_and_render_are_written(tmp_path):
    x = np.radians(np.arange(0.0, 361.0, 30.0))
    steps = Steps(time=x, input=x, translation=np.full(x.size, 0.02), direction=np.ones(x.size),
                  repetition=np.ones(x.size, dtype=int), reading=x, model=x,
                  settled=np.ones(x.size, dtype=bool))
    plots.plot_centerline(steps, TUBES, tmp_path / 'centerline.png')
    assert (tmp_path / 'centerline.png').read_bytes().startswith(PNG)
    assert render.main(['-o', str(tmp_path / 'tubes.png'), '--config', str(CONFIG)]) == 0
    data = (tmp_path / 'tubes.png').read_bytes()
    assert data.startswith(PNG) and len(data) > 20_000


@pytest.mark.parametrize('args, message', [
    (['--translation', '0.3'], 'render: translation: 0.3 m is outside the limits [-0.1, 0.1] m'),
    (['--config', 'missing.yaml'], None),
])
def test_render_refuses_with_one_line(tmp_path, capsys, args, message):
    assert render.main(['-o', str(tmp_path / 'tubes.png'), *args]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('render: ')
    if message:
        assert err == message + '\n'
    assert not (tmp_path / 'tubes.png').exists()


def test_render_keeps_an_existing_image_unless_forced(tmp_path, capsys):
    image = tmp_path / 'tubes.png'
    image.write_bytes(b'mine')
    assert render.main(['-o', str(image)]) == 2
    assert capsys.readouterr().err == f'render: {image} exists; use --force to overwrite it\n'
    assert image.read_bytes() == b'mine'
