"""Task specs: the shipped ones load; bad ones fail naming the file and the field."""

from pathlib import Path

import pytest

from sgbench.sim.spec import TaskSpecError, load_task_spec
from sgbench.sim.tasks import TASKS, TASKS_DIR, get_task_spec

POLE = (TASKS_DIR / "pole.toml").read_text()


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def test_shipped_tasks_match_the_paper():
    pole, two_wall, chairs = (get_task_spec(n) for n in ("pole", "two-wall", "random-chairs"))
    assert len(pole.targets) == 5 and {o.tag for o in pole.objects} == {"table", "pole"}
    assert next(o for o in pole.objects if o.tag == "pole").color == "red"
    assert len(two_wall.targets) == 6 and len({t.on for t in two_wall.targets}) == 2
    assert {two_wall.room.wall_color("west"), two_wall.room.wall_color("east")} == {"blue", "yellow"}
    for t in two_wall.targets:  # the command names the colour of the wall by the target's table
        colour = "blue" if t.position[0] < 4 else "yellow"
        assert f"{colour} wall" in t.command
    assert sum(o.shape == "cylinder" for o in two_wall.objects) == 4
    assert sum(o.tag == "box" for o in two_wall.objects) == 2
    assert len(chairs.chair_configs) == 9
    assert sorted({len(c) for c in chairs.chair_configs}) == [0, 1, 2, 3]
    assert {ch.color for c in chairs.chair_configs for ch in c} == {"red", "black"}
    assert all(s.episode.max_steps == 512 and s.episode.success_distance == 1.1
               and s.episode.success_angle_deg == 13.0 for s in (pole, two_wall, chairs))
    assert sorted(TASKS.names()) == ["pole", "random-chairs", "two-wall"]


def test_unknown_field_names_file_and_field(tmp_path):
    path = write(tmp_path, POLE.replace('color = "red"', 'colr = "red"\ncolor = "red"'))
    with pytest.raises(TaskSpecError) as err:
        load_task_spec(path)
    msg = str(err.value)
    assert str(path) in msg and "objects[1].colr" in msg and "unknown field" in msg


def test_unknown_colour_names_file_and_field(tmp_path):
    path = write(tmp_path, POLE.replace('color = "red"', 'color = "pink"'))
    with pytest.raises(TaskSpecError) as err:
        load_task_spec(path)
    msg = str(err.value)
    assert str(path) in msg and "objects[1].color" in msg and "pink" in msg and "known colours" in msg


def test_target_inside_obstacle_names_file_and_field(tmp_path):
    # move the pole onto the third target's position: the bowl would be inside it
    path = write(tmp_path, POLE.replace("center = [6.0, 3.0]", "center = [7.5, 3.0]"))
    with pytest.raises(TaskSpecError) as err:
        load_task_spec(path)
    msg = str(err.value)
    assert str(path) in msg and "targets[2].position" in msg and "inside the obstacle 'pole'" in msg


def test_target_not_on_its_table_and_unknown_support(tmp_path):
    path = write(tmp_path, POLE.replace("position = [7.5, 2.2, 0.7]", "position = [5.0, 1.0, 0.7]"))
    with pytest.raises(TaskSpecError, match=r"targets\[0\]\.position: .* is not on 'table'"):
        load_task_spec(path)
    path = write(tmp_path, POLE.replace('on = "table"', 'on = "desk"', 1))
    with pytest.raises(TaskSpecError, match=r"targets\[0\]\.on: no object with id 'desk'"):
        load_task_spec(path)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(TaskSpecError, match="no such task spec file"):
        load_task_spec(tmp_path / "nope.toml")
    with pytest.raises(TaskSpecError, match="not valid TOML"):
        load_task_spec(write(tmp_path, "name = [unclosed"))


def test_content_hash_ignores_formatting(tmp_path):
    path = write(tmp_path, "# a comment\n" + POLE.replace(" = ", "="))
    assert load_task_spec(path).content_hash == get_task_spec("pole").content_hash
    changed = write(tmp_path, POLE.replace("radius = 0.1", "radius = 0.12"))
    assert load_task_spec(changed).content_hash != get_task_spec("pole").content_hash
