#!/usr/bin/env bash
# Runs every fuzz target for N inputs, one target at a time under nice, and
# prints the table of the README ("Bad input, interruptions and deadlines").
#
#   fuzz/run-all.sh [RUNS] [TARGET...]     (RUNS defaults to 10000000)
#   FUZZ_SECONDS=600 fuzz/run-all.sh ...   (also stop each target after 600 s)
#
# Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
# Each target's corpus, fuzz/corpus/TARGET/, is seeded from the real files
# of tests/fuzz-corpus/ (the CI property test's seeds) and keeps what
# libFuzzer adds; crashes go to fuzz/artifacts/TARGET/, logs to fuzz/runs/.
# Built without a sanitizer (`-s none`: the parsers are safe Rust, and a
# sanitizer halves the speed) but with overflow checks and debug assertions;
# the sweep_* targets into fuzz/target-csv/ with csv_core uninstrumented.
set -euo pipefail
cd "$(dirname "$0")"
runs=${1:-10000000}
shift || true
all=(opencv_yaml opencv_pair ros_pair rig_toml marker_toml image sweep_trials sweep_timings sweep_budget mavlink_link)
targets=("${@:-${all[@]}}")
seeds=../tests/fuzz-corpus

# The seeds of one target, written into its corpus directory.
seed() {
  local t=$1 dir=corpus/$1
  mkdir -p "$dir"
  case $t in
    opencv_yaml) cp "$seeds"/opencv/{stereo,rodrigues}.yml "$dir"/ ;;
    # Two files as one input, cut at a NUL byte (fuzz/src/lib.rs).
    opencv_pair) cat "$seeds"/opencv/intrinsics.yml <(printf '\0') "$seeds"/opencv/extrinsics.yml > "$dir"/pair ;;
    ros_pair) cat "$seeds"/ros/left.yaml <(printf '\0') "$seeds"/ros/right.yaml > "$dir"/pair ;;
    rig_toml) cp "$seeds"/rig/*.toml "$dir"/ ;;
    marker_toml) cp "$seeds"/marker/*.toml "$dir"/ ;;
    image) cp "$seeds"/image/* "$dir"/ ;;
    # The first byte chooses --resume (even) or merge (odd).
    sweep_trials|sweep_timings)
      local f=${t#sweep_}.csv
      cat <(printf '\0') "$seeds"/sweep/"$f" > "$dir"/resume
      cat <(printf '\1') "$seeds"/sweep/"$f" > "$dir"/merge ;;
    sweep_budget) cp "$seeds"/sweep/budget.csv "$dir"/ ;;
    mavlink_link) cp "$seeds"/mavlink/*.bin "$dir"/ ;;
  esac
}

# Per target: the longest input (a few times the seeds' size) and the dictionary.
max_len() {
  case $1 in
    opencv_pair|ros_pair|image) echo 8192 ;;
    sweep_budget) echo 1024 ;;
    mavlink_link) echo 2048 ;;
    *) echo 4096 ;;
  esac
}
dict() {
  case $1 in
    opencv_*|ros_*) echo dict/yaml.dict ;;
    rig_toml|marker_toml) echo dict/toml.dict ;;
    image) echo dict/image.dict ;;
    sweep_*) echo dict/csv.dict ;;
    mavlink_link) echo dict/mavlink.dict ;;
  esac
}

nice -n 19 cargo +nightly fuzz build -s none >&2
# The sweep targets again, csv_core uninstrumented (see rustc-no-sancov.sh).
for t in sweep_trials sweep_timings sweep_budget; do
  RUSTC_WRAPPER=$PWD/rustc-no-sancov.sh NO_SANCOV_CRATES=csv_core \
    nice -n 19 cargo +nightly fuzz build -s none --target-dir target-csv "$t" >&2
done
bin() {
  case $1 in
    sweep_*) echo target-csv/x86_64-unknown-linux-gnu/release/"$1" ;;
    *) echo target/x86_64-unknown-linux-gnu/release/"$1" ;;
  esac
}
mkdir -p runs
echo "| target | inputs | exec/s | wall s | cov | ft | corpus | peak RSS MB | crashes/timeouts/OOMs |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|---|"
for t in "${targets[@]}"; do
  [ -d corpus/"$t" ] || seed "$t"
  mkdir -p artifacts/"$t"
  log=runs/$t.log
  start=$(date +%s)
  status=0
  nice -n 19 "$(bin "$t")" corpus/"$t" -runs="$runs" -max_len="$(max_len "$t")" \
    -rss_limit_mb=2048 -timeout=10 -dict="$(dict "$t")" -print_final_stats=1 \
    -artifact_prefix=artifacts/"$t"/ -max_total_time="${FUZZ_SECONDS:-0}" 2> "$log" || status=$?
  wall=$(( $(date +%s) - start ))
  stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\)\/.*/\1/p' <<<"$last")
  found=$(ls artifacts/"$t" | sed 's/-.*//' | sort | uniq -c | awk '{printf "%s%s %s", sep, $1, $2; sep=", "}')
  [ $status -eq 0 ] || found="exit $status${found:+: $found}"
  echo "| $t | $(stat number_of_executed_units) | $(stat average_exec_per_sec) | $wall | $cov | $ft | $corp | $(stat peak_rss_mb) | ${found:-none} |"
done
