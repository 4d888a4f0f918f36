#!/usr/bin/env bash
# Does a refactor compute the same? Run one profile's workflow from clean at commit BASE and at
# HEAD (each in a scratch clone, with its own package on PYTHONPATH), then compare every output
# of the two, clocks aside (tools/compare_results.py).
#
#   tools/same_results.sh BASE [PROFILE] [SCRATCH]     # e.g. tools/same_results.sh 0b4fd14 tiny
#
# PROFILE defaults to default (about 15-25 min per side on two cores), SCRATCH to a new
# temporary directory; both results trees are left there. Exit code: that of the comparison.
set -euo pipefail
base=${1:?usage: tools/same_results.sh BASE [PROFILE] [SCRATCH]}
profile=${2:-default}
scratch=${3:-$(mktemp -d -t paperrepro-same-XXXXXX)}
repo=$(git rev-parse --show-toplevel)
git -C "$repo" rev-parse --verify --quiet "$base^{commit}" >/dev/null ||
  { echo "same_results: $base: not a commit of $repo" >&2; exit 2; }

for side in base head; do
  rev=$base
  [ "$side" = head ] && rev=HEAD
  dir="$scratch/$side"
  rm -rf "$dir"
  git clone --quiet "$repo" "$dir"
  git -C "$dir" checkout --quiet --detach "$rev"
  echo "same_results: $side ($(git -C "$dir" rev-parse --short HEAD)): snakemake -c2 all --config profile=$profile" >&2
  (cd "$dir" && PYTHONPATH="$dir/src" snakemake -c2 all --config "profile=$profile" >"$scratch/$side.log" 2>&1) ||
    { echo "same_results: the $side run failed: see $scratch/$side.log" >&2; exit 2; }
done
python "$repo/tools/compare_results.py" "$scratch/base/results/$profile" "$scratch/head/results/$profile"
