#!/usr/bin/env bash
# The GPU check, one script, under 8 minutes on one GPU:
#   environment throughput up to 65 536 environments, training throughput at 1 to 64 seeds
#   (vmapped), and the default run's time end to end with its success.
# Writes JSON under $OUT (default benchmarks/results/gpu): env_throughput.jsonl,
# env_throughput_mjx.jsonl, train_throughput.jsonl, default_run/ (the CLI's files) and
# default_run_time.json.
# SIZES=small shrinks every size so that the script runs on a CPU in a minute
# (tests/benchmarks/test_gpu_script.py).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-benchmarks/results/gpu}
mkdir -p "$OUT"
if [ "${SIZES:-full}" = small ]; then
  batches=(1 64); mjx_batches=(4); seeds=(1 2); algos=(dqn); ticks=20
  run_args=(--steps 100 --eval-episodes 4 --eval-large 0)
else
  batches=(1 1024 4096 16384 65536); mjx_batches=(1 1024 8192); seeds=(1 8 64); algos=(dqn td3)
  ticks=200
  run_args=()
fi
python -m benchmarks.env_throughput --batches "${batches[@]}" --ticks "$ticks" \
  --out "$OUT/env_throughput.jsonl"
# MuJoCo MJX physics (envs/mjx_physics.py): ten MuJoCo steps per tick, so fewer environments.
python -m benchmarks.env_throughput --physics mjx --batches "${mjx_batches[@]}" --ticks "$ticks" \
  --skip-vmap --out "$OUT/env_throughput_mjx.jsonl"
python -m benchmarks.train_throughput --algos "${algos[@]}" --methods ic gsp \
  --seeds "${seeds[@]}" --ticks "$ticks" --out "$OUT/train_throughput.jsonl"
start=$(date +%s.%N)
python -m jaxswarm.run --out "$OUT/default_run" --no-progress "${run_args[@]}"
end=$(date +%s.%N)
python - "$OUT" "$start" "$end" <<'PY'
import json, os, sys
from benchmarks.common import environment_record
out, start, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
with open(os.path.join(out, "default_run", "eval.json")) as f:
    report = json.load(f)
record = {
    "benchmark": "default_run_time",
    "wall_s": end - start,
    "success_rate": report["success_rate"],
    "ticks": report["ticks"],
    **environment_record(),
}
with open(os.path.join(out, "default_run_time.json"), "w") as f:
    json.dump(record, f, indent=2)
print(json.dumps(record))
PY
