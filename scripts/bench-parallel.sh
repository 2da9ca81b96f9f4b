#!/usr/bin/env bash
# Parallel efficiency of `gauntlet campaign run` from 1 to 2 threads (issue #4
# "Speed"), next to what the machine itself allows: the same campaign run as
# two *independent* single-thread processes side by side. Those two share no
# memory, lock or allocator, so their slowdown against one process alone is the
# machine's (shared host core, frequency, caches), not Gauntlet's.
#
#   scripts/bench-parallel.sh [SPEC] [REPEATS]   (defaults: a 64-run cut of
#                                                 campaigns/robustness-1k.toml, 3)
#
# Prints, per repeat: wall time at 1 thread (T1), at 2 threads (T2), and of the
# two side-by-side processes (Tpair); then
#   efficiency         = T1 / (2 T2)       (1.0 = perfect scaling)
#   machine ceiling    = T1 / Tpair        (the best any 2-thread run can do:
#                                           2 runs' work in Tpair)
#   share of ceiling   = Tpair / (2 T2)    (how much of it Gauntlet gets)
# Needs a release build (`cargo build --release -p gauntlet`) and an idle machine.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${GAUNTLET_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/gauntlet}
WORK=$(mktemp -d /tmp/gauntlet-bench-parallel.XXXXXX)
trap 'rm -rf "$WORK"' EXIT
SPEC=${1:-}
REPEATS=${2:-3}
if [ -z "$SPEC" ]; then
  SPEC=$WORK/spec.toml
  sed -e 's/^name = .*/name = "parallel-bench"/' -e 's/^runs = .*/runs = 64/' \
    "$ROOT/campaigns/robustness-1k.toml" >"$SPEC"
fi

now() { date +%s.%N; }
run() { # out-dir threads
  "$BIN" campaign run "$SPEC" --campaigns "$ROOT/campaigns" --out "$1" --threads "$2" >/dev/null 2>&1
}

printf '%-8s %8s %8s %8s %11s %9s %9s\n' repeat T1/s T2/s Tpair/s efficiency ceiling share
for r in $(seq 1 "$REPEATS"); do
  rm -rf "$WORK"/out*
  t0=$(now); run "$WORK/out1" 1; t1=$(now)
  run "$WORK/out2" 2; t2=$(now)
  run "$WORK/outa" 1 & a=$!
  run "$WORK/outb" 1 & b=$!
  wait $a; wait $b; t3=$(now)
  python3 - "$t0" "$t1" "$t2" "$t3" "$r" <<'EOF'
import sys
t0, t1, t2, t3 = map(float, sys.argv[1:5])
T1, T2, Tp = t1 - t0, t2 - t1, t3 - t2
print(f"{sys.argv[5]:<8} {T1:8.2f} {T2:8.2f} {Tp:8.2f} {T1/(2*T2):11.2f} {T1/Tp:9.2f} {Tp/(2*T2):9.2f}")
EOF
done
