#!/usr/bin/env bash
# valid_for_ms is a dead-man: a commander streaming `position` every 20 ms valid for 100 ms is killed with
# SIGKILL (no goodbye on the wire); the valve must be in FAULT/command_expired with both coils off within
# valid_for + one loop period of the tick that applied the commander's last command (TelemetrySample.applied_seq),
# and within that + ECAV_FAULT_SLACK_MS (delivery of a command in flight at the kill) of the kill itself, on
# every one of ECAV_FAULT_REPS repetitions (default 20). Prints both times and their distributions.
. "$ECAV_SRC/tests/fault/lib_fault.sh"

REPS=${ECAV_FAULT_REPS:-20}
PERIOD_MS=20
VALID_MS=100
SLACK_MS=${ECAV_FAULT_SLACK_MS:-20}
RATE_HZ=5000
# The guarantee: safe within valid_for + one loop period of the tick that applied the last command. Sample times
# are wake-up times: the faulted tick may itself wake late (p99 ~0.3 ms, more under ctest -j), JITTER_MS.
JITTER_MS=${ECAV_FAULT_JITTER_MS:-5}
HOLD_MS=$(awk -v v="$VALID_MS" -v r="$RATE_HZ" -v j="$JITTER_MS" 'BEGIN{print v + 1000/r + j}')
# Seen from the kill: that command may still have been in flight (written, not yet applied) when the commander
# died, so allow its delivery on top (SLACK_MS, default 20 ms for a loaded CI host; typically < 5 ms).
BOUND_MS=$(awk -v h="$HOLD_MS" -v s="$SLACK_MS" 'BEGIN{print h + s}')

start_daemon --set sim.valve=poppet --set loop.rate_hz=$RATE_HZ || exit 1
start_monitor "$WORK/tel.csv"
sleep 1 # let the recorder's discovery settle before the first streamer starts
: >"$WORK/lat.txt"
: >"$WORK/hold.txt"
has_row() { [ -n "$(first_row_after "$WORK/tel.csv" "$1" 1)" ]; }
measure() { # measure REP KILL_NS
    local i=$1 kt=$2 row lat cv st
    if ! wait_until 5 state_is FAULT; then fail "rep $i: FAULT after the kill"; return; fi
    # ecavmon flushes its CSV every few hundred ms
    if ! wait_until 3 has_row "$kt"; then fail "rep $i: a command_expired sample after the kill"; return; fi
    row=$(first_row_after "$WORK/tel.csv" "$kt" 1)
    lat=$(ms_between "$kt" "$(field "$row" "$WORK/tel.csv" t_ns)")
    cv="$(field "$row" "$WORK/tel.csv" coil_open_v)/$(field "$row" "$WORK/tel.csv" coil_close_v)"
    st=$(field "$row" "$WORK/tel.csv" state)
    # When the last command was applied: the start of the run of samples carrying its applied_seq.
    local tr at hold
    tr=$(field "$row" "$WORK/tel.csv" t_ns)
    # ... and the tick before the faulted one (the expiry must fall between the two).
    local at tp prevhold
    read -r at tp < <(awk -F, -v ca="$(col "$WORK/tel.csv" applied_seq)" -v ct="$(col "$WORK/tel.csv" t_ns)" -v tr="$tr" \
        'NR>1 { if ($ca != prev) { start = $ct; prev = $ca } if ($ct == tr) { print start, last; exit } last = $ct }' "$WORK/tel.csv")
    hold=$(ms_between "$at" "$tr"); prevhold=$(ms_between "$at" "$tp")
    echo "$lat" >>"$WORK/lat.txt"
    echo "$hold" >>"$WORK/hold.txt"
    # The drive of the last command lasted valid_for to within one tick: the faulted sample is no more than one
    # period (+ 50 us of wake-time noise) early and at most one period + JITTER_MS (its own wake-up latency)
    # late. (The previous tick's time is printed; on a host that is not real-time it is too noisy to assert.)
    local early
    early=$(awk -v v="$VALID_MS" -v r="$RATE_HZ" 'BEGIN{print v - 1000/r - 0.05}')
    if [ "$cv" = "0/0" ] && [ "$st" = FAULT ] && fcmp "$lat" "<=" "$BOUND_MS" && fcmp "$hold" ">=" "$early" &&
        fcmp "$hold" "<=" "$HOLD_MS"; then
        pass "rep $i: FAULT/command_expired, coils off: $lat ms after the kill (<= $BOUND_MS), $hold ms after the last command was applied (previous tick $prevhold ms; bound $HOLD_MS)"
    else
        fail "rep $i: first expired sample $lat ms after the kill (bound $BOUND_MS), $hold ms after the last applied command (previous tick $prevhold ms, wanted $early <= hold <= $HOLD_MS), state $st, coils $cv"
    fi
}
for i in $(seq 1 "$REPS"); do
    : >"$WORK/stream.out"
    bg_start SPID "$FAULTCMD" stream "$ECAV_DOMAIN" v1 "streamer-$i" $PERIOD_MS $VALID_MS 2.0 30 \
        >"$WORK/stream.out" 2>"$WORK/stream.err"
    if ! wait_until 10 grep -q streaming "$WORK/stream.out"; then
        fail "rep $i: the streamer started ($(cat "$WORK/stream.err"))"; bg_wait "$SPID" 1; break
    fi
    # Kill at a different phase of the 20 ms period each time.
    sleep "0.$((300 + RANDOM % 200))"
    kt=$("$FAULTCMD" kill "$SPID" 9 2>/dev/null)
    bg_wait "$SPID" 5
    if [ -z "$kt" ]; then
        wait_until 5 state_is FAULT
        fail "rep $i: the streamer had already exited before the kill: $(cat "$WORK/stream.err") (fault: $(status_field fault_reason))"
    else
        measure "$i" "$kt"
    fi
    ctl reset >/dev/null || fail "rep $i: reset"
done
echo "    kill -> safe (ms): $(stats <"$WORK/lat.txt")"
echo "    last command applied -> safe (ms): $(stats <"$WORK/hold.txt")"
echo "    distribution (10 ms bins): $(awk '{b=int($1/10)*10; n[b]++} END{for(k in n) printf "%d-%d:%d ", k, k+10, n[k]}' "$WORK/lat.txt" | tr ' ' '\n' | sort -n | tr '\n' ' ')"
check "all $REPS repetitions measured" test "$(wc -l <"$WORK/lat.txt")" -eq "$REPS"
check "the service still answers" ctl status
check "ecavd exits 0 on SIGTERM" stop_daemon
stop_monitor
finish
