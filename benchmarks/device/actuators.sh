# Issue 33's actuator cost: training env steps/s at 8192 envs with experiment=paper (its levers)
# for actuator=ideal_pd, network (layered kernels), network_fused (actuator.fused=true: one kernel
# a physics step) and dc_motor back to back on one warm machine, with raw physics once
# (benchmarks/sim_gpu.py; SECS timed seconds for task+π and for the torque law's kernels alone,
# the "act ms" column; TRAIN_SECS for training, whose second half is the "late" column). NET: the
# network file (WTW's Go1 file; default .device/net's copy, which a staged machine is sent).
# Tables to $OUT/act_*.log/json. Three actuators took 337 s on a warm H200; four, ~450-500 s.
# usage: SECS=5 TRAIN_SECS=40 [NET=FILE] [ACTUATORS="ideal_pd network network_fused dc_motor"] bash benchmarks/device/actuators.sh
source benchmarks/device/common.sh
s=${SECS:-5}; ts=${TRAIN_SECS:-40}
NET=$(realpath -m "${NET:-.device/net/unitree_go1.pt}")
declare -A OV=([ideal_pd]="" [network]="actuator=network actuator.path=$NET"
               [network_fused]="actuator=network actuator.path=$NET actuator.fused=true" [dc_motor]="actuator=dc_motor")
raw=raw,
for a in ${ACTUATORS:-ideal_pd network network_fused dc_motor}; do
  act=act,; [ $a = ideal_pd ] && act=  # MuJoCo's servos have no kernels of their own to time
  timeout $(( 170 + ts )) python3 benchmarks/sim_gpu.py --n 8192 --seconds $s --train-seconds $ts --raw-iterations '' \
    --columns $raw${act}task,train experiment=paper ${OV[$a]} --json $OUT/act_$a.json > $OUT/act_$a.log 2>&1
  echo "$a rc=$? at ${SECONDS}s"
  last_table $OUT/act_$a.log
  raw=  # raw physics does not depend on the actuator (the servo model's mjw.step): once
done
