# Call 1's companion: put a Warp kernel cache brought back by an earlier session (study.sh
# CACHE=1, saved here as .device/warp/warp_cache.txz, carried with .device/a) where Warp looks,
# so this machine's first stretch loads the Go2 kernels instead of compiling them (~70 s).
# usage: bash .device/a/receive.sh && bash benchmarks/device/restore_cache.sh
f=.device/warp/warp_cache.txz
[ -f $f ] || { echo "no $f: Warp compiles on first use"; exit 0; }
mkdir -p ~/.cache && xz -dc $f | tar x -C ~/.cache && du -sh ~/.cache/warp
