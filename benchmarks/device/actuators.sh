# Issue 33's actuator cost: training env steps/s at 8192 envs with experiment=paper (its levers)
# for actuator=ideal_pd, network and dc_motor back to back on one warm machine, with raw physics
# once (benchmarks/sim_gpu.py; SECS timed seconds for task+π, TRAIN_SECS for training, whose second
# half is the "late" column). NET: the network file (WTW's Go1 file; default .device/net's copy,
# which a staged machine is sent). Tables to $OUT/act_*.log/json.
# usage: SECS=5 TRAIN_SECS=40 [NET=FILE] [ACTUATORS="ideal_pd network dc_motor"] bash benchmarks/device/actuators.sh
source benchmarks/device/common.sh
s=${SECS:-5}; ts=${TRAIN_SECS:-40}
NET=$(realpath -m "${NET:-.device/net/unitree_go1.pt}")
declare -A OV=([ideal_pd]="" [network]="actuator=network actuator.path=$NET" [dc_motor]="actuator=dc_motor")
cols=raw,task,train
for a in ${ACTUATORS:-ideal_pd network dc_motor}; do
  timeout $(( 170 + ts )) python3 benchmarks/sim_gpu.py --n 8192 --seconds $s --train-seconds $ts --raw-iterations '' \
    --columns $cols experiment=paper ${OV[$a]} --json $OUT/act_$a.json > $OUT/act_$a.log 2>&1; echo "$a rc=$? at ${SECONDS}s"
  tail -4 $OUT/act_$a.log
  cols=task,train  # raw physics does not depend on the actuator (the servo model's mjw.step)
done
