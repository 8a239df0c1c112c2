"""The offscreen renderer: BOP camera conventions, silhouettes, symmetry, threads, EGL errors."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import numpy as np
import pytest
import trimesh

from sarr_viz import render
from sarr_viz.render import RenderError, default_intrinsics, fit_distance, get_renderer
from sarr_viz.sarr import euler_to_matrix

from .conftest import random_rotations

pytestmark = pytest.mark.render


def _l_shape() -> trimesh.Trimesh:
    """An asymmetric solid: a long bar with a short stub at one end (no rotation symmetry)."""
    bar = trimesh.creation.box((60.0, 14.0, 14.0))
    stub = trimesh.creation.box((14.0, 30.0, 14.0), transform=trimesh.transformations.translation_matrix([23.0, 20.0, 0.0]))
    tip = trimesh.creation.box((10.0, 10.0, 26.0), transform=trimesh.transformations.translation_matrix([-25.0, 0.0, 17.0]))
    return trimesh.util.concatenate([bar, stub, tip])


@pytest.fixture(scope="module")
def rnd() -> render.Renderer:
    r = get_renderer(128, 128)
    try:
        r.render_depth(trimesh.creation.box((1.0, 1.0, 1.0)), np.eye(3), [0, 0, 10])
    except RenderError as exc:  # pragma: no cover - machines without EGL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    return r


def test_cube_depth_at_known_distance(rnd):
    box = trimesh.creation.box((40.0, 40.0, 40.0))
    depth = rnd.render_depth(box, np.eye(3), [0.0, 0.0, 300.0])
    assert depth.shape == (128, 128) and depth.dtype == np.float32
    # Front face at z = 300 - 20 mm; background 0.
    assert depth[64, 64] == pytest.approx(280.0, abs=0.05)
    assert depth[0, 0] == 0.0
    fg = depth[depth > 0]
    assert np.allclose(fg, 280.0, atol=0.05)
    # Silhouette = the front face: side f * 40 / 280 pixels; centred on the principal point.
    side = rnd.K[0, 0] * 40.0 / 280.0
    assert (depth > 0).sum() == pytest.approx(side**2, rel=0.04)
    ys, xs = np.nonzero(depth)
    assert xs.mean() == pytest.approx(rnd.K[0, 2], abs=0.05)
    assert ys.mean() == pytest.approx(rnd.K[1, 2], abs=0.05)


def test_bop_axes_x_right_y_down(rnd):
    """BOP: +x moves the object right (larger column), +y moves it down (larger row)."""
    plate = trimesh.creation.box((20.0, 20.0, 0.2))  # facing the camera: projects to an exact square
    cx, cy = rnd.K[0, 2], rnd.K[1, 2]
    f = rnd.K[0, 0]
    for t, axis in (([30.0, 0.0, 300.0], 0), ([0.0, 30.0, 300.0], 1)):
        ys, xs = np.nonzero(rnd.render_depth(plate, np.eye(3), t))
        centroid = (xs.mean(), ys.mean())
        expected = (cx + f * t[0] / t[2], cy + f * t[1] / t[2])
        assert centroid[axis] == pytest.approx(expected[axis], abs=0.55)  # pixel quantisation
        assert centroid[1 - axis] == pytest.approx((cx, cy)[1 - axis], abs=0.05)


def test_rotation_is_model_to_camera(rnd):
    """R rotates the model into the camera frame: a bar along model x, turned by Rz(90), lies along image y."""
    bar = trimesh.creation.box((80.0, 10.0, 10.0))
    Rz = euler_to_matrix(np.array([0.0, 0.0, np.pi / 2]))
    flat = rnd.render_mask(bar, np.eye(3), [0, 0, 400])
    turned = rnd.render_mask(bar, Rz, [0, 0, 400])
    ys, xs = np.nonzero(flat)
    assert np.ptp(xs) > 3 * np.ptp(ys)
    ys, xs = np.nonzero(turned)
    assert np.ptp(ys) > 3 * np.ptp(xs)
    # Rx(90) maps model +z to camera -y (up): the tip on model +z moves to the top half.
    L = _l_shape()
    Rx = euler_to_matrix(np.array([np.pi / 2, 0.0, 0.0]))
    depth = rnd.render_depth(L, Rx, [0, 0, 300])
    ys, _ = np.nonzero(depth)
    assert ys.mean() < rnd.K[1, 2]


def test_asymmetric_silhouettes_differ(rnd):
    L = _l_shape()
    R = random_rotations(6, seed=3)
    masks = [rnd.render_mask(L, Ri, [0, 0, 300]) for Ri in R]
    for i in range(len(masks)):
        assert masks[i].sum() > 200
        for j in range(i + 1, len(masks)):
            assert (masks[i] ^ masks[j]).sum() > 50, (i, j)
    # A 180-degree turn about z of an asymmetric object changes the image too.
    Rz = euler_to_matrix(np.array([0.0, 0.0, np.pi]))
    d0 = rnd.render_depth(L, R[0], [0, 0, 300])
    d1 = rnd.render_depth(L, R[0] @ Rz, [0, 0, 300])
    assert np.abs(d0 - d1).max() > 5.0


def test_symmetric_pose_pair_renders_identical_depth(rnd):
    """A cuboid (kappa 2,2,2): R and R @ Rz(pi) look the same, so their depth images agree."""
    cuboid = trimesh.creation.box((50.0, 30.0, 16.0))
    Rz = euler_to_matrix(np.array([0.0, 0.0, np.pi]))
    Rx = euler_to_matrix(np.array([np.pi, 0.0, 0.0]))
    for R in random_rotations(4, seed=5):
        d0 = rnd.render_depth(cuboid, R, [0, 0, 250])
        for g in (Rz, Rx):
            d1 = rnd.render_depth(cuboid, R @ g, [0, 0, 250])
            assert ((d0 > 0) != (d1 > 0)).sum() <= 2
            both = (d0 > 0) & (d1 > 0)
            assert np.abs(d0[both] - d1[both]).max() < 0.05


def test_color_two_meshes_in_one_image(rnd):
    box = trimesh.creation.box((30.0, 30.0, 30.0))
    img = rnd.render_color(
        [(box, np.eye(3), [-25.0, 0, 300], (0.0, 1.0, 0.0, 1.0)), (box, np.eye(3), [25.0, 0, 300], (0, 0, 255, 255))]
    )
    assert img.shape == (128, 128, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == (255, 255, 255)  # white background by default
    cx, cy = int(round(rnd.K[0, 2])), int(round(rnd.K[1, 2]))
    f = rnd.K[0, 0]
    left = img[cy, int(round(cx - f * 25 / 285))]
    right = img[cy, int(round(cx + f * 25 / 285))]
    assert left[1] > 150 and left[0] < 120 and left[2] < 120  # green
    assert right[2] > 150 and right[0] < 120 and right[1] < 120  # blue
    gray = rnd.render_gray(box, np.eye(3), [0, 0, 300])
    assert gray.shape == (128, 128) and gray[cy, cx] > 60 and gray[0, 0] == 0


def test_labels_and_occlusion(rnd):
    back = trimesh.creation.box((40.0, 40.0, 40.0))
    front = trimesh.creation.box((10.0, 10.0, 10.0))
    depth, labels, each = rnd.render_labels([(back, np.eye(3), [0, 0, 300]), (front, np.eye(3), [0, 0, 200])])
    assert labels[64, 64] == 1 and depth[64, 64] == pytest.approx(195.0, abs=0.05)
    assert labels[64, 64 + 14] == 0 and labels[0, 0] == -1
    # The back box's own silhouette is complete; its visible part is smaller.
    assert (each[0] > 0).sum() > (labels == 0).sum() > 0


def test_fit_distance_fills_view(rnd):
    L = _l_shape()
    K = default_intrinsics(128, 128, fov_deg=40.0)
    d = fit_distance(L, K, 128, fill=0.9)
    r = np.sqrt((L.vertices**2).sum(1)).max()
    assert d > r
    seen = []
    for R in random_rotations(12, seed=1):
        depth = rnd.render_depth(L, R, [0, 0, d], K)
        ys, xs = np.nonzero(depth)
        assert xs.min() > 0 and ys.min() > 0 and xs.max() < 127 and ys.max() < 127  # never clipped
        seen.append(max(np.ptp(xs), np.ptp(ys)))
    assert max(seen) > 0.5 * 128  # and not tiny


def test_sizes_and_intrinsics_reuse_one_renderer(rnd):
    box = trimesh.creation.box((20.0, 20.0, 20.0))
    small = get_renderer(64, 48)
    assert get_renderer(64, 48) is small
    d = small.render_depth(box, np.eye(3), [0, 0, 200])
    assert d.shape == (48, 64)
    big = get_renderer(200, 100).render_depth(box, np.eye(3), [0, 0, 200])
    assert big.shape == (100, 200)
    again = rnd.render_depth(box, np.eye(3), [0, 0, 200])
    assert again.shape == (128, 128)
    # One pyrender renderer for the process.
    assert render._BACKEND._renderer is not None


def test_atlas_passes_leave_other_renders_as_they_were(rnd):
    """An atlas pass (single-sampled, raw depth read back) in the framebuffer of a render of its
    size, then that render and one of another size: both give what they gave before
    (pyrender's multisampling and read-back come back), and the crop has their silhouette."""
    mesh = _l_shape()
    R = euler_to_matrix(np.array([0.3, -0.5, 1.1]))
    t = [4.0, -3.0, 260.0]
    before = rnd.render_depth(mesh, R, t)
    tall = get_renderer(128, 256)  # the atlas of one 128 x 128 crop renders at this size
    tall_before = tall.render_depth(mesh, R, t)
    crop = render.render_depth_crops([(mesh, R, t, rnd.K, (0, 0, 128, 128))])[0]
    assert np.array_equal(tall.render_depth(mesh, R, t), tall_before)
    assert np.array_equal(rnd.render_depth(mesh, R, t), before)
    assert int(((crop > 0) != (before > 0)).sum()) <= 2
    both = (crop > 0) & (before > 0)
    assert np.abs(crop[both] - before[both]).max() < 5e-2


def test_thread_safety(rnd):
    meshes = [trimesh.creation.box((20.0 + 5 * i, 20.0, 20.0)) for i in range(4)]
    R = random_rotations(8, seed=11)
    expected = {(i, j): rnd.render_depth(meshes[i], R[j], [0, 0, 250]) for i in range(4) for j in range(8)}
    errors: list[BaseException] = []
    mismatches: list[tuple[int, int]] = []

    def work(i: int) -> None:
        try:
            for _ in range(3):
                for j in range(8):
                    d = rnd.render_depth(meshes[i], R[j], [0, 0, 250])
                    if not np.array_equal(d, expected[(i, j)]):
                        mismatches.append((i, j))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert not mismatches


def test_bad_inputs(rnd):
    box = trimesh.creation.box((20.0, 20.0, 20.0))
    with pytest.raises(ValueError, match="shape"):
        rnd.render_depth(box, np.eye(4), [0, 0, 200])
    with pytest.raises(ValueError, match="translation"):
        rnd.render_depth(box, np.eye(3), [0, 200])
    with pytest.raises(ValueError, match="non-finite"):
        rnd.render_depth(box, np.full((3, 3), np.nan), [0, 0, 200])
    with pytest.raises(ValueError, match="K"):
        rnd.render_depth(box, np.eye(3), [0, 0, 200], K=np.eye(2))


@pytest.mark.slow
def test_missing_egl_says_what_to_install():
    """With no EGL vendor library to load, the first render raises RenderError with the apt-get line."""
    code = (
        "import numpy as np, trimesh\n"
        "from sarr_viz.render import get_renderer, RenderError\n"
        "try:\n"
        "    get_renderer(16, 16).render_depth(trimesh.creation.box((1, 1, 1)), np.eye(3), [0, 0, 10])\n"
        "except RenderError as exc:\n"
        "    print('RENDER-ERROR', exc)\n"
    )
    env = dict(os.environ, PYOPENGL_PLATFORM="egl", __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl_vendor.json")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert "RENDER-ERROR" in out.stdout, out.stdout + out.stderr
    assert "apt-get install libegl1 libgl1 libegl-mesa0" in out.stdout


@pytest.mark.slow
def test_forked_child_gets_a_clear_error_not_a_hang(rnd):
    """Mesa cannot render in a child forked after the parent rendered: say so instead of hanging."""
    import multiprocessing as mp

    box = trimesh.creation.box((10.0, 10.0, 10.0))
    ctx = mp.get_context("fork")
    q = ctx.Queue()

    def child(queue):
        try:
            get_renderer(32, 32).render_depth(box, np.eye(3), [0, 0, 100])
            queue.put("rendered")
        except RenderError as exc:
            queue.put(str(exc))

    p = ctx.Process(target=child, args=(q,))
    p.start()
    msg = q.get(timeout=60)
    p.join(30)
    assert "spawn" in msg and "forked" in msg
