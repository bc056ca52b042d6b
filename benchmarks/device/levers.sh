# Issue 16 item 1 on a warm GPU: what each update lever buys, in one call. The PPO update alone
# (benchmarks/ppo.py, 8192 envs, as shipped and with torch.compile), then `experiment=paper`
# training for ITERS iterations as shipped, with algo.compile, with env.rewards.compile and
# with both (env steps/s over the last half, from metrics.csv), then the compiled paths' CUDA
# tests. Figures to $OUT/levers.txt.
# usage: ITERS=50 bash benchmarks/device/levers.sh     (PROFILE=1: also kernels per step by file)
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
o=$OUT/levers.txt; nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $o
for flags in "" "--compile"; do
  echo "ppo.py $flags" >> $o
  timeout 150 python3 benchmarks/ppo.py --device cuda --repeats 5 $flags 2>&1 | tail -1 >> $o
done
R=/tmp/levers; rm -rf $R
i=0
for set in "" "algo.compile=true" "env.rewards.compile=true" "algo.compile=true env.rewards.compile=true"; do
  i=$((i + 1))
  timeout 200 python3 -m ahc.cli train experiment=paper train.iterations=${ITERS:-50} $set \
    logger=none run_root=$R/$i > $R.$i.log 2>&1; echo "train ${set:-as shipped} rc=$?" >> $o
  python3 benchmarks/device/rate.py $R/$i | tail -n +2 >> $o
done
if [ "${PROFILE:-0}" = 1 ]; then  # kernels per step by file, as shipped and with the compiled rewards
  for set in "" "env.rewards.compile=true"; do
    echo "profile_step.py $set" >> $o
    timeout 120 python3 benchmarks/profile_step.py --n 8192 --steps 10 --top 0 $set 2>&1 | grep -A30 "per source file" >> $o
  done
fi
timeout 100 python3 -m pytest -q -x tests/test_rl_ppo.py tests/test_rollout.py -k "graphed_update or compiled" > $OUT/pytest.log 2>&1
tail -3 $OUT/pytest.log >> $o
cat $o
