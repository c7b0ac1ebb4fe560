#!/bin/sh
# Runs every bundled study with 2 workers (about 10 minutes on a quiet 2-core machine),
# prints each wall time, and copies the figures the README shows into docs/ as 128-colour
# PNGs. Run from the repository root with the venv's dlcc on PATH.
set -e
work=$(mktemp -d)
for study in $(dlcc studies | cut -d' ' -f1); do
    start=$(python -c 'import time; print(time.time())')
    dlcc study "$study" --out "$work/$study" --workers 2 > "$work/$study.txt" 2>&1
    python -c "import time; print('$study', round(time.time() - $start, 1), 's')"
done
python - "$work" <<'PY'
import sys
from pathlib import Path

from PIL import Image

work, docs = Path(sys.argv[1]), Path("docs")
pick = {"seed6r-uncertainty": "study-uncertainty.png",
        "seed6r-sensitivity": "study-sensitivity.png",
        "seed6r-wrist-gains": "study-wrist-gains.png",
        "paper-ptp-duration": "study-duration.png", "seed6r-workspace": "study-workspace.png",
        "seed6r-payload-diagram": "study-payload-diagram.png",
        "seed6r-payload-diagram-hold": "study-payload-diagram-hold.png"}
for study, target in pick.items():
    Image.open(work / study / "study.png").convert("RGB").quantize(colors=128).save(
        docs / target, optimize=True)
PY
rm -rf "$work"
