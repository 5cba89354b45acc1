"""Regenerate docs/result.schema.json from the models in swarm/runner/result.py.

    python tools/result_schema.py

``tests/unit/test_result.py`` fails while the committed file differs from what
the models make.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarm.files import write_text_atomic  # noqa: E402
from swarm.runner.result import result_schema_text  # noqa: E402

SCHEMA_PATH = ROOT / "docs" / "result.schema.json"


def main() -> int:
    write_text_atomic(SCHEMA_PATH, result_schema_text())
    print(f"wrote {SCHEMA_PATH.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
