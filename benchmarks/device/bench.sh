# call 3: the throughput table, then resume determinism on the GPU, then CUDA tests
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name --format=csv > $OUT/gpu.txt
timeout 320 python3 benchmarks/sim_gpu.py --json $OUT/sim_gpu.json > $OUT/sim_gpu.log 2>&1; echo "bench rc=$?"
tail -22 $OUT/sim_gpu.log
d=$(ls -d /tmp/runs/*/ | head -1); d=${d%/}
if [ -n "$d" ]; then
  K=$(python3 -c "import pandas as p; print(int(p.read_csv('$d/metrics.csv')['iteration'].max()))")
  cp -r $d /tmp/resA; cp -r $d /tmp/resB
  for r in A B; do timeout 100 python3 -m ahc.cli train resume=/tmp/res$r train.iterations=$((K+6)) > $OUT/resume_$r.log 2>&1; echo "resume $r rc=$?"; done
  python3 benchmarks/device/compare_resumes.py /tmp/resA/metrics.csv /tmp/resB/metrics.csv $K > $OUT/resume_cmp.txt 2>&1; head -12 $OUT/resume_cmp.txt
fi
timeout 60 python3 -m pytest -q -x tests/test_rollout.py tests/test_rl_ppo.py -k "replay_matches or no_host_sync or graphed_update" > $OUT/pytest.log 2>&1; tail -3 $OUT/pytest.log
