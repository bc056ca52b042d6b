# Issue 16 item 1 on a warm GPU: what each update lever buys, in one call. The PPO update alone
# (benchmarks/ppo.py, 8192 envs: default, bf16, torch.compile, both), then `experiment=paper`
# training for ITERS iterations with and without algo.compile (env steps/s over the last half,
# from metrics.csv), then the compiled path's CUDA tests. Figures to $OUT/levers.txt.
# usage: ITERS=60 bash benchmarks/device/levers.sh
source .device/b/install.sh || exit 9
export PYTHONUNBUFFERED=1
o=$OUT/levers.txt; nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $o
for flags in "" "--amp" "--compile" "--amp --compile"; do
  echo "ppo.py $flags" >> $o
  timeout 150 python3 benchmarks/ppo.py --device cuda --repeats 5 $flags 2>&1 | tail -1 >> $o
done
R=/tmp/levers; rm -rf $R
for c in false true; do
  timeout 240 python3 -m ahc.cli train experiment=paper train.iterations=${ITERS:-60} algo.compile=$c \
    logger=none run_root=$R/$c > $R.$c.log 2>&1; echo "train algo.compile=$c rc=$?" >> $o
  python3 - $R/$c >> $o <<'PY'
import sys, pathlib, pandas as pd
m = next(pathlib.Path(sys.argv[1]).glob("*/metrics.csv"))
d = pd.read_csv(m); d = d[d.iteration > d.iteration.max() / 2]
print(f"  {d.env_steps.diff().dropna().sum() / (d.collect_s + d.curriculum_s + d.learn_s).iloc[1:].sum():,.0f}"
      f" env steps/s; learn {d.learn_s.median():.3f} s, collect {d.collect_s.median():.3f} s per iteration;"
      f" return {d.episode_return.iloc[-1]:.2f}")
PY
done
timeout 120 python3 -m pytest -q -x tests/test_rl_ppo.py -k "graphed_update or compiled" > $OUT/pytest.log 2>&1
tail -3 $OUT/pytest.log >> $o
cat $o
