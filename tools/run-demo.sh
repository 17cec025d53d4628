#!/usr/bin/env bash
# The README's main command: install what is missing, build, and run the main job on the
# embedded default (the simulated robot, eye phantom and OCT). Results go to
# ${OCTCAL_OUT:-out/demo}.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
out="${OCTCAL_OUT:-$root/out/demo}"
"$root/tools/build.sh" >/dev/null
octcal="$build/tools/octcal/octcal"
rm -rf "$out"
mkdir -p "$out"

echo "== 1. OCT calibration (paper §III-A): three simulated glass-slide volumes at random tilts"
"$octcal" simulate "$out/slides" --scene slide --frames 3 --threads 2 >/dev/null
"$octcal" distortion-calibrate "$out"/slides/slide_*.nrrd --out "$out/distortion.json"

echo "== 2. Calibration run: paper trajectory #1, 31 full-size volumes, with the estimated distortion"
"$octcal" simulate "$out/trajectory1" --trajectory 1 --threads 2 --preview \
  --dataset-distortion "$out/distortion.json"

echo "== 3. Hand-eye calibration (needle tip, robust registration)"
"$octcal" calibrate "$out/trajectory1" --out "$out/calibration.json" --tfm "$out/calibration.tfm"

echo "== 4. Against the simulator's hidden ground truth"
python3 "$root/tools/compare_truth.py" "$out/calibration.json" "$out/trajectory1.truth.json"

echo "== 5. Held-out validation: 12 random positions in a 1 mm cube"
"$octcal" simulate "$out/held_out" --trajectory random --frames 12 --cube-mm 1.0 --threads 2 \
  --dataset-distortion "$out/distortion.json" >/dev/null
"$octcal" evaluate "$out/calibration.json" "$out/held_out"
echo "results in $out (previews: $out/trajectory1/preview_*.png)"
