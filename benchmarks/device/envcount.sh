# Issue 37's env-count curve: raw physics, the replayed task+π step and training (env steps/s, and
# the training's peak GPU memory) for experiment=paper at each of NS envs, in one process
# (benchmarks/sim_gpu.py: Warp compiles once; SECS timed seconds for raw and task+π, TRAIN_SECS
# for training, whose second half is "late"). Smallest count first: the table and
# $OUT/envcount.json are rewritten after each count, so a run stopped by its deadline (CALL_SECS
# from the script's start, the call's 600 s less a margin) keeps the counts it finished.
# An estimate, not yet a measurement: ~60-90 s a count on a warm H100 with the defaults (three
# builds of the model and its graphs, torch.compile for a new count's shapes, 26 timed s), plus
# Warp's ~70 s compile on a fresh machine: 400-550 s for all five. Where it stops short, split the
# counts over two calls (NS="2048 4096 8192", then NS="16384 32768").
# usage: [SECS=3] [TRAIN_SECS=20] [NS="2048 4096 8192 16384 32768"] [ARGS=overrides] bash benchmarks/device/envcount.sh
source benchmarks/device/common.sh
s=${SECS:-3}; ts=${TRAIN_SECS:-20}; left=$(( ${CALL_SECS:-570} - SECONDS ))
timeout $left python3 benchmarks/sim_gpu.py --n ${NS:-2048 4096 8192 16384 32768} --seconds $s --train-seconds $ts \
  --raw-iterations '' --columns raw,task,train experiment=paper ${ARGS:-} --json $OUT/envcount.json > $OUT/envcount.log 2>&1
echo "envcount rc=$? at ${SECONDS}s"
last_table $OUT/envcount.log
