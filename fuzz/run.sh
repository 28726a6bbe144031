#!/usr/bin/env bash
# Build the fuzz targets with libFuzzer's coverage instrumentation on stable Rust and run
# each reader's corpus for SECONDS (default 600). Crashes land in fuzz/artifacts/<corpus>/.
# Usage: bash fuzz/run.sh [SECONDS] [corpus...]   (corpora: see CORPORA below)
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-600}
shift || true
triple=$(rustc -vV | sed -n 's/^host: //p')
# The same instrumentation cargo-fuzz asks for, without its nightly-only sanitizer flags. The
# explicit --target keeps build scripts and proc macros uninstrumented.
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing"
cargo build --release --target "$triple" --bins
declare -A TARGET=([msh41_ascii]=msh [msh41_binary]=msh [msh22]=msh [medit_mesh]=medit_mesh \
  [medit_sol]=medit_sol [vtu]=vtu [node_data]=node_data [meshb]=meshb [solb]=solb)
CORPORA=(msh41_ascii msh41_binary msh22 medit_mesh medit_sol vtu node_data meshb solb)
[ $# -gt 0 ] && CORPORA=("$@")
mkdir -p logs
for c in "${CORPORA[@]}"; do
  mkdir -p "artifacts/$c" "corpus/$c"
  # -rss_limit_mb and -timeout turn the faults of issue 10 (huge allocations, hangs) into
  # findings; -max_len keeps mutations of the real files affordable; fork mode goes on after
  # a finding, so one run reports them all.
  "target/$triple/release/${TARGET[$c]}" "corpus/$c" -max_total_time="$secs" \
    -rss_limit_mb=1024 -malloc_limit_mb=512 -timeout=10 -max_len=65536 \
    -fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1 \
    -artifact_prefix="artifacts/$c/" > "logs/$c.log" 2>&1 || true
  echo "$c: $(grep -E '^#[0-9]+' "logs/$c.log" | tail -1)"
  echo "$c findings: $(ls "artifacts/$c" | wc -l)"
done
