"""Study grids: seeds, TOML grid files, task ids, config overrides, and
their errors. Every error is a StudyError, a ValueError through
sapsom_rs.SapSomError, whose message names what is wrong."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from sapsom_rs import SapSomError
from sapsom_rs.recipes import PAPER
from sapsom_rs.studies import Grid, Setting, StudyError, Task, parse_seeds, read_grid
from sapsom_rs.studies.experiments import EXPERIMENTS, apply_overrides, reproduce_config


def test_study_error_is_a_value_error() -> None:
    assert issubclass(StudyError, SapSomError)
    assert issubclass(StudyError, ValueError)


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("0-19", tuple(range(20))),
        ("3", (3,)),
        ("0-2,10, 12-13", (0, 1, 2, 10, 12, 13)),
        ("7-7", (7,)),
    ],
)
def test_parse_seeds(text: str, seeds: tuple[int, ...]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "is not a seed"),
        ("a-3", "is not a seed"),
        ("5-2", "not a range"),
        ("-3", "is not a seed"),
        ("0-3,2", "listed twice"),
        ("1,,2", "is not a seed"),
    ],
)
def test_bad_seeds(text: str, message: str) -> None:
    with pytest.raises(StudyError, match=message):
        parse_seeds(text)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return path


def test_grid_file_product_and_named_settings(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
        experiment = "reproduce"
        seeds = "0-2"
        backend = "native"
        [base]
        quick = true
        [base.balancing]
        episodes = 5
        [grid]
        rows = [6, 8]
        "qlearning.episodes" = [50, 100]
        [[settings]]
        name = "a"
        [[settings]]
        name = "b"
        cols = 6
        """,
    )
    grid = read_grid(path, experiment="reproduce")
    assert grid.seeds == (0, 1, 2)
    assert len(grid.settings) == 2 * 2 * 2
    first = grid.settings[0]
    assert first.name == "a, rows=6, qlearning.episodes=50"
    assert first.params == {
        "backend": "native",
        "quick": True,
        "balancing.episodes": 5,
        "rows": 6,
        "qlearning.episodes": 50,
    }
    assert grid.settings[-1].params["cols"] == 6
    assert len(grid.tasks()) == 8 * 3
    # The command's seeds and backend win over the file's.
    again = read_grid(path, experiment="reproduce", seeds=(4,), backend="gymnasium")
    assert again.seeds == (4,)
    assert {s.params["backend"] for s in again.settings} == {"gymnasium"}


def test_grid_file_without_settings_names_them_by_parameters(tmp_path: Path) -> None:
    path = write(tmp_path, "[grid]\nrows = [6, 8]\n")
    grid = read_grid(path, experiment="beyond", seeds=(0,))
    assert [s.name for s in grid.settings] == ["rows=6", "rows=8"]
    assert all(s.params["backend"] == "gymnasium" for s in grid.settings)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seeds = [0, 1", "not valid TOML"),
        ('seeds = "0-1"\nsetting = 3', "unknown keys \\['setting'\\]"),
        ('experiment = "beyond"\nseeds = "0"', "is a grid for 'beyond', not for 'reproduce'"),
        ("[base]\nrows = 8", "names no seeds"),
        ('seeds = "0"\n[grid]\nrows = 8', "\\[grid\\] rows must be a non-empty array"),
        ('seeds = "0"\n[grid]\nrows = []', "\\[grid\\] rows must be a non-empty array"),
        ('seeds = "0"\nsettings = 3', "settings must be an array of tables"),
        ('seeds = "0"\n[[settings]]\nname = 3', "name must be a string"),
        ('seeds = "3-1"', "not a range"),
        (
            'seeds = "0"\n[[settings]]\nname = "x"\nrows = 8\n[[settings]]\nname = "x"',
            "names must differ",
        ),
        ('seeds = "0"\n[[settings]]\nrows = 8\n[[settings]]\nrows = 8', "same parameters"),
    ],
)
def test_bad_grid_files(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(StudyError, match=message):
        read_grid(write(tmp_path, text), experiment="reproduce")


def test_task_id_is_a_hash_of_experiment_params_and_seed() -> None:
    setting = Setting("mine", {"rows": 8, "backend": "native"})
    task = Task("reproduce", setting, 3)
    key = {"experiment": "reproduce", "params": {"backend": "native", "rows": 8}, "seed": 3}
    canonical = json.dumps(key, sort_keys=True, separators=(",", ":"))
    assert task.id == hashlib.sha256(canonical.encode()).hexdigest()[:16]
    # The name is not part of it, the order of the parameters neither.
    renamed = Task("reproduce", Setting("other", {"backend": "native", "rows": 8}), 3)
    assert renamed.id == task.id
    assert Task("reproduce", setting, 4).id != task.id
    assert Task("beyond", setting, 3).id != task.id
    assert Task("reproduce", Setting("mine", {"rows": 9, "backend": "native"}), 3).id != task.id


def test_grid_needs_settings_and_seeds() -> None:
    with pytest.raises(StudyError, match="at least one seed"):
        Grid.single("reproduce", (), {})
    with pytest.raises(StudyError, match="at least one setting"):
        Grid("reproduce", (), (0,))


def test_overrides_set_nested_fields() -> None:
    config = reproduce_config(
        {
            "quick": True,
            "backend": "native",
            "rows": 6,
            "balancing.episodes": 7,
            "controlled_tilt.theta_dot_goals": [0.5, 1],
            "controlled_tilt.theta_goal": 0,
            "beyond.recipe.planning.discount": 0.9,
            "beyond.recipe.recognition_weights": [1, 1, 1, 1],
            "beyond.ablation": False,
        },
        seed=5,
    )
    assert (config.seed, config.backend, config.quick) == (5, "native", True)
    assert config.rows == 6
    assert config.balancing.episodes == 7
    assert config.controlled_tilt.theta_dot_goals == (0.5, 1)
    assert config.controlled_tilt.theta_goal == 0.0
    assert isinstance(config.controlled_tilt.theta_goal, float)
    assert config.beyond.recipe.planning.discount == 0.9
    assert config.beyond.recipe.recognition_weights == (1, 1, 1, 1)
    assert config.beyond.ablation is False
    assert reproduce_config({"beyond.recipe": "paper"}, 0).beyond.recipe == PAPER
    # The paper's budgets without "quick".
    assert reproduce_config({}, 0).train_episodes == 3000


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"row": 8}, "ReproduceConfig has no field 'row'"),
        ({"balancing.episode": 8}, "BalancingConfig has no field 'episode'"),
        ({"rows.x": 8}, "int has no fields"),
        ({"rows": "8"}, "rows must be like 16 \\(int\\), got '8'"),
        ({"rows": 8.5}, "rows must be like 16"),
        ({"beyond.ablation": 1}, "beyond.ablation must be like True"),
        ({"balancing.episodes": True}, "must be like 100"),
        ({"seed": 3}, "seed is not a parameter"),
        ({"quick": "yes"}, "quick must be true or false"),
        ({"backend": "mujoco"}, "backend must be one of"),
        ({"beyond.recipe": "best"}, "unknown recipe 'best'"),
    ],
)
def test_bad_overrides(params: dict[str, object], message: str) -> None:
    with pytest.raises(StudyError, match=message):
        EXPERIMENTS["reproduce"].check(params)  # type: ignore[arg-type]


def test_apply_overrides_leaves_the_original() -> None:
    base = reproduce_config({}, 0)
    changed = apply_overrides(base, {"rows": 4})
    assert (base.rows, changed.rows) == (16, 4)
