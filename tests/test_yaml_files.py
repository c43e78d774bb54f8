"""The shipped YAML files read by libyaml's loader give what the pure-Python loader gives."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from gpal.config.settings import CONFIG_SCHEMA_FILE
from gpal.data.surfaces import CATALOG_FILE, CATALOG_SCHEMA_FILE
from gpal.yaml_files import SAFE_LOADER, read_yaml


@pytest.mark.parametrize("path", [CONFIG_SCHEMA_FILE, CATALOG_FILE, CATALOG_SCHEMA_FILE])
def test_a_shipped_file_reads_as_the_pure_python_safe_loader_reads_it(path: Path) -> None:
    assert read_yaml(path) == yaml.safe_load(path.read_text())


def test_the_loader_is_libyaml_s_where_pyyaml_has_it() -> None:
    assert SAFE_LOADER is (yaml.CSafeLoader if yaml.__with_libyaml__ else yaml.SafeLoader)
