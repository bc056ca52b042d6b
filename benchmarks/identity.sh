# Fingerprints of six short CPU runs (run_fingerprint.py), for a refactor's "bit-identical
# before and after": run it on both commits and compare the printed lines.
# usage: bash benchmarks/identity.sh [OUT_ROOT]
set -e
export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}  # this checkout, not the installed one
# An editable install maps ahc.conf to its own checkout's conf/ whatever PYTHONPATH says: in
# another worktree, `ln -s ../conf ahc/conf` first, or the runs compose the other conf/.
conf=$(python -c "import ahc.conf; print(ahc.conf.__path__[0])")
[ "$(realpath $conf)" = "$(realpath $PWD/conf)" ] || { echo "error: ahc.conf is $conf, not this checkout's conf/"; exit 2; }
R=${1:-/tmp/ahc-identity}; rm -rf $R; mkdir -p $R
common="experiment=quick env.num_envs=64 logger=none hydra/job_logging=none"
run() {  # name, overrides...
  local n=$1; shift
  python -m ahc.cli train $common run_root=$R/$n "$@" > $R/$n.log 2>&1 || { tail -5 $R/$n.log; exit 1; }
  echo "$n: $(python benchmarks/run_fingerprint.py $R/$n/*/)"
}
run ahc seed=3 train.iterations=12 payload.advance.window=3
run wtw seed=4 variant=wtw train.iterations=8
run ahc_wo_gate seed=5 variant=ahc_wo_gate train.iterations=6
run ranks seed=6 train.iterations=6 distributed=true nproc_per_node=2
python -m ahc.cli train $common run_root=$R/resume seed=7 train.iterations=4 > $R/resume.log 2>&1
python -m ahc.cli train resume=$(ls -d $R/resume/*/) train.iterations=8 >> $R/resume.log 2>&1
echo "resume: $(python benchmarks/run_fingerprint.py $R/resume/*/)"
# The study's actuator (Walk-These-Ways' Go1 network, a user's file: NET) on the Warp backend on
# Warp's CPU device: what the lines above leave out of a study_v2 run's code path.
NET=${NET:-$(dirname $PWD)/shared/actuator_nets/unitree_go1.pt}
if [ -f "$NET" ]; then
  run network seed=3 train.iterations=3 env.num_envs=16 sim=warp sim.device=cpu device=cpu actuator=network actuator.path=$NET
else
  echo "network: skipped (no $NET; NET=FILE)"
fi
