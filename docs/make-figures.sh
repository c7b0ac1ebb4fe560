#!/bin/sh
# Regenerates the docs site's figures (docs/*.png) with dlcc's own commands (about 1 min), then
# shrinks them to 128-colour PNGs. Run from the repository root with the venv's dlcc on PATH.
set -e
work=$(mktemp -d)
for case in torque accuracy torque-ramp accuracy-ramp; do
    dlcc simulate "paper-circle-$case" --out "$work/$case" > /dev/null
done
dlcc plot "$work/torque" "$work/accuracy" --out "$work/circle"
dlcc plot "$work/torque-ramp" "$work/accuracy-ramp" --out "$work/circle-ramp"
dlcc animate "$work/accuracy-ramp" --frames 12 --out "$work/arm.gif"
dlcc optimal-capacity twolink-ptp --out "$work/optimal" > /dev/null
dlcc controllers paper-ptp --workers 2 --set capacity.ceiling_kg=20 --set capacity.step_kg=0.5 \
    --set capacity.resolution_kg=0.01 --out "$work/controllers" > /dev/null
# docs/tradeoff.png is dlcc-out/paper-circle-torque-tradeoff/tradeoff.png of
# `dlcc tradeoff paper-circle-torque --workers 2` (about 2.5 min), shrunk the same way.
# docs/paper-ptp-threshold.png and docs/puma560-motor-sizing.png are threshold.png and
# motor_sizing.png of the `dlcc threshold paper-ptp ...` and `dlcc motor-sizing puma560-ptp
# --target-kg 52.9 ...` commands of docs/sizing.md
# (about 1 min together), shrunk the same way.
python - "$work" <<'PY'
import sys
from pathlib import Path

from PIL import Image

work, docs = Path(sys.argv[1]), Path("docs")
pick = {"circle/path_3d.png": "circle-path.png", "circle/joint_torques.png": "circle-torques.png",
        "circle/tracking_error.png": "circle-error.png",
        "circle-ramp/path_3d.png": "circle-ramp-path.png",
        "circle-ramp/joint_torques.png": "circle-ramp-torques.png",
        "circle-ramp/tracking_error.png": "circle-ramp-error.png",
        "optimal/optimal_joints.png": "optimal-twolink-ptp-joints.png",
        "optimal/optimal_torques.png": "optimal-twolink-ptp-torques.png",
        "controllers/controllers.png": "controllers-paper-ptp.png"}
for source, target in pick.items():
    Image.open(work / source).convert("RGB").quantize(colors=128).save(docs / target,
                                                                       optimize=True)
with Image.open(work / "arm.gif") as gif:
    gif.seek(7)
    gif.convert("RGB").quantize(colors=128).save(docs / "arm-frame.png", optimize=True)
PY
rm -rf "$work"
