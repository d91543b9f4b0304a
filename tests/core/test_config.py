"""Config files (core/config.py, core/schema.py): the shipped files, and one-line errors naming the dotted path.

The shipped files also hold the simulated lab's sections (physics, control, ...), which the
lab reads through its extension of ``Config``. The problems below are built from the
learning core's sections of paper.yaml and read with the core's own ``Config``.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from pathlib import Path

import pytest
import yaml

from pushlab.core.actions import ActionSet
from pushlab.core.config import Config, load_config, parse_config
from pushlab.core.qlearning import LearningConfig
from pushlab.core.schema import MAX_NODES, ConfigError, bounded, build_from_yaml, load_yaml

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "assets" / "configs" / "paper.yaml"
TINY = ROOT / "assets" / "configs" / "tiny.yaml"

UNSET = object()
MAX_CONFIG_BYTES = 1 << 20  # 1 MiB: larger files are refused unread
CORE_SECTIONS = tuple(f.name for f in dataclasses.fields(Config))


def core_sections(path: Path) -> dict:
    """The learning core's sections of a shipped config file."""
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    return {name: data[name] for name in CORE_SECTIONS}


def paper_data() -> dict:
    return core_sections(PAPER)


def core_config(path: Path) -> Config:
    return parse_config(yaml.safe_dump(core_sections(path)), str(path))


def write_config(tmp_path: Path, data, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def with_value(section: str, key: str, value) -> dict:
    """paper.yaml with one value changed (UNSET: the key removed)."""
    data = copy.deepcopy(paper_data())
    if value is UNSET:
        del data[section][key]
    else:
        data[section][key] = value
    return data


def config_error(path: Path) -> ConfigError:
    """The ConfigError of loading ``path``, checked to be a single line."""
    with pytest.raises(ConfigError) as info:
        load_config(path)
    text = str(info.value)
    assert "\n" not in text and "\r" not in text, f"message is not one line: {text!r}"
    assert type(info.value) is ConfigError
    return info.value


def assert_error(tmp_path: Path, data, dotted: str, message: str) -> None:
    path = write_config(tmp_path, data)
    err = config_error(path)
    assert str(err) == f"{path}: {dotted}: {message}"
    assert err.path == dotted
    assert err.message == message
    assert err.source == str(path)


# --- the shipped files ----------------------------------------------------------------------


def test_core_sections_are_the_five_of_the_spec():
    assert CORE_SECTIONS == ("state", "actions", "learning", "ga", "arbitration")


@pytest.mark.parametrize("path", [PAPER, TINY], ids=["paper", "tiny"])
def test_shipped_files_load_with_the_lab_sections(path):
    from pushlab.robots.config import LabConfig  # the lab's extension of Config, which the shipped files are written for

    cfg = load_config(path, LabConfig)
    assert isinstance(cfg, Config)
    assert core_config(path) == Config(**{name: getattr(cfg, name) for name in CORE_SECTIONS})


def test_paper_yaml_holds_the_papers_values():
    cfg = core_config(PAPER)
    assert isinstance(cfg, Config)
    lr = cfg.learning
    assert (lr.algorithm, lr.epsilon, lr.mu, lr.tau0, lr.tau_decay, lr.tau_min) == ("sequential", 0.9, 0.8, 0.99, 0.999, 0.02)
    ga = cfg.ga
    assert ga.population == 10
    assert ga.crossover_fraction == 0.2
    assert ga.mutation_rate == 0.5
    assert ga.sweep_fitness == 10
    assert ga.weights == (0.4, 0.3, 0.05, 0.1, 0.15)
    assert (ga.fitness_threshold, ga.max_generations) == (0.9, 30)
    assert (ga.force_min, ga.force_max) == (30, 60)
    # eta p / 2 = 1 pair of offspring, (1 - eta) p = 8 kept members.
    assert (ga.n_pairs, ga.n_kept) == (1, 8)
    assert cfg.arbitration.rl_probability == 0.7
    st = cfg.state
    assert (st.n_theta, st.n_sectors, st.detection_range) == (8, 16, 72)
    assert st.measured_from == "outline" and st.walls_are_obstacles is True
    assert st.n_states == 8 * 2**16
    # The paper's Fig. 4 as paper.yaml reads it: 12 contact points x 1 beta x 2 forces = 24 pushes, then sweep and hold.
    assert cfg.actions.forces == (30, 60) and cfg.actions.betas_deg == (0,)
    assert cfg.actions.exclusion == "location"
    actions = ActionSet(cfg.actions, 120, 80)
    assert (actions.n_push, actions.sweep, actions.hold, actions.size) == (24, 24, 25, 26)
    assert len(actions.contact_xy) == 12


def test_tiny_yaml_loads():
    cfg = core_config(TINY)
    assert cfg.state.n_theta == 4
    assert cfg.actions.contact_fractions == (0.0,)
    assert cfg.ga.max_generations == 5
    assert ActionSet(cfg.actions, 120, 80).n_push == 8


@pytest.mark.parametrize("path", [PAPER, TINY], ids=["paper", "tiny"])
def test_config_keeps_every_value_as_written(path, tmp_path):
    cfg = load_config(write_config(tmp_path, core_sections(path), "core.yaml"))
    assert cfg.to_dict() == core_sections(path)
    assert parse_config(yaml.safe_dump(cfg.to_dict())) == cfg


def test_config_values_have_the_declared_types_and_are_frozen():
    cfg = core_config(PAPER)
    assert type(cfg.state.detection_range) is float  # written as 72
    assert type(cfg.state.n_theta) is int
    assert type(cfg.actions.forces) is tuple and all(type(f) is float for f in cfg.actions.forces)
    hash(cfg)  # frozen all the way down: tuples, not lists
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.learning.epsilon = 0.5


@pytest.mark.parametrize(
    "section, key, value",
    [
        ("learning", "tau_decay", 1.0),  # le=1: the end is allowed
        ("arbitration", "rl_probability", 0.0),
        ("arbitration", "rl_probability", 1.0),
        ("ga", "mutation_rate", 0.0),
        ("state", "n_theta", 1),
        ("state", "n_sectors", 32),
        ("learning", "tau_min", 0.99),  # equal to tau0
        ("learning", "epsilon", 1e-9),
    ],
)
def test_values_at_the_ends_of_their_ranges_load(tmp_path, section, key, value):
    cfg = load_config(write_config(tmp_path, with_value(section, key, value), "edge.yaml"))
    assert getattr(getattr(cfg, section), key) == value


# --- the message of each kind of problem ---------------------------------------------------


def test_message_without_a_source_is_path_and_rule():
    text = yaml.safe_dump(with_value("learning", "epsilon", 1.7))
    with pytest.raises(ConfigError) as info:
        parse_config(text)
    assert str(info.value) == "learning.epsilon: must be in (0, 1), got 1.7"


def test_unknown_top_level_key(tmp_path):
    data = paper_data()
    data["extra"] = 1
    assert_error(tmp_path, data, "extra", "unknown key (known keys here: state, actions, learning, ga, arbitration)")


def test_unknown_nested_key(tmp_path):
    data = with_value("learning", "epsilonn", 0.5)
    assert_error(tmp_path, data, "learning.epsilonn", "unknown key (known keys here: algorithm, epsilon, mu, tau0, tau_decay, tau_min, tau_on_load, sequential_tables, sequential_next_max)")


def test_missing_section(tmp_path):
    data = paper_data()
    del data["ga"]
    assert_error(tmp_path, data, "ga", "missing required key")


def test_missing_nested_key(tmp_path):
    assert_error(tmp_path, with_value("learning", "mu", UNSET), "learning.mu", "missing required key")


@pytest.mark.parametrize(
    "section, key, value, message",
    [
        ("learning", "epsilon", "0.9", "must be a number, got '0.9'"),
        ("learning", "mu", True, "must be a number, got True"),
        ("learning", "epsilon", None, "must be a number, got nothing (null)"),
        ("state", "n_theta", True, "must be an integer, got True"),
        ("state", "n_theta", 8.0, "must be an integer, got 8.0"),
        ("state", "n_theta", 8.5, "must be an integer, got 8.5"),
        ("state", "n_theta", "8", "must be an integer, got '8'"),
        ("state", "detection_range", [72], "must be a number, got a list"),
        ("state", "n_theta", [8], "must be an integer, got a list"),
        ("state", "measured_from", {"a": 1}, "must be a string, got a mapping"),
        ("actions", "forces", {"low": 30, "high": 60}, "must be a list, got a mapping"),
        ("actions", "forces", 30, "must be a list, got 30"),
        ("actions", "forces", "30, 60", "must be a list, got '30, 60'"),
        ("state", "walls_are_obstacles", 1, "must be true or false, got 1"),
        ("state", "walls_are_obstacles", "yes", "must be true or false, got 'yes'"),
        ("learning", "algorithm", 1, "must be a string, got 1"),
    ],
)
def test_wrong_type(tmp_path, section, key, value, message):
    assert_error(tmp_path, with_value(section, key, value), f"{section}.{key}", message)


@pytest.mark.parametrize("section", ["state", "actions", "learning", "ga", "arbitration"])
def test_section_that_is_not_a_mapping(tmp_path, section):
    data = paper_data()
    data[section] = [1, 2]
    assert_error(tmp_path, data, section, "must be a mapping, got a list")


@pytest.mark.parametrize(
    "section, key, value, message",
    [
        ("learning", "epsilon", 1.7, "must be in (0, 1), got 1.7"),
        ("learning", "epsilon", 0.0, "must be in (0, 1), got 0.0"),
        ("learning", "mu", -0.5, "must be in (0, 1), got -0.5"),
        ("learning", "tau0", 0.0, "must be > 0, got 0.0"),
        ("learning", "tau_decay", 1.5, "must be in (0, 1], got 1.5"),
        ("arbitration", "rl_probability", 1.5, "must be in [0, 1], got 1.5"),
        ("arbitration", "rl_probability", -0.1, "must be in [0, 1], got -0.1"),
        ("state", "n_sectors", 40, "must be in [4, 32], got 40"),
        ("state", "n_theta", 0, "must be in [1, 360], got 0"),
        ("state", "detection_range", -5.5, "must be > 0, got -5.5"),
        ("state", "outline_spacing", 20.5, "must be in (0, 20], got 20.5"),
        ("ga", "population", 3, "must be in [4, 1000], got 3"),
        ("ga", "max_generations", 0, "must be in [1, 10000], got 0"),
        ("ga", "beta_max_deg", 90.0, "must be in [0, 90), got 90.0"),
    ],
)
def test_out_of_range(tmp_path, section, key, value, message):
    assert_error(tmp_path, with_value(section, key, value), f"{section}.{key}", message)


@pytest.mark.parametrize(
    "section, key, literal, dotted, message",
    [
        ("learning", "epsilon", ".nan", "learning.epsilon", "must be a finite number, got nan"),
        ("learning", "tau0", ".inf", "learning.tau0", "must be a finite number, got inf"),
        ("learning", "tau0", "-.inf", "learning.tau0", "must be a finite number, got -inf"),
        ("state", "detection_range", ".NaN", "state.detection_range", "must be a finite number, got nan"),
        ("actions", "forces", "[30, .inf]", "actions.forces[1]", "must be a finite number, got inf"),
    ],
)
def test_non_finite_number(tmp_path, section, key, literal, dotted, message):
    text = yaml.safe_dump(with_value(section, key, "SENTINEL-VALUE"))
    assert text.count("SENTINEL-VALUE") == 1
    path = tmp_path / "nonfinite.yaml"
    path.write_text(text.replace("SENTINEL-VALUE", literal), encoding="utf-8")  # as a user writes it
    err = config_error(path)
    assert str(err) == f"{path}: {dotted}: {message}"


@pytest.mark.parametrize(
    "section, key, value, message",
    [
        ("learning", "algorithm", "double", "must be one of sequential, single, team, got 'double'"),
        ("learning", "algorithm", "Sequential", "must be one of sequential, single, team, got 'Sequential'"),
        ("actions", "exclusion", "nearby", "must be one of location, exact, got 'nearby'"),
        ("state", "measured_from", "", "must be one of outline, center, got ''"),
    ],
)
def test_bad_choice(tmp_path, section, key, value, message):
    assert_error(tmp_path, with_value(section, key, value), f"{section}.{key}", message)


@pytest.mark.parametrize(
    "section, key, value, dotted, message",
    [
        ("actions", "forces", [30, -1.5], "actions.forces[1]", "must be > 0, got -1.5"),
        ("actions", "forces", [30, "high"], "actions.forces[1]", "must be a number, got 'high'"),
        ("actions", "forces", [30, [60]], "actions.forces[1]", "must be a number, got a list"),
        ("actions", "contact_fractions", [0.0, 0.5, 1.5], "actions.contact_fractions[2]", "must be in [-0.99, 0.99], got 1.5"),
        ("actions", "betas_deg", [0, 95.5], "actions.betas_deg[1]", "must be in (-90, 90), got 95.5"),
        ("ga", "weights", [0.4, 0.3, -0.1, 0.1, 0.15], "ga.weights[2]", "must be >= 0, got -0.1"),
        ("ga", "weights", [0.4, 0.3, 0.05, True, 0.15], "ga.weights[3]", "must be a number, got True"),
        ("actions", "forces", [], "actions.forces", "must have at least 1 entries, got 0"),
    ],
)
def test_list_element_errors_carry_the_index(tmp_path, section, key, value, dotted, message):
    assert_error(tmp_path, with_value(section, key, value), dotted, message)


@pytest.mark.parametrize(
    "section, key, value, dotted, message",
    [
        ("learning", "tau_min", 1.5, "learning.tau_min", "must be <= tau0 (0.99), got 1.5"),
        ("ga", "force_min", 60, "ga.force_min", "must be < force_max (60), got 60"),
        ("ga", "force_min", 70.5, "ga.force_min", "must be < force_max (60), got 70.5"),
        ("ga", "weights", [0.4, 0.3, 0.05, 0.1, 0.1, 0.05], "ga.weights", "must have exactly 5 entries (k1 .. k5), got 6"),
        ("ga", "weights", [0.4, 0.3, 0.05, 0.1], "ga.weights", "must have at least 5 entries, got 4"),
        ("ga", "weights", [0, 0, 0, 0, 0], "ga.weights", "must not all be 0, got [0.0, 0.0, 0.0, 0.0, 0.0]"),
        ("ga", "crossover_fraction", 0.05, "ga.crossover_fraction", "gives no crossover pair for population 10, got 0.05"),
        ("actions", "forces", [30, 30], "actions.forces", "entries must differ, got [30.0, 30.0]"),
    ],
)
def test_cross_field_checks(tmp_path, section, key, value, dotted, message):
    assert_error(tmp_path, with_value(section, key, value), dotted, message)


def test_force_max_below_force_min_is_reported_on_force_min(tmp_path):
    assert_error(tmp_path, with_value("ga", "force_max", 20.5), "ga.force_min", "must be < force_max (20.5), got 30")


# --- file-level problems -------------------------------------------------------------------


def test_yaml_python_tag_is_refused_and_not_run(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "tag.yaml"
    path.write_text(f'learning: !!python/object/apply:os.system ["touch {marker}"]\n', encoding="utf-8")
    err = config_error(path)
    assert str(err) == (
        f"{path}: not valid YAML at line 1, column 11: "
        "could not determine a constructor for the tag 'tag:yaml.org,2002:python/object/apply:os.system'"
    )
    assert not marker.exists()


@pytest.mark.parametrize("content", ["", "\n\n", "# only a comment\n", "---\n"], ids=["empty", "blank", "comment", "doc-start"])
def test_empty_file(tmp_path, content):
    path = tmp_path / "empty.yaml"
    path.write_text(content, encoding="utf-8")
    assert str(config_error(path)) == f"{path}: the file is empty"


@pytest.mark.parametrize(
    "content, kind", [("[1, 2]\n", "list"), ("just some text\n", "str"), ("42\n", "int")], ids=["list", "str", "int"]
)
def test_top_level_not_a_mapping(tmp_path, content, kind):
    path = tmp_path / "top.yaml"
    path.write_text(content, encoding="utf-8")
    assert str(config_error(path)) == f"{path}: the top level must be a mapping, got {kind}"


@pytest.mark.parametrize(
    "content, message",
    [
        ("state: [1, 2\n", "not valid YAML at line 2, column 1: expected ',' or ']', but got '<stream end>'"),
        ("a: b: c\n", "not valid YAML at line 1, column 5: mapping values are not allowed here"),
        ("state:\n  n_theta: 8\n n_sectors: 16\n", "not valid YAML at line 3, column 2: expected <block end>, but found '<block mapping start>'"),
        ("a: \x07\n", "not valid YAML: unacceptable character #x0007: special characters are not allowed"),
    ],
    ids=["unclosed-list", "nested-colon", "bad-indent", "control-char"],
)
def test_invalid_yaml_syntax(tmp_path, content, message):
    path = tmp_path / "syntax.yaml"
    path.write_text(content, encoding="utf-8")
    assert str(config_error(path)) == f"{path}: {message}"


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    assert str(config_error(path)) == f"{path}: no such file"


def test_folder_instead_of_file(tmp_path):
    assert str(config_error(tmp_path)) == f"{tmp_path}: is a folder, not a file"


def test_non_utf8_bytes(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("# café\n".encode("latin-1") + yaml.safe_dump(paper_data()).encode())
    assert str(config_error(path)) == f"{path}: not UTF-8 text"


def test_oversized_file(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(yaml.safe_dump(paper_data()).encode() + b"#" * MAX_CONFIG_BYTES + b"\n")
    assert str(config_error(path)) == f"{path}: larger than {MAX_CONFIG_BYTES} bytes, not a config file"


# --- input that must still give a one-line ConfigError -------------------------------------


def test_unknown_key_with_a_line_break_gives_one_line(tmp_path):
    assert_error(
        tmp_path, with_value("learning", "eps\nilon", 0.5), "learning.'eps\\nilon'",
        "unknown key (known keys here: algorithm, epsilon, mu, tau0, tau_decay, tau_min, tau_on_load, sequential_tables, sequential_next_max)",
    )


def test_unknown_key_that_is_not_a_string_is_quoted(tmp_path):
    data = paper_data()
    data["state"][7] = 1
    path = write_config(tmp_path, data)
    err = config_error(path)
    assert err.path == "state.7" and err.message.startswith("unknown key (known keys here: n_theta, ")


HUGE = 10**400
HUGE_QUOTED = "1" + "0" * 56 + "..."  # long values are cut to 60 characters


@pytest.mark.parametrize("section, key", [("state", "detection_range"), ("learning", "tau0")])
def test_integer_too_large_for_a_float_is_a_config_error(tmp_path, section, key):
    assert_error(tmp_path, with_value(section, key, HUGE), f"{section}.{key}", f"must be a finite number, got {HUGE_QUOTED}")


def test_integer_too_large_for_a_float_in_a_list_is_a_config_error(tmp_path):
    assert_error(tmp_path, with_value("actions", "forces", [30, HUGE]), "actions.forces[1]", f"must be a finite number, got {HUGE_QUOTED}")


def test_huge_integer_for_an_integer_field_is_quoted_short(tmp_path):
    assert_error(tmp_path, with_value("state", "n_theta", HUGE), "state.n_theta", f"must be in [1, 360], got {HUGE_QUOTED}")


def test_long_bad_string_is_quoted_short(tmp_path):
    value = "x" * 500
    assert_error(
        tmp_path, with_value("learning", "algorithm", value), "learning.algorithm",
        f"must be one of sequential, single, team, got {repr(value)[:57]}...",
    )


def test_deeply_nested_yaml_is_a_config_error(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text("[" * 10_000 + "]" * 10_000, encoding="utf-8")
    assert path.stat().st_size < MAX_CONFIG_BYTES
    assert str(config_error(path)) == f"{path}: not a config file: nested too deeply"


def keys_text(count: int) -> str:
    return "".join(f"k{i}: {i}\n" for i in range(count))


def test_sixty_thousand_keys_are_refused_fast(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text(keys_text(60_000), encoding="utf-8")
    assert path.stat().st_size < MAX_CONFIG_BYTES
    started = time.process_time()  # CPU time: other work on the machine does not stretch it
    assert str(config_error(path)) == f"{path}: not a config file: more than {MAX_NODES} keys, values and list entries"
    assert time.process_time() - started < 1


def test_the_node_limit_counts_keys_and_values(tmp_path):
    """The top mapping and two nodes per key: 4999 keys are 9999 nodes, 5000 keys 10001."""
    below = write_config(tmp_path, None, "below.yaml")
    below.write_text(keys_text(MAX_NODES // 2 - 1), encoding="utf-8")
    assert config_error(below).message.startswith("unknown key")
    above = write_config(tmp_path, None, "above.yaml")
    above.write_text(keys_text(MAX_NODES // 2), encoding="utf-8")
    assert "more than" in config_error(above).message


@pytest.mark.parametrize(
    "literal, column",
    [("9" * 5000, 9), ("0x" + "f" * 5000, 9), ("1_" * 600, 9), ("-" + "1" * 1000, 9)],
    ids=["5000-digits", "hex", "underscores", "negative"],
)
def test_an_integer_too_long_to_read_is_a_config_error(tmp_path, literal, column):
    path = tmp_path / "long.yaml"
    path.write_text(f"learning:\n  tau0: {literal}\n", encoding="utf-8")
    assert str(config_error(path)) == f"{path}: not valid YAML at line 2, column {column}: an integer of more than 1000 characters"


def test_an_integer_of_a_thousand_characters_is_read(tmp_path):
    assert_error(tmp_path, with_value("state", "n_theta", int("9" * 1000)), "state.n_theta", f"must be in [1, 360], got {'9' * 57}...")


@pytest.mark.parametrize(
    "value, message",
    [
        ("0000-01-01", "cannot be read as timestamp (year 0 is out of range)"),
        ("2001-02-30", "cannot be read as timestamp (day is out of range for month)"),
        ('!!float "x"', "cannot be read as float (could not convert string to float: 'x')"),
        ('!!bool "maybe"', "cannot be read as bool ('maybe')"),
        ('!!timestamp "x"', "cannot be read as timestamp ('NoneType' object has no attribute 'groupdict')"),
    ],
    ids=["year-0", "february-30", "float-tag", "bool-tag", "timestamp-tag"],
)
def test_a_value_yaml_cannot_construct_is_a_config_error(tmp_path, value, message):
    path = tmp_path / "value.yaml"
    path.write_text(f"learning:\n  tau0: {value}\n", encoding="utf-8")
    assert str(config_error(path)) == f"{path}: not valid YAML at line 2, column 9: {message}"


# --- overrides (--set KEY=VALUE) -----------------------------------------------------------


def override_error(tmp_path: Path, *overrides: str) -> ConfigError:
    """The one-line ConfigError of loading paper.yaml's core sections with ``overrides``."""
    with pytest.raises(ConfigError) as info:
        load_config(write_config(tmp_path, paper_data(), "paper.yaml"), overrides=overrides)
    assert "\n" not in str(info.value)
    return info.value


def test_overrides_set_values_read_as_yaml(tmp_path):
    path = write_config(tmp_path, paper_data(), "paper.yaml")
    cfg = load_config(path, overrides=["learning.tau0=0.5", "learning.algorithm=single", "actions.forces=[20, 40]"])
    assert (cfg.learning.tau0, cfg.learning.algorithm, cfg.actions.forces) == (0.5, "single", (20.0, 40.0))
    assert cfg.learning.epsilon == load_config(path).learning.epsilon  # the rest as in the file


def test_later_override_of_a_key_wins(tmp_path):
    cfg = load_config(write_config(tmp_path, paper_data(), "paper.yaml"), overrides=["ga.population=12", "ga.population=14"])
    assert cfg.ga.population == 14


def test_override_of_a_whole_section(tmp_path):
    cfg = load_config(write_config(tmp_path, paper_data(), "paper.yaml"), overrides=["arbitration={rl_probability: 0.25}"])
    assert cfg.arbitration.rl_probability == 0.25


def test_bad_override_value_gives_the_files_message_naming_the_override(tmp_path):
    err = override_error(tmp_path, "learning.tau0=0.5", "learning.epsilon=1.7")
    assert str(err) == "--set learning.epsilon=1.7: learning.epsilon: must be in (0, 1), got 1.7"
    assert (err.source, err.path, err.message) == ("--set learning.epsilon=1.7", "learning.epsilon", "must be in (0, 1), got 1.7")


def test_bad_value_in_an_overridden_section_names_the_override(tmp_path):
    err = override_error(tmp_path, "arbitration={rl_probability: 2}")
    assert str(err) == "--set arbitration={rl_probability: 2}: arbitration.rl_probability: must be in [0, 1], got 2"


def test_an_override_with_an_integer_too_long_names_the_override(tmp_path):
    err = override_error(tmp_path, "learning.tau0=" + "9" * 5000)
    assert err.source == "--set learning.tau0=" + "9" * 5000
    assert err.message == "not valid YAML at line 1, column 1: an integer of more than 1000 characters"


@pytest.mark.parametrize(
    "override, message",
    [
        ("learning.nope=1", "no such key (known keys in learning: " + ", ".join(f.name for f in dataclasses.fields(LearningConfig)) + ")"),
        ("nope=1", "no such key (known sections: state, actions, learning, ga, arbitration)"),
        ("physics.dt=0.1", "no such key (known sections: state, actions, learning, ga, arbitration)"),  # not a section of Config
        ("learning.tau0.x=1", "no such key (learning.tau0 is a value, not a section)"),
        ("learning..tau0=1", "no such key (known keys in learning: "),
        ("=1", "no such key (known sections: "),
        ("learning", "expected KEY=VALUE"),
        ("learning.tau0=[1,", "not valid YAML at line 1, column 4: "),
        ("learning.tau0=!!python/object/apply:os.system [true]", "not valid YAML at line 1, column 1: "),
    ],
    ids=["unknown-key", "unknown-section", "other-schemas-section", "below-a-value", "empty-name", "empty-key", "no-equals", "bad-yaml", "python-tag"],
)
def test_bad_override_key_or_syntax(tmp_path, override, message):
    err = override_error(tmp_path, override)
    assert str(err).startswith(f"--set {override}: {message}")
    assert err.source == f"--set {override}"


@pytest.mark.parametrize(
    "override, message",
    [
        ("learning.tau0=abc", "learning.tau0: must be a number, got 'abc'"),
        ("state.n_theta=2.5", "state.n_theta: must be an integer, got 2.5"),
        ("learning.tau0=", "learning.tau0: must be a number, got nothing (null)"),
        ("state.walls_are_obstacles=maybe", "state.walls_are_obstacles: must be true or false, got 'maybe'"),
    ],
)
def test_override_of_the_wrong_type(tmp_path, override, message):
    assert str(override_error(tmp_path, override)) == f"--set {override}: {message}"


def test_override_that_breaks_a_relation_names_the_file_with_the_overrides(tmp_path):
    err = override_error(tmp_path, "ga.population=12", "learning.tau0=0.01")
    path = tmp_path / "paper.yaml"
    assert str(err) == f"{path} with --set ga.population=12 --set learning.tau0=0.01: learning.tau_min: must be <= tau0 (0.01), got 0.02"


def test_an_override_can_repair_the_file(tmp_path):
    cfg = load_config(write_config(tmp_path, with_value("learning", "epsilon", 1.7)), overrides=["learning.epsilon=0.5"])
    assert cfg.learning.epsilon == 0.5


def config_error_with(path: Path, *overrides: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides=overrides)
    return info.value


def test_file_errors_come_before_the_overrides(tmp_path):
    assert str(config_error_with(tmp_path / "nope.yaml", "learning")) == f"{tmp_path / 'nope.yaml'}: no such file"


@dataclasses.dataclass(frozen=True)
class _Inner:
    v: int = bounded(ge=0)
    w: int = bounded(ge=0, default=7)


@dataclasses.dataclass(frozen=True)
class _Outer:
    a: _Inner
    b: _Inner = _Inner(v=0)


def test_override_of_a_key_the_file_leaves_to_its_default():
    assert build_from_yaml(_Outer, "a: {v: 1}", "f.yaml", "file", ["a.w=3", "b.v=2"]) == _Outer(a=_Inner(1, 3), b=_Inner(2, 7))


def test_override_does_not_reach_a_section_shared_through_a_yaml_alias():
    cfg = build_from_yaml(_Outer, "a: &x {v: 1}\nb: *x\n", "f.yaml", "file", ["a.v=5"])
    assert (cfg.a.v, cfg.b.v) == (5, 1)


def test_override_below_a_section_that_is_not_a_mapping_is_the_files_error():
    with pytest.raises(ConfigError) as info:
        build_from_yaml(_Outer, "a: {v: 1}\nb: 3\n", "f.yaml", "file", ["b.v=5"])
    assert str(info.value) == "f.yaml: b: must be a mapping, got 3"


def test_numbers_with_an_exponent_and_no_dot_are_numbers(tmp_path):
    """YAML 1.1 reads 1e-3 as a string; a config, a --set value and a schedule read it as 0.001."""
    path = write_config(tmp_path, with_value("learning", "epsilon", "EPSILON"))
    path.write_text(path.read_text(encoding="utf-8").replace("EPSILON", "9e-1"), encoding="utf-8")
    cfg = load_config(path, overrides=["learning.tau_min=1e-3", "learning.tau0=2E+0"])
    assert (cfg.learning.epsilon, cfg.learning.tau_min, cfg.learning.tau0) == (0.9, 0.001, 2.0)
    for text in ("1e9", "-2.5e-4", ".5e3", "1_000e2"):
        assert isinstance(load_yaml(text, "--set", "value"), float)
    for text in ("1e", "e3", "1e-3x", "v1e3"):  # not numbers: strings, as before
        assert isinstance(load_yaml(text, "--set", "value"), str)
    assert str(override_error(tmp_path, "state.n_theta=8e0")) == "--set state.n_theta=8e0: state.n_theta: must be an integer, got 8.0"
