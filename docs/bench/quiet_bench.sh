#!/bin/bash
# The speed issue's benches side by side with the JAX reference (docs/PERFORMANCE.md):
# three alternating rounds of the reference and the `small` step with one and two task
# threads, then the `paper` step once, then the reference again.
#
# Run from the repository root after `cargo build --release -p paper_repro`:
#     docs/bench/quiet_bench.sh
# With PAUSE_BUILDS=1, every running rustc/cargo/cc/ld process is paused (SIGSTOP) for the
# duration and resumed at the end (also on Ctrl-C), so that a shared machine is quiet.
set -euo pipefail
B=${PAPER_REPRO:-target/release/paper_repro}
REF=${JAX_REFERENCE:-../shared/reference/daml_ref_jax.py}
signal() { for n in rustc cargo cc ld; do for p in $(pgrep -x "$n" || true); do kill "-$1" "$p" 2>/dev/null || true; done; done; }
pause() { if [ "${PAUSE_BUILDS:-0}" = 1 ]; then signal STOP; fi; }
resume() { if [ "${PAUSE_BUILDS:-0}" = 1 ]; then signal CONT; fi; }
trap resume EXIT
pause; uptime
for r in 1 2 3; do
  echo "== round $r $(date +%T)"
  pause; python3 "$REF" 10 2>&1 | tail -1
  pause; "$B" bench meta-step --preset small 2>&1 | tail -1
  pause; "$B" bench meta-step --preset small --task-threads 2 2>&1 | tail -1
done
echo "== paper, 10 tasks x 40 frames, two task threads $(date +%T)"
pause; "$B" bench meta-step --preset paper --task-threads 2 --steps 1 2>&1 | tail -1
echo "== $(date +%T)"
pause; python3 "$REF" 10 2>&1 | tail -1
uptime
