# lib_kill.sh — sourced by the training CLI tests: kill a
# training run with SIGKILL at random moments, check after every kill that
# the checkpoint on disk is complete and loadable, finish with --resume, and
# compare with an uninterrupted run.  The caller defines pass / failt.

# A random number of iterations (3..12) to let pass before the kill, and a
# kill that waits for them in the loss log, so every round kills a run in
# the middle however fast the machine is (a fixed sleep could miss the run).
kill_rnd() { awk -v s="$1" 'BEGIN { srand(s); printf "%d", 3 + int(10 * rand()) }'; }
kill_lines() { if [ -f "$1" ]; then wc -l < "$1"; else echo 0; fi; }
kill_mid_run() { # PID LOG BASE MORE
  _i=0
  while kill -0 "$1" 2>/dev/null && [ "$(kill_lines "$2")" -lt $(($3 + $4)) ] && [ $_i -lt 6000 ]; do
    sleep 0.01; _i=$((_i + 1))
  done
  kill -9 "$1" 2>/dev/null
}

# kill_resume_test NAME DIR REF_OUT REF_LOG CMD...: CMD (a `mola train-*`
# command without --out/--log/--resume, with a small --checkpoint-every) is
# started 4 times in DIR and killed mid-run; after each kill the checkpoint on
# disk is probed (a copy resumed with --stop-after 1 must load and save again:
# exit 0 and a new checkpoint); then the run is finished with --resume, and its
# loss log and model must equal REF_LOG and REF_OUT (an uninterrupted run)
# byte for byte.
kill_resume_test() {
  _name=$1; _d=$2; _ref=$3; _reflog=$4; shift 4
  _out=$_d/k.safetensors; _log=$_d/k.tsv
  _kills=0; _bad=""
  for _round in 1 2 3 4; do
    if [ -f "$_out.ckpt" ]; then _res="--resume"; else _res=""; fi
    _base=$(kill_lines "$_log")
    "$@" --out "$_out" --log "$_log" $_res &
    _pid=$!
    if kill_mid_run $_pid "$_log" "$_base" "$(kill_rnd $$$_round$_name)"; then _kills=$((_kills + 1)); fi
    wait $_pid 2>/dev/null
    if [ -f "$_out.ckpt" ]; then
      cp "$_out.ckpt" "$_d/probe.safetensors.ckpt"
      if ! "$@" --stop-after 1 --resume --out "$_d/probe.safetensors" 2>"$_d/e" >/dev/null \
         || [ ! -s "$_d/probe.safetensors.ckpt" ]; then
        _bad="$_bad round $_round: $(head -c 200 "$_d/e")"
      fi
      rm -f "$_d/probe.safetensors" "$_d/probe.safetensors.ckpt"
    fi
  done
  if [ -f "$_out.ckpt" ]; then _res="--resume"; else _res=""; fi
  "$@" --out "$_out" --log "$_log" $_res >/dev/null 2>&1
  if [ -z "$_bad" ] && [ $_kills -ge 2 ]; then pass "${_name}_kill_checkpoint_loadable ($_kills kills)"
  else failt "${_name}_kill_checkpoint_loadable" "$_kills kills; $_bad"; fi
  if cmp -s "$_reflog" "$_log" && cmp -s "$_ref" "$_out"; then pass "${_name}_kill_resume_identical"
  else failt "${_name}_kill_resume_identical" "($_kills kills) $(diff "$_reflog" "$_log" | head -3)"; fi
}
