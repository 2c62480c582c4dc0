#!/usr/bin/env python3
"""Train, test and export the seastate sea-state model: see training/README.md.

    python training/train.py --data DATA.parquet --out MODEL.onnx [--epochs N --batch N --seed N --filters N ...]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from seastate_train.cli import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
