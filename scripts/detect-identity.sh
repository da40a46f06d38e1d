#!/usr/bin/env bash
# Byte-identical `safeland detect --json` between two builds or installs (issue 17, part 3): every
# image of the shared labelled sets and every ODM photo, through configs/paper.yaml and
# configs/paper_as_published.yaml, at 30 m with fx 1000 px.
#   scripts/detect-identity.sh OLD_DIR NEW_DIR      # each holding bin/safeland and lib/ (a build, an install or a copy of one)
# Prints one line per image and pipeline, "same" or "DIFFERENT", and exits 1 on any difference.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 2 ] || { echo "usage: $0 OLD_DIR NEW_DIR" >&2; exit 2; }
data=${SAFELAND_DATA_DIR:-../shared/data}
[ -d "$data/aerial_labelled" ] || { echo "no shared data at $data (set SAFELAND_DATA_DIR)" >&2; exit 2; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
mapfile -t images < <(find "$data/aerial_labelled" -type f \( -name '*image*' -o -name '*_img.*' -o -name '*reference*' \
  -o -path '*/images/*' \) \( -iname '*.png' -o -iname '*.jpg' \) | sort; find "$data/odm_toledo_nadir" -iname '*.jpg' | sort)
different=0 n=0
for image in "${images[@]}"; do
  for config in configs/paper.yaml configs/paper_as_published.yaml; do
    for side in old new; do
      dir=$1; [ $side = new ] && dir=$2
      LD_LIBRARY_PATH="$dir/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" "$dir/bin/safeland" detect "$config" --image "$image" --altitude-m 30 --fx-px 1000 --json > "$out/$side.json" 2> "$out/$side.err" ||
        echo "exit $? from $side" >> "$out/$side.json"
    done
    n=$((n + 1))
    if cmp -s "$out/old.json" "$out/new.json"; then
      echo "same      $(wc -c < "$out/new.json") bytes  $config  ${image#"$data"/}"
    else
      echo "DIFFERENT $config  ${image#"$data"/}"; different=$((different + 1))
    fi
  done
done
echo "$n outputs compared, $different different"
[ "$different" -eq 0 ]
