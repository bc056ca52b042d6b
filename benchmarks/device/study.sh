# Study runs on one warm GPU machine: steps run in order within one call, results to $OUT.
# usage (after call 1, `bash .device/a/receive.sh`):
#   bash benchmarks/device/study.sh train:ahc:0:480                 # a new run, or its resume
#   bash benchmarks/device/study.sh train:ahc:0 eval:ahc:0 train:wtw:0
# A step is train:VARIANT:SEED[:SECS] (a new run, or the same run resumed to train.iterations;
# without SECS it takes what is left of the call) or eval:VARIANT:SEED (`ahc eval`, 100 trials).
# CALL_SECS (570) bounds the call; CHECK=1 first runs the CUDA-graph tests; CACHE=1 brings
# Warp's kernel cache back; COMMIT=<hash> is written beside the GPU's name.
# After each step the run folder (less checkpoints and TensorBoard events) goes to
# $OUT/VARIANT_sSEED.tgz, so a machine taken back later in the call loses only that step.
# Here: python benchmarks/device/unpack.py FILES_AT results/study --gzip
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
start=$(date +%s)
left() { echo $((${CALL_SECS:-570} - ($(date +%s) - start))); }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/machine.txt
[ -n "$COMMIT" ] && echo "commit $COMMIT" >> $OUT/machine.txt
log=$OUT/log.txt
if [ "${CHECK:-0}" = 1 ]; then  # before new runs on changed code: captured graphs == eager
  timeout 150 python3 -m pytest -q -x -rs tests/test_rollout.py tests/test_sim_warp.py \
    -k "graph or replay" > /tmp/pytest.log 2>&1; echo "pytest rc=$?" | tee -a $log
  tail -3 /tmp/pytest.log | tee -a $log
fi
for step in "$@"; do
  IFS=: read -r what variant seed secs <<< "$step"
  name=${variant}_s${seed}; root=/tmp/study/$name; mkdir -p $root
  d=$(ls -d $root/*/ 2>/dev/null | head -1); d=${d%/}
  budget=$(left); [ -n "$secs" ] && [ "$secs" -lt "$budget" ] && budget=$secs
  [ "$budget" -gt 20 ] || { echo "== $step: no time left in the call" | tee -a $log; break; }
  echo "== $step ($budget s, $(( $(date +%s) - start )) s into the call)" | tee -a $log
  case $what in
    train)
      if [ -z "$d" ]; then
        timeout -s INT $budget python3 -m ahc.cli train experiment=study variant=$variant \
          seed=$seed run_root=$root >> $log 2>&1
      else
        timeout -s INT $budget python3 -m ahc.cli train resume=$d >> $log 2>&1
      fi
      echo "train rc=$?" | tee -a $log ;;
    eval)
      [ -n "$d" ] || { echo "no run $name on this machine (cold?)" | tee -a $log; continue; }
      # The protocols finished by the deadline are in eval.json (written after each one).
      timeout -s INT $budget python3 -m ahc.cli eval $d >> $log 2>&1
      echo "eval rc=$?" | tee -a $log ;;
    *) echo "error: unknown step $step" | tee -a $log; exit 2 ;;
  esac
  d=$(ls -d $root/*/ 2>/dev/null | head -1); d=${d%/}
  [ -n "$d" ] || continue
  tar czf $OUT/$name.tgz -C $d --exclude=./checkpoints --exclude=./tb .
  echo "$name: $(tail -1 $d/metrics.csv | cut -c1-60)" | tee -a $log
done
# Warp's kernel cache (issue 16: can a fresh machine skip the ~70 s compile?): its size, and
# the cache itself where it fits what a call brings back.
du -sh ~/.cache/warp >> $OUT/machine.txt 2>&1
if [ "${CACHE:-0}" = 1 ]; then
  tar cf - -C ~/.cache warp | xz -1 -T0 > $OUT/warp_cache.txz
  [ $(stat -c %s $OUT/warp_cache.txz) -lt 16000000 ] || { rm $OUT/warp_cache.txz; echo "cache too big" >> $OUT/machine.txt; }
fi
grep -v "^\s*$" $log | tail -12
