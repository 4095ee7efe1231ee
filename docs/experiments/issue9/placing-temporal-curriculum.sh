#!/usr/bin/env bash
# The thirtieth session's three stages for placing, one after another (about 65 minutes on
# one core of the 2-core development machine, plus the dataset's generation the first time):
#   1. MIL with actions, the inner step size fixed    -> out/issue9-mil
#   2. the temporal loss on the robot demo's video    -> out/issue9-robot-video
#   3. the temporal loss on the human video           -> out/issue9-human-video
# Each stage warm-starts from the model the one before selected (the recipes' `warm_start`
# paths are relative to the repository root, so this script runs from there). A stage whose
# cell is done is reused; a killed stage continues from its checkpoint. The last stage's
# table (Table 1's protocol: one human demo per held-out object, with its controls) is in
# out/issue9-human-video/table1.md. Usage: docs/experiments/issue9/placing-temporal-curriculum.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
recipes=docs/experiments/issue9
run() { cargo run --release --locked -p paper_repro -- table1 --scene placing --learner daml "$@"; }
# The three stages share one dataset: stage 1 generates it, the others get it hard-linked
# (copied where links are not possible) instead of generating it again.
share_data() {
  mkdir -p "$1/data"
  for d in out/issue9-mil/data/placing-*; do
    [ -e "$1/data/$(basename "$d")" ] || cp -al "$d" "$1/data/" 2>/dev/null || cp -r "$d" "$1/data/"
  done
}
run --config "$recipes/placing-mil-fixed-step.toml" --loss bc --out out/issue9-mil
share_data out/issue9-robot-video
run --config "$recipes/placing-temporal-robot-video-warm.toml" --loss temporal --out out/issue9-robot-video
share_data out/issue9-human-video
run --config "$recipes/placing-temporal-human-video-warm.toml" --loss temporal --out out/issue9-human-video
