/* cmd_synth.c — `mola synth --out DIR [--count N] [--seed S] [--threads K]`:
 * write a procedural HumanML3D-format corpus (ref/data/synth.h) and print a
 * summary: clips per family, foot-skate ratio, time. */
#include <stdio.h>

#include "data/synth.h"
#include "io/util.h"
#include "cli.h"

int cmd_synth(int argc, char **argv)
{
    const char *out = NULL;
    long count = 1000, seed = 0, threads = 2;
    cli_opt opts[] = {
        { "--out", OPT_STR, &out, 0, 0, 1 },
        { "--count", OPT_INT, &count, 1, 1000000, 0 },
        { "--seed", OPT_INT, &seed, 0, 2147483647.0, 0 },
        { "--threads", OPT_INT, &threads, 1, 64, 0 },
    };
    if (cli_parse(argc, argv, opts, 4)) return 2;
    synth_summary s;
    if (synth_corpus(out, count, (uint64_t)seed, (int)threads, &s)) return 2;
    printf("synth: %ld clips, %ld feature rows (%.1f min at 20 fps) in %s\n", s.clips, s.rows, s.rows / 20.0 / 60.0, out);
    printf("synth: statures %.2f .. %.2f m\n", s.min_height, s.max_height);
    for (int f = 0; f < SYN_N_FAMILIES; f++) printf("  %-16s %6ld\n", synth_family_name(f), s.per_family[f]);
    printf("synth: foot skate %.3f %% of frame pairs (%ld of %ld; joints 10, 11: below 0.05 m in both frames and "
           "faster than 0.5 m/s)\n",
           100.0 * s.skate_frames / (s.skate_pairs ? s.skate_pairs : 1), s.skate_frames, s.skate_pairs);
    printf("synth: %.2f s with %d threads (%.0f clips/s)\n", s.seconds, s.threads, s.clips / (s.seconds > 0 ? s.seconds : 1e-9));
    return 0;
}
