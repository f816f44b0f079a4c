"""The contract's mapping labels are README's table (README, *Mapping labels*)."""

from __future__ import annotations

import re
from pathlib import Path

from wedgemc.contract.records import KERNEL_LABEL_PENDING, LABEL_PENDING, MAPPING_LABELS, PACK_BASE, MappingLabel
from wedgemc.contract.status import Mode

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_label_rows() -> dict[int, str]:
    text = README.read_text().split("### Mapping labels", 1)[1].split("\n### ", 1)[0]
    return {int(m.group(1)): m.group(2) for m in re.finditer(r"^\| (\d) \| ([^|]+) \|", text, re.MULTILINE)}


def test_every_readme_label_is_a_member_with_its_mode_and_direction():
    rows = readme_label_rows()
    assert sorted(rows) == list(MAPPING_LABELS) == [int(label) for label in MappingLabel]
    for value, text in rows.items():
        label = MappingLabel(value)
        assert text.startswith(label.mode.name), (label, text)
        moving = "up" if " up" in text else "down" if " down" in text else None
        assert label.direction == {"up": 1, "down": -1, None: 0}[moving], (label, text)
        assert (label.mode == Mode.STICK) == (moving is not None)


def test_pending_labels_are_no_mapping_label_and_fit_the_packing():
    assert LABEL_PENDING not in MAPPING_LABELS and KERNEL_LABEL_PENDING not in MAPPING_LABELS
    assert max(MAPPING_LABELS) < KERNEL_LABEL_PENDING < PACK_BASE
