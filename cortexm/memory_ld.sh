#!/bin/sh
# memory_ld.sh "MAP" SECTIONS — the linker script of one memory map of cortexm/targets.tsv
# (columns kmem / gmem): MAP is "region=ORIGIN:LENGTH ..." with the regions flash and ram
# (required) and code (optional: the vector table and code, default flash), e.g.
#   code=0x10000000:512K flash=0x38000000:8M ram=0x31000000:4M
# Prints MEMORY { ... }, the CODE alias when there is no code region, and INCLUDE SECTIONS.
# A malformed map is an error (exit 2) naming it.
map=$1 sections=$2
out=$(printf '%s\n' $map | awk -F'[=:]' -v map="$map" '
  NF != 3 || $2 !~ /^0x[0-9a-fA-F]+$/ || $3 !~ /^[0-9]+[KM]?$/ || ($1 != "flash" && $1 != "ram" && $1 != "code") {
    printf "memory_ld.sh: malformed region \"%s\" in \"%s\" (want flash|ram|code=0xORIGIN:LENGTH[K|M])\n", $0, map > "/dev/stderr"; bad = 1; exit 2 }
  { o[$1] = $2; l[$1] = $3 }
  END {
    if (bad) exit 2
    if (!("flash" in o) || !("ram" in o)) { printf "memory_ld.sh: \"%s\" needs a flash and a ram region\n", map > "/dev/stderr"; exit 2 }
    print "MEMORY\n{"
    if ("code" in o) printf "    CODE  (rx)  : ORIGIN = %s, LENGTH = %s\n", o["code"], l["code"]
    printf "    FLASH (rx)  : ORIGIN = %s, LENGTH = %s\n", o["flash"], l["flash"]
    printf "    RAM   (rwx) : ORIGIN = %s, LENGTH = %s\n}\n", o["ram"], l["ram"]
    if (!("code" in o)) print "REGION_ALIAS(\"CODE\", FLASH);"
  }') || exit 2
printf '/* written by cortexm/memory_ld.sh from cortexm/targets.tsv: %s */\n%s\nINCLUDE %s\n' "$map" "$out" "$sections"
