# What each throughput lever buys, on one GPU. The PPO update alone
# (benchmarks/ppo.py, 8192 envs, plain, with torch.compile and with padded inputs), then
# `experiment=paper` training for ITERS iterations with every lever off (seeds 0 and 1), with the task's
# step fused (env.compile, sim.compile), with padded first layers (algo.networks.align_inputs=8)
# and with all of them plus bf16 (seeds 0 and 1) (env steps/s over the last half, from
# metrics.csv; each lever's learning curve against the two levers-off seeds,
# benchmarks/learning_match.py), then the compiled paths' CUDA tests
# (TESTS=0 skips them). Also a profile of one eager update by op, and the first layers' matmuls
# as-is vs padded (benchmarks/matmul_align.py). Figures to $OUT/levers.txt.
# usage: ITERS=50 bash benchmarks/device/levers.sh
# ~11 minutes on an H200 (Warp's compile included); in two parts where a run is time-limited:
#   UPDATE=0 TESTS=0 ITERS=50 bash benchmarks/device/levers.sh     (the trainings)
#   TRAINS=none PROFILE=1 bash benchmarks/device/levers.sh         (update figures,
#           kernels per step by file plain and fused, the CUDA tests)
# TRAINS picks the training runs, each NAME:SEED (names: off, algo, task, both, align, amp,
# all, full = all + algo.compile, experiment=paper's default; none: no training), e.g.
# TRAINS="off:0 off:1 align:0". Every run starts from OFF, all levers off, and adds its own.
source benchmarks/device/common.sh
o=$OUT/levers.txt; nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $o
if [ "${UPDATE:-1}" = 1 ]; then
  # Do the first layers' unaligned widths (1595, 1590) slow their matmuls? (a few seconds)
  timeout 60 python3 benchmarks/matmul_align.py --device cuda >> $o 2>&1
  for flags in "" "--compile" "--align 8"; do
    echo "ppo.py $flags" >> $o
    timeout 150 python3 benchmarks/ppo.py --device cuda --repeats 5 $flags 2>&1 | tail -1 >> $o
  done
  # Where an update's GPU time goes, op by op (eager: a replayed graph hides its kernels' names).
  echo "ppo.py --eager --profile" >> $o
  timeout 120 python3 benchmarks/ppo.py --device cuda --repeats 2 --eager --profile 2>&1 | grep -v Warning >> $o
fi
R=/tmp/levers; rm -rf $R
# CALL_SECS bounds the trainings, counted from the script's start (default 560 on a staged
# machine, whose calls end at 600 s; none elsewhere), so that every finished run's metrics are in
# $OUT when it ends (SIGINT stops a run early).
[ $STAGED = 1 ] && CALL_SECS=${CALL_SECS:-560}
train() {  # name seed overrides...: an ITERS-iteration training in $R/name/sSEED
  local name=$1 seed=$2; shift 2
  local left=$(( ${CALL_SECS:-86400} - SECONDS ))
  [ $left -lt 60 ] && { echo "train $name seed $seed skipped: ${left} s left of CALL_SECS" >> $o; return; }
  timeout -s INT $(( left < 200 ? left : 200 )) python3 -m ahc.cli train experiment=paper $OFF \
    train.iterations=${ITERS:-50} seed=$seed "$@" logger=none run_root=$R/$name/s$seed > $R.$name.$seed.log 2>&1
  echo "train $name seed $seed ${*:-levers off} rc=$?" >> $o
  python3 benchmarks/device/rate.py $R/$name/s$seed | tail -n +2 >> $o
  # The curves, for learning_match.py here should the call end before it runs there.
  (cd $R && tar czf $OUT/levers_metrics.tgz $(find . -name metrics.csv -o -path "*/.hydra/config.yaml"))
}
# off:1 is the seed noise that learning_match.py holds the levers to.
TASK="env.compile=true sim.compile=true"; PAD="algo.networks.align_inputs=8"
OFF="env.compile=false sim.compile=false algo.compile=false algo.networks.align_inputs=0 algo.amp=false"
for run in ${TRAINS:-off:0 off:1 task:0 align:0 all:0 all:1}; do
  name=${run%:*}
  case $name in
    none) continue ;;
    off) set -- ;;
    algo) set -- algo.compile=true ;;
    task) set -- $TASK ;;
    both) set -- algo.compile=true $TASK ;;
    align) set -- $PAD ;;
    amp) set -- $PAD algo.amp=true ;;
    all) set -- $TASK $PAD algo.amp=true ;;
    full) set -- algo.compile=true $TASK $PAD algo.amp=true ;;
    *) echo "error: unknown training run $run" >> $o; continue ;;
  esac
  train $name ${run#*:} "$@"
done
levers=$(ls -d $R/*/ 2>/dev/null | grep -v "/off/$")
[ -n "$levers" ] && python3 benchmarks/learning_match.py $R/off $levers >> $o 2>&1
if [ "${PROFILE:-0}" = 1 ]; then  # kernels per step by file, plain and with the step fused
  for set in "" "$TASK"; do
    echo "profile_step.py $set" >> $o
    timeout 150 python3 benchmarks/profile_step.py --n 8192 --steps 10 --top 0 $set 2>&1 | grep -A30 "per source file" >> $o
  done
fi
[ "${TESTS:-1}" = 1 ] && timeout 300 python3 -m pytest -q -x tests/test_rl_ppo.py tests/test_rollout.py -k "graphed_update or compiled" > $OUT/pytest.log 2>&1
[ -f $OUT/pytest.log ] && tail -3 $OUT/pytest.log >> $o
cat $o
