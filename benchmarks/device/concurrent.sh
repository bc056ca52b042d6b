# Aggregate training throughput of 1, 2 and 3 concurrent jobs on one GPU, without and (where it
# can be started) with CUDA MPS: does sharing a GPU between sweep jobs pay (joblib_gpu's
# gpus_per_job=1/m)? Each job is `ahc train $ARGS` for ITERS iterations; the figure is the sum
# over jobs of env steps / collection+update time over their last half (compile excluded).
# usage: ITERS=60 [ARGS=experiment=paper] bash benchmarks/device/concurrent.sh
source benchmarks/device/common.sh
ITERS=${ITERS:-40}; ARGS=${ARGS:-experiment=paper}
R=/tmp/concurrent; rm -rf $R; mkdir -p $R
# Warm Warp's kernel cache once, so no job's figures include a compile.
timeout 300 python3 -m ahc.cli train $ARGS train.iterations=2 run_root=$R/warm logger=none > $R/warm.log 2>&1
trial() {  # label, jobs
  local d=$R/$1_$2; mkdir -p $d
  for j in $(seq 1 $2); do
    timeout 400 python3 -m ahc.cli train $ARGS train.iterations=$ITERS seed=$j run_root=$d/j$j logger=none \
      > $d/j$j.log 2>&1 &
  done
  wait
  # Whole output to a file: `| head -1` broke rate.py's pipe before its per-job lines.
  python3 benchmarks/device/rate.py $d > $d/rate.txt
  echo "$1, $(head -1 $d/rate.txt)" | tee -a $OUT/concurrent.txt
  tail -n +2 $d/rate.txt >> $OUT/concurrent.txt
}
nvidia-smi --query-gpu=name --format=csv,noheader > $OUT/concurrent.txt
for n in 1 2 3; do trial plain $n; done
if command -v nvidia-cuda-mps-control > /dev/null && nvidia-cuda-mps-control -d 2>> $OUT/concurrent.txt; then
  for n in 2 3; do trial mps $n; done
  echo quit | nvidia-cuda-mps-control
else
  echo "MPS: could not be started" >> $OUT/concurrent.txt
fi
