# Training against raw physics in one run (issue 16's ratio): raw physics, the replayed task+π step
# and training end to end at 8192 envs as shipped, then the task+π step and training with every
# throughput lever on (benchmarks/sim_gpu.py, SECS timed seconds per measurement, TRAIN_SECS for
# training, whose second half is the "late" column: a run speeds up as its policy learns, so seconds
# from a fresh policy understate it). Tables to $OUT/ratio_*.log/json.
# The levers' run measures raw physics again, so its late / raw is within one process; the
# shipped training runs SHIPPED_TRAIN_SECS (default SECS): its rate is known and time is scarce.
# usage: SECS=5 TRAIN_SECS=90 [PROFILE=1] bash benchmarks/device/ratio.sh
source benchmarks/device/common.sh
# The levers as experiment=paper sets them (its other keys are the benchmark's own or unused);
# the shipped rows are conf/'s defaults, every lever off.
LEVERS="experiment=paper"
s=${SECS:-5}; ts=${TRAIN_SECS:-$s}; sts=${SHIPPED_TRAIN_SECS:-$s}
timeout $(( 200 + sts )) python3 benchmarks/sim_gpu.py --n 8192 --seconds $s --train-seconds $sts --raw-iterations '' --columns raw,task,train \
  --json $OUT/ratio_shipped.json > $OUT/ratio_shipped.log 2>&1; echo "shipped rc=$?"
tail -8 $OUT/ratio_shipped.log
timeout $(( 270 + ts )) python3 benchmarks/sim_gpu.py --n 8192 --seconds $s --train-seconds $ts --raw-iterations '' \
  --columns raw,task,train $LEVERS \
  --json $OUT/ratio_levers.json > $OUT/ratio_levers.log 2>&1; echo "levers rc=$?"
tail -8 $OUT/ratio_levers.log
# PROFILE=1: where the task+π step's GPU time goes with the levers, op by op and by file (eager).
# A staged machine's call is killed at 600 s with nothing sent back: there the profile (~60 s)
# runs only if it still fits.
if [ "${PROFILE:-0}" = 1 ] && [ $STAGED = 1 ] && [ $SECONDS -gt 420 ]; then echo "profile skipped: ${SECONDS} s gone"
elif [ "${PROFILE:-0}" = 1 ]; then
  timeout 150 python3 benchmarks/profile_step.py --n 8192 --steps 10 --top 40 $LEVERS \
    --out $OUT/profile_levers.txt > $OUT/profile_levers.log 2>&1; echo "profile rc=$?"
  grep -A40 "per source file" $OUT/profile_levers.txt
fi
