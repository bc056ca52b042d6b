# call 3: the throughput table, then resume determinism on the GPU, then CUDA tests
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name --format=csv > $OUT/gpu.txt
timeout 320 python3 benchmarks/sim_gpu.py --json $OUT/sim_gpu.json > $OUT/sim_gpu.log 2>&1; echo "bench rc=$?"
tail -22 $OUT/sim_gpu.log
d=$(ls -d /tmp/runs/*/ | head -1); d=${d%/}
[ -n "$d" ] && bash benchmarks/device/resume_pair.sh $d resume 6
timeout 60 python3 -m pytest -q -x tests/test_rollout.py tests/test_rl_ppo.py -k "replay_matches or no_host_sync or graphed_update" > $OUT/pytest.log 2>&1; tail -3 $OUT/pytest.log
