"""The docs hooks (scripts/docs_hooks.py): the options tables are read from NNConfig's fields."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest

from nnpolicy.policies.config import OPTIONS, PAPER


def _hooks() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "scripts" / "docs_hooks.py"
    spec = importlib.util.spec_from_file_location("docs_hooks", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_option_is_one_row_of_the_full_table() -> None:
    rows = _hooks()._options(None).splitlines()[2:]
    assert len(rows) == len(OPTIONS)
    for option, row in zip(OPTIONS, rows, strict=True):
        assert row.startswith(f"| `--{option.flag.replace('_', '-')}` | `")


def test_the_section_tables_split_the_full_table() -> None:
    hooks = _hooks()
    sections = list(dict.fromkeys(option.section for option in OPTIONS))
    assert sections[0] == PAPER
    rows = [row for s in sections for row in hooks._options(s).splitlines()[2:]]
    assert rows == hooks._options(None).splitlines()[2:]


def test_python_fields_name_the_field_or_the_group() -> None:
    fields = _hooks()._python_fields()
    assert fields["threshold"] == "NNConfig.threshold"
    assert fields["neighbours"] == "NN2Retrieval.neighbours"
    assert fields["empty_buffer"] == "Exploration.empty_buffer"
    assert fields["empty_buffer_sigma"] == "EmptyBufferNoise.sigma"
    assert fields["key_scale"] == "KeyScale.scale"


def test_markers_are_replaced_and_an_unknown_section_refused() -> None:
    hooks = _hooks()
    page = hooks.on_page_markdown("before\n<!-- options: keys -->\nafter\n")
    assert "`--key-scale` | `KeyScale.scale`" in page and "<!--" not in page
    with pytest.raises(ValueError, match="no such section"):
        hooks.on_page_markdown("<!-- options: nowhere -->\n")
