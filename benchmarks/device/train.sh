# call 2: install, a first stretch of `ahc train $ARGS` (default experiment=paper), results to $OUT
source .device/b/install.sh || exit 9
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/machine.txt
export PYTHONUNBUFFERED=1
mkdir -p /tmp/runs
SECS=${SECS:-450}
timeout -s INT $SECS python3 -m ahc.cli train ${ARGS:-experiment=paper} run_root=/tmp/runs > $OUT/train.log 2>&1
echo "train rc=$?" >> $OUT/train.log
d=$(ls -d /tmp/runs/*/ | head -1)
bash benchmarks/device/collect.sh $d
tail -25 $OUT/train.log
