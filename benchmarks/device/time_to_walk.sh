# Issue 16 item 2 on the GPU: `ahc train experiment=paper`, a checkpoint and a log line every K
# iterations, then benchmarks/time_to_walk.py finds the first that walks at 1 m/s.
# usage (warm machine): K=10 ITERS=300 bash benchmarks/device/time_to_walk.sh  (ARGS: overrides)
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
K=${K:-10}; R=/tmp/walk; rm -rf $R
start=$(date +%s.%N)
timeout -s INT ${SECS:-300} python3 -m ahc.cli train experiment=paper train.iterations=${ITERS:-300} $ARGS \
  train.checkpoint_every=$K train.log_every=$K train.keep_checkpoints=0 logger=none run_root=$R \
  > $OUT/walk_train.log 2>&1
d=$(ls -d $R/*/ | head -1)
python3 benchmarks/time_to_walk.py $d --start $start 2>&1 | grep --line-buffered -v "^eval " | tee $OUT/walk.txt
