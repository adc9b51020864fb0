#!/usr/bin/env bash
# Equal-time comparison of restir with Mitsuba 3 and Cycles on the many-light plaza (see
# README.md beside this file). Usage: bench/peers/run.sh OUT_DIR
#   RESTIR          the restir binary [target/release/restir of this checkout]
#   MITSUBA_PYTHON  a python with mitsuba==3.9.1, numpy and openexr (runs compare.py too)
#   BLENDER_PYTHON  a python with bpy==5.0.1
#   LIGHTS          emissive triangle counts [1000 32000 1000000]
#   BUDGETS         whole seconds per render [2 8 32]; SEEDS [1 2 3]; WIDTH, HEIGHT [256, 192]
#   MITSUBA_SAMPLER Mitsuba's sampler [multijitter]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${1:?usage: run.sh OUT_DIR}
restir=$(realpath "${RESTIR:-$here/../../target/release/restir}")
: "${MITSUBA_PYTHON:?set MITSUBA_PYTHON}" "${BLENDER_PYTHON:?set BLENDER_PYTHON}"
mitsuba=$(realpath -s "$(command -v "$MITSUBA_PYTHON")")  # -s: a venv's python is a symlink
blender=$(realpath -s "$(command -v "$BLENDER_PYTHON")")
lights=${LIGHTS:-1000 32000 1000000}
budgets=${BUDGETS:-2 8 32}
seeds=${SEEDS:-1 2 3}
w=${WIDTH:-256}
h=${HEIGHT:-192}
sampler=${MITSUBA_SAMPLER:-multijitter}
trap 'echo "run.sh: a step failed; its log is the newest file in $out" >&2' ERR
mkdir -p "$out"
cd "$out"
# Scenes and references are reused from an earlier run into the same folder: one folder per size.
if [ -f size ] && [ "$(cat size)" != "${w}x$h" ]; then
  echo "run.sh: $out holds a run at $(cat size); use another folder for ${w}x$h" >&2
  exit 1
fi
echo "${w}x$h" >size
for n in $lights; do
  scene=plaza_$n.glb
  [ -f "$scene" ] || "$restir" generate --kind many-lights --emissive "$n" --seed 1 -o "$scene" >/dev/null
  # Reference: the path tracer at max depth 1 with the light tree, two independent halves
  # (8192 spp in all; 2048 at a million lights, where a sample costs 5x).
  spp=$(( n >= 1000000 ? 1024 : 4096 ))
  for half in 1 2; do
    [ -f "ref_${n}_h$half.exr" ] || "$restir" render "$scene" --integrator path --max-depth 1 \
      --width "$w" --height "$h" --spp "$spp" --seed $((900 + half)) -o "ref_${n}_h$half.exr" \
      >"ref_${n}_h$half.log" 2>&1
  done
  for s in $seeds; do
    for t in $budgets; do
      "$restir" render "$scene" --integrator restir-di --width "$w" --height "$h" --time "$t" \
        --seed "$s" -o "rd_${n}_${t}_$s.exr" >"rd_${n}_${t}_$s.log" 2>&1
      "$mitsuba" "$here/mitsuba_direct.py" "$scene" "$w" "$h" "$t" "$s" \
        "mi_${n}_${t}_$s.exr" --sampler "$sampler" >"mi_${n}_${t}_$s.log" 2>&1
      "$blender" "$here/cycles_direct.py" "$scene" "$w" "$h" "$t" "$s" \
        "cy_${n}_${t}_$s.exr" >"cy_${n}_${t}_$s.log" 2>&1
    done
    for ls in power tree; do
      "$restir" render "$scene" --integrator path --max-depth 1 --light-sampler "$ls" \
        --width "$w" --height "$h" --time 8 --seed "$s" -o "p${ls}_${n}_8_$s.exr" \
        >"p${ls}_${n}_8_$s.log" 2>&1
    done
  done
done
"$mitsuba" "$here/compare.py" .
