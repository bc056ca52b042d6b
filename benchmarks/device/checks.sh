# The CUDA-only tests, then two resumes of one checkpoint compared (is a GPU continuation
# reproducible?). DET=true|false sets sim.deterministic; ENVS the envs (default 1024); TESTS=0
# skips the tests (e.g. a second run on the same machine); EXTRA: more overrides for the three runs.
# usage: DET=true [TESTS=0] bash benchmarks/device/checks.sh
source benchmarks/device/common.sh
DET=${DET:-false}; ENVS=${ENVS:-1024}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
if [ "${TESTS:-1}" = 1 ]; then
  timeout 240 python3 -m pytest -q -rs tests/test_curriculum_state.py tests/test_phase_clock.py \
    tests/test_rl_ppo.py tests/test_rollout.py > $OUT/pytest.log 2>&1; echo "pytest rc=$?"; tail -4 $OUT/pytest.log
fi
R=/tmp/base_$DET; rm -rf $R
args="experiment=paper curriculum=elo env.num_envs=$ENVS sim.deterministic=$DET ${EXTRA:-}"
timeout 200 python3 -m ahc.cli train $args train.iterations=4 train.checkpoint_every=4 run_root=$R/base \
  > $OUT/pair_${DET}_base.log 2>&1; echo "base rc=$?"
d=$(ls -d $R/base/*/ | head -1); d=${d%/}
[ -n "$d" ] || { tail -5 $OUT/pair_${DET}_base.log; exit 7; }
bash benchmarks/device/resume_pair.sh $d pair_$DET 4
