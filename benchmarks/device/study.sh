# Study runs on one warm GPU machine: steps run in order within one call, results to $OUT.
# usage (after call 1, `bash .device/a/receive.sh`):
#   bash benchmarks/device/study.sh train:ahc:0:480                 # a new run, or its resume
#   bash benchmarks/device/study.sh train:ahc:0 eval:ahc:0:100 train:wtw:0
#   bash benchmarks/device/study.sh train:wtw:1+train:ahc:1+train:ahc_wo_gate:1   # side by side
# A step is train:VARIANT:SEED[:SECS] (a new run, or the same run resumed to train.iterations;
# without SECS it takes what is left of the call) or eval:VARIANT:SEED[:SECS] (`ahc eval`, 100
# trials per condition). CALL_SECS (570) bounds the steps from the call's start; ITERS=N trains to N iterations;
# CHECK=1 first runs the CUDA-graph tests; CACHE=1 brings the kernel cache back;
# COMMIT=<hash> goes beside the GPU's name. KEEP_CKPT=1 also sends each trained run's portable
# checkpoint (`ahc portable`: latest.pt less its per-env state, 29.8 MB at study_v2's networks
# whatever env.num_envs; a few seconds), in 15 MB parts ($OUT/VARIANT_sSEED.ckpt.NN), so that a later
# session can go on with it: put the parts and the run's .tgz in .device/hold/ here, carry it,
# and start with restore:VARIANT:SEED (it puts them back as the run folder with
# checkpoints/portable.pt, which train:VARIANT:SEED resumes from with every env reset).
# KEEP_CKPT=VARIANT:SEED keeps that run's alone: a call brings back 64 MiB, one run's worth; the
# step keep:VARIANT:SEED sends another run's in a call of its own (a few seconds).
# PRESET (study) names the experiment of a new run
# and EXTRA adds overrides to it (e.g. PRESET=study_v2 EXTRA="actuator.path=$PWD/.device/net/x.pt").
# After each step the run folder (less checkpoints and TensorBoard events) goes to
# $OUT/VARIANT_sSEED.tgz, so a machine taken back later in the call loses only that step.
# Here: python benchmarks/device/unpack.py FILES_AT results/study --gzip
# From the call's start, install included: a fresh machine's install once pushed a
# CALL_SECS=575 call past the 600 s limit before any archive was written.
start=$(date +%s)
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
left() { echo $((${CALL_SECS:-570} - ($(date +%s) - start))); }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/machine.txt
[ -n "$COMMIT" ] && echo "commit $COMMIT" >> $OUT/machine.txt
log=$OUT/log.txt
# ITERS=N trains to N iterations instead of the preset's (a pilot that must go on past them:
# change conf/experiment/study.yaml to match before any other run starts).
extra=${ITERS:+train.iterations=$ITERS}
if [ "${CHECK:-0}" = 1 ]; then  # before new runs on changed code: captured graphs == eager
  timeout 150 python3 -m pytest -q -x -rs tests/test_rollout.py tests/test_sim_warp.py \
    -k "(graph or replay) and not compiled" > /tmp/pytest.log 2>&1; echo "pytest rc=$?" >> $log
  tail -3 /tmp/pytest.log >> $log
fi
run_dir() { local d; d=$(ls -d $1/*/ 2>/dev/null | head -1); echo ${d%/}; }  # "" before the first train
step() {  # one step; its output goes to log.txt when it ends (steps may run side by side)
  local what variant seed secs name root d budget o
  IFS=: read -r what variant seed secs <<< "$1"
  name=${variant}_s${seed}; root=/tmp/study/$name; mkdir -p $root; o=/tmp/study/$name.out
  d=$(run_dir $root)
  budget=$(left); [ -n "$secs" ] && [ "$secs" -lt "$budget" ] && budget=$secs
  [ "$budget" -gt 20 ] || { echo "== $1: no time left in the call" >> $log; return 1; }
  echo "== $1 ($budget s, $(( $(date +%s) - start )) s into the call)" > $o
  case $what in
    train)
      if [ -z "$d" ]; then
        timeout -s INT $budget python3 -m ahc.cli train experiment=${PRESET:-study} variant=$variant \
          seed=$seed run_root=$root $extra $EXTRA >> $o 2>&1
      else
        timeout -s INT $budget python3 -m ahc.cli train resume=$d $extra >> $o 2>&1
      fi
      echo "train rc=$?" >> $o ;;
    restore)  # a run brought back with KEEP_CKPT=1, from the carried .device/hold/
      [ -z "$d" ] || { echo "$name is already on this machine" >> $o; cat $o >> $log; return 1; }
      d=$root/restored; mkdir -p $d/checkpoints
      tar xzf .device/hold/$name.tgz -C $d && cat .device/hold/$name.ckpt.* > $d/checkpoints/portable.pt
      echo "restore rc=$? ($(du -sh $d/checkpoints/portable.pt | cut -f1))" >> $o
      cat $o >> $log; return 0 ;;
    keep)  # only send the run's portable checkpoint: a call brings back one run's worth
      [ -n "$d" ] || { echo "no run $name on this machine (cold?)" >> $o; cat $o >> $log; return 1; } ;;
    eval)
      [ -n "$d" ] || { echo "no run $name on this machine (cold?)" >> $o; cat $o >> $log; return 1; }
      # The protocols finished by the deadline are in eval.json (written after each one).
      timeout -s INT $budget python3 -m ahc.cli eval $d >> $o 2>&1
      echo "eval rc=$?" >> $o ;;
    *) echo "error: unknown step $1" >> $o; cat $o >> $log; return 2 ;;
  esac
  d=$(run_dir $root)
  if [ -n "$d" ]; then
    # With policy.pt, the policy alone: results/ keeps it so that `ahc eval` works on a clone.
    tar czf $OUT/$name.tgz -C $d --exclude=./checkpoints --exclude=./tb --exclude=./.ahc.lock .
    echo "$name: $(tail -1 $d/metrics.csv | cut -c1-60)" >> $o
    # One part where it fits in 15 MB.
    if [ $what = keep ] || { [ $what = train ] && { [ "${KEEP_CKPT:-0}" = 1 ] || [ "$KEEP_CKPT" = $variant:$seed ]; }; }; then
      rm -f $OUT/$name.ckpt.*
      python3 -m ahc.cli portable $d >> $o 2>&1 && split -b 15000000 -d $d/checkpoints/portable.pt $OUT/$name.ckpt.
    fi
  fi
  cat $o >> $log
}
# A group a+b+c runs its steps side by side under CUDA MPS (1.26x the throughput of one job
# for three, docs/benchmarks.md); without MPS they would time-slice the GPU and lose ~5 %.
mps=0
for group in "$@"; do
  if [[ $group == *+* ]]; then
    if [ $mps = 0 ]; then
      if nvidia-cuda-mps-control -d 2>> $log; then mps=1; else echo "MPS: not started" >> $log; mps=2; fi
    fi
    for s in ${group//+/ }; do step $s & done
    wait
  else
    step $group
  fi
done
[ $mps = 1 ] && echo quit | nvidia-cuda-mps-control
# Warp's kernel cache (issue 16: can a fresh machine skip the ~70 s compile?): its size, and
# the cache itself where it fits what a call brings back.
du -sh ~/.cache/warp >> $OUT/machine.txt 2>&1
if [ "${CACHE:-0}" = 1 ]; then
  tar cf - -C ~/.cache warp | xz -1 -T0 > $OUT/warp_cache.txz
  [ $(stat -c %s $OUT/warp_cache.txz) -lt 16000000 ] || { rm $OUT/warp_cache.txz; echo "cache too big" >> $OUT/machine.txt; }
fi
grep -v "^\s*$" $log | tail -${TAIL:-14}
