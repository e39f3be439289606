#!/usr/bin/env bash
# `make mutation`: mutmut over the pure cores, then bench/results/mutation.md with the score per module.
#
# mutmut runs in a staging copy (build/mutation: the six import packages side by side, the tests, this folder's
# setup.cfg), at nice 19 with one child process, so that it can share the machine with other work. Each run starts
# from a fresh copy. MUTATION_ARGS is passed to `mutmut run` (e.g. a mutant-name glob to run a subset).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PY=$ROOT/.venv/bin/python
STAGE=build/mutation

"$PY" -m pip install -q -r requirements-mutation.txt 2>&1 | { grep -v "is ignored: it is neither" || true; }
rm -rf "$STAGE"
mkdir -p "$STAGE"
for pkg in dog_common sim_bridge joint_executor dog_tools dqn_decision dog_learning; do
  cp -r "$pkg/$pkg" "$STAGE/$pkg"
done
cp -r tests "$STAGE/tests"
cp pytest.ini tools/mutation/setup.cfg "$STAGE/"
find "$STAGE" -name __pycache__ -prune -exec rm -rf {} +

cd "$STAGE"
start=$(date +%s)
# mutmut exits non-zero when mutants survive; the summary below is the verdict.
MUJOCO_GL=${MUJOCO_GL:-osmesa} OMP_NUM_THREADS=1 nice -n 19 "$ROOT/.venv/bin/mutmut" run --max-children 1 ${MUTATION_ARGS:-} \
  > mutmut.log 2>&1 || true
end=$(date +%s)
tail -n 5 mutmut.log | tr '\r' '\n' | tail -n 3
"$PY" "$ROOT/tools/mutation/summary.py" --stage . --equivalent "$ROOT/tests/mutation_equivalent.md" \
  --out "$ROOT/bench/results/mutation.md" --seconds $((end - start))
