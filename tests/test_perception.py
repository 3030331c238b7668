"""The perception builder: a scene graph from rendered RGB-D + instance segmentation only."""

import math
import time
import tomllib

import numpy as np
import pytest

from sgbench.builders import SceneView, build_graph, make_builder, validate_graph
from sgbench.builders.perception import (
    SceneRenderer,
    _spec_toml,
    fit_box,
    get_renderer,
    nearest_palette_colour,
    perception_view,
    scan_poses,
    write_ply,
)
from sgbench.quality import box_iou, score_graph
from sgbench.sim.spec import TaskSpec
from sgbench.sim.tasks import get_task_spec
from sgbench.text import make_text_encoder

TARGET = 2  # pole: the bowl at (7.5, 3.0) on the table


@pytest.fixture(scope="module")
def text_encoder():
    return make_text_encoder("hashing")


@pytest.fixture(scope="module")
def builder():
    return make_builder("perception")


@pytest.fixture(scope="module")
def pole_graph(builder, text_encoder):
    """The perception graph of pole / target 2 (builds the renderer once for the module)."""
    view = perception_view("pole", TARGET)
    graph = build_graph(view, builder, text_encoder, "hashing", cache=None)
    return view, graph


class NoGroundTruthView(SceneView):
    """A scene view whose privileged ground truth cannot be read."""

    def objects(self):
        raise AssertionError("the perception builder read the ground-truth object list")


def _by_tag(graph, tag):
    nodes = [n for n in graph.nodes if n.tag == tag]
    assert len(nodes) == 1, f"expected one {tag!r} node, got {graph.tags()}"
    return nodes[0]


def test_pole_graph_finds_table_pole_and_bowl_near_ground_truth(pole_graph):
    view, graph = pole_graph
    truth = {o.tag: o for o in view.objects()}
    assert {"table", "pole", "bowl", "white wall"} <= set(graph.tags())
    assert graph.tags().count("white wall") == 4
    for tag in ("table", "pole", "bowl"):
        node, obj = _by_tag(graph, tag), truth[tag]
        assert np.linalg.norm(node.center - obj.center_array) < 0.15, (tag, node.center, obj.center)
        assert np.allclose(node.extent, obj.extent_array, atol=0.1), (tag, node.extent, obj.extent)
    table = _by_tag(graph, "table")
    assert box_iou((table.center, table.extent, table.yaw), (truth["table"].center, truth["table"].extent, 0.0)) > 0.5
    assert _by_tag(graph, "pole").color == "red" and table.color == "wood" and _by_tag(graph, "bowl").color == "white"
    assert ("bowl", "on", "table") in graph.relations("on")
    assert all(0 < n.confidence < 1 for n in graph.nodes)


def test_graph_carries_the_fused_point_cloud(pole_graph):
    _, graph = pole_graph
    points, colors, labels = (graph.extras[k] for k in ("points", "colors", "labels"))
    assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 3
    assert colors.shape == points.shape and colors.min() >= 0 and colors.max() <= 1
    assert len(labels) == len(points) and set(np.unique(labels)) == set(range(-1, len(graph.nodes)))
    # the floor is kept, unlabelled, at z = 0; all points lie in the room
    assert np.allclose(points[labels == -1][:, 2], 0.0, atol=0.02)
    assert points[:, :2].min() > -0.05 and points[:, 0].max() < 8.05 and points[:, 1].max() < 6.05
    # each node's box holds its points
    for k, node in enumerate(graph.nodes):
        own = points[labels == k]
        assert len(own) >= 20
        assert np.all(np.abs(own[:, 2] - node.center[2]) <= node.extent[2] / 2 + 1e-3)


def test_builder_reads_no_object_poses(pole_graph, builder, text_encoder, monkeypatch):
    """Only images, depth, segmentation, camera parameters and actor names: no ground-truth
    list, no actor pose, no privileged environment accessor."""
    from mani_skill.utils.structs import Actor

    from sgbench.sim.env import SceneGraphNavEnv

    view, reference = pole_graph
    original = Actor.pose

    def forbidden(self):
        raise AssertionError(f"the perception builder read the pose of actor {self.name!r}")

    monkeypatch.setattr(Actor, "pose", property(forbidden, original.fset))
    for name in ("ground_truth_objects", "target_position"):
        monkeypatch.setattr(SceneGraphNavEnv, name, property(forbidden))
    blind = NoGroundTruthView(view.spec, TARGET, None, renderer_factory=lambda: get_renderer("pole"))
    graph = validate_graph(builder.build(blind, text_encoder), "perception", text_encoder.dim)
    with pytest.raises(AssertionError, match="pose of actor 'target'"):  # the trap was armed
        get_renderer("pole").env().built.target.pose
    assert graph.tags() == reference.tags()
    np.testing.assert_allclose(graph.to_tensor(), reference.to_tensor(), atol=1e-6)


def test_warm_scan_takes_under_ten_seconds(pole_graph, builder, text_encoder):
    view, _ = pole_graph
    other = SceneView(view.spec, 0, None, renderer_factory=view.renderer_factory)  # same task: same renderer
    t0 = time.perf_counter()
    graph = build_graph(other, builder, text_encoder, cache=None)
    elapsed = time.perf_counter() - t0
    assert elapsed < 10.0, graph.extras["timing"]
    assert graph.extras["frames"] == 6 * 8
    bowl = _by_tag(graph, "bowl")
    assert np.linalg.norm(bowl.center[:2] - np.array([7.5, 2.2])) < 0.1  # target 0 moved the bowl
    assert get_renderer("pole") is other.renderer() is view.renderer()


def test_perception_scores_well_but_below_ground_truth(pole_graph):
    view, graph = pole_graph
    scores = score_graph(graph, view)
    assert scores["miou"] > 0.85 and scores["mrecall"] > 0.85 and scores["mprecision"] > 0.9
    assert 0.3 < scores["box_iou"] < 1.0  # walls are seen as surfaces, thinner than their boxes
    assert scores["miou"] < 1.0


def test_ply_round_trips_through_open3d(pole_graph, tmp_path):
    import open3d as o3d

    _, graph = pole_graph
    path = write_ply(graph, tmp_path / "sub" / "pole.ply")
    assert path.exists() and not list(path.parent.glob("*.tmp*"))
    legacy = o3d.io.read_point_cloud(str(path))
    np.testing.assert_allclose(np.asarray(legacy.points), graph.extras["points"], atol=1e-6)
    np.testing.assert_allclose(np.asarray(legacy.colors), graph.extras["colors"], atol=1 / 255 + 1e-6)
    tensor = o3d.t.io.read_point_cloud(str(path))
    np.testing.assert_array_equal(tensor.point.labels.numpy().ravel(), graph.extras["labels"])


def test_ply_of_a_box_only_graph(text_encoder, tmp_path):
    import open3d as o3d

    view = SceneView(get_task_spec("pole"), 0, None)
    graph = build_graph(view, make_builder("ground-truth"), text_encoder, cache=None)
    path = write_ply(graph, tmp_path / "gt.ply")
    cloud = o3d.t.io.read_point_cloud(str(path))
    labels = cloud.point.labels.numpy().ravel()
    assert len(labels) > 1000 and set(np.unique(labels)) == set(range(len(graph.nodes)))


def test_random_chairs_sees_exactly_the_configurations_chairs(builder, text_encoder):
    spec = get_task_spec("random-chairs")
    for config in (0, 6):
        view = perception_view(spec, 1, config)
        graph = build_graph(view, builder, text_encoder, cache=None)
        chairs = [n for n in graph.nodes if n.tag == "chair"]
        truth = [o for o in view.objects() if o.tag == "chair"]
        assert len(chairs) == len(truth) == len(spec.chair_configs[config])
        for obj in truth:
            best = max(box_iou((n.center, n.extent, n.yaw), (obj.center, obj.extent, obj.yaw)) for n in chairs)
            assert best > 0.7
        assert {"blue wall", "yellow wall"} <= set(graph.tags())


def test_a_spec_of_ones_own_is_rendered_from_a_temporary_file(builder, text_encoder):
    data = get_task_spec("pole").model_dump(mode="json", exclude_none=True)
    data["name"] = "pole-moved"
    data["objects"][1]["center"] = [5.0, 2.0]  # the pole
    spec = TaskSpec.model_validate(data)
    graph = build_graph(perception_view(spec, 0), builder, text_encoder, cache=None)
    assert get_renderer(spec)._task_arg.endswith(".toml")
    pole = _by_tag(graph, "pole")
    assert np.linalg.norm(pole.center[:2] - np.array([5.0, 2.0])) < 0.05


def test_options_are_checked():
    builder = make_builder("perception", camera_size=64, viewpoints=2, headings=4, voxel_size=0.05,
                           max_depth=6.0, min_points=5, box="aligned")
    assert builder.camera_size == 64 and builder.box == "aligned" and not builder.stochastic
    for bad in (dict(camera_size=2), dict(voxel_size=0), dict(box="sphere"), dict(min_depth=5, max_depth=1),
                dict(viewpoints=0), dict(no_such_option=1)):
        with pytest.raises(ValueError):
            make_builder("perception", **bad)


def test_scan_poses_come_from_the_room_size():
    poses = scan_poses((8.0, 6.0), viewpoints=6, headings=8)
    assert poses.shape == (48, 3)
    assert sorted(set(np.round(poses[:, 0], 3))) == [1.333, 4.0, 6.667]
    assert sorted(set(np.round(poses[:, 1], 3))) == [1.5, 4.5]
    assert np.all((-math.pi <= poses[:, 2]) & (poses[:, 2] < math.pi))
    assert len(scan_poses((3.0, 3.0), viewpoints=1, headings=5)) == 5


def test_fit_box_recovers_yaw_and_keeps_round_things_aligned():
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.5, 0.5, (4000, 3)) * np.array([1.0, 2.0, 0.7])
    yaw = 0.5
    c, s = math.cos(yaw), math.sin(yaw)
    points = local @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + np.array([3.0, 2.0, 0.35])
    centre, extent, got = fit_box(points)
    assert abs(got - yaw) < 0.02 and np.allclose(centre, [3.0, 2.0, 0.35], atol=0.02)
    assert np.allclose(extent, [1.0, 2.0, 0.7], atol=0.03)
    angle = rng.uniform(0, 2 * math.pi, 2000)
    disc = np.stack([0.3 * np.cos(angle), 0.3 * np.sin(angle), rng.uniform(0, 1, 2000)], axis=1)
    centre, extent, got = fit_box(disc)
    assert got == 0.0 and np.allclose(extent[:2], 0.6, atol=0.01)
    _, extent, _ = fit_box(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), min_extent=0.02)
    assert np.all(extent >= 0.02)


def test_palette_colour_of_rendered_means():
    assert nearest_palette_colour(np.array([0.65, 0.1, 0.1])) == "red"
    assert nearest_palette_colour(np.array([0.2, 0.31, 0.52])) == "blue"
    assert nearest_palette_colour(np.array([0.57, 0.47, 0.36])) == "wood"


def test_renderer_rejects_another_tasks_scene():
    renderer = SceneRenderer("pole")
    with pytest.raises(ValueError, match="cannot render"):
        renderer.render(SceneView(get_task_spec("two-wall"), 0, None), np.zeros((1, 3)))


def test_spec_toml_round_trips():
    for task in ("pole", "two-wall", "random-chairs"):
        spec = get_task_spec(task)
        again = TaskSpec.model_validate(tomllib.loads(_spec_toml(spec)))
        assert again.content_hash == spec.content_hash
