# Does a saved Warp kernel cache spare the first run its compile? On one machine: time `ahc train` to its first iterations with Warp's cache emptied (what a fresh
# machine does), then again with the cache that run wrote restored from an archive (what
# restore_cache.sh gives a fresh machine). Figures to $OUT/cache.txt.
# usage: bash benchmarks/device/cache_check.sh
source benchmarks/device/common.sh
o=$OUT/cache.txt; nvidia-smi --query-gpu=name --format=csv,noheader > $o
first() {  # label: wall seconds of a 3-iteration run from a cold process
  local t0=$(date +%s.%N)
  timeout 240 python3 -m ahc.cli train experiment=paper train.iterations=3 logger=none \
    run_root=/tmp/cache_$1 > /tmp/cache_$1.log 2>&1
  echo "$1: rc=$? $(python3 -c "print(f'{$(date +%s.%N) - $t0:.1f} s')"), cache $(du -sh ~/.cache/warp | cut -f1)" >> $o
}
rm -rf ~/.cache/warp.kept; [ -d ~/.cache/warp ] && mv ~/.cache/warp ~/.cache/warp.kept
first empty_cache
tar cf /tmp/warp_cache.tar -C ~/.cache warp
rm -rf ~/.cache/warp && tar xf /tmp/warp_cache.tar -C ~/.cache
first restored_cache
# Give back the kernels the machine had before (other solver settings, e.g. the tests').
[ -d ~/.cache/warp.kept ] && cp -rn ~/.cache/warp.kept/. ~/.cache/warp/ && rm -rf ~/.cache/warp.kept
grep -h "compil" /tmp/cache_*.log | head -5 >> $o
cat $o
