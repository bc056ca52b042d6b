# The lightweight results of a run folder to $OUT (no checkpoints, no TensorBoard events):
# metrics.csv on its own (to read at once), and run.tgz with the rest: .hydra/ (config,
# overrides, Hydra's choices: what `ahc report` reads), policy.pt (the policy alone: what
# `ahc eval` reads without checkpoints), the curriculum snapshots, the gate's segment log and
# the run's log (train.sh, resume.sh). Here: `tar xzf FILES_AT/run.tgz -C DEST`;
# study runs come back through study.sh and unpack.py instead.
# usage: bash benchmarks/device/collect.sh RUN_FOLDER
d=${1%/}
cp $d/metrics.csv $OUT/ 2>/dev/null
tar czf $OUT/run.tgz -C $d --exclude=./checkpoints --exclude=./tb --exclude=./eval --exclude=./.ahc.lock . 2>/dev/null
ls -R $d >> $OUT/machine.txt
