#!/usr/bin/env bash
# Benchmark, not a test: the emulator's SDO server on SocketCAN against a
# trivial responder, and the CPU its five drives use when no one talks to them,
# in ONE boot of the throw-away vcan VM (.ci/lib.sh, run-in-vcan-vm; the host
# kernel may have no CAN). In the guest, on vcan0:
#   1. idle: ds402-drive-emulator --nodes 1-5 (Pre-operational, no client):
#      its CPU over IDLE_S seconds (utime + stime of /proc/PID/stat);
#   2. ROUNDS times, alternating the servers so that both see the same VM:
#      ds402-drive-emulator --nodes 1-5, then `vcan_sdo_bench respond vcan0 1`
#      (answers every 0x601 request at once with a fixed expedited response);
#      against each, `vcan_sdo_bench client vcan0 1 SECONDS` reads 0x1000:00 of
#      node 1 as fast as it can (one request, wait for the response), and the
#      server's CPU is measured over the same seconds.
# It prints each measurement, then the summary: round trips per second of each
# server (the mean over the rounds), ratio = the median over the rounds of
# emulator / responder (target >= 0.95, the issue on event-driven drives), the
# ratio of the means beside it, and the idle CPU (target <= 2 % of a vCPU).
#
# Usage: test/bench/vcan-sdo-ratio.sh [BUILD_DIR]   (default build/default)
# Environment: ROUNDS (default 3), SECONDS_PER_RUN (default 3), IDLE_S
# (default 10), VCAN_VM_TOOL and VCAN_VM_ACCEL as for .ci/lib.sh.
# Needs the build's ds402-drive-emulator and test/bench/vcan_sdo_bench.
# Exit status: 0 with a summary (whatever the ratio: performance is reported,
# not asserted), 1 when a measurement is missing, or the VM tool's own status
# (124 time-out, 125 VM failure).
set -euo pipefail

. "$(dirname "$0")/../../.ci/lib.sh"
vcan_init vcan-sdo-ratio "$@"
emulator="$build/drive_emulator/ds402-drive-emulator"
bench="$build/test/bench/vcan_sdo_bench"
config="$root/examples/robot.toml"
vcan_require "$emulator" "$bench"
rounds=${ROUNDS:-3}
seconds=${SECONDS_PER_RUN:-3}
idle_s=${IDLE_S:-10}

# The guest script (busybox sh): "@@" lines carry the measurements.
guest_script='
emulator=$1 bench=$2 config=$3 rounds=$4 seconds=$5 idle_s=$6
start_emulator() {
  "$emulator" --bus vcan0 --config "$config" --nodes 1-5 --log-level info 2> /tmp/emulator.err &
  pid=$!
  n=0
  while ! grep -q "drive(s) on" /tmp/emulator.err 2> /dev/null; do
    n=$((n + 1))
    if [ $n -gt 200 ]; then echo "@@error the emulator did not come up"; cat /tmp/emulator.err; exit 1; fi
    sleep 0.05
  done
  sleep 1  # boot-ups sent, nothing left to do
}
stop() { kill "$pid"; wait "$pid" 2> /dev/null; }
echo "@@guest kernel $(uname -r), $(grep -c ^processor /proc/cpuinfo) vCPU"
start_emulator
echo "@@idle $("$bench" cpu "$pid" "$idle_s")"
stop
r=1
while [ $r -le "$rounds" ]; do
  start_emulator
  "$bench" cpu "$pid" "$seconds" > /tmp/cpu.out &
  meter=$!
  result=$("$bench" client vcan0 1 "$seconds")
  wait $meter
  echo "@@emulator $result $(cat /tmp/cpu.out)"
  stop
  "$bench" respond vcan0 1 > /dev/null &
  pid=$!
  sleep 0.3
  "$bench" cpu "$pid" "$seconds" > /tmp/cpu.out &
  meter=$!
  result=$("$bench" client vcan0 1 "$seconds")
  wait $meter
  echo "@@responder $result $(cat /tmp/cpu.out)"
  stop
  r=$((r + 1))
done
'

log=$(mktemp)
trap 'rm -f "$log"' EXIT
set +e
"$vm" --timeout $((120 + rounds * seconds * 4 + idle_s)) --copy "$emulator" --copy "$bench" --copy "$config" \
  -- sh -c "$guest_script" vcan-sdo-ratio "$emulator" "$bench" "$config" "$rounds" "$seconds" "$idle_s" 2>&1 | tee "$log"
vm_status=${PIPESTATUS[0]}
set -e
if vm_failed "$vm_status"; then
  echo "vcan-sdo-ratio: the VM itself failed (run-in-vcan-vm exit $vm_status; its messages are above)" >&2
  exit "$vm_status"
fi

# mean FIELD over the lines starting with TAG: e.g. mean @@emulator rate
mean() {
  awk -v tag="$1" -v key="$2" '
    $1 == tag { for (i = 2; i <= NF; ++i) if (index($i, key "=") == 1) { s += substr($i, length(key) + 2); n++ } }
    END { if (n > 0) printf "%.3f", s / n }' "$log"
}
emulator_rate=$(mean @@emulator rate)
responder_rate=$(mean @@responder rate)
emulator_cpu=$(mean @@emulator percent)
responder_cpu=$(mean @@responder percent)
idle_cpu=$(mean @@idle percent)
if [[ -z $emulator_rate || -z $responder_rate || -z $idle_cpu ]]; then
  echo "vcan-sdo-ratio: a measurement is missing (see the guest's output above)" >&2
  exit 1
fi
ratio_of_means=$(awk -v a="$emulator_rate" -v b="$responder_rate" 'BEGIN { printf "%.3f", (b > 0 ? a / b : 0) }')
# Each round's emulator rate over the responder rate right after it; the
# median of those is the ratio (robust against one round the host disturbed).
round_ratios=$(awk '
    function rate(   i) { for (i = 2; i <= NF; ++i) if (index($i, "rate=") == 1) return substr($i, 6); return 0 }
    $1 == "@@emulator" { e = rate() }
    $1 == "@@responder" { r = rate(); if (r > 0) printf "%.3f\n", e / r }' "$log" | sort -n)
ratio=$(printf '%s\n' "$round_ratios" | awk '{ v[NR] = $1 } END { if (NR == 0) print ""; else if (NR % 2) printf "%.3f", v[(NR + 1) / 2]; else printf "%.3f", (v[NR / 2] + v[NR / 2 + 1]) / 2 }')
echo
echo "== vcan-sdo-ratio ($(sed -n 's/^@@guest kernel //p' "$log" | tail -n 1), accel $VCAN_VM_ACCEL, $rounds rounds of $seconds s) =="
printf '  SDO round trips/s  emulator (5 drives) %s   trivial responder %s\n' "$emulator_rate" "$responder_rate"
printf '  ratio              %s, the median of the rounds (%s); of the means %s   (target >= 0.95)\n' "$ratio" \
  "$(printf '%s' "$round_ratios" | tr '\n' ' ')" "$ratio_of_means"
printf '  CPU under the client: emulator %s %%, responder %s %% of a vCPU\n' "$emulator_cpu" "$responder_cpu"
printf '  idle CPU, 5 drives %s %% of a vCPU over %s s   (target <= 2 %%)\n' "$idle_cpu" "$idle_s"

# The same figures as Google Benchmark JSON for the bench target's table
# (run_benchmarks.cmake merges it when it is there).
mkdir -p "$build/bench-results"
json="$build/bench-results/vcan_sdo_ratio.json"
cat > "$json" <<JSON
{
  "context": {"host_name": "$(hostname)", "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)", "vm": "run-in-vcan-vm, accel $VCAN_VM_ACCEL"},
  "benchmarks": [
    {"name": "vcan_sdo_ratio_emulator_vs_responder (vcan VM)", "run_type": "iteration", "iterations": $rounds,
     "real_time": $seconds, "time_unit": "s", "ratio": ${ratio:-0}, "ratio_target_min": 0.95, "ratio_of_means": $ratio_of_means,
     "emulator_round_trips_per_s": $emulator_rate, "responder_round_trips_per_s": $responder_rate,
     "emulator_cpu_percent": ${emulator_cpu:-0}, "responder_cpu_percent": ${responder_cpu:-0}},
    {"name": "vcan_idle_cpu_five_drives (vcan VM)", "run_type": "iteration", "iterations": 1,
     "real_time": $idle_s, "time_unit": "s", "cpu_percent": $idle_cpu, "cpu_percent_target_max": 2}
  ]
}
JSON
echo "  (written to $json; the bench target's table includes it)"
