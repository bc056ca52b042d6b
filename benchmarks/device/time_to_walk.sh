# Time to a walking Go2 on the GPU: `ahc train experiment=paper`, a checkpoint and a log line every K
# iterations, then benchmarks/time_to_walk.py finds the first that walks at 1 m/s. One seed's
# run is not the spread: two runs of seed 0 walked at iterations 80 and 200 (docs/benchmarks.md),
# so SEEDS runs several one after another, each within SECS of training.
# usage: K=20 ITERS=300 SECS=120 SEEDS="0 1 2" bash benchmarks/device/time_to_walk.sh
# (ARGS: more overrides; ~170 s a seed on an H100, evaluation included)
source benchmarks/device/common.sh
K=${K:-10}
for seed in ${SEEDS:-0}; do
  R=/tmp/walk/s$seed; rm -rf $R
  start=$(date +%s.%N)
  timeout -s INT ${SECS:-300} python3 -m ahc.cli train experiment=paper train.iterations=${ITERS:-300} \
    seed=$seed $ARGS train.checkpoint_every=$K train.log_every=$K train.keep_checkpoints=0 logger=none \
    run_root=$R > $OUT/walk_train_s$seed.log 2>&1
  d=$(ls -d $R/*/ | head -1)
  echo "seed $seed ${ARGS}" | tee -a $OUT/walk.txt
  python3 benchmarks/time_to_walk.py $d --start $start 2>&1 | grep --line-buffered -v "^eval " | tee -a $OUT/walk.txt
  # The curves, for rate.py here (env steps/s rise as a policy learns; the log holds every K-th).
  (cd /tmp/walk && tar czf $OUT/walk_metrics.tgz $(find . -name metrics.csv -o -path "*/.hydra/config.yaml"))
done
