#!/usr/bin/env bash
# `make mutation [PKG=<pkg>] [FRESH=1]`: mutmut over one package's pure modules (every package in turn without PKG),
# then bench/results/mutation_<pkg>.md with the score per module.
#
# Each package runs in its own staging folder, build/mutation/<pkg>: the six import packages side by side, the tests,
# and a setup.cfg made of this folder's setup.cfg (the keys every package shares) and <pkg>.cfg (the modules to mutate
# and the test files that guard them). mutmut runs there at nice 19 with one child process, so that it can share the
# machine with other work. The folder is kept between runs, so a second run resumes: mutmut keeps the verdict of every
# function whose source is unchanged. It would keep a survivor's verdict too when only the tests changed, so retest.py
# sets the survivors back to "not checked" and has the tests' coverage map collected again first: a new test is seen
# killing them. FRESH=1 starts the package over. MUTATION_ARGS is passed to `mutmut run` (e.g. a mutant-name glob).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
VENV=${VENV:-$ROOT/.venv}
PY=$VENV/bin/python
PACKAGES=(dog_common sim_bridge joint_executor dog_tools dqn_decision dog_learning)

"$PY" -m pip install -q -r requirements-mutation.txt 2>&1 | { grep -v "is ignored: it is neither" || true; }

run_package() {
  local pkg=$1 stage=build/mutation/$1 status=0
  [ -f "tools/mutation/$pkg.cfg" ] || { echo "mutation: no tools/mutation/$pkg.cfg" >&2; return 1; }
  [ "${FRESH:-0}" = 1 ] && rm -rf "$stage"
  mkdir -p "$stage"
  for p in "${PACKAGES[@]}" tests; do
    rm -rf "${stage:?}/$p"
    if [ "$p" = tests ]; then cp -r tests "$stage/tests"; else cp -r "$p/$p" "$stage/$p"; fi
  done
  cp pytest.ini "$stage/"
  rm -rf "${stage:?}/docs" && cp -r docs "$stage/docs"  # tests read docs/parameters.md
  find "$stage" -name __pycache__ -prune -exec rm -rf {} +
  # mutmut copies the packages' data files (robot models, shipped policies) into mutants/ only when missing there.
  if [ -d "$stage/mutants" ]; then
    for p in "${PACKAGES[@]}"; do
      (cd "$stage/$p" && find . -type f ! -name '*.py' -print0) | while IFS= read -r -d '' f; do
        mkdir -p "$stage/mutants/$p/$(dirname "$f")" && cp "$stage/$p/$f" "$stage/mutants/$p/$f"
      done
    done
  fi
  "$PY" tools/mutation/retest.py --stage "$stage" --common tools/mutation/setup.cfg --package "tools/mutation/$pkg.cfg"

  local start end
  start=$(date +%s)
  # mutmut exits non-zero when mutants survive; the summary below is the verdict.
  # Each mutant's tests run in a process forked from one that ran them all: llvmpipe's render threads (OSMesa) and DDS
  # do not survive a fork, so offscreen rendering runs without threads and the tests that start nodes are skipped.
  (cd "$stage" && env -u PYTHONPATH MUJOCO_GL="${MUJOCO_GL:-osmesa}" OMP_NUM_THREADS=1 LP_NUM_THREADS=0 DOG_MUTATION=1 \
    nice -n 19 "$VENV/bin/mutmut" run --max-children 1 ${MUTATION_ARGS:-} > mutmut.log 2>&1) || true
  end=$(date +%s)
  tail -n 5 "$stage/mutmut.log" | tr '\r' '\n' | tail -n 3
  "$PY" tools/mutation/summary.py --stage "$stage" --package "$pkg" --equivalent tests/mutation_equivalent.md \
    --out "bench/results/mutation_$pkg.md" --seconds $((end - start)) || status=$?
  return $status
}

if [ -n "${PKG:-}" ]; then
  run_package "$PKG"
else
  failed=0
  for pkg in "${PACKAGES[@]}"; do run_package "$pkg" || failed=1; done
  exit $failed
fi
