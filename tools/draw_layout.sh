#!/bin/sh
# draw_layout.sh [OUT.svg] — draw doc/img/layout.svg, the rooms of the source
# tree and which way they depend (README "Layout"), from the #include lines
# of the tree itself: an arrow A -> B is drawn when a file of A includes a
# header of B (directly; a room reaches the ones below through its arrows).
#   - the ref/ rooms, one row each, lowest (io) at the bottom, in the order
#     of tests/cli_layout.sh's ROOMS; their arrows run down the left margin;
#   - the top-level folders cli/, conform/, quant/, ref/, fixed/, arch/ with
#     the arrows between them (one fixed route per pair; a pair without one
#     is an error, so a new dependency cannot go undrawn).
# Without OUT the picture goes to stdout.  tests/cli_layout.sh checks that the
# committed picture is what this script draws.  POSIX sh + awk, no tools.
cd "$(dirname "$0")/.." || exit 1
out=${1:-}

# the ref/ rooms, lowest first, and what each holds (README "Layout")
ROOMS="io kernels grad text infer data draw eval train"
caption() {
  case $1 in
    io) echo "errors, .npy, safetensors, JSON, crash-safe output" ;;
    kernels) echo "forward kernels, naive + fast (OpenBLAS)" ;;
    grad) echo "hand-written backward kernels (editing and training)" ;;
    text) echo "tokens, GRU, the evaluator's networks, text encoders, CLIP" ;;
    infer) echo "model file, VAE + layer walker, DiT, DDIM, editing, motion" ;;
    data) echo "dataset, procedural corpus, mocap import, controls" ;;
    draw) echo "SVG filmstrips and plots" ;;
    eval) echo "protocol, metrics, motion numbers" ;;
    train) echo "stage 1 + SAN, stage 2, text encoder, evaluator" ;;
  esac
}

# includes FILE -> its quoted #include targets
includes() { sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$1"; }

# the ref/ room edges "A B": a file of ref/A includes "B/x.h"
room_edges() {
  for f in $(find ref -name '*.[ch]' | sort); do
    me=$(echo "$f" | cut -d/ -f2)
    for i in $(includes "$f"); do
      case $i in */*) b=${i%%/*}; [ "$b" != "$me" ] && [ -f "ref/$i" ] && echo "$me $b" ;; esac
    done
  done | sort -u
}

# the folder edges "A B": a file of A includes a header that lives in B (found as the
# compiler finds it: the including file's folder, then -Iref, -Iarch, -Ifixed)
TOPS="cli conform quant ref fixed arch"
top_edges() {
  for d in $TOPS; do
    for f in $(find "$d" -name '*.[ch]' -o -name '*.inc' | sort); do
      dir=$(dirname "$f")
      for i in $(includes "$f"); do
        for base in "$dir" ref arch fixed; do
          if [ -f "$base/$i" ]; then
            p=$(cd "$(dirname "$base/$i")" && pwd -P)
            t=${p#"$(pwd -P)"/}
            t=${t%%/*}
            [ "$t" != "$d" ] && echo "$d $t"
            break
          fi
        done
      done
    done
  done | sort -u
}

draw() {
  { echo "ROOMS $ROOMS"
    for r in $ROOMS; do echo "CAP $r $(caption "$r")"; done
    room_edges | sed 's/^/RE /'
    top_edges | sed 's/^/TE /'
  } | awk '
  function box(cls, x, y, w, h) { printf "<rect class=\"%s\" x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" rx=\"6\"/>\n", cls, x, y, w, h }
  function text(cls, x, y, s, anchor) {
    gsub(/&/, "\\&amp;", s); gsub(/</, "\\&lt;", s); gsub(/>/, "\\&gt;", s)
    printf "<text class=\"%s\" x=\"%d\" y=\"%d\"%s>%s</text>\n", cls, x, y, anchor ? " text-anchor=\"middle\"" : "", s
  }
  $1 == "ROOMS" { nr = NF - 1; for (i = 2; i <= NF; i++) { room[i - 2] = $i; rank[$i] = i - 2 }; next }
  $1 == "CAP" { c = $0; sub(/^CAP [a-z]+ /, "", c); cap[$2] = c; next }
  $1 == "RE" { ne++; ea[ne] = $2; eb[ne] = $3; next }
  $1 == "TE" { nt++; ta[nt] = $2; tb[nt] = $3; next }
  END {
    RH = 36; GAP = 12; RX = 165; RW = 340          # a room row; rooms at x RX .. RX+RW
    top = 232                                       # the highest room row
    for (i = 0; i < nr; i++) ry[room[i]] = top + (nr - 1 - i) * (RH + GAP)
    refb = top + nr * (RH + GAP) + 6               # the bottom of the ref/ frame
    archy = refb + 26; H = archy + 70
    print "<?xml version=\"1.0\" encoding=\"UTF-8\"?>"
    print "<!-- doc/img/layout.svg: the rooms of the source tree and which way they depend, drawn by"
    print "     tools/draw_layout.sh from the #include lines (an arrow A -> B: a file of A includes a"
    print "     header of B); tests/cli_layout.sh checks the rules and that this picture is current. -->"
    printf "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"820\" height=\"%d\" viewBox=\"0 0 820 %d\" font-family=\"sans-serif\">\n", H, H
    print "<defs>"
    print "  <marker id=\"a\" viewBox=\"0 0 10 10\" refX=\"10\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\" orient=\"auto-start-reverse\">"
    print "    <path d=\"M0,0 L10,5 L0,10 z\" fill=\"#444\"/>"
    print "  </marker>"
    print "  <style>"
    print "    .box { fill: #ffffff; stroke: #444; stroke-width: 1.5; }"
    print "    .ref { fill: #eaf2fb; stroke: #1f5fb4; stroke-width: 1.5; fill-opacity: 0.5; }"
    print "    .fix { fill: #fdeeee; stroke: #b4321f; stroke-width: 1.5; }"
    print "    .arc { fill: #eef7ea; stroke: #2f7d1f; stroke-width: 1.5; }"
    print "    .brg { fill: #fff6e0; stroke: #b47d1f; stroke-width: 1.5; }"
    print "    .t { font-size: 14px; font-weight: bold; }"
    print "    .s { font-size: 11px; fill: #333; }"
    print "    .e { stroke: #444; stroke-width: 1.2; fill: none; marker-end: url(#a); }"
    print "    .r { stroke: #1f5fb4; stroke-width: 1.0; fill: none; marker-end: url(#a); }"
    print "  </style>"
    print "</defs>"
    print "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>"
    text("t", 20, 26, "MoLA in C: the rooms and which way they depend (A → B: A includes B)", 0)

    # the folders
    box("box", 250, 44, 320, 44); text("t", 410, 63, "cli/   build/mola", 1)
    text("s", 410, 80, "one file per subcommand", 1)
    box("brg", 120, 112, 260, 44); text("t", 250, 131, "conform/   libmola_conform.a", 1)
    text("s", 250, 148, "the golden-vector runner (both engines)", 1)
    box("brg", 440, 112, 260, 44); text("t", 570, 131, "quant/   libmola_quant.a", 1)
    text("s", 570, 148, "float model + calibration → .q8", 1)
    box("ref", 20, 180, 500, refb - 180)
    text("t", 36, 200, "ref/   libmola_ref.a — the float engine (C11, OpenBLAS)", 0)
    text("s", 36, 216, "a room includes only itself and the rooms below it", 0)
    fy = 300
    box("fix", 560, fy, 230, 130); text("t", 575, fy + 22, "fixed/   libmola_fixed.a", 0)
    text("s", 575, fy + 42, "the integer engine (C99):", 0)
    text("s", 575, fy + 58, "int8 kernels, requantisation,", 0)
    text("s", 575, fy + 74, "the .q8 reader, the whole pipeline;", 0)
    text("s", 575, fy + 90, "no float, no libm, no malloc;", 0)
    text("s", 575, fy + 106, "runs on the devices (cortexm/)", 0)
    box("arc", 20, archy, 770, 50)
    text("t", 36, archy + 20, "arch/   libmola_arch.a — what both engines share (C99, integers only)", 0)
    text("s", 36, archy + 38, "sizes, layer lists + tensor names, the layer/shape walker, DDIM timesteps and the ᾱ₀ rule, step-size modes, the noise generator", 0)

    # the ref/ rooms and their arrows down the left margin, one lane per distance
    for (i = 0; i < nr; i++) {
      r = room[i]; box("box", RX, ry[r], RW, RH)
      text("t", RX + 10, ry[r] + 16, r, 0); text("s", RX + 10, ry[r] + 30, cap[r], 0)
    }
    # lanes: the shorter arrows first, each in the innermost lane where it overlaps no other
    nl = 0
    for (d = 1; d < nr; d++)
      for (k = 1; k <= ne; k++) {
        a = ea[k]; b = eb[k]
        if (!(a in rank) || !(b in rank)) {
          if (d == 1) { print "draw_layout: unknown room in " a " -> " b > "/dev/stderr"; bad = 1 }
          continue
        }
        if (rank[a] - rank[b] != d) continue
        lo = rank[b]; hi = rank[a]
        for (l = 0; l < nl; l++) {
          free = 1
          for (j = 1; j <= used[l]; j++) if (lo < uhi[l, j] && ulo[l, j] < hi) { free = 0; break }
          if (free) break
        }
        if (l == nl) nl++
        used[l]++; ulo[l, used[l]] = lo; uhi[l, used[l]] = hi
        lane = RX - 8 - 9 * l
        y1 = ry[a] + 8 + 3 * rank[b]; y2 = ry[b] + 28 - 3 * rank[a]
        printf "<path class=\"r\" d=\"M%d,%d L%d,%d L%d,%d L%d,%d\"/>\n", RX, y1, lane, y1, lane, y2, RX, y2
      }

    # the arrows between the folders: one route per pair
    route["cli conform"] = "M350,88 L300,112"
    route["cli quant"] = "M470,88 L520,112"
    route["cli ref"] = "M260,88 L90,150 L90,180"
    route["cli fixed"] = "M560,88 L740,112 L740,300"
    route["cli arch"] = "M570,76 L800,76 L800," archy
    route["conform quant"] = "M380,134 L440,134"
    route["conform ref"] = "M200,156 L200,180"
    route["conform fixed"] = "M330,156 L600,300"
    route["conform arch"] = "M125,156 L125,166 L10,166 L10," archy
    route["quant ref"] = "M540,156 L470,180"
    route["quant fixed"] = "M640,156 L660,300"
    route["quant arch"] = "M690,156 L690,230 L545,230 L545," archy
    route["ref arch"] = "M275," refb " L275," archy
    route["fixed arch"] = "M770,430 L770," archy
    for (k = 1; k <= nt; k++) {
      p = ta[k] " " tb[k]
      if (!(p in route)) { print "draw_layout: no route for " p " (add one to tools/draw_layout.sh)" > "/dev/stderr"; bad = 1; continue }
      printf "<path class=\"e\" d=\"%s\"/>\n", route[p]
      if (p == "ref fixed" || p == "fixed ref") crossed = 1
    }
    if (!crossed) {
      text("s", 560, 470, "ref/ ⇸ fixed/, fixed/ ⇸ ref/:", 0)
      text("s", 560, 486, "neither includes the other; only", 0)
      text("s", 560, 502, "the bridges (quant/, conform/) and", 0)
      text("s", 560, 518, "cli/ see both", 0)
    }
    print "</svg>"
    exit bad
  }'
}

if [ -n "$out" ]; then
  tmp="$out.tmp.$$"
  if draw > "$tmp"; then mv "$tmp" "$out"; else rm -f "$tmp"; exit 2; fi
else
  draw
fi
