# Does `ahc train` stop cleanly on SIGINT here, the way study.sh sent it (before train.time_limit_s)?
#   [PRESET=study_v2 EXTRA=...] [T=60] bash benchmarks/device/sigint.sh
# Twice on the GPU a run resumed from its latest.pt and sent `timeout -s INT` in a lone step died
# without its stop line or checkpoint (docs/benchmarks-history.md, "The second study's second
# session"). This trains a short run, resumes it in the foreground under `timeout -s INT T`, and
# just before the signal records which signals the process catches (SigCgt: a handler set at
# the C level; SIGINT is bit 1, 0x2) and ignores, and what each thread blocks. Then: did it say
# "SIGINT: stopped after iteration", and is its checkpoint the last row of metrics.csv?
source benchmarks/device/common.sh
W=${WORK:-/tmp/sigint}; T=${T:-60}; rm -rf $W
python3 -m ahc.cli train experiment=${PRESET:-study_v2} $EXTRA train.iterations=3 run_root=$W \
  > $OUT/new.log 2>&1 || { echo "error: the first run failed:"; tail -5 $OUT/new.log; exit 1; }
d=$(ls -d $W/*/ | head -1); d=${d%/}
( sleep $((T - 5))
  pid=$(pgrep -P "$(pgrep -f "^timeout -s INT $T python3 -m ahc.cli train resume=$d" | head -1)" | head -1)
  { echo "pid $pid"; grep -E "^Sig(Cgt|Ign|Blk|Pnd)|^ShdPnd" /proc/$pid/status
    for t in /proc/$pid/task/*; do echo "thread $(basename $t) $(cat $t/comm): $(grep SigBlk $t/status)"; done
  } > $OUT/signals.txt 2>&1 ) &
timeout -s INT $T python3 -m ahc.cli train resume=$d train.iterations=1000000 > $OUT/resume.log 2>&1
echo "resume rc=$?" | tee -a $OUT/signals.txt
wait
cgt=$(awk '/^SigCgt/ {print $2}' $OUT/signals.txt)
[ -n "$cgt" ] && echo "SIGINT caught at the C level: $(( (0x$cgt >> 1) & 1 ))  (SigCgt $cgt)"
grep -E "SIGINT|stopped|Traceback|rror" $OUT/resume.log | tail -5
python3 - "$d" <<'EOF'
import sys
from ahc.rundir import RunDir, find_checkpoint
run = RunDir(sys.argv[1])
_, ckpt = find_checkpoint(run, quiet=True)
rows = sum(1 for line in run.metrics.read_text().splitlines()[1:] if line)
print(f"checkpoint at iteration {ckpt['iteration']}, metrics.csv to {rows}:",
      "the stop kept every iteration" if ckpt["iteration"] == rows else "iterations lost")
EOF
