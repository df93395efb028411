#!/bin/sh
# cli_pictures.sh BUILD — the pictures say what the motion does (ref/draw/render.c,
# cli/cmd_describe.c, cli/cmd_edit.c), one check per property, each by parsing the SVG
# (Python's xml.etree) and looking at the element:
#   - the animated SVG has a head (a circle whose cx / cy are animated);
#   - its footer lies under the legend, not on it (no overlapping boxes);
#   - a height-only target (x = z = 0) is drawn above its joint, not at the world origin;
#   - the edit filmstrip is titled with the caption;
#   - the targets of path:circle lie inside the top-view panel;
#   - describe says "below the head" for a wrist under the head, never "-0.xx m above".
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
PY=/usr/bin/python3
T=$(mktemp -d "${TMPDIR:-/tmp}/mola-pictures.XXXXXX")
trap 'rm -rf "$T"' EXIT INT TERM
. tests/lib_cli.sh

"$MOLA" synth --out "$T/c" --count 4 --families v1 --quiet >/dev/null 2>&1 || bad synth
J="$T/c/new_joints/000000.npy" # family 0: a walk

# ---- the animated SVG: head, footer under the legend ----
"$MOLA" render --joints "$J" --animate --out "$T/a.svg" 2>"$T/e" || bad render_animate "$(cat "$T/e")"
if $PY - "$T/a.svg" <<'EOF'
import sys, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
r = ET.parse(sys.argv[1]).getroot()
heads = [c for c in r.iter(ns + "circle") if c.get("class") == "head"]
assert len(heads) == 1, "%d head circles" % len(heads)
anim = {a.get("attributeName"): a.get("values").split(";") for a in heads[0].iter(ns + "animate")}
assert set(anim) == {"cx", "cy"}, anim.keys()
assert len(set(anim["cx"])) > 5, "the head does not move"
EOF
then ok animate_has_head; else bad animate_has_head; fi
# a narrow motion (a figure standing still) makes the narrowest picture: the footer must still clear the legend
$PY - "$J" "$T/still.npy" <<'EOF'
import sys, numpy as np
j = np.load(sys.argv[1]); np.save(sys.argv[2], np.repeat(j[:1], 30, axis=0).astype(np.float32))
EOF
"$MOLA" render --joints "$T/still.npy" --animate --out "$T/s.svg" 2>"$T/e" || bad render_still "$(cat "$T/e")"
if $PY - "$T/a.svg" "$T/s.svg" <<'EOF'
import sys, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
CHAR_W, H = 6.5, 12  # 11 px sans text: at most 6.5 px a character
def box(t):
    x, y = float(t.get("x")), float(t.get("y"))
    return (x, y - H, x + CHAR_W * len(t.text), y)
for f in sys.argv[1:]:
    r = ET.parse(f).getroot()
    texts = list(r.iter(ns + "text"))
    # by their words, not their markup: the footer ends in "loops", the legend names the chains
    foot = [box(t) for t in texts if t.text.endswith(", loops")]
    leg = [box(t) for t in texts if t.text in ("left leg", "right leg", "spine", "left arm", "right arm")]
    assert len(foot) == 1 and len(leg) == 5, (len(foot), len(leg))
    W = float(r.get("width"))
    for b in leg + foot:
        assert b[2] <= W, "%s: text beyond the width %g: %s" % (f, W, b)
        for l in leg:
            if b is l: continue
            overlap = b[0] < l[2] and l[0] < b[2] and b[1] < l[3] and l[1] < b[3]
            assert not overlap, "%s: %s overlaps %s" % (f, b, l)
EOF
then ok animate_footer_clear_of_legend; else bad animate_footer_clear_of_legend; fi

# ---- a height-only target: above its joint, not at the world origin ----
# the left wrist (joint 20) held at 1.9 m on every frame, x = z = 0; the walk has travelled
# metres away from the origin, so a cross at x = z = 0 would sit far from the figure
$PY - "$J" "$T/ctl.npy" <<'EOF'
import sys, numpy as np
j = np.load(sys.argv[1]); c = np.zeros_like(j, dtype=np.float32); c[:, 20, 1] = 1.9
np.save(sys.argv[2], c)
EOF
"$MOLA" render --joints "$J" --control "$T/ctl.npy" --every 10 --out "$T/h.svg" 2>"$T/e" || bad render_ctl "$(cat "$T/e")"
if $PY - "$T/h.svg" "$J" <<'EOF'
import sys, re, numpy as np, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
r = ET.parse(sys.argv[1]).getroot()
j = np.load(sys.argv[2])
# the cells: every <g> holds one figure (its polylines) and the crosses (purple paths)
cells = [g for g in r.iter(ns + "g")]
assert len(cells) >= 5
far = 0
for g in cells:
    lines = [p for p in g.iter(ns + "polyline")]
    xs = [float(v.split(",")[0]) for p in lines for v in p.get("points").split()]
    crosses = [p for p in g.iter(ns + "path") if p.get("stroke") == "#9b00c8"]
    assert len(crosses) == 1, len(crosses)
    x0 = float(re.match(r"M([-0-9.]+)", crosses[0].get("d")).group(1)) + 5  # the cross's centre
    # on the figure's own column: within its drawn width (plus an arm's length)
    assert min(xs) - 60 <= x0 <= max(xs) + 60, (x0, min(xs), max(xs))
# and the top view draws no cross for a target without a ground position
top = [p for p in r if p.tag == ns + "path" and p.get("stroke") == "#9b00c8"]
assert not top, "%d height-only crosses in the top view" % len(top)
EOF
then ok height_only_target_on_its_joint; else bad height_only_target_on_its_joint; fi

# ---- edit: the filmstrip's title is the caption; path:circle fits the top view ----
CAP="a person walks in a circle"
if "$MOLA" edit --text "$CAP" --control path:circle --steps 2 --out "$T/ed" --quiet >"$T/o" 2>"$T/e"; then
  if $PY - "$T/ed/filmstrip.svg" "$CAP" <<'EOF'
import sys, re, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
r = ET.parse(sys.argv[1]).getroot()
title = [t for t in r if t.tag == ns + "text"][0].text
assert sys.argv[2] in title, title
EOF
  then ok edit_title_is_caption; else bad edit_title_is_caption; fi
  # the circle's targets under a figure that stands still: the panel must fit the targets, not only the pelvis
  $PY - "$J" "$T/ed/control.npy" "$T/still2.npy" <<'EOF'
import sys, numpy as np
j, c = np.load(sys.argv[1]), np.load(sys.argv[2])
np.save(sys.argv[3], np.repeat(j[:1], len(c), axis=0).astype(np.float32))
EOF
  "$MOLA" render --joints "$T/still2.npy" --control "$T/ed/control.npy" --out "$T/circle.svg" 2>"$T/e" || bad render_circle "$(cat "$T/e")"
  if $PY - "$T/ed/filmstrip.svg" "$T/circle.svg" <<'EOF'
import sys, re, xml.etree.ElementTree as ET
ns = "{http://www.w3.org/2000/svg}"
for f in sys.argv[1:]:
    r = ET.parse(f).getroot()
    panel = [e for e in r if e.tag == ns + "rect" and e.get("fill") == "#f7f7f2"][0]
    x0, y0 = float(panel.get("x")), float(panel.get("y"))
    x1, y1 = x0 + float(panel.get("width")), y0 + float(panel.get("height"))
    crosses = [e for e in r if e.tag == ns + "path" and e.get("stroke") == "#9b00c8"]  # top-level: the top view's
    assert len(crosses) > 10, len(crosses)
    for c in crosses:
        v = [float(a) for a in re.findall(r"[-0-9.]+", c.get("d"))]
        for x, y in zip(v[0::2], v[1::2]):
            assert x0 <= x <= x1 and y0 <= y <= y1, "%s: cross at %g, %g outside the panel" % (f, x, y)
EOF
  then ok path_circle_fits_top_view; else bad path_circle_fits_top_view; fi
else
  bad edit_path_circle "$(cat "$T/e")"
fi

# ---- describe: a wrist under the head is "below", never a negative "above" ----
"$MOLA" describe --joints "$J" >"$T/d" 2>&1
if grep -q "m below the head" "$T/d" && ! grep -q -- "-[0-9.]* m above" "$T/d" &&
   ! grep -q -- "-[0-9.]* m below" "$T/d"; then ok describe_below_the_head
else bad describe_below_the_head "$(cat "$T/d")"; fi
