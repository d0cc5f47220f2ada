#!/usr/bin/env bash
# Runs over ranks against one process and another seed (reports/mpi/determinism.md): the
# 3 x 10 000 galaxy with every module, 50 Myr, on K = 1, 2, 3 (seed 42), K = 1 (seed 43) and K = 2 again.
# Prints K, seed, then the last stats.csv row (step, e_tot, H2, gas mass, new-star mass, SFR, stars), wall s.
set -e
B=${CARGO_TARGET_DIR:-$HOME/.cache/baryon-target}/release/baryon
M="mpirun --oversubscribe --allow-run-as-root --mca btl self,vader,tcp --mca btl_tcp_if_include lo --bind-to none"
S="--set ic.n_per_type=10000 --set time.end_myr=50 --set live.enabled=false --set output.mcap=false --set output.rerun=false --quiet"
cd "$(dirname "$0")/.."
for case in "1 42" "2 42" "3 42" "1 43" "2 42"; do
  set -- $case; k=$1; seed=$2
  out=${TMPDIR:-/tmp}/baryon-det-$k-$seed; rm -rf $out
  start=$(date +%s.%N)
  if [ $k = 1 ]; then $B --threads 1 run config/sb_galaxy.toml --out $out $S --set scene.seed=$seed > /dev/null 2>&1
  else $M -np $k $B --threads 1 run config/sb_galaxy.toml --out $out $S --set scene.seed=$seed > /dev/null 2>&1; fi
  end=$(date +%s.%N)
  echo "$k,$seed,$(tail -1 $out/stats.csv | cut -d, -f1,9,13,14,15,16,18),$(echo "$end - $start" | bc)"
done
