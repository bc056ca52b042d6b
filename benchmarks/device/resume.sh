# call 3: continue the same run (GPU resume) for another stretch, results to $OUT
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
d=$(ls -d /tmp/runs/*/ | head -1); d=${d%/}
[ -n "$d" ] || { echo "no run on this machine (cold?)"; exit 8; }
cp $d/metrics.csv $OUT/metrics_part1.csv
timeout -s INT ${SECS:-240} python3 -m ahc.cli train resume=$d > $OUT/resume.log 2>&1
echo "resume rc=$?" >> $OUT/resume.log
bash benchmarks/device/collect.sh $d
tail -12 $OUT/resume.log
