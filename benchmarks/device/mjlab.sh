# Issue 37: mjlab's Go1 flat velocity task beside ahc on one GPU, back to back on one warm machine
# (benchmarks/mjlab_side.py measures mjlab as benchmarks/sim_gpu.py and time_to_walk.py measure ahc).
# usage:
#   bash benchmarks/device/mjlab.sh stage        # here: .device/mj, mjlab 1.6.0's wheels for the
#                                                # GPU machine's Python 3.12 (~50 MB, one call's carry)
#   bash benchmarks/device/mjlab.sh mjlab [ARGS] # there, carrying .device/mj: mjlab_side.py ARGS
#                                                # (default --n 4096 8192 --seconds 10 --iterations 60)
#   bash benchmarks/device/mjlab.sh ahc          # there: sim_gpu.py at 4096 and 8192 envs, AHC
#                                                # (experiment=paper) and WTW (variant=wtw)
# Any other CUDA host: `pip install mjlab==1.6.0` into a venv of its own and run mjlab_side.py there.
# mjlab imports scipy (rough terrain), wandb (a logger), mediapy and imageio-ffmpeg (video) when it
# loads; the flat task's training uses none of them, so a staged machine gets the stand-ins in
# mjlab_standins/ (each fails loudly if used) instead of their 125 MB of wheels.

what=${1:-mjlab}; shift || true
if [ "$what" = stage ]; then
  PY="--python-version 3.12 --implementation cp --only-binary=:all: --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64"
  rm -rf .device/mj && mkdir -p .device/mj
  # mjlab 1.6.0's closure as pip resolved it (2026-12-24), less what the GPU machine has (torch,
  # numpy, tensorboard, ...) or ahc's staging brings (warp-lang, tensordict) and the stand-ins.
  python3 -m pip download -q --no-deps $PY -d .device/mj mjlab==1.6.0 mujoco==3.11.0 mujoco-warp==3.11.0 \
    rsl-rl-lib==5.4.2 tyro==1.0.17 docstring-parser==0.18.0 typeguard==4.7.0 prettytable==3.19.0 \
    wcwidth==0.9.6 tqdm==4.70.2 trimesh==5.2.5 viser==1.1.1 mjviser==0.0.14 msgspec==0.23.0 \
    websockets==17.4 zstandard==0.26.0 onnx==1.24.0 onnxscript==0.7.2 onnx-ir==1.2.0 ml-dtypes==0.7.0 \
    gitpython==3.2.1 gitdb==4.0.12 smmap==5.0.3 pyopengl==4.0.0 glfw==2.11.1 2>&1 | grep -v 'is ignored' || true
  du -sh .device/mj; exit 0
fi
source benchmarks/device/common.sh
case $what in
  mjlab)
    [ -d /tmp/mjsite/mjlab ] || python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/mjsite .device/mj/*.whl
    # mjlab's mujoco 3.11 and mujoco-warp 3.11 ahead of ahc's 4.0 in /tmp/site; Warp is shared.
    PYTHONPATH=/tmp/mjsite:$PWD/benchmarks/device/mjlab_standins:$PYTHONPATH python3 benchmarks/mjlab_side.py \
      ${@:---n 4096 8192 --seconds 10 --iterations 60} --json $OUT/mjlab.json > $OUT/mjlab.log 2>&1
    echo "mjlab rc=$?"; grep -E '^\{"|^walk' $OUT/mjlab.log | tail -8 ;;
  ahc)
    for v in paper wtw; do
      ov="experiment=paper"; [ $v = wtw ] && ov="experiment=paper variant=wtw"
      timeout 280 python3 benchmarks/sim_gpu.py --n 4096 8192 --seconds ${SECS:-10} --train-seconds ${TRAIN_SECS:-40} \
        --raw-iterations '' --columns raw,task,train $ov --json $OUT/ahc_$v.json > $OUT/ahc_$v.log 2>&1
      echo "$v rc=$?"; tail -4 $OUT/ahc_$v.log
    done ;;
  *) echo "error: unknown step $what (stage, mjlab or ahc)"; exit 2 ;;
esac
