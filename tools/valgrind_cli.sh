#!/bin/sh
# valgrind_cli.sh [BUILD] — memcheck runs of `mola generate` and `mola edit` on
# the small oracle model (vectors/ref/small/model.safetensors) and, for the
# integer engine, on its .q8 (vectors/fixed/dit/small.q8): no invalid
# access, no use of uninitialised values, no leak (--leak-check=full,
# definite and indirect leaks are errors), else exit 1.  Prints one
# "valgrind NAME: OK|FAILED (N s)" line per run.  A separate command (not part
# of make test: see doc/reliability.md for its time): sh tools/valgrind_cli.sh build
build=${1:-build}
MOLA=$build/mola
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_valgrind.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
command -v valgrind >/dev/null 2>&1 || { echo "valgrind: not installed (apt-get install valgrind)"; exit 1; }
[ -x "$MOLA" ] || { echo "valgrind: no $MOLA (make BUILD=$build)"; exit 1; }
# one OpenBLAS thread: valgrind serialises threads anyway, and the pool's
# per-thread buffers would only add noise
export OPENBLAS_NUM_THREADS=1 LC_ALL=C
status=0
vg() { # vg NAME EXPECTED_EXIT -- CMD...
  name=$1 want=$2
  shift 3
  t0=$(date +%s)
  valgrind --tool=memcheck --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect \
    --track-origins=yes --log-file="$T/$name.log" "$@" >/dev/null 2>"$T/$name.err"
  rc=$?
  if [ "$rc" -eq "$want" ]; then
    echo "valgrind $name: OK ($(( $(date +%s) - t0 )) s)"
  else
    echo "valgrind $name: FAILED, exit $rc ($(( $(date +%s) - t0 )) s); log:"
    grep -E '==[0-9]+== ( (Invalid|Conditional|Use of|Syscall)|.*definitely|.*indirectly|ERROR SUMMARY)' "$T/$name.log" | head -20
    head -c 300 "$T/$name.err"
    status=1
  fi
}
vg generate 0 -- "$MOLA" generate --model "$M" --text-emb $V/den_text.npy --length 40 --steps 3 --seed 1 --quiet --out "$T/gen"
vg edit 0 -- "$MOLA" edit --model "$M" --text-emb $V/den_text.npy --control path:zigzag --steps 2 --seed 1 --quiet --out "$T/ed"
vg generate-refusal 2 -- "$MOLA" generate --model "$M" --text-emb $V/den_zt.npy --quiet --out "$T/bad"
# the integer engine on the committed small .q8 (vectors/fixed/dit)
Q=vectors/fixed/dit/small.q8
vg generate-q8 0 -- "$MOLA" generate --model "$Q" --text-emb $V/den_text.npy --length 40 --steps 3 --seed 1 --quiet \
  --out "$T/genq" --raw-out
vg edit-q8 0 -- "$MOLA" edit --model "$Q" --text-emb $V/den_text.npy --control path:zigzag --length 40 --steps 2 --seed 1 \
  --quiet --out "$T/edq"
exit $status
