# Move Warp's bytes between the two staged halves so that each call's carry (its half, plus
# the checkout, which results/ grows) stays under the 64 MiB a call takes. install.sh joins
# /tmp/stage/warp_part.aa (call 1) and .device/b/warp_part.ab (call 2) whatever the split.
# usage (here, after ../shared/gpu/stage.sh): bash benchmarks/device/rebalance.sh [A_MB]
# A_MB: megabytes of Warp in .device/a (default 45: room for .device/warp's kernel cache too).
set -e
a=.device/a/warp_part.aa; b=.device/b/warp_part.ab
[ -f $a ] && [ -f $b ] || { echo "error: stage first (bash ../shared/gpu/stage.sh)"; exit 2; }
tmp=$(mktemp -d)
cat $a $b > $tmp/warp
sum=$(sha256sum < $tmp/warp)
head -c $(( ${1:-45} * 1000000 )) $tmp/warp > $a
tail -c +$(( ${1:-45} * 1000000 + 1 )) $tmp/warp > $b
[ "$(cat $a $b | sha256sum)" = "$sum" ] || { echo "error: split does not rejoin"; exit 1; }
rm -rf $tmp
checkout=$(git ls-files -z | du -cb --files0-from=- 2>/dev/null | tail -1 | cut -f1); checkout=${checkout:-0}
for d in .device/a .device/b; do
  echo "$d: $(( ($(du -sb $d | cut -f1) + checkout) / 1048576 )) MiB with the checkout"
done
