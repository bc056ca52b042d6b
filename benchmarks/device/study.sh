# One study run on one warm GPU machine, in stretches, then its evaluation; results to $OUT.
# usage (after call 1, `bash .device/a/receive.sh`):
#   VARIANT=ahc SEED=0 SECS=540 bash benchmarks/device/study.sh      # first stretch: a new run
#   (CHECK=1 first runs the CUDA-graph tests; CACHE=1 brings Warp's kernel cache back)
#   VARIANT=ahc SEED=0 SECS=540 bash benchmarks/device/study.sh      # later: resume the same run
#   EVAL=1 bash benchmarks/device/study.sh                           # the finished run's eval
# Each call copies the lightweight results (collect.sh) and, after EVAL=1, eval/ as one archive.
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
# $OUT takes 8 files: the machine, the commit and the run folder's listing share one.
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/machine.txt
[ -n "$COMMIT" ] && echo "commit $COMMIT" >> $OUT/machine.txt
R=/tmp/study; mkdir -p $R
d=$(ls -d $R/*/ 2>/dev/null | head -1); d=${d%/}
if [ "${EVAL:-0}" = 1 ]; then
  [ -n "$d" ] || { echo "no run on this machine (cold?)"; exit 8; }
  # Within the call: the protocols finished by then still come back.
  timeout -s INT ${SECS:-540} python3 -m ahc.cli eval $d > $OUT/eval.log 2>&1; echo "eval rc=$?" >> $OUT/eval.log
  tar czf $OUT/eval.tgz -C $d eval
  bash benchmarks/device/collect.sh $d
  tail -40 $OUT/eval.log
  exit 0
fi
if [ "${CHECK:-0}" = 1 ]; then  # before a new run on changed code: captured graphs == eager
  timeout 150 python3 -m pytest -q -x -rs tests/test_rollout.py tests/test_sim_warp.py \
    -k "graph or replay" > $OUT/pytest.log 2>&1; echo "pytest rc=$?"; tail -3 $OUT/pytest.log
fi
if [ -z "$d" ]; then
  timeout -s INT ${SECS:-540} python3 -m ahc.cli train experiment=study variant=${VARIANT:-ahc} \
    seed=${SEED:-0} run_root=$R > $OUT/train.log 2>&1
else
  timeout -s INT ${SECS:-540} python3 -m ahc.cli train resume=$d > $OUT/train.log 2>&1
fi
echo "train rc=$?" >> $OUT/train.log
d=$(ls -d $R/*/ | head -1)
bash benchmarks/device/collect.sh $d
# Warp's kernel cache (issue 16: can a fresh machine skip the ~70 s compile?): its size, and
# the cache itself where it fits what a call brings back.
du -sh ~/.cache/warp >> $OUT/machine.txt 2>&1
if [ "${CACHE:-0}" = 1 ]; then
  tar cf - -C ~/.cache warp | xz -1 -T0 > $OUT/warp_cache.txz
  [ $(stat -c %s $OUT/warp_cache.txz) -lt 16000000 ] || { rm $OUT/warp_cache.txz; echo "cache too big" >> $OUT/machine.txt; }
fi
tail -8 $OUT/train.log
