#!/usr/bin/env bash
# A RUSTC_WRAPPER that builds the crates named in NO_SANCOV_CRATES (space
# separated, e.g. "csv_core") without libFuzzer's coverage instrumentation,
# every other crate as cargo-fuzz asks. Why: csv_core builds its DFA each
# time a CSV reader is made, input-independent work that, instrumented, is
# ~90% of a sweep_* target's time (perf); uninstrumented, the sweep targets
# run ~10x faster while seadock's own code, the csv crate and serde stay
# instrumented. Used by run-all.sh for the sweep_* targets.
rustc=$1
shift
name=
prev=
for a in "$@"; do
  [ "$prev" = --crate-name ] && name=$a
  prev=$a
done
case " ${NO_SANCOV_CRATES:-} " in
  *" $name "*)
    args=()
    skip=
    for a in "$@"; do
      if [ -n "$skip" ]; then
        skip=
        case $a in
          passes=sancov-module|llvm-args=-sanitizer-coverage*) continue ;;
          *) args+=(-C "$a"); continue ;;
        esac
      fi
      case $a in
        -C) skip=1; continue ;;
        -Cpasses=sancov-module|-Cllvm-args=-sanitizer-coverage*) continue ;;
      esac
      args+=("$a")
    done
    exec "$rustc" "${args[@]}" ;;
  *) exec "$rustc" "$@" ;;
esac
