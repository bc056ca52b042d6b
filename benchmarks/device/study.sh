# Study runs on one CUDA host: the steps run in order, results to $OUT (README.md, "The reproduction study").
#   bash benchmarks/device/study.sh train:ahc:0                              # a new run, or its resume
#   bash benchmarks/device/study.sh train:ahc:0 eval:ahc:0 train:wtw:0       # one after another
#   bash benchmarks/device/study.sh train:ahc:0+train:wtw:0                  # side by side (CUDA MPS)
#   bash benchmarks/device/study.sh train:ahc:0,eval:ahc:0+train:wtw:0       # a lane of two beside one
# Steps, VARIANT:SEED naming the run (its folder: $WORK/VARIANT_sSEED/<run>):
#   train:VARIANT:SEED[:SECS]  a new run of experiment=$PRESET, or the run resumed to train.iterations
#   eval:VARIANT:SEED[:SECS]   `ahc eval` of the run, every protocol ($EVAL_EXTRA: more overrides)
#   keep:VARIANT:SEED          send the run's portable checkpoint (below)
#   restore:VARIANT:SEED       put a run kept before back from $HOLD, to be resumed by train:
# SECS caps a step; CALL_SECS bounds every step from the script's start, install included
# (default: 570 on a staged machine, whose calls end at 600 s; none elsewhere). The variables:
#   OUT (runs/device/study where the environment sets none)  WORK (/tmp/study)  HOLD (.device/hold)
#   PRESET (study) and EXTRA: the experiment of a new run and overrides on top of it
#   ITERS=N: train to N iterations; CHECK=1: the CUDA-graph tests first; CACHE=1: Warp's kernel
#   cache to $OUT/warp_cache.txz; COMMIT=<hash>: written beside the GPU's name in machine.txt
#   (default: this checkout's commit, -dirty if changed; needed for train/eval where git is not)
#   KEEP_CKPT=1 (or VARIANT:SEED, that run's alone): each train step also sends the run's
#   portable checkpoint (`ahc portable`) in 15 MB parts (PART_BYTES), $OUT/VARIANT_sSEED.ckpt.NN.
# After each step the run folder less checkpoints and TensorBoard events goes to
# $OUT/VARIANT_sSEED.tgz, so a step that is cut off loses only itself. Unpack them with
# python benchmarks/device/unpack.py $OUT results/study --gzip
start=$(date +%s)
# The code a run's machine.txt names: COMMIT, or this checkout's (a copy without git needs COMMIT).
COMMIT=${COMMIT:-$(git describe --always --dirty --abbrev=40 2> /dev/null)}
if [ -z "$COMMIT" ] && [[ " $* " =~ [\ +](train|eval): ]]; then
  echo "error: no git here to name the code: pass COMMIT=<hash> (written to each run's machine.txt)"; exit 2
fi
source benchmarks/device/common.sh
WORK=${WORK:-/tmp/study}; HOLD=${HOLD:-.device/hold}
[ $STAGED = 1 ] && CALL_SECS=${CALL_SECS:-570}
left() {  # seconds left of CALL_SECS, or (unbounded) a day
  if [ -n "$CALL_SECS" ]; then echo $((CALL_SECS - ($(date +%s) - start))); else echo 86400; fi
}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/machine.txt 2> /dev/null \
  || echo "no nvidia-smi on $(hostname)" > $OUT/machine.txt
[ -n "$COMMIT" ] && echo "commit $COMMIT" >> $OUT/machine.txt
log=$OUT/log.txt
# ITERS=N trains to N iterations instead of the preset's (a pilot that must go on past them:
# change conf/experiment/study.yaml to match before any other run starts).
extra=${ITERS:+train.iterations=$ITERS}
if [ "${CHECK:-0}" = 1 ]; then  # before new runs on changed code: captured graphs == eager
  timeout 150 python3 -m pytest -q -x -rs tests/test_rollout.py tests/test_sim_warp.py \
    -k "(graph or replay) and not compiled" > $WORK.pytest.log 2>&1; echo "pytest rc=$?" >> $log
  tail -3 $WORK.pytest.log >> $log
fi
run_dir() { local d; d=$(ls -d $1/*/ 2>/dev/null | head -1); echo ${d%/}; }  # "" before the first train
step() {  # one step; its output goes to log.txt when it ends (steps may run side by side)
  local what variant seed secs name root d budget o limit rc
  IFS=: read -r what variant seed secs <<< "$1"
  name=${variant}_s${seed}; root=$WORK/$name; mkdir -p $root; o=$WORK/$name.out
  d=$(run_dir $root)
  budget=$(left); [ -n "$secs" ] && [ "$secs" -lt "$budget" ] && budget=$secs
  [ "$budget" -gt 20 ] || { echo "== $1: no time left in the call" >> $log; return 1; }
  echo "== $1 ($budget s, $(( $(date +%s) - start )) s into the call)" > $o
  case $what in
    train)
      # The run stops itself at its time limit (rc 0, counted from the trainer's start, 15 s short
      # of the budget); SIGINT 15 s past the budget is the backstop only: twice on the GPU a run
      # died on it without its checkpoint (cause unknown: docs/benchmarks-history.md).
      limit="train.time_limit_s=$((budget - 15))"
      if [ -z "$d" ]; then
        timeout -s INT $((budget + 15)) python3 -m ahc.cli train experiment=${PRESET:-study} variant=$variant \
          seed=$seed run_root=$root $extra $EXTRA $limit >> $o 2>&1
      else
        timeout -s INT $((budget + 15)) python3 -m ahc.cli train resume=$d $extra $limit >> $o 2>&1
      fi
      rc=$?; echo "train rc=$rc" >> $o
      [ $rc = 0 ] || echo "warning: $name stopped by a signal or failed: its newest checkpoint may be older than metrics.csv" >> $o ;;
    restore)  # a run sent with KEEP_CKPT or keep:, its .tgz and .ckpt.NN parts in $HOLD
      [ -z "$d" ] || { echo "$name is already on this machine" >> $o; cat $o >> $log; return 1; }
      d=$root/restored; mkdir -p $d/checkpoints
      tar xzf $HOLD/$name.tgz -C $d && cat $HOLD/$name.ckpt.* > $d/checkpoints/portable.pt
      echo "restore rc=$? ($(du -sh $d/checkpoints/portable.pt | cut -f1))" >> $o
      cat $o >> $log; return 0 ;;
    keep)  # only send the run's portable checkpoint: a call brings back one run's worth
      [ -n "$d" ] || { echo "no run $name on this machine (cold?)" >> $o; cat $o >> $log; return 1; } ;;
    eval)
      [ -n "$d" ] || { echo "no run $name on this machine (cold?)" >> $o; cat $o >> $log; return 1; }
      # The protocols finished by the deadline are in eval.json (written after each one).
      timeout -s INT $budget python3 -m ahc.cli eval $d $EVAL_EXTRA >> $o 2>&1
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
      python3 -m ahc.cli portable $d >> $o 2>&1 && split -b ${PART_BYTES:-15000000} -d $d/checkpoints/portable.pt $OUT/$name.ckpt.
    fi
  fi
  cat $o >> $log
}
# A group a+b+c runs its lanes side by side under CUDA MPS (1.26x the throughput of one job for
# three, docs/benchmarks.md; without MPS they would time-slice the GPU and lose ~5 %). A lane
# a,b runs its steps in order: an eval as soon as its run is trained, beside another training.
mps=0
for group in "$@"; do
  if [[ $group == *+* ]]; then
    if [ $mps = 0 ]; then
      if nvidia-cuda-mps-control -d 2>> $log; then mps=1; else echo "MPS: not started" >> $log; mps=2; fi
    fi
    for lane in ${group//+/ }; do
      ( for s in ${lane//,/ }; do step $s; done ) &
    done
    wait
  else
    for s in ${group//,/ }; do step $s; done
  fi
done
[ $mps = 1 ] && echo quit | nvidia-cuda-mps-control
# Warp's kernel cache: its size, and the cache itself where it fits what a call brings back.
du -sh ~/.cache/warp >> $OUT/machine.txt 2> /dev/null
if [ "${CACHE:-0}" = 1 ]; then
  tar cf - -C ~/.cache warp | xz -1 -T0 > $OUT/warp_cache.txz
  [ $(stat -c %s $OUT/warp_cache.txz) -lt 16000000 ] || { rm $OUT/warp_cache.txz; echo "cache too big" >> $OUT/machine.txt; }
fi
grep -v "^\s*$" $log | tail -${TAIL:-14}
