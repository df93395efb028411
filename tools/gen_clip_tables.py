#!/usr/bin/python3
"""gen_clip_tables.py — generate the Unicode and HTML tables of the CLIP tokenizer in C.

  /usr/bin/python3 tools/gen_clip_tables.py        # rewrites ref/text/clip_unicode.c and ref/text/clip_entities.c

CLIP's tokenizer (openai/CLIP clip/simple_tokenizer.py; doc/text.md, "CLIP
text encoder") runs Python's html.unescape, str.strip, str.lower and the
`regex` module's pattern with \\s, \\p{L} and \\p{N}.  ref/text/clip_tokenizer.c
reproduces them from tables made here from the very functions it mirrors,
so each table is exactly what this Python and this `regex` do:

  ref/text/clip_unicode.c
    clip_class_start/clip_class_kind  the class of every code point under the
                      split pattern, as the `regex` module (Debian's
                      python3-regex) matches it with IGNORECASE: letter
                      ([\\p{L}]), number ([\\p{N}]), space (\\s), other
                      ([^\\s\\p{L}\\p{N}]) or none (U+0345 matches no
                      alternative under IGNORECASE and is skipped);
    clip_isspace      the code points of str.isspace (str.strip);
    clip_lower_from/clip_lower_to  the single-code-point mappings of
                      str.lower (U+0130 -> "i" U+0307 and U+03A3, the final
                      sigma, are coded by hand in ref/text/clip_tokenizer.c);
    clip_ci_start/clip_ci_end, clip_cased_start/clip_cased_end
                      the Case_Ignorable and Cased ranges that str.lower's
                      Final_Sigma rule reads, found by asking str.lower itself
                      ("A" + c + "\\u03a3" ends in a final sigma iff c is
                      case-ignorable or cased, " " + c + "\\u03a3" iff c is
                      cased and not case-ignorable);
  ref/text/clip_entities.c
    clip_entity_name/clip_entity_value  html.entities.html5, sorted by name
                      (the table html.unescape uses, 2231 names);
    clip_charref_num/clip_charref_value and clip_invalid_cp
                      html's _invalid_charrefs and _invalid_codepoints.

The generated files say which Python, Unicode database and `regex` made
them; tests/test_clip.c checks the tokenizer against tools/clip_torch.py
(which uses the same libraries) on a few hundred captions.
"""
import html
import html.entities
import sys
import unicodedata

import regex

OUT_UNI = "ref/text/clip_unicode.c"
OUT_ENT = "ref/text/clip_entities.c"
MAXCP = 0x110000

# The class codes, shared with ref/text/clip_tokenizer.c (enum clip_class in ref/text/clip.h).
OTHER, LETTER, NUMBER, SPACE, NONE = 0, 1, 2, 3, 4


def is_surrogate(c):
    return 0xD800 <= c <= 0xDFFF


def classes():
    letter = regex.compile(r"[\p{L}]", regex.IGNORECASE)
    number = regex.compile(r"[\p{N}]", regex.IGNORECASE)
    other = regex.compile(r"[^\s\p{L}\p{N}]", regex.IGNORECASE)
    space = regex.compile(r"\s")
    kinds = []
    for c in range(MAXCP):
        if is_surrogate(c):
            kinds.append(NONE)  # never in a decoded text
            continue
        ch = chr(c)
        hits = [k for k, p in ((LETTER, letter), (NUMBER, number), (SPACE, space), (OTHER, other)) if p.match(ch)]
        if len(hits) > 1:
            sys.exit(f"U+{c:04X} is in two classes {hits}")
        kinds.append(hits[0] if hits else NONE)
    return kinds


def runs(flags):
    """[start, end) ranges where flags[c] is true."""
    out, start = [], None
    for c, f in enumerate(flags):
        if f and start is None:
            start = c
        elif not f and start is not None:
            out.append((start, c))
            start = None
    if start is not None:
        out.append((start, len(flags)))
    return out


def sigma_sets():
    ci, cased = [False] * MAXCP, [False] * MAXCP
    for c in range(MAXCP):
        if is_surrogate(c):
            continue
        ch = chr(c)
        t1 = ("A" + ch + "\u03a3").lower().endswith("\u03c2")  # CI or cased
        t2 = (" " + ch + "\u03a3").lower().endswith("\u03c2")  # cased and not CI
        ci[c] = t1 and not t2
        cased[c] = t2  # only consulted for code points that are not CI
    return ci, cased


def lower_pairs():
    pairs = []
    for c in range(MAXCP):
        if is_surrogate(c) or c in (0x130, 0x3A3):
            continue
        lo = chr(c).lower()
        if lo != chr(c):
            if len(lo) != 1:
                sys.exit(f"U+{c:04X} lowers to {len(lo)} code points: extend ref/text/clip_tokenizer.c")
            pairs.append((c, ord(lo)))
    if chr(0x130).lower() != "i\u0307" or chr(0x3A3).lower() != "\u03c3":
        sys.exit("U+0130 / U+03A3 lower differently than ref/text/clip_tokenizer.c codes by hand")
    return pairs


def c_str(s):
    b = s.encode("utf-8")
    return '"' + "".join(chr(x) if 32 <= x < 127 and chr(x) not in '"\\?' else "\\%03o" % x for x in b) + '"'


def u32_rows(vals, per=10):
    return ",\n".join("    " + ", ".join("0x%x" % v for v in vals[i:i + per]) for i in range(0, len(vals), per))


def provenance():
    return (f"Python {sys.version.split()[0]}, unicodedata {unicodedata.unidata_version}, "
            f"regex {regex.__version__}")


def write_unicode():
    kinds = classes()
    starts, ks = [0], [kinds[0]]
    for c in range(1, MAXCP):
        if kinds[c] != kinds[c - 1]:
            starts.append(c)
            ks.append(kinds[c])
    spaces = [c for c in range(MAXCP) if not is_surrogate(c) and chr(c).isspace()]
    pairs = lower_pairs()
    ci, cased = sigma_sets()
    ci_r, cased_r = runs(ci), runs(cased)
    with open(OUT_UNI, "w") as f:
        f.write("/* clip_unicode.c — GENERATED by tools/gen_clip_tables.py; do not edit.\n"
                f" * From {provenance()}.\n"
                " * The tables of ref/text/clip_tokenizer.c (declared in ref/text/clip.h): the split\n"
                " * classes of the `regex` pattern, str.isspace, str.lower, and the Case_Ignorable /\n"
                " * Cased sets of its Final_Sigma rule (doc/text.md, \"CLIP text encoder\"). */\n"
                "#include <stdint.h>\n\n#include \"clip.h\"\n\n")
        f.write(f"/* class runs: code points [start[i], start[i+1]) have kind[i] (enum clip_class) */\n")
        f.write(f"const int clip_class_n = {len(starts)};\n")
        f.write("const uint32_t clip_class_start[] = {\n" + u32_rows(starts) + "\n};\n")
        f.write("const uint8_t clip_class_kind[] = {\n" +
                ",\n".join("    " + ", ".join(str(k) for k in ks[i:i + 30]) for i in range(0, len(ks), 30)) +
                "\n};\n\n")
        f.write(f"/* str.isspace, sorted */\nconst int clip_isspace_n = {len(spaces)};\n")
        f.write("const uint32_t clip_isspace[] = {\n" + u32_rows(spaces) + "\n};\n\n")
        f.write(f"/* str.lower of one code point, sorted by from (U+0130, U+03A3 by hand) */\n")
        f.write(f"const int clip_lower_n = {len(pairs)};\n")
        f.write("const uint32_t clip_lower_from[] = {\n" + u32_rows([a for a, _ in pairs]) + "\n};\n")
        f.write("const uint32_t clip_lower_to[] = {\n" + u32_rows([b for _, b in pairs]) + "\n};\n\n")
        for name, r in (("ci", ci_r), ("cased", cased_r)):
            f.write(f"/* {name} ranges [start, end) */\nconst int clip_{name}_n = {len(r)};\n")
            f.write(f"const uint32_t clip_{name}_start[] = {{\n" + u32_rows([a for a, _ in r]) + "\n};\n")
            f.write(f"const uint32_t clip_{name}_end[] = {{\n" + u32_rows([b for _, b in r]) + "\n};\n")
    print(f"{OUT_UNI}: {len(starts)} class runs, {len(spaces)} spaces, {len(pairs)} lower pairs, "
          f"{len(ci_r)} CI ranges, {len(cased_r)} cased ranges")


def write_entities():
    names = sorted(html.entities.html5, key=lambda k: k.encode("utf-8"))
    refs = sorted(html._invalid_charrefs.items())
    bad = sorted(html._invalid_codepoints)
    with open(OUT_ENT, "w") as f:
        f.write("/* clip_entities.c — GENERATED by tools/gen_clip_tables.py; do not edit.\n"
                f" * From {provenance()}.\n"
                " * What html.unescape knows (doc/text.md, \"CLIP text encoder\"): the HTML5\n"
                " * named character references (html.entities.html5, names sorted bytewise,\n"
                " * with and without the ';' where the standard has both) and the numeric\n"
                " * references it replaces or drops (html._invalid_charrefs, _invalid_codepoints). */\n"
                "#include <stdint.h>\n\n#include \"clip.h\"\n\n")
        f.write(f"const int clip_entity_n = {len(names)};\n")
        f.write("const char *const clip_entity_name[] = {\n" +
                "\n".join(f"    {c_str(n)}," for n in names) + "\n};\n")
        f.write("const char *const clip_entity_value[] = {\n" +
                "\n".join(f"    {c_str(html.entities.html5[n])}," for n in names) + "\n};\n\n")
        f.write(f"const int clip_charref_n = {len(refs)};\n")
        f.write("const uint32_t clip_charref_num[] = {\n" + u32_rows([a for a, _ in refs]) + "\n};\n")
        f.write("const uint32_t clip_charref_value[] = {\n" + u32_rows([ord(b) for _, b in refs]) + "\n};\n\n")
        f.write(f"const int clip_invalid_cp_n = {len(bad)};\n")
        f.write("const uint32_t clip_invalid_cp[] = {\n" + u32_rows(bad) + "\n};\n")
    if any(len(v) != 1 for _, v in refs):
        sys.exit("an _invalid_charrefs value is not one code point")
    print(f"{OUT_ENT}: {len(names)} entities, {len(refs)} charrefs, {len(bad)} invalid code points")


if __name__ == "__main__":
    write_unicode()
    write_entities()
