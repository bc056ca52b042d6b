# Two resumes of one run folder, compared: is a continuation on this machine reproducible?
# usage: bash benchmarks/device/resume_pair.sh RUN_FOLDER NAME ITERS
# copies RUN_FOLDER twice, continues each for ITERS iterations past its last recorded one, and
# writes $OUT/NAME_{A,B}.log, $OUT/NAME_{A,B}.csv and the comparison $OUT/NAME_cmp.txt.
src=${1%/}; name=$2; iters=$3
K=$(python3 -c "import pandas as p; print(int(p.read_csv('$src/metrics.csv')['iteration'].max()))")
R=/tmp/pair_$name; rm -rf $R; mkdir -p $R
for r in A B; do
  cp -r $src $R/$r
  timeout 150 python3 -m ahc.cli train resume=$R/$r train.iterations=$((K + iters)) > $OUT/${name}_$r.log 2>&1
  echo "resume $r rc=$?"
  cp $R/$r/metrics.csv $OUT/${name}_$r.csv
done
python3 benchmarks/device/compare_resumes.py $R/A/metrics.csv $R/B/metrics.csv $K > $OUT/${name}_cmp.txt 2>&1
head -12 $OUT/${name}_cmp.txt
