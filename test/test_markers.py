# Copyright 2026 grkoa_planner developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""grkoa_msgs_py.markers: the scenario as a MarkerArray (built and serialised, no ROS graph)."""

from builtin_interfaces.msg import Time
from grkoa_msgs_py import markers as mk
from grkoa_planner.resources import config_path
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray


@pytest.fixture(scope='module')
def forest():
    return Scenario.from_yaml(config_path('complex_forest.yaml'))


def by_key(array):
    """(ns, id) -> marker, for every ADD marker; asserts that keys are unique."""
    out = {}
    for m in array.markers:
        if m.action == Marker.ADD:
            assert (m.ns, m.id) not in out, (m.ns, m.id)
            out[(m.ns, m.id)] = m
    return out


def xyz(points):
    return np.array([[p.x, p.y, p.z] for p in points])


def test_the_array_starts_with_deleteall_and_every_marker_is_in_the_scenario_frame(forest):
    scenario = forest.replace(frame_id='world')
    array = mk.scenario_markers(scenario)
    assert array.markers[0].action == Marker.DELETEALL
    assert all(m.action == Marker.ADD for m in array.markers[1:])
    assert {m.header.frame_id for m in array.markers} == {'world'}
    assert all(m.header.stamp == Time() for m in array.markers)  # "latest transform"
    assert {m.ns for m in array.markers[1:]} <= set(mk.NAMESPACES)
    stamp = Time(sec=7, nanosec=8)
    assert {m.header.stamp.sec for m in mk.scenario_markers(scenario, stamp=stamp).markers} == {7}


def test_threats_have_a_cylinder_two_bands_and_a_label_each(forest):
    array = by_key(mk.scenario_markers(forest))
    d, s = forest.uav_diameter, forest.safety_margin
    lo, hi = forest.bounds_min, forest.bounds_max
    assert forest.n_threats > 0
    for k in range(forest.n_threats):
        x, y, r = forest.threats_x[k], forest.threats_y[k], forest.threats_radius[k]
        for ns, radius in (
            (mk.NS_THREATS, r),
            (mk.NS_COLLISION, r + d),
            (mk.NS_SAFETY, r + d + s),
        ):
            m = array[(ns, k)]
            assert m.type == Marker.CYLINDER
            assert (m.scale.x, m.scale.y) == pytest.approx((2 * radius, 2 * radius))
            assert m.scale.z == pytest.approx(hi[2] - lo[2])  # the box's height
            p = m.pose.position
            assert (p.x, p.y, p.z) == pytest.approx((x, y, (lo[2] + hi[2]) / 2))
        # The bands are see-through and fainter outwards; the cylinder is the most solid.
        alphas = [array[(ns, k)].color.a for ns in (mk.NS_THREATS, mk.NS_COLLISION, mk.NS_SAFETY)]
        assert alphas == sorted(alphas, reverse=True) and alphas[1] < 1.0
        assert array[(mk.NS_LABELS, k)].text == f'threat {k}'
    assert (mk.NS_THREATS, forest.n_threats) not in array


def test_a_scenario_without_threats_has_no_threat_markers_and_deleteall_clears_old_ones(forest):
    bare = forest.replace(threats_x=(), threats_y=(), threats_radius=())
    array = mk.scenario_markers(bare)
    assert not [m for m in array.markers if m.ns.startswith('threats')]
    # What removes the threats of an earlier array from a viewer: DELETEALL, first.
    assert array.markers[0].action == Marker.DELETEALL


def test_threats_are_read_through_threat_arrays(forest, monkeypatch):
    monkeypatch.setattr(
        mk, 'threat_arrays', lambda s: (np.array([50.0]), np.array([40.0]), np.array([3.0]))
    )
    array = by_key(mk.scenario_markers(forest))
    threats = [key for key in array if key[0] == mk.NS_THREATS]
    assert threats == [(mk.NS_THREATS, 0)]
    assert array[threats[0]].pose.position.y == 40.0


def test_terrain_is_a_bounded_triangle_mesh_at_the_terrain_height(forest):
    m = by_key(mk.scenario_markers(forest))[(mk.NS_TERRAIN, 0)]
    assert m.type == Marker.TRIANGLE_LIST
    assert (m.scale.x, m.scale.y, m.scale.z) == (1.0, 1.0, 1.0)  # points are not scaled
    g = mk.TERRAIN_GRID
    assert len(m.points) == 3 * 2 * (g - 1) ** 2 == len(m.colors)
    P = xyz(m.points)
    np.testing.assert_allclose(P[:, 2], forest.terrain_height(P[:, 0], P[:, 1]), atol=1e-9)
    lo, hi = forest.bounds_min, forest.bounds_max
    assert P[:, 0].min() == lo[0] and P[:, 0].max() == hi[0]
    assert P[:, 1].min() == lo[1] and P[:, 1].max() == hi[1]
    # Every triangle faces up (counter-clockwise seen from above).
    T = P.reshape(-1, 3, 3)
    normal_z = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])[:, 2]
    assert np.all(normal_z > 0)


def test_terrain_colour_follows_height(forest):
    m = by_key(mk.scenario_markers(forest, terrain_grid=30))[(mk.NS_TERRAIN, 0)]
    z = xyz(m.points)[:, 2]
    rgb = np.array([[c.r, c.g, c.b] for c in m.colors])
    low, high = int(np.argmin(z)), int(np.argmax(z))
    np.testing.assert_allclose(rgb[low], mk.TERRAIN_RAMP[0], atol=1e-6)
    np.testing.assert_allclose(rgb[high], mk.TERRAIN_RAMP[-1], atol=1e-6)
    assert all(c.a == 1.0 for c in m.colors)
    # The same height, the same colour.
    same = np.isclose(z, z[high])
    assert np.ptp(rgb[same], axis=0).max() < 1e-6


def test_terrain_grid_is_bounded(forest):
    with pytest.raises(ValueError):
        mk.terrain_mesh(forest, grid=1)
    with pytest.raises(ValueError):
        mk.terrain_mesh(forest, grid=mk.MAX_TERRAIN_GRID + 1)
    flat = forest.replace(hills_height=np.zeros(forest.n_hills))
    vertices, triangles = mk.terrain_mesh(flat, grid=3)
    assert vertices.shape == (9, 3) and triangles.shape == (8, 3)
    np.testing.assert_array_equal(
        mk.terrain_colors(vertices[:, 2]), np.tile(mk.TERRAIN_RAMP[0], (9, 1))
    )


def test_bounds_are_the_twelve_edges_of_the_box(forest):
    m = by_key(mk.scenario_markers(forest))[(mk.NS_BOUNDS, 0)]
    assert m.type == Marker.LINE_LIST and len(m.points) == 24 and m.scale.x > 0
    P = xyz(m.points).reshape(12, 2, 3)
    lo, hi = forest.bounds_min, forest.bounds_max
    for a, b in P:
        assert np.count_nonzero(a != b) == 1  # parallel to an axis
        for p in (a, b):
            assert np.all((p == lo) | (p == hi))  # corners only
    assert len({tuple(sorted(map(tuple, e))) for e in P}) == 12


def test_start_goal_waypoints_and_path(forest):
    waypoints = np.array([[30.0, 30.0, 80.0], [60.0, 60.0, 120.0]])
    path = np.linspace(forest.start, forest.goal, 10)
    array = by_key(
        mk.scenario_markers(forest, start=(20.0, 20.0, 60.0), waypoints=waypoints, path=path)
    )
    s, g = array[(mk.NS_START, 0)], array[(mk.NS_GOAL, 0)]
    assert s.type == g.type == Marker.SPHERE
    assert (s.pose.position.x, s.pose.position.y, s.pose.position.z) == (20.0, 20.0, 60.0)
    assert [g.pose.position.x, g.pose.position.y, g.pose.position.z] == list(forest.goal)
    w = array[(mk.NS_WAYPOINTS, 0)]
    assert w.type == Marker.SPHERE_LIST
    np.testing.assert_array_equal(xyz(w.points), waypoints)
    p = array[(mk.NS_PATH, 0)]
    assert p.type == Marker.LINE_STRIP
    np.testing.assert_array_equal(xyz(p.points), path)
    # Without them, neither is drawn; start and goal default to the scenario's.
    plain = by_key(mk.scenario_markers(forest))
    assert (mk.NS_WAYPOINTS, 0) not in plain and (mk.NS_PATH, 0) not in plain
    start = plain[(mk.NS_START, 0)].pose.position
    assert [start.x, start.y, start.z] == list(forest.start)
    assert (mk.NS_PATH, 0) not in by_key(mk.scenario_markers(forest, path=np.zeros((0, 3))))


def test_every_marker_has_a_unit_orientation_and_a_visible_size(forest):
    array = mk.scenario_markers(forest, waypoints=np.ones((3, 3)), path=np.ones((4, 3)))
    for m in array.markers[1:]:
        o = m.pose.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0)
        assert m.color.a > 0
        if m.type in (Marker.LINE_LIST, Marker.LINE_STRIP):
            assert m.scale.x > 0
        elif m.type == Marker.TEXT_VIEW_FACING:
            assert m.scale.z > 0
        else:
            assert min(m.scale.x, m.scale.y, m.scale.z) > 0


def test_the_array_survives_cdr_and_ids_are_stable(forest):
    array = mk.scenario_markers(forest, waypoints=np.ones((3, 3)))
    back = deserialize_message(serialize_message(array), MarkerArray)
    assert [(m.ns, m.id, m.type, m.action) for m in back.markers] == [
        (m.ns, m.id, m.type, m.action) for m in array.markers
    ]
    np.testing.assert_array_equal(xyz(back.markers[1].points), xyz(array.markers[1].points))
    again = mk.scenario_markers(forest, waypoints=np.ones((3, 3)))
    assert [(m.ns, m.id) for m in again.markers] == [(m.ns, m.id) for m in array.markers]


# ---- the two parts the node sends -------------------------------------------------------------
def test_the_world_and_the_plan_parts_make_up_the_whole_array(forest):
    P = np.linspace(forest.start, forest.goal, 50)
    whole = mk.scenario_markers(forest, waypoints=P[10:40:10], path=P)
    world = mk.world_markers(forest)
    plan = mk.plan_markers(forest, waypoints=P[10:40:10], path=P)
    for part in (world, plan):
        assert part.markers[0].action == Marker.DELETEALL  # each replaces its own topic's
    assert [(m.ns, m.id, m.type) for m in world.markers + plan.markers[1:]] == [
        (m.ns, m.id, m.type) for m in whole.markers
    ]
    assert {m.ns for m in world.markers[1:]} == {
        mk.NS_TERRAIN,
        mk.NS_BOUNDS,
        mk.NS_THREATS,
        mk.NS_COLLISION,
        mk.NS_SAFETY,
        mk.NS_LABELS,
    }
    assert {m.ns for m in plan.markers[1:]} == {
        mk.NS_START,
        mk.NS_GOAL,
        mk.NS_WAYPOINTS,
        mk.NS_PATH,
    }


def test_the_plan_part_is_small(forest):
    # What a streamed start re-sends: the start and the goal (and the plan's path), not the
    # terrain mesh.
    P = np.linspace(forest.start, forest.goal, 100)
    world = len(serialize_message(mk.world_markers(forest)))
    plan = len(serialize_message(mk.plan_markers(forest, waypoints=P[::20], path=P)))
    assert plan < 8_000 and world > 100 * plan
