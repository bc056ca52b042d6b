# Move Warp's bytes between the staged parts so that each call's carry (its part, plus the
# checkout, which results/ grows) stays under the 64 MiB a call takes. install.sh joins
# /tmp/stage/warp_part.aa (call 1, and call 1b's bytes appended to it) and .device/b/warp_part.ab
# (the last call) whatever the split.
# usage (here, after ../shared/gpu/stage.sh): bash benchmarks/device/rebalance.sh [A_MB [C_MB]]
# A_MB: megabytes of Warp in .device/a (default 45: room for .device/warp's kernel cache too).
# C_MB: megabytes in a third part, .device/c, sent between the two (call 1b: `bash
# .device/c/receive.sh`), for when the checkout has grown too big for two (default 0: none).
set -e
a=.device/a/warp_part.aa; b=.device/b/warp_part.ab; c=.device/c/warp_part.ac
[ -f $a ] && [ -f $b ] || { echo "error: stage first (bash ../shared/gpu/stage.sh)"; exit 2; }
A=${1:-45}; C=${2:-0}
tmp=$(mktemp -d)
cat $a $([ -f $c ] && echo $c) $b > $tmp/warp
# A .device/c left from before a re-staging (stage.sh clears only a and b) would join stale bytes.
if [ -f .device/cache/warp_slim.tar.xz ]; then
  cmp -s $tmp/warp .device/cache/warp_slim.tar.xz || { echo "error: the parts are not the staged Warp: rm -rf .device/c, then stage again"; exit 2; }
else
  xz -t < $tmp/warp || { echo "error: the parts do not join into Warp: rm -rf .device/c, then stage again"; exit 2; }
fi
sum=$(sha256sum < $tmp/warp)
head -c $(( A * 1000000 )) $tmp/warp > $a
rm -rf .device/c
if [ "$C" -gt 0 ]; then
  mkdir -p .device/c
  tail -c +$(( A * 1000000 + 1 )) $tmp/warp | head -c $(( C * 1000000 )) > $c
  cat > .device/c/receive.sh <<EOF
#!/usr/bin/env bash
# GPU machine, step 1b: Warp's middle part, appended to what step 1 left in /tmp/stage (once:
# a repeated call finds it longer than part a).
set -e
f=/tmp/stage/warp_part.aa
[ -f \$f ] || { echo "the machine is cold: run step 1 (.device/a) first"; exit 3; }
case \$(stat -c %s \$f) in
  $(( A * 1000000 ))) cat .device/c/warp_part.ac >> \$f; echo "received part c; now the last step, right away" ;;
  $(( (A + C) * 1000000 ))) echo "part c was already received; now the last step" ;;
  *) echo "error: /tmp/stage holds a part a of another split: run step 1 again"; exit 4 ;;
esac
EOF
fi
tail -c +$(( (A + C) * 1000000 + 1 )) $tmp/warp > $b
[ "$(cat $a $([ -f $c ] && echo $c) $b | sha256sum)" = "$sum" ] || { echo "error: split does not rejoin"; exit 1; }
rm -rf $tmp
checkout=$(git ls-files -z | du -cb --files0-from=- 2>/dev/null | tail -1 | cut -f1); checkout=${checkout:-0}
for d in .device/a .device/c .device/b; do
  [ -d $d ] && echo "$d: $(( ($(du -sb $d | cut -f1) + checkout) / 1048576 )) MiB with the checkout"
done
true
