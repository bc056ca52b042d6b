# One study run on one warm GPU machine, in stretches, then its evaluation; results to $OUT.
# usage (after call 1, `bash .device/a/receive.sh`):
#   VARIANT=ahc SEED=0 SECS=540 bash benchmarks/device/study.sh      # first stretch: a new run
#   VARIANT=ahc SEED=0 SECS=540 bash benchmarks/device/study.sh      # later: resume the same run
#   EVAL=1 bash benchmarks/device/study.sh                           # the finished run's eval
# Each call copies the lightweight results (collect.sh) and, after EVAL=1, eval/ as one archive.
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
[ -n "$COMMIT" ] && echo $COMMIT > $OUT/commit.txt
R=/tmp/study; mkdir -p $R
d=$(ls -d $R/*/ 2>/dev/null | head -1); d=${d%/}
if [ "${EVAL:-0}" = 1 ]; then
  [ -n "$d" ] || { echo "no run on this machine (cold?)"; exit 8; }
  python3 -m ahc.cli eval $d > $OUT/eval.log 2>&1; echo "eval rc=$?" >> $OUT/eval.log
  tar czf $OUT/eval.tgz -C $d eval
  bash benchmarks/device/collect.sh $d
  tail -40 $OUT/eval.log
  exit 0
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
tail -8 $OUT/train.log
