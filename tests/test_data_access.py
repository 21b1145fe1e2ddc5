"""Third-party data is found through one setting (SEAFUSE_DATA, default ../shared/data/real) and tests
reach it only through tests/helpers.py, which skips with one reason when it is absent: a clone with
nothing beside it passes `make test`."""

from __future__ import annotations

import re

from tests.helpers import ROOT

TEST_PATTERNS = re.compile(r"REAL_DATA|SHARED\b|shared/data|data/real|SEAFUSE_DATA|/work/")
CODE_PATTERNS = re.compile(r"\"shared\"|'shared'|/work/shared|SEAFUSE_REAL_DATA")
PACKAGES = ("bags", "fusion_nodes", "recon_nodes", "msgs")


def test_tests_reach_third_party_data_only_through_the_helpers():
    own = {ROOT / "tests" / name for name in ("helpers.py", "conftest.py", "test_data_access.py")}
    offenders = [
        f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
        for path in sorted((ROOT / "tests").rglob("*.py"))
        if path not in own
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if TEST_PATTERNS.search(line)
    ]
    assert not offenders, "use tests.helpers.data_path / requires_data / real_data instead:\n" + "\n".join(offenders)


def test_code_finds_third_party_data_through_real_data_dir():
    allowed = ROOT / "bags" / "seafuse_common" / "paths.py"  # real_data_dir itself
    offenders = [
        f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        if path != allowed
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if CODE_PATTERNS.search(line)
    ]
    assert not offenders, "use seafuse_common.paths.real_data_dir():\n" + "\n".join(offenders)
