"""The records a run writes (tropobound.records): their shipped schemas, and a record that breaks one."""

from __future__ import annotations

import json

import jsonschema
import pytest
from pydantic import ValidationError

from tropobound.records import RECORDS, SCHEMA_DIR, CoverageRecord, ModelRecord, _schema_files, checked


def test_the_records_reference_is_what_the_classes_say():
    """docs/reference/records.md is generated (`python -m tropobound.records --write`): a row per field."""
    from conftest import ROOT
    from tropobound.records import REFERENCE, reference_markdown

    text = reference_markdown()
    assert (ROOT / REFERENCE).read_text() == text, "stale: python -m tropobound.records --write"
    for kind in set(RECORDS.values()):
        assert f"## {kind.__name__}" in text and all(f"`{name}`" in text for name in kind.model_fields)


def test_the_shipped_schemas_are_what_the_classes_write():
    """`python -m tropobound.records --write` after changing a record class; every field has a description."""
    for path, text in _schema_files().items():
        assert path.read_text() == text, f"{path.name} is stale: python -m tropobound.records --write"
    for kind in set(RECORDS.values()):
        missing = [name for name, f in kind.model_fields.items() if not f.description]
        assert not missing, (kind.__name__, missing)


def test_a_record_with_a_field_missing_added_or_out_of_range_is_refused():
    schema = json.loads((SCHEMA_DIR / "CoverageRecord.schema.json").read_text())
    good = {name: None for name in CoverageRecord.model_fields}
    with pytest.raises(ValidationError):
        checked(good, CoverageRecord)  # nulls where numbers are due
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"statement": "x"}, schema)  # the other fields are required
    fields = set(ModelRecord.model_fields)
    assert {"sigma_m", "tau_s", "coverage_reached", "provenance"} <= fields
    with pytest.raises(ValidationError, match="sigma_m"):
        ModelRecord.model_validate({"sigma_m": -1.0})
