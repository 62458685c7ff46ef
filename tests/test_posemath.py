"""Pose and symmetry math against geometry with analytic answers."""

import math

import numpy as np
import pytest

from scenegen.posemath import labels, rotations, symmetry, views
from scenegen.posemath.symmetry import INF


def test_dodecahedron_and_subdivided_icosahedron_have_the_paper_counts():
    assert views.dodecahedron_vertices().shape == (20, 3)
    assert views.subdivided_icosahedron_vertices().shape == (42, 3)
    for n in (80, 168):
        assert views.view_quats(n).shape == (n, 4)
        R = views.view_rotations(n)
        assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(R), 1.0)


@pytest.mark.parametrize("n", [80, 168])
def test_every_view_looks_at_the_model_origin_from_its_direction(n):
    R, d = views.view_rotations(n), views.view_directions(n)
    # camera centre C = d (unit sphere); origin in camera frame = R @ (0 - C) lies on +z
    p = np.einsum("nij,nj->ni", R, -d)
    assert np.allclose(p[:, :2], 0.0, atol=1e-9)
    assert np.all(p[:, 2] > 0.99)


def test_roll_zero_shows_model_z_up_in_the_image():
    R = views.view_rotations(80)[0::4]
    up_in_cam = R @ np.array([0.0, 0.0, 1.0])
    assert np.all(up_in_cam[:, 1] < 0)  # image y points down, so model +Z has negative y


def test_pole_views_are_well_defined():
    R = views.look_at_origin(np.array([0.0, 0.0, 1.0]))
    assert np.allclose(R @ R.T, np.eye(3))
    assert np.allclose(R[2], [0, 0, -1])


def test_adjacent_viewpoints_match_the_paper_spacing():
    for n, paper in ((80, 21.2), (168, 17.8)):
        q = views.view_quats(n)
        d = np.degrees(rotations.d_rot(q, q))
        np.fill_diagonal(d, np.inf)
        nn = d.min(axis=1)
        print(f"N={n}: adjacent d_rot {nn.min():.2f}..{nn.max():.2f} deg (paper {paper})")
        assert abs(nn.max() - paper) < 0.5  # 21.25 and 18.0 here


def test_nearest_view_of_each_view_is_itself():
    for n in (80, 168):
        q = views.view_quats(n)
        assert np.array_equal(rotations.nearest(q, q), np.arange(n))


def test_quaternion_matrix_round_trip_is_scalar_first():
    rng = np.random.default_rng(0)
    R = rotations.random_rotations(rng, 100)
    q = rotations.matrix_to_quat(R)
    assert np.allclose(rotations.quat_to_matrix(q), R)
    rz90 = rotations.matrix_to_quat(rotations.axis_angle_matrix([0, 0, 1], math.pi / 2))
    assert np.allclose(rz90, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])


def test_d_rot_is_half_the_geodesic_angle():
    qa = rotations.matrix_to_quat(np.eye(3))[None]
    qb = rotations.matrix_to_quat(rotations.axis_angle_matrix([1, 0, 0], math.radians(50)))[None]
    assert math.isclose(math.degrees(rotations.geodesic(qa, qb)[0, 0]), 50.0, abs_tol=1e-6)
    assert math.isclose(math.degrees(rotations.d_rot(qa, qb)[0, 0]), 25.0, abs_tol=1e-6)


def test_allocentric_equals_egocentric_on_the_optical_axis():
    R = rotations.random_rotations(np.random.default_rng(1), 5)
    t = np.array([[0.0, 0.0, 0.7]] * 5)
    assert np.allclose(rotations.allocentric(R, t), R)


def test_allocentric_rotation_maps_the_object_ray_onto_the_optical_axis():
    t = np.array([0.2, -0.1, 0.6])
    Rc = rotations.ray_alignment(t)
    assert np.allclose(Rc @ (t / np.linalg.norm(t)), [0, 0, 1])


def test_cube_group_has_24_elements_and_orders_4_4_4():
    g = symmetry.group((4, 4, 4))
    assert len(g.discrete) == 24
    mats = rotations.quat_to_matrix(g.discrete)
    assert [symmetry.axis_order(mats, a) for a in np.eye(3)] == [4, 4, 4]


def test_two_twofold_axes_force_a_third_so_2_2_1_is_invalid():
    assert not symmetry.is_valid((2, 2, 1))
    assert symmetry.is_valid((2, 2, 2))
    assert not symmetry.is_valid((4, 2, 1))


def test_closure_keeps_18_of_the_64_triples():
    valid = symmetry.valid_triples()
    assert len(valid) == 18
    assert (1, 1, INF) in valid and (2, 2, INF) in valid and (2, 1, INF) not in valid
    assert (INF, INF, 1) not in valid


def test_hex_nut_rotated_60_degrees_is_at_distance_zero():
    g = symmetry.group((2, 2, 6))
    ident = np.array([[1.0, 0, 0, 0]])
    r60 = rotations.matrix_to_quat(rotations.axis_angle_matrix([0, 0, 1], math.radians(60)))[None]
    assert labels.sym_d_rot(r60, ident, g)[0, 0] < 1e-7
    r30 = rotations.matrix_to_quat(rotations.axis_angle_matrix([0, 0, 1], math.radians(30)))[None]
    assert math.isclose(math.degrees(labels.sym_d_rot(r30, ident, g)[0, 0]), 15.0, abs_tol=1e-6)


def test_continuous_axis_is_exact_and_agrees_with_sampling():
    g = symmetry.group((2, 2, INF))
    rng = np.random.default_rng(3)
    q = rotations.matrix_to_quat(rotations.random_rotations(rng, 50))
    v = views.view_quats(80)
    exact = np.degrees(labels.sym_d_rot(q, v, g))
    sampled = np.degrees(labels.sym_d_rot_sampled(q, v, g, step_deg=1.0))
    assert np.all(exact <= sampled + 1e-9)
    assert np.max(sampled - exact) < 0.26  # a 1 degree step is at most 0.25 deg of d_rot off


def test_equally_right_views_of_a_symmetric_pose():
    g = symmetry.group((1, 1, INF))
    q = views.view_quats(80)[:1]
    lab = labels.view_labels(q, g, 80)
    assert lab["nearest"][0] == 0 or lab["dist_deg"][0, lab["nearest"][0]] < 1e-6
    assert lab["equally_right"][0].sum() >= 1


def test_equivalent_pairs_are_symmetric_and_empty_without_symmetry():
    assert len(labels.equivalent_view_pairs(symmetry.group((1, 1, 1)), 80, 1.0)) == 0
    pairs = labels.equivalent_view_pairs(symmetry.group((1, 1, 2)), 80, 1.0)
    assert len(pairs) > 0
    s = {tuple(p) for p in pairs.tolist()}
    assert all((j, i) in s for i, j in s)


@pytest.mark.parametrize("orders", [(1, 1, 1), (2, 2, 6), (4, 4, 4), (1, 1, INF), (2, 2, INF),
                                    (INF, 1, 1), (1, 2, 1)])
def test_bop_round_trip(orders):
    info = symmetry.to_bop(orders, diameter_m=0.1)
    assert symmetry.from_bop(info) == symmetry.normalize_orders(orders)
    for flat in info.get("symmetries_discrete", []):
        assert len(flat) == 16 and flat[3] == flat[7] == flat[11] == 0.0


@pytest.mark.parametrize("orders", symmetry.valid_triples() + [(2, 2, 6), (2, 1, 3), (1, 1, 5)])
def test_qa_label_math_agrees_with_the_writer_on_random_poses(orders):
    """QA's matrix-and-closure code (qa/label_math.py) and the writer's quaternion code
    (posemath.labels, rotations.allocentric) are two implementations of one definition."""
    from scenegen.qa import label_math

    rng = np.random.default_rng(7)
    R = rotations.random_rotations(rng, 40)
    t = np.column_stack([rng.uniform(-0.3, 0.3, (40, 2)), rng.uniform(0.3, 1.0, 40)])
    assert np.allclose(label_math.allocentric_matrix(R, t), rotations.allocentric(R, t), atol=1e-9)
    q = rotations.matrix_to_quat(R)
    assert np.allclose(label_math.quat_matrix(q), R, atol=1e-12)
    mine = [0 if math.isinf(o) else int(o) for o in orders]
    finite, axis = label_math.group(mine)
    if axis is None:  # with an axis QA keeps the rotations about it too (redundant, harmless)
        assert len(finite) == len(symmetry.group(orders).discrete)
    V = label_math.quat_matrix(views.view_quats(80))
    ours = label_math.view_distances_deg(R, V, mine)
    theirs = labels.view_labels(q, symmetry.group(orders), 80)["dist_deg"]
    assert np.abs(ours - theirs).max() < 1e-3


def test_the_amodal_raster_takes_exactly_the_pixel_centres_inside():
    from scenegen.crops.crop import fill_triangles

    # a rectangle (two triangles) from (2.3, 1.7) to (10.6, 8.2): centres x 3..10, y 2..8
    uv = np.array([[[2.3, 1.7], [10.6, 1.7], [10.6, 8.2]], [[2.3, 1.7], [10.6, 8.2], [2.3, 8.2]]])
    m = fill_triangles(uv, 20, 20)
    ys, xs = np.nonzero(m)
    assert m.sum() == 8 * 7 and (xs.min(), xs.max(), ys.min(), ys.max()) == (3, 10, 2, 8)
    # a disk as a 400-gon fan (off-grid centre; no pixel centre lies between its chords and
    # the circle), whole and partly off the canvas
    c, r = np.array([15.2, 14.9]), 7.3
    a = np.linspace(0, 2 * np.pi, 401)
    rim = c + r * np.stack([np.cos(a), np.sin(a)], 1)
    fan = np.stack([np.repeat(c[None], 400, 0), rim[:-1], rim[1:]], 1)
    yy, xx = np.mgrid[:40, :40]
    assert (fill_triangles(fan, 40, 40) == ((xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r)).all()
    cut = fill_triangles(fan - [10.0, 10.0], 12, 12)  # the disk's centre at (5.2, 4.9)
    assert (cut == ((xx[:12, :12] - 5.2) ** 2 + (yy[:12, :12] - 4.9) ** 2 <= r * r)).all()
    assert not fill_triangles(np.zeros((0, 3, 2)), 5, 5).any()
