"""The column contract: README's tables are generated from it, and written files carry it."""

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from wedgemc.atlas.shards import INSTANCE_SCHEMA, write_shard
from wedgemc.contract import columns
from wedgemc.study.switching import SWITCHING_SCHEMA

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_column_tables_are_current():
    text = README.read_text()
    block = text.split("<!-- columns:begin -->\n", 1)[1].split("\n<!-- columns:end -->", 1)[0]
    assert block == columns.readme_tables(), "run `python -m wedgemc.contract.columns` and paste into README"


def test_table_schemas_follow_the_contract():
    assert INSTANCE_SCHEMA.names == list(columns.names(columns.INSTANCE))
    assert SWITCHING_SCHEMA.names == list(columns.names(columns.SWITCHING))
    for schema in (INSTANCE_SCHEMA, SWITCHING_SCHEMA):
        for field in schema:
            assert field.metadata[b"description"], field.name


def test_templated_names_match_their_family_only():
    assert columns.describe("mu_bin", columns.ATLAS).name == "{axis}_bin"
    assert columns.describe("share_periodic", columns.ATLAS).name == "share_{status}"
    assert columns.describe("bin", columns.ATLAS) is None
    assert columns.describe("share_periodic_low", columns.ATLAS).name == "share_{status}_low"
    assert columns.describe("mu_low", columns.ATLAS).name == "{axis}_low"
    assert columns.describe("stuck_prone_fraction_high", columns.ATLAS).name == "stuck_prone_fraction_high"


def test_a_written_shard_carries_units_and_descriptions(tmp_path):
    from wedgemc.simulation.ensemble import integrate_ensemble

    table = integrate_ensemble(__import__("pandas").DataFrame({"mu": [0.1, 0.5]}), {"transient_periods": 4,
                               "record_periods": 4}, engine="reference")
    path = write_shard(table, tmp_path / "part-00000.parquet", {"config_sha256": "x"})
    schema = pq.read_schema(path)
    assert schema.field("Omega").metadata == {b"unit": b"rad/s", b"description": b"excitation frequency"}
    assert all(f.metadata and f.metadata[b"description"] for f in schema)
    assert isinstance(schema, pa.Schema)
