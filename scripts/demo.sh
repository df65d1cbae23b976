#!/usr/bin/env bash
# The demo command: installs what is missing, builds, and runs the demo. Outputs land in
# ${CIID_DEMO_OUT:-out/demo}: the Go2 jump scenario (ciidd + ciid-sim in lockstep over DDS: trace CSV,
# summary JSON with its metrics, the paper's Fig. 5 layout as PNG), both robots' dynamics (JSON),
# and a Go2 drop simulated with frictional contact (trajectory CSV, JSON summary, PNG plot).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
build=${CIID_BUILD_DIR:-$root/build}
out=${CIID_DEMO_OUT:-$root/out/demo}
mkdir -p "$out"

echo "== Go2 jump: the controller breaks and re-makes the four contacts itself (ciid scenario: ciidd + ciid-sim, lockstep)"
"$build/cli/ciid" scenario go2_jumping --out "$out/go2_jumping"

for robot in panda go2; do
  flags=()
  [ "$robot" = go2 ] && flags=(--floating-base)
  "$build/cli/ciid" model --urdf "$root/configs/robots/$robot/$robot.urdf" "${flags[@]}" --json \
    >"$out/${robot}_model.json"
  echo "== $robot: $("$build/cli/ciid" model --urdf "$root/configs/robots/$robot/$robot.urdf" "${flags[@]}" | sed -n 2p)"
done

echo "== Go2 dropped from 0.4 m onto flat ground (ciid-sim --offline, 2 s)"
"$build/sim/ciid-sim" --offline --config "$root/configs/scenes/go2_drop.yaml" --duration 2 \
  --out "$out/go2_drop.csv" --json >"$out/go2_drop_summary.json"
/usr/bin/python3 "$root/scripts/plot_sim.py" "$out/go2_drop.csv" --floating-base \
  --title "Go2 dropped on flat ground (ciid-sim)" --out "$out/go2_drop.png"
/usr/bin/python3 - "$out/go2_drop_summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"   final base height {s['final_q'][2]:.4f} m, contacts per step {s['contacts_per_step']['min']}"
      f"..{s['contacts_per_step']['max']}, max penetration {s.get('max_penetration', float('nan')):.2e} m")
PY
echo "Demo outputs in $out"
