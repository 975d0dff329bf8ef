#!/bin/bash
# A study spread over a Slurm job array: one array task per shard, each running the runs whose
# index is TASK mod COUNT; then one dependent job aggregates every finished run.
#
# Submit from the repository root (the output folder must be on a file system all nodes share):
#
#   STUDY=scenes/studies/article-section6.toml OUT=out/studies/article-section6
#   jid=$(sbatch --parsable --array=0-44 --export=ALL,STUDY=$STUDY,OUT=$OUT \
#         scenes/studies/slurm-array.sbatch)
#   sbatch --dependency=afterany:$jid --export=ALL,STUDY=$STUDY,OUT=$OUT,AGGREGATE=1 \
#         --array=0 scenes/studies/slurm-array.sbatch
#
# The array size sets the shard count (45 runs in article-section6: one run per task; fewer
# tasks give each several runs). afterany: the summary is drawn up even when some runs failed;
# resubmitting the same array reruns only the unfinished runs (finished ones are skipped).
# To submit only the unfinished runs, one task each, give the plan's size as SHARDS (the array
# is then sparse, and its task count is not the shard count):
#
#   sbatch --array=$(target/release/shaketrack study $STUDY --out $OUT --unfinished) \
#         --export=ALL,STUDY=$STUDY,OUT=$OUT,SHARDS=45 scenes/studies/slurm-array.sbatch
#
# (`study $STUDY --out $OUT --list` shows every run and whether it has finished.)
# A 60 s test takes about 30 min on 2 cores at the current renderer speed; on 8 cores expect
# a quarter of that.
#SBATCH --job-name=shaketrack-study
#SBATCH --cpus-per-task=8
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out

set -euo pipefail
: "${STUDY:?set STUDY to the study file}"
: "${OUT:?set OUT to the study output folder}"
BIN=${SHAKETRACK:-target/release/shaketrack}
export CI=1 RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

if [[ -n "${AGGREGATE:-}" ]]; then
    # SCORES=DIR also copies the finished runs' scores (0.15 MB a run) into DIR, to keep.
    exec "$BIN" study "$STUDY" --out "$OUT" --aggregate-only ${SCORES:+--export-scores "$SCORES"}
fi
exec "$BIN" study "$STUDY" --out "$OUT" \
    --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS:-$SLURM_ARRAY_TASK_COUNT}"
