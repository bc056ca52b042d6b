# call 2: install, ~7.5 min of experiment=paper curriculum=elo, results to $OUT
source .device/b/install.sh || exit 9
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
export PYTHONUNBUFFERED=1
mkdir -p /tmp/runs
SECS=${SECS:-450}
timeout -s INT $SECS python3 -m ahc.cli train experiment=paper curriculum=elo run_root=/tmp/runs > $OUT/train.log 2>&1
echo "train rc=$?" >> $OUT/train.log
d=$(ls -d /tmp/runs/*/ | head -1)
cp $d/metrics.csv $OUT/ 2>/dev/null
cp $d/.hydra/config.yaml $OUT/config.yaml 2>/dev/null
ls -R $d > $OUT/rundir.txt
c=$(ls $d/curriculum 2>/dev/null | tail -1); [ -n "$c" ] && cp $d/curriculum/$c $OUT/
tail -25 $OUT/train.log
