/* cmd_synth.c — `mola synth --out DIR [--count N] [--seed S] [--threads K]
 * [--families v1|v2]`: write a procedural HumanML3D-format corpus
 * (ref/data/synth.h) and print a summary: clips per family, foot-skate ratio,
 * time.  `mola synth --list [--families v1|v2]` prints the families of a set
 * with an example caption each and writes nothing.  The family set v1 is the
 * one the committed bundled model was trained on (doc/data.md). */
#include <stdio.h>

#include "data/synth.h"
#include "io/util.h"
#include "cli.h"

static int list_families(int version)
{
    int n = synth_n_families(version);
    printf("synth: family set v%d, %d families (a clip's family is its index modulo %d)\n", version, n, n);
    for (int f = 0; f < n; f++) {
        char cap[SYNTH_CAPTION_LEN];
        synth_example_caption(cap, sizeof cap, version, f);
        printf("  %2d %-16s %s\n", f, synth_family_name(f), cap);
    }
    return 0;
}

int cmd_synth(int argc, char **argv)
{
    const char *out = NULL, *families = "v2";
    long count = 1000, seed = 0, threads = 2;
    int list = 0;
    cli_opt opts[] = {
        { "--out", OPT_STR, &out, 0, 0, 0, NULL },
        { "--count", OPT_INT, &count, 1, 1000000, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 2147483647.0, 0, NULL },
        { "--threads", OPT_INT, &threads, 1, 64, 0, NULL },
        { "--families", OPT_STR, &families, 0, 0, 0, NULL },
        { "--list", OPT_FLAG, &list, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 6)) return 2;
    int version = synth_version_parse(families);
    if (!version) {
        mola_error("--families: '%s' is not a family set (v1 or v2)", families);
        return 2;
    }
    if (list) return list_families(version);
    if (!out) {
        mola_error("missing --out");
        return 2;
    }
    synth_summary s;
    if (synth_corpus(out, count, (uint64_t)seed, version, (int)threads, &s)) return 2;
    printf("synth: %ld clips, %ld feature rows (%.1f min at 20 fps) in %s\n", s.clips, s.rows, s.rows / 20.0 / 60.0, out);
    printf("synth: statures %.2f .. %.2f m\n", s.min_height, s.max_height);
    for (int f = 0; f < s.n_families; f++) printf("  %-16s %6ld\n", synth_family_name(f), s.per_family[f]);
    printf("synth: family set v%d (%d families)\n", s.version, s.n_families);
    printf("synth: foot skate %.3f %% of frame pairs (%ld of %ld; joints 10, 11: below 0.05 m in both frames and "
           "faster than 0.5 m/s)\n",
           100.0 * s.skate_frames / (s.skate_pairs ? s.skate_pairs : 1), s.skate_frames, s.skate_pairs);
    printf("synth: %.2f s with %d threads (%.0f clips/s)\n", s.seconds, s.threads, s.clips / (s.seconds > 0 ? s.seconds : 1e-9));
    return 0;
}
