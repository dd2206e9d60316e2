"""The configuration's one definition (tropobound.config_types): the generated files, the defaults, the types."""

from __future__ import annotations

import ast
import copy

import pytest
import yaml

from conftest import ROOT
from tropobound import config_types
from tropobound.config_types import GENERATED, SECTIONS, section
from tropobound.errors import ConfigError


@pytest.mark.parametrize("path", sorted(GENERATED))
def test_the_generated_files_are_what_the_definition_writes(path):
    """The schema, config/config.yaml and the reference are regenerated and equal to what is committed
    (`python -m tropobound.config_types --write` after editing the definition)."""
    assert (ROOT / path).read_text() == GENERATED[path](), f"{path} is stale: python -m tropobound.config_types --write"


def _filled(over: dict) -> dict:
    from snakemake.utils import validate

    cfg = copy.deepcopy(over)
    validate(cfg, str(ROOT / "workflow/schemas/config.schema.json"), set_default=True)
    return cfg


@pytest.mark.parametrize("name", ["config.yaml", *sorted(p.name for p in (ROOT / "config").glob("*.yaml"))])
def test_the_schema_and_the_typed_definition_fill_the_same_configuration(name):
    """Each shipped configuration, filled by the Snakefile's validation against the generated schema, equals the
    typed definition's reading of it: the workflow and a library call take the same defaults."""
    over = yaml.safe_load((ROOT / "config" / name).read_text()) or {}
    typed = section("", over).model_dump(mode="json")
    assert _filled(over) == typed
    assert yaml.safe_load((ROOT / "config/config.yaml").read_text()) == section("").model_dump(mode="json")


def test_a_partial_section_takes_the_definitions_defaults_and_a_bad_one_names_its_key():
    b = section("imu.bound", {"max_lines": 0})
    assert (b.max_lines, b.lift, b.line_tolerance, b.tau_grid.n) == (0, "spread", 0.25, 50)
    assert section("imu.bound", b) is b
    with pytest.raises(ConfigError, match=r"config imu\.bound\.lift: Input should be 'spread' or 'uniform'"):
        section("imu.bound", {"lift": "flat"})
    with pytest.raises(ConfigError, match=r"config bound\.tau_grid\.nn: Extra inputs are not permitted"):
        section("bound", {"tau_grid": {"nn": 3}})
    assert {"bound.tail", "imu.bound.tau_grid", "ztd"} <= set(SECTIONS)


def _configuration_gets(tree: ast.AST) -> list[int]:
    """Lines of ``<configuration>.get("key", <literal>)``: a receiver named like a configuration (``*cfg*``,
    ``*config*``, ``*settings*``) or a subscript of one."""

    def is_config(node) -> bool:
        while isinstance(node, ast.Subscript):
            node = node.value
        name = node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else ""
        return any(w in name.lower() for w in ("cfg", "config", "settings"))

    return [
        n.lineno
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        and isinstance(n.func, ast.Attribute)
        and n.func.attr == "get"
        and len(n.args) == 2
        and isinstance(n.args[0], ast.Constant)
        and isinstance(n.args[1], (ast.Constant, ast.List, ast.Dict, ast.Tuple))
        and is_config(n.func.value)
    ]


def test_no_configuration_is_read_with_a_default_of_its_own():
    """No `.get(<key>, <literal default>)` on configuration in the package: a default lives in the definition
    only (config_types), which a stage reads through `section`."""
    files = [*(ROOT / "src/tropobound").rglob("*.py"), *(ROOT / "workflow/scripts").glob("*.py")]
    found = {
        str(p.relative_to(ROOT)): lines
        for p in sorted(files)
        if (lines := _configuration_gets(ast.parse(p.read_text())))
    }
    assert not found, found
    assert _configuration_gets(ast.parse("x = bound_cfg.get('lift', 'uniform')\ny = row.get('a', 0)")) == [1]


#: Parameter names that hold settings.
SETTING_NAMES = {"cfg", "config", "settings", "bound", "bound_cfg", "imu", "tail", "section", "segmentation"}


def _untyped_settings(tree: ast.AST) -> list[str]:
    """Functions taking a settings parameter annotated as a raw mapping (``dict``, ``Mapping``)."""
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for a in [*fn.args.args, *fn.args.kwonlyargs]:
                text = ast.unparse(a.annotation) if a.annotation else ""
                if a.arg in SETTING_NAMES and ("dict" in text or "Mapping" in text):
                    out.append(f"{fn.name}({a.arg}: {text})")
    return out


def test_stages_take_typed_settings_never_a_raw_mapping():
    """Every stage reads its settings typed (config_types): a raw section's missing key would take no default."""
    found = {
        str(p.relative_to(ROOT)): bad
        for p in sorted((ROOT / "src/tropobound/stages").rglob("*.py"))
        if (bad := _untyped_settings(ast.parse(p.read_text())))
    }
    assert not found, found
    assert _untyped_settings(ast.parse("def f(x, bound: dict, n: int): pass")) == ["f(bound: dict)"]


def test_every_key_has_a_description():
    missing = [
        f"{key}.{name}"
        for key, model in {"": config_types.Settings, **SECTIONS}.items()
        for name, field in model.model_fields.items()
        if not field.description
    ]
    assert not missing, missing
