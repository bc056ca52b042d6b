# The lightweight results of a run folder to $OUT (no checkpoints): the composed config,
# metrics.csv, the gate's segment log and every curriculum snapshot (one archive).
# usage: bash benchmarks/device/collect.sh RUN_FOLDER
d=${1%/}
cp $d/metrics.csv $OUT/ 2>/dev/null
cp $d/.hydra/config.yaml $OUT/config.yaml 2>/dev/null
cp $d/segments.pt $OUT/ 2>/dev/null
tar czf $OUT/curriculum.tgz -C $d curriculum 2>/dev/null
ls -R $d >> $OUT/machine.txt
