"""The YAML files gpal ships (its schemas, the surface catalog), read fast.

Every trial process and every Snakemake run reads them, so they are parsed with PyYAML's
libyaml loader where PyYAML was built with it (several times faster than the
pure-Python loader; a test checks that both give the same data), and with the
pure-Python safe loader otherwise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

#: The safe loader: libyaml's where available.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: Path) -> Any:
    """The data of a YAML file gpal ships (safe constructs only)."""
    return yaml.load(path.read_text(), Loader=SAFE_LOADER)
