#!/bin/sh
# cli_citations.sh BUILD — the repository explains itself: what a comment or
# a page cites is in the repository, the paper or the release.
#   - no tracked file cites the material beside the project (the spec
#     sheets and the paper's text in the folder beside it) or the v2 spec sheet:
#     the facts the code relies on are in doc/model.md (its data, the CMU
#     clips and the release's controls, may be read: tests skip without it);
#   - no C file (.c, .h, .inc) cites an issue number of the project (another
#     project's, "CMSIS-NN issue 214", may be named);
#   - every `doc/model.md "Section"` names a heading of doc/model.md;
#   - every path of a source file cited (ref/…, quant/…, conform/…, arch/…,
#     fixed/…, cli/…, bench/…) exists.
# Prints ok/FAIL lines for tests/run.sh; each check also runs on a probe
# tree with one bad citation of each kind, which it must reject.
cd "$(dirname "$0")/.." || exit 1

# TODO(coordinator): empty this list once fixed/ and cortexm/ cite doc/model.md
# instead of the spec sheet and no issue number (their remaining hits are
# printed as "# todo" lines below).
TODO_DIRS=""
# files whose bad citations are deliberate (the probes of the doclinks checker and of this one)
PROBES="tests/cli_doclinks.sh tests/cli_citations.sh"

# the patterns, spelled in pieces so that this file does not cite them itself
SHARED='shared/sp''ec|shared/pa''per|mola-v2[.]''md'
ISSUE='(^|[^A-Za-z-])[Ii]ssues? #?[0-9]'
OTHER_PROJECT='(CMSIS-NN|tflite-micro|TFLite|PyTorch|numpy|diffusers) issues? #?[0-9]'
SRC_PATH='(^|[^A-Za-z0-9_/.$-])(ref|quant|conform|arch|fixed|cli|bench)/[A-Za-z0-9_/]+\.(c|h|inc)\b'

# scan ROOT FILE... (paths relative to ROOT) -> one "FAIL citations: ..." line per bad citation
scan() {
  root=$1; shift
  (
    cd "$root" || exit 1
    heads=$(sed -n 's/^#\{1,6\} \(.*\)$/\1/p' doc/model.md 2>/dev/null)
    grep -H -n -E "$SHARED" "$@" /dev/null |
      sed 's|^\([^:]*\):\([0-9]*\):.*|FAIL citations: \1:\2 cites the material beside the project (its spec sheets or the paper text): cite doc/model.md|'
    for f in "$@"; do case $f in *.c|*.h|*.inc) echo "$f" ;; esac; done | xargs -r grep -H -n -E "$ISSUE" /dev/null |
      grep -v -E "$OTHER_PROJECT" | sed 's|^\([^:]*\):\([0-9]*\):.*|FAIL citations: \1:\2 cites an issue number|'
    # doc/model.md "A", "B": every quoted name after the citation on its line
    grep -H -n -o -E 'doc/model\.md "[^"]+"(, "[^"]+")*' "$@" /dev/null | while IFS=: read -r f ln cite; do
      printf '%s\n' "$cite" | grep -o -E '"[^"]+"' | tr -d '"' | while read -r sec; do
        printf '%s\n' "$heads" | grep -qxF "$sec" || echo "FAIL citations: $f:$ln cites doc/model.md \"$sec\", which is not a heading there"
      done
    done
    for f in "$@"; do case " $PROBES " in *" $f "*) ;; *) echo "$f" ;; esac; done | xargs -r grep -H -n -o -E "$SRC_PATH" /dev/null |
      sed -E 's/^([^:]*):([0-9]+):[^a-z]?/\1 \2 /' | while read -r f ln path; do
        [ -e "$path" ] || echo "FAIL citations: $f:$ln cites $path, which does not exist"
      done
  )
}

tracked() { # the text files of the repository outside the TODO folders and the probes
  git ls-files | grep -v -E '\.(npy|safetensors|q8|svg|png|bin|gz|tar)$' | while read -r f; do
    top=${f%%/*}
    case " $TODO_DIRS " in *" $top "*) continue ;; esac
    case " $PROBES " in *" $f "*) continue ;; esac
    echo "$f"
  done
}

rc=0
out=$(scan . $(tracked))
if [ -z "$out" ]; then echo "ok citations (nothing cited outside the repository, the paper and the release; every doc/model.md section and source path exists)"
else printf '%s\n' "$out" | head -40; rc=1; fi
for d in $TODO_DIRS; do
  n=$(scan . $(git ls-files "$d" | grep -v -E '\.(npy|bin)$') | wc -l)
  [ "$n" -gt 0 ] && echo "# todo citations: $d/ still has $n (TODO_DIRS in tests/cli_citations.sh)"
done

# the checks must be able to fail: a probe tree with one bad citation of each kind
probe=$(mktemp -d)
trap 'rm -rf "$probe"' EXIT
mkdir -p "$probe/doc" "$probe/ref/io"
printf '# The model\n## Stage 1\n### Encoder input\n' > "$probe/doc/model.md"
printf '/* see ../shared/sp''ec/x */\n' > "$probe/ref/io/a.c"
printf '/* spec mola-v2.''md "Stage 1" */\n' > "$probe/ref/io/b.h"
printf '/* the rule of iss''ue 12 */\n/* CMSIS-NN issue 214 is fine */\n' > "$probe/ref/io/c.c"
printf '/* doc/model.md "Stage 1", "No such section" */\n/* doc/model.md "Encoder input" */\n' > "$probe/ref/io/d.c"
printf '/* ref/io/a.c exists, ref/io/gone.c does not */\n' > "$probe/ref/io/e.c"
got=$(scan "$probe" ref/io/a.c ref/io/b.h ref/io/c.c ref/io/d.c ref/io/e.c | wc -l)
if [ "$got" -eq 5 ]; then echo "ok citations-selftest (5 bad citations of a probe tree caught, its good ones passed)"
else scan "$probe" ref/io/a.c ref/io/b.h ref/io/c.c ref/io/d.c ref/io/e.c | sed 's/^/# /'; echo "FAIL citations-selftest: $got of 5 caught"; rc=1; fi
exit $rc
