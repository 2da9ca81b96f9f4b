#!/usr/bin/env bash
# Latency of `GET /v1/campaigns/{id}` and `GET /v1/campaigns/{id}/stats` on a
# 100 000-row campaign, on loopback, while another campaign keeps every core
# busy (issue #5 "Speed"). Measured twice: simulation threads at the default
# niceness (10) and at 0, to show what lowering their priority buys. Repeated
# /stats queries are answered from the server's cache; 20 distinct queries
# (one metric each) show what a query costs when computed from the Parquet.
#
#   scripts/bench-serve.sh [RUNS] [REQUESTS]      (defaults 100000, 500)
#
# Needs curl and a release build (`cargo build --release -p gauntlet`).
# Everything is on 127.0.0.1; the script stops its server when done.
set -euo pipefail
RUNS=${1:-100000}
REQUESTS=${2:-500}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${GAUNTLET_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/gauntlet}
DATA=$(mktemp -d /tmp/gauntlet-bench-serve.XXXXXX)
PORT=${PORT:-18473}
BASE=http://127.0.0.1:$PORT
SERVER=

stop() { if [ -n "$SERVER" ]; then kill -TERM "$SERVER" 2>/dev/null || true; wait "$SERVER" 2>/dev/null || true; SERVER=; fi; }
trap 'stop; rm -rf "$DATA"' EXIT

start() { # $1 = niceness of the simulation threads
  "$BIN" serve --addr 127.0.0.1:$PORT --data "$DATA" --campaigns "$ROOT/campaigns" --max-running 1 --sim-nice "$1" 2>>"$DATA/server.log" &
  SERVER=$!
  for _ in $(seq 1 100); do curl -sf "$BASE/healthz" >/dev/null && return; sleep 0.1; done
  echo "server did not start" >&2; exit 1
}

field() { python3 -c "import json,sys; print(json.load(sys.stdin)$1)"; }

wait_status() { # id status
  while [ "$(curl -sf "$BASE/v1/campaigns/$1" | field "['status']")" != "$2" ]; do sleep 0.5; done
}

# p50 and p99 (nearest rank) of $REQUESTS sequential GETs, in milliseconds.
measure() { # label path
  local f=$DATA/lat.txt
  for _ in $(seq 1 "$REQUESTS"); do
    curl -s -o /dev/null -w '%{time_total}\n' "$BASE$2"
  done | sort -g >"$f"
  awk -v label="$1" '{ v[NR] = $1 * 1000 } END {
    p50 = v[int(0.50 * NR + 0.999999)]; p99 = v[int(0.99 * NR + 0.999999)];
    printf "  %-34s p50 %7.2f ms   p99 %7.2f ms   (max %.2f ms, %d requests)\n", label, p50, p99, v[NR], NR }' "$f"
}

# p50 and max of uncached `/stats` queries: each names a different metric, so
# each is a new cache entry and is computed from the Parquet.
COLD_METRICS="mae_x_m mae_y_m mae_z_m rmse_pos_m rrmse_att_pct rrmse_pos_pct nmauee_inner_pct
nmauee_outer_pct control_effort_n fdd_mae fdd_detect_s h1_min h2_min h3_min h4_min
max_cross_track_m qp_solves qp_infeasible sim_time_s wall_time_ms"
measure_cold() { # label query-suffix
  local f=$DATA/cold.txt
  for m in $COLD_METRICS; do
    # An error answer would be fast and flatter the figure: only 200s count.
    local out; out=$(curl -s -o /dev/null -w '%{http_code} %{time_total}' "$BASE/v1/campaigns/$BIG/stats?metrics=$m$2")
    [ "${out% *}" = 200 ] || { echo "/stats?metrics=$m$2 answered ${out% *}" >&2; exit 1; }
    echo "${out#* }"
  done | sort -g >"$f"
  awk -v label="$1" '{ v[NR] = $1 * 1000 } END {
    printf "  %-34s p50 %7.2f ms   max %7.2f ms   (%d distinct queries)\n", label, v[int(0.50 * NR + 0.999999)], v[NR], NR }' "$f"
}

big_spec() {
cat <<TOML
name = "bench-100k"
seed = 1
runs = $RUNS
sampling = "monte_carlo"

[scenario]
name = "tiny-hover"
duration_s = 0.25
trajectory = { kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }

[dispersions]
mass_scale = { dist = "uniform", low = 0.9, high = 1.1 }
wind_speed_m_s = { dist = "uniform", low = 0.0, high = 4.0 }

[faults]
count = { dist = "int_range", low = 0, high = 2 }
onset_s = { dist = "uniform", low = 0.05, high = 0.2 }
TOML
}

# The busy campaign: the smoke campaign's S3 flights, many of them.
busy_spec() { sed 's/^runs = 24/runs = 100000/; s/^name = "smoke"/name = "busy"/' "$ROOT/campaigns/smoke.toml"; }

echo "gauntlet serve benchmark: $(nproc) cores, $RUNS-run campaign, $REQUESTS requests per figure"
start 10
t0=$(date +%s.%N)
BIG=$(big_spec | curl -sf -H 'content-type: application/toml' --data-binary @- "$BASE/v1/campaigns" | field "['id']")
wait_status "$BIG" completed
t1=$(date +%s.%N)
printf "  %d runs flown in %.0f s\n" "$RUNS" "$(echo "$t1 - $t0" | bc)"
BUSY=$(busy_spec | curl -sf -H 'content-type: application/toml' --data-binary @- "$BASE/v1/campaigns" | field "['id']")
wait_status "$BUSY" running
cold=$(curl -s -o /dev/null -w '%{time_total}' "$BASE/v1/campaigns/$BIG/stats")
printf "  first /stats (computed, then cached): %.0f ms\n" "$(echo "$cold * 1000" | bc)"
curl -sf "$BASE/v1/campaigns/$BIG/stats" | field "['runs']" | sed 's/^/  rows counted by \/stats: /'
cold_by=$(curl -s -o /dev/null -w '%{time_total}' "$BASE/v1/campaigns/$BIG/stats?by=fault_count")
printf "  first /stats?by=fault_count: %.0f ms\n" "$(echo "$cold_by * 1000" | bc)"
echo "simulation threads at niceness 10 (the default), both cores busy with '$BUSY':"
measure "GET /v1/campaigns/{id}" "/v1/campaigns/$BIG"
measure "GET /v1/campaigns/{id}/stats" "/v1/campaigns/$BIG/stats"
measure "GET /v1/campaigns/{id}/stats?by=..." "/v1/campaigns/$BIG/stats?by=fault_count"
measure_cold "uncached /stats?metrics=M" ""
measure_cold "uncached /stats?metrics=M&by=..." "&by=fault_count"
stop
# Same data directory: the busy campaign resumes (the stats cache is cold again).
start 0
wait_status "$BUSY" running
curl -s -o /dev/null "$BASE/v1/campaigns/$BIG/stats"
curl -s -o /dev/null "$BASE/v1/campaigns/$BIG/stats?by=fault_count"
echo "simulation threads at niceness 0, both cores busy:"
measure "GET /v1/campaigns/{id}" "/v1/campaigns/$BIG"
measure "GET /v1/campaigns/{id}/stats" "/v1/campaigns/$BIG/stats"
measure "GET /v1/campaigns/{id}/stats?by=..." "/v1/campaigns/$BIG/stats?by=fault_count"
curl -s -o /dev/null -X POST "$BASE/v1/campaigns/$BUSY/cancel"
